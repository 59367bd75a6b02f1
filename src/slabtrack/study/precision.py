"""Runs that stop at a target precision of the CoV (docs/theory.md §13.4).

It sits with the statistics (layer ``presentation``, tests/test_layers.py): its decisions are
the multi-fidelity intervals of :mod:`slabtrack.stats.multifidelity`; it drives the Monte Carlo runner.

A precision run of one configuration is a folder with two ordinary Monte Carlo stores and a
manifest::

    STORE/precision.json   target, caps, seed, the rounds run so far
    STORE/dynamic          dynamic passages (with their companions qs_*), indices 0..n-1
    STORE/companion        companion-only samples (qs_obs_*), indices 0..N-1

It runs in rounds: dynamic samples in whole lane groups of 4, companion samples as needed,
until the 95 % interval of the CoV of each of :data:`TARGETS` has a relative half-width
(hi - lo) / (2 CoV) <= the target, or the caps are reached. The multi-fidelity estimators
(:func:`slabtrack.stats.multifidelity.mf_describe`) use the n dynamic samples and their companions plus
the companion-only samples n..N-1.

Every decision (the next n and N) is a deterministic function of the stored results and of
a deterministic cost ratio (:func:`cost_ratio`), never of wall-clock timings, so a run is
bit-identical across executors, worker counts and interruptions (resume).
"""

from __future__ import annotations

import itertools
import json
import math
import shutil
import sys
from pathlib import Path

import numpy as np

from ..base.errors import ConfigError
from ..mc.confighash import config_hash
from ..solve.quasistatic import QS_PREFIX

__all__ = ["TARGETS", "PrecisionSpec", "run_to_precision", "run_precision", "run_study_precision",
           "is_precision_store", "precision_summary", "precision_study_rows", "check_precision_options", "cost_ratio"]

#: The four paper quantities whose CoV intervals the run drives to the target.
TARGETS = ("obs_rail_displacement", "obs_slab_displacement", "obs_rail_moment", "obs_slab_moment")
LANE_GROUP = 4
FIRST_DYNAMIC = 32        # dynamic samples of the first round (8 lane groups)
FIRST_COMPANION = 2048    # companion samples of the first round
MAX_COMPANION = 2 ** 17   # cap of the companion samples per cell
N_BOOT = 1000
_FORMAT = "slabtrack-precision-run"
#: Dynamic steps per companion-only sample of equal cost (measured, docs/performance.md:
#: 0.17 s dynamic at 31 557 steps vs 0.3 ms companion on the paper mesh).
STEPS_PER_COMPANION = 60.0


def is_precision_store(path, study: bool = False) -> bool:
    """Whether ``path`` is a precision run (``study``: a study store run with --precision)."""
    if study:
        try:
            return json.loads((Path(path) / "study.json").read_text()).get("mode") == "precision"
        except (OSError, ValueError):
            return False
    p = Path(path) / "precision.json"
    if not p.is_file():
        return False
    try:
        return json.loads(p.read_text()).get("format") == _FORMAT
    except (OSError, ValueError):
        return False


def check_precision_options(precision, max_samples) -> tuple[float, int]:
    """Validated (target, max_samples); one-line ConfigError naming the option otherwise."""
    if isinstance(precision, bool) or not isinstance(precision, (int, float)) or not 0 < precision < 1:
        raise ConfigError("--precision", precision, "must lie strictly between 0 and 1 (relative half-width of the CoV interval)")
    if max_samples is None:
        max_samples = 4096
    if isinstance(max_samples, bool) or not isinstance(max_samples, int) or max_samples < LANE_GROUP:
        raise ConfigError("--max-samples", max_samples, f"must be an integer >= {LANE_GROUP} (one lane group of dynamic samples)")
    return float(precision), int(max_samples)


def _check_budget_options(n, precision, max_samples) -> None:
    """-n and --precision exclude each other; --max-samples needs --precision; the target's range."""
    if n is not None and precision is not None:
        raise ConfigError("--precision", precision, "cannot be combined with -n (fixed budget); give one of them")
    if precision is None and max_samples is not None:
        raise ConfigError("--max-samples", max_samples, "only used with --precision")
    if precision is not None:
        check_precision_options(precision, max_samples)


def check_mode(n, precision, max_samples, keep=(), store=None, force=False) -> None:
    """The CLI's choice between the fixed budget (-n) and the precision target."""
    if n is None and precision is None:
        raise ConfigError("-n/--precision", None, "give a sample count (-n) or a precision target (--precision)")
    _check_budget_options(n, precision, max_samples)
    if precision is not None:
        if keep:
            raise ConfigError("--keep-history", list(keep), "not available with --precision")
    elif store is not None and is_precision_store(store):
        raise ConfigError("-n", n, f"{store} was made with --precision; use --precision to continue it "
                          "(or remove it yourself: -n --force never deletes a precision run)")


def check_study_mode(n, precision, max_samples, store) -> None:
    """The study command's choice between -n and --precision (an -n study may use the file's n)."""
    _check_budget_options(n, precision, max_samples)
    if precision is None and store is not None and is_precision_store(store, study=True):
        raise ConfigError("-n", n, f"{store} was made with --precision; use --precision to continue it")


def check_companion_useful(cfg: dict) -> None:
    """A precision run needs a random stiffness: with only the irregularity random (or nothing)
    the quasi-static companion is the same for every sample and helps no output."""
    rnd = cfg.get("random")
    if rnd is None:
        raise ConfigError("--precision", "random", "needs a random bed or pad stiffness ([random]): the quasi-static "
                          "companion is otherwise the same for every sample; use -n")
    for spec in (rnd, rnd.get("pad") or {}):
        if spec and spec.get("sampling", "mc") != "mc":
            raise ConfigError("random.sampling", spec.get("sampling"), "must be 'mc' for --precision (an LHS/Sobol "
                              "design depends on the final sample count, which a precision run does not know)")


def cost_ratio(model) -> float:
    """Cost of a dynamic passage in companion-only samples (deterministic: from the step count)."""
    return max(1.0, model.n_steps / STEPS_PER_COMPANION)


class PrecisionSpec:
    """Target and caps of a precision run."""

    def __init__(self, target: float, max_samples: int, max_companion: int = MAX_COMPANION):
        self.target, self.max_samples, self.max_companion = float(target), int(max_samples), int(max_companion)

    def to_dict(self) -> dict:
        return {"target": self.target, "max_samples": self.max_samples, "max_companion": self.max_companion}


def _manifest(path: Path) -> dict:
    return json.loads((path / "precision.json").read_text())


def _write_manifest(path: Path, data: dict) -> None:
    tmp = path / ".precision.json.tmp"
    tmp.write_text(json.dumps(data, indent=1))
    tmp.replace(path / "precision.json")


def prepare_store(path, cfg: dict, spec: PrecisionSpec, seed: int, *, resume: bool, force: bool) -> Path:
    """Create (or check for resuming) the precision-run folder; nothing is deleted without ``force``."""
    from ..mc.store import _is_store, check_resumable, create_store

    path = Path(path)
    meta = {"format": _FORMAT, "version": 1, "config_hash": config_hash(cfg), "seed": int(seed), **spec.to_dict(),
            "rounds": []}
    if path.exists() and any(path.iterdir()):
        if is_precision_store(path):
            old = _manifest(path)
            if resume and not force:
                same = {k: old.get(k) for k in ("config_hash", "seed", "target", "max_samples", "max_companion")}
                want = {k: meta[k] for k in same}
                if same != want:
                    diff = [k for k in same if same[k] != want[k]]
                    raise ConfigError("--resume", str(path), f"the stored precision run differs in {', '.join(diff)}; nothing was changed")
                check_resumable(path / "dynamic", cfg, spec.max_samples, seed)
                check_resumable(path / "companion", cfg, spec.max_companion, seed)
                return path
            if not force:
                raise ConfigError("store", str(path), "exists; use --force to overwrite or --resume to continue")
            shutil.rmtree(path)
        elif _is_store(path):
            if not force:
                raise ConfigError("--precision", str(path), "the store was made with -n (a fixed sample count); "
                                  "use --force to replace it, or -n to continue it")
            shutil.rmtree(path)
        else:
            raise ConfigError("store", str(path), "exists and is not a slabtrack store; nothing was changed")
    path.mkdir(parents=True, exist_ok=True)
    create_store(path / "dynamic", cfg, spec.max_samples, seed)
    create_store(path / "companion", cfg, spec.max_companion, seed)
    _write_manifest(path, meta)
    return path


def _values(store: Path, names, count: int) -> dict[str, np.ndarray]:
    from ..mc.store import open_store

    ds = open_store(store)
    done = ds["done"].values[:count]
    if not done.all():
        raise RuntimeError(f"{store}: samples 0..{count - 1} not all done")
    failed = ds["error"].values[:count].astype(str) != ""
    out = {}
    for k in names:
        v = ds[k].values[:count].astype(float) if k in ds else np.full(count, np.nan)
        out[k] = np.where(failed, np.nan, v)
    return out


def cell_estimates(path, n: int, N: int, names=TARGETS, n_boot: int = N_BOOT) -> dict[str, dict]:
    """:func:`slabtrack.stats.multifidelity.mf_describe` of ``names`` from n dynamic and N companion samples."""
    from ..stats.multifidelity import mf_describe

    path = Path(path)
    dyn = _values(path / "dynamic", list(names) + [QS_PREFIX + k for k in names], n)
    comp = _values(path / "companion", [QS_PREFIX + k for k in names], N) if N > n else {}
    out = {}
    for k in names:
        x = dyn[QS_PREFIX + k]
        if not np.any(np.isfinite(x)):
            out[k] = mf_describe(dyn[k], n_boot=n_boot)
            continue
        rest = comp[QS_PREFIX + k][n:] if comp else ()
        out[k] = mf_describe(dyn[k], x, rest, n_boot=n_boot)
    return out


def half_width(d: dict) -> float:
    """Relative half-width (hi - lo) / (2 CoV) of the CoV interval of an estimate (inf if none)."""
    lo, hi, cov = d["cov_lo"], d["cov_hi"], d["cov"]
    if not all(np.isfinite([lo, hi, cov])) or cov <= 0:
        return math.inf
    return (hi - lo) / (2 * cov)


def next_allocation(est: dict, n: int, N: int, spec: PrecisionSpec, w: float) -> tuple[int, int]:
    """The next (n, N): two-model MFMC allocation (Peherstorfer et al. 2016, §3.3) for the
    quantity furthest from the target, sized by the variance model
    ``h^2 ∝ (1 - rho^2) / n + rho^2 / N``; growth at most ×4 in n and ×8 in N per round."""
    worst = max(est.values(), key=half_width)
    h = half_width(worst)
    rho2 = min(worst["rho"] ** 2, 0.999999) if np.isfinite(worst.get("rho", np.nan)) else 0.0
    r = math.sqrt(w * rho2 / (1 - rho2)) if rho2 > 0 else 1.0

    def model(n1, N1):
        return (1 - rho2) / n1 + rho2 / max(N1, n1)

    now = model(n, N)
    need = (spec.target / h) ** 2 if np.isfinite(h) and h > 0 else 0.25
    best = None
    n1 = n
    while n1 <= min(spec.max_samples, 4 * n):
        N1 = int(min(spec.max_companion, max(N, math.ceil(r * n1)), 8 * N))
        if model(n1, N1) <= need * now / 1.1 ** 2:
            best = (n1, N1)
            break
        n1 += LANE_GROUP
    if best is None:  # the target is not reachable in one round: grow as far as allowed
        n1 = min(spec.max_samples, 4 * n)
        n1 -= n1 % LANE_GROUP if n1 > LANE_GROUP else 0
        best = (max(n1, n), int(min(spec.max_companion, max(N, math.ceil(r * n1)), 8 * N)))
    return best


def run_to_precision(cfg: dict, path, spec: PrecisionSpec, *, pool, seed: int = 0, chunk_size=None,
                     progress_bar=None, label: str = "") -> dict:
    """Run one configuration in rounds until the target; returns the manifest (with the rounds)."""
    from ..mc.evaluate import evaluate, evaluate_companion, prepare

    path = Path(path)
    meta = _manifest(path)
    w = cost_ratio(prepare(cfg, spec.max_samples, seed).model)
    n = min(FIRST_DYNAMIC, spec.max_samples - spec.max_samples % LANE_GROUP)
    N = min(FIRST_COMPANION, spec.max_companion)
    rounds = []
    while True:
        _fill(pool, path / "dynamic", evaluate, cfg, n, spec.max_samples, seed, chunk_size)
        _fill(pool, path / "companion", evaluate_companion, cfg, N, spec.max_companion, seed, chunk_size)
        est = cell_estimates(path, n, N)
        reached = max(half_width(d) for d in est.values())
        rounds.append({"n": n, "N": N, "precision": reached})
        if progress_bar is not None:
            progress_bar.set_postfix_str(f"{label} n={n} N={N} ±{100 * reached:.1f} %")
        at_cap = n >= spec.max_samples - spec.max_samples % LANE_GROUP and N >= spec.max_companion
        if reached <= spec.target or at_cap:
            break
        n1, N1 = next_allocation(est, n, N, spec, w)
        if (n1, N1) == (n, N):
            if N < spec.max_companion:
                N1 = min(spec.max_companion, 2 * N)
            elif n < spec.max_samples:
                n1 = min(spec.max_samples, n + LANE_GROUP)
            else:
                break
        n, N = n1, N1
    meta.update({"rounds": rounds, "n": n, "N": N, "precision_reached": reached,
                 "target_reached": bool(reached <= spec.target)})
    _write_manifest(path, meta)
    return meta


def _fill(pool, store: Path, evaluate, cfg, count: int, n_cap: int, seed: int, chunk_size) -> None:
    """Evaluate the samples 0..count-1 of ``store`` that are not done (whole lane groups per chunk)."""
    from concurrent.futures import FIRST_COMPLETED, wait

    from ..mc.runner import collect_result, evaluate_chunk
    from ..mc.store import StoreWriter

    writer = StoreWriter(store)
    todo = writer.pending()
    todo = todo[todo < count]
    if todo.size == 0:
        return
    n_workers = max(1, getattr(pool, "n_workers", 1))
    size = chunk_size or max(LANE_GROUP, int(math.ceil(todo.size / (4 * n_workers) / LANE_GROUP)) * LANE_GROUP)
    if evaluate.__name__ == "evaluate_companion":
        size = chunk_size or max(256, int(math.ceil(todo.size / (2 * n_workers))))
    chunks = [todo[s:s + size] for s in range(0, todo.size, size)]
    futures = {pool.submit(evaluate_chunk, evaluate, cfg, c, seed, n_cap, frozenset()): c for c in chunks}
    pending = set(futures)
    while pending:
        done, pending = wait(pending, return_when=FIRST_COMPLETED)
        for fut in done:
            writer.write_chunk(collect_result(fut, futures[fut], writer))


def precision_summary(path, names=None, n_boot: int = 2000) -> list[dict]:
    """Rows (one per quantity) of a finished precision run: estimator, n, N, rho, VRF, mean,
    CoV with intervals and the precision reached."""
    from ..solve.quasistatic import COMPANION_OF
    from ..solve.results import SUMMARY_UNITS

    path = Path(path)
    meta = _manifest(path)
    n, N = int(meta.get("n", 0)), int(meta.get("N", 0))
    if n == 0:
        raise ConfigError("store", str(path), "the precision run has not finished a round yet; use --resume")
    names = list(names or [k for k in SUMMARY_UNITS if k in COMPANION_OF or k.startswith(("max_contact", "dynamic"))])
    est = cell_estimates(path, n, N, names=[k for k in names if k in COMPANION_OF], n_boot=n_boot)
    from ..stats.multifidelity import mf_describe

    dyn = _values(path / "dynamic", [k for k in names if k not in COMPANION_OF], n)
    for k in names:
        if k not in est:
            est[k] = mf_describe(dyn[k], n_boot=n_boot)
    rows = []
    for k in names:
        d = est[k]
        rows.append({"quantity": k, "units": SUMMARY_UNITS[k], "estimator": d["estimator"], "note": d["note"],
                     "n": d["n"], "N": d["N"], "rho": d["rho"], "vrf_cov": d["vrf_cov"],
                     "mean": d["mean"], "mean_lo": d["mean_lo"], "mean_hi": d["mean_hi"],
                     "cov": d["cov"], "cov_lo": d["cov_lo"], "cov_hi": d["cov_hi"],
                     "precision": half_width(d), "target": meta["target"]})
    return rows


def format_rows(rows, cells: bool = False) -> str:
    """Plain-text table of :func:`precision_summary` rows (``cells``: with the grid values)."""
    grid = [k for k in rows[0] if k not in _ROW_KEYS] if cells and rows else []
    pre = "".join(f"{g[5:][:10]:>11}" for g in grid)
    head = pre + f"{'quantity':<26} {'estimator':<15} {'n':>5} {'N':>7} {'rho':>7} {'VRF':>7} {'CoV':>9} {'95 % interval':>21} {'±':>6}"
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append("".join(f"{str(r[g])[:10]:>11}" for g in grid) + f"{r['quantity']:<26} {r['estimator']:<15} {r['n']:>5} {r['N']:>7} {r['rho']:>7.4f} "
                     f"{r['vrf_cov']:>7.1f} {r['cov']:>9.4f} [{r['cov_lo']:>9.4f}, {r['cov_hi']:>9.4f}] "
                     f"{100 * r['precision']:>5.1f}%")
    notes = sorted({f"{r['quantity']}: {r['note']}" for r in rows if r["note"]})
    return "\n".join(lines + (["", "plain Monte Carlo where:"] + ["  " + t for t in notes] if notes else []))


_ROW_KEYS = ("quantity", "units", "estimator", "note", "n", "N", "rho", "vrf_cov", "mean", "mean_lo", "mean_hi",
             "cov", "cov_lo", "cov_hi", "precision", "target")


def rows_csv(rows, path, cells: bool = False) -> None:
    """CSV of the rows: per quantity ``<q>_cov``, ``_cov_lo``, ``_cov_hi``, ``_n`` (as in the
    fixed-n tables) and beside them ``_N``, ``_estimator``, ``_vrf``, ``_precision``; one line
    per cell (``cells``: the grid values first)."""
    import csv

    grid = [k for k in rows[0] if k not in _ROW_KEYS] if cells and rows else []
    records: dict = {}
    for r in rows:
        key = tuple(r[g] for g in grid)
        rec = records.setdefault(key, dict(zip(grid, key)))
        q = r["quantity"]
        rec.update({f"{q}_mean": r["mean"], f"{q}_cov": r["cov"], f"{q}_cov_lo": r["cov_lo"], f"{q}_cov_hi": r["cov_hi"],
                    f"{q}_n": r["n"], f"{q}_N": r["N"], f"{q}_estimator": r["estimator"], f"{q}_vrf": r["vrf_cov"],
                    f"{q}_precision": r["precision"]})
    lines = list(records.values())
    with open(path, "w", newline="") as fh:
        wr = csv.DictWriter(fh, fieldnames=list(lines[0]))
        wr.writeheader()
        wr.writerows(lines)


def run_precision(cfg: dict, store, target: float, max_samples: int | None = None, *, executor: str = "processes",
                  workers=None, scheduler=None, seed: int = 0, chunk_size=None, resume: bool = False,
                  force: bool = False, progress: bool = True) -> dict:
    """``slabtrack mc CONFIG --precision TARGET``: one configuration run to the target.

    Returns the manifest: ``rounds`` (n, N, precision reached), ``n``, ``N``,
    ``precision_reached``, ``target_reached``."""
    from tqdm import tqdm

    from ..mc.executors import check_executor_kind, check_workers, make_executor

    target, max_samples = check_precision_options(target, max_samples)
    check_companion_useful(cfg)
    if resume and force:
        raise ConfigError("--force", force, "cannot be combined with --resume")
    executor = check_executor_kind(executor)
    workers = check_workers(workers)
    spec = PrecisionSpec(target, max_samples)
    path = prepare_store(store, cfg, spec, seed, resume=resume, force=force)
    with make_executor(executor, workers=workers, scheduler=scheduler, preload=("slabtrack.mc.evaluate",)) as pool:
        with tqdm(total=1, desc="precision", disable=not (progress and sys.stderr.isatty())) as bar:
            meta = run_to_precision(cfg, path, spec, pool=pool, seed=seed, chunk_size=chunk_size, progress_bar=bar)
            bar.update(1)
    return meta


def run_study_precision(study, store, target: float, max_samples: int | None = None, *,
                        executor="processes", workers=None, scheduler=None, chunk_size=None, resume=False,
                        force=False, progress=True) -> Path:
    """Run every cell of ``study`` (a :class:`slabtrack.study.grid.Study`) to a precision target.

    Each cell is a precision-run folder ``cells/cell_<i>_<j>…``; the cells share the sample
    seeds (common random numbers, docs/theory.md §13.3). Cells run one after the other, each
    round's chunks spread over all workers."""
    from tqdm import tqdm

    from ..config.loader import config_to_json
    from ..mc.executors import make_executor
    from .grid import _MARK, _cell_path, refuse_changed_definition

    target, max_samples = check_precision_options(target, max_samples)
    if resume and force:
        raise ConfigError("--force", force, "cannot be combined with --resume")
    cells = list(study.cells())
    for _, _, cfg in cells:
        check_companion_useful(cfg)
    store = Path(store)
    definition = json.loads(config_to_json(study.definition()))
    index = store / "study.json"
    meta = {"format": _MARK, "version": 1, "definition": definition, "dims": list(study.dims),
            "coords": [list(c) for c in study.coords], "units": list(study.units), "keys": list(study.keys),
            "mode": "precision", "target": target, "max_samples": max_samples}
    if store.exists() and any(store.iterdir()):
        if not index.exists():
            raise ConfigError("store", str(store), "exists and is not a slabtrack study store; nothing was changed")
        stored = json.loads(index.read_text())
        if stored.get("mode") != "precision" and not force:
            raise ConfigError("--precision", str(store), "the study store was made with -n (a fixed sample count); "
                              "use --force to replace it")
        if resume and not force:
            refuse_changed_definition(stored["definition"], definition, store,
                                      [k for k in ("target", "max_samples") if stored.get(k) != meta[k]])
        elif force:
            shutil.rmtree(store)
        else:
            raise ConfigError("store", str(store), "exists; use --force to overwrite or --resume to continue")
    store.mkdir(parents=True, exist_ok=True)
    if not index.exists():
        index.write_text(json.dumps(meta, indent=1))
    spec = PrecisionSpec(target, max_samples)
    with make_executor(executor, workers=workers, scheduler=scheduler, preload=("slabtrack.mc.evaluate",)) as pool:
        with tqdm(total=len(cells), unit="cell", desc="study", disable=not (progress and sys.stderr.isatty())) as bar:
            for idx, _, cfg in cells:
                path = prepare_store(_cell_path(store, idx), cfg, spec, study.seed, resume=True, force=False)
                run_to_precision(cfg, path, spec, pool=pool, seed=study.seed, chunk_size=chunk_size,
                                 progress_bar=bar, label="cell " + "_".join(map(str, idx)))
                bar.update(1)
    return store


def precision_study_rows(path) -> list[dict]:
    """Per cell and quantity of a precision study: grid values (keys ``grid_<dim>``) and the
    :func:`precision_summary` rows."""
    from .grid import _cell_path

    path = Path(path)
    meta = json.loads((path / "study.json").read_text())
    rows = []
    for idx in itertools.product(*(range(len(c)) for c in meta["coords"])):
        cell = _cell_path(path, idx)
        if not is_precision_store(cell):
            continue
        for r in precision_summary(cell, names=TARGETS):
            grid = {f"grid_{d}": meta["coords"][k][i] for k, (d, i) in enumerate(zip(meta["dims"], idx))}
            rows.append({**grid, **r})
    return rows
