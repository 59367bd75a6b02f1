"""Runs that stop at a target precision of the CoV (docs/theory.md §13.4).

It sits with the statistics (layer ``presentation``, tests/test_layers.py): its decisions are
the multi-fidelity intervals of :mod:`slabtrack.stats.multifidelity`; it drives the Monte Carlo runner.

A precision run of one configuration is a folder with two ordinary Monte Carlo stores and a
manifest::

    STORE/precision.json   target, caps, seed, the rounds run so far
    STORE/dynamic          dynamic passages (with their companions qs_*), indices 0..n-1
    STORE/companion        companion-only samples (qs_obs_*), indices 0..max(n, N)-1

In a study the cells that differ only in speed share one companion-only store instead
(``STUDY/companions/cell_…``, named in each cell's manifest as ``companion_store``;
docs/theory.md §13.3), and all cells run side by side over one queue of chunks.

It runs in rounds: dynamic samples in whole lane groups of 4, companion samples as needed,
until the 95 % interval of the CoV of each of :data:`TARGETS` has a relative half-width
(hi - lo) / (2 CoV) <= the target, or the caps are reached. The multi-fidelity estimators
(:func:`slabtrack.stats.multifidelity.mf_describe`) use the n dynamic samples with their
companions (taken from the companion-only store, indices 0..n-1) plus the companion-only
samples n..N-1.

Every decision (the next n and N) is a deterministic function of the stored results and of
a deterministic cost ratio (:func:`cost_ratio`), never of wall-clock timings, so a run is
bit-identical across executors, worker counts and interruptions (resume).
"""

from __future__ import annotations

import itertools
import json
import math
import os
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


def prepare_store(path, cfg: dict, spec: PrecisionSpec, seed: int, *, resume: bool, force: bool,
                  companion: str | None = None) -> Path:
    """Create (or check for resuming) the precision-run folder; nothing is deleted without ``force``.

    ``companion``: the companion-only store shared with other cells of a study (a path
    relative to this folder, created by the caller); None: the run's own ``companion/``. A
    resumed run keeps the layout it was made with (a study store written before companion
    stores were shared keeps one per cell)."""
    from ..mc.store import _is_store, check_resumable, create_store

    path = Path(path)
    meta = {"format": _FORMAT, "version": 1, "config_hash": config_hash(cfg), "seed": int(seed), **spec.to_dict(),
            "rounds": []}
    if companion is not None:
        meta["companion_store"] = str(companion)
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
                if "companion_store" not in old:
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
    if companion is None:
        create_store(path / "companion", cfg, spec.max_companion, seed)
    _write_manifest(path, meta)
    return path


def companion_store(path) -> Path:
    """The companion-only store of the precision run ``path`` (its own or a study's shared one)."""
    path = Path(path)
    rel = _manifest(path).get("companion_store")
    return path / "companion" if rel is None else Path(os.path.normpath(path / rel))


def _read(group, names, count: int) -> dict[str, np.ndarray]:
    """Values 0..count-1 of ``names`` from an open store group (NaN where failed or absent)."""
    done = np.asarray(group["done"][:count], bool)
    if not done.all():
        raise RuntimeError(f"{group.store}: samples 0..{count - 1} not all done")
    failed = np.asarray(group["error"][:count]).astype(object).astype(str) != ""
    have = set(group.array_keys())
    out = {}
    for k in names:
        v = np.asarray(group[k][:count], float) if k in have else np.full(count, np.nan)
        out[k] = np.where(failed, np.nan, v)
    return out


def _values(store: Path, names, count: int, check: bool = True) -> dict[str, np.ndarray]:
    """Values 0..count-1 of ``names`` in a store (``check``: refuse a damaged store first)."""
    from ..mc.store import _open_group, check_intact

    if check:
        check_intact(store)
    return _read(_open_group(store), names, count)


def estimates_from(dyn: dict, comp: dict, n: int, N: int, names=TARGETS, n_boot: int = N_BOOT) -> dict[str, dict]:
    """:func:`slabtrack.stats.multifidelity.mf_describe` of ``names`` from the values of the dynamic store
    (``dyn``: y and ``qs_`` columns, length >= n) and of the companion-only store (``comp``:
    ``qs_`` columns, length >= max(n, N)).

    The paired companions x_i (i < n) are taken from the companion-only store where it has the
    quantity, so that x is the same function of the inputs for the paired and the
    companion-only samples (the control variate of a cell whose companion store is shared
    with the other speeds of its study, docs/theory.md §13.3); else from the dynamic store.
    """
    from ..stats.multifidelity import mf_describe

    out = {}
    for k in names:
        qk = QS_PREFIX + k
        c = comp.get(qk)
        own = c is not None and np.any(np.isfinite(c[:max(n, N)]))
        x = c[:n] if own else dyn[qk][:n]
        if not np.any(np.isfinite(x)):
            out[k] = mf_describe(dyn[k][:n], n_boot=n_boot)
            continue
        rest = c[n:N] if c is not None and N > n else ()
        out[k] = mf_describe(dyn[k][:n], x, rest, n_boot=n_boot)
    return out


def cell_estimates(path, n: int, N: int, names=TARGETS, n_boot: int = N_BOOT) -> dict[str, dict]:
    """:func:`slabtrack.stats.multifidelity.mf_describe` of ``names`` from n dynamic and N companion samples."""
    path = Path(path)
    dyn = _values(path / "dynamic", list(names) + [QS_PREFIX + k for k in names], n)
    comp = _values(companion_store(path), [QS_PREFIX + k for k in names], max(n, N))
    return estimates_from(dyn, comp, n, N, names, n_boot)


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


#: Samples per chunk of the precision runs: 8 dynamic passages (two lane groups) and 1024
#: companion-only samples; the cells of a study run side by side (:func:`_drive`), so
#: chunks this size keep both cores busy without splitting a round further.
DYNAMIC_CHUNK, COMPANION_CHUNK = 8, 1024


class _Fill:
    """One store filled on demand (the dynamic store of a cell, or a companion-only store that
    the cells of a study with the same bed and the same companion share)."""

    def __init__(self, path: Path, evaluate, cfg: dict, n_cap: int, seed: int, size: int):
        from ..mc.store import StoreWriter, check_intact

        check_intact(path)  # a resumed store with damaged chunks: a one-line error, not NaN values
        self.path, self.evaluate, self.cfg, self.n_cap, self.seed, self.size = path, evaluate, cfg, n_cap, seed, size
        self.writer = StoreWriter(path)
        self.done = np.ones(n_cap, bool)
        self.done[self.writer.pending()] = False
        self.requested = self.done.copy()

    def request(self, count: int) -> list[np.ndarray]:
        """Chunks of the samples 0..count-1 that are neither done nor requested yet."""
        todo = np.flatnonzero(~self.requested[:count])
        self.requested[todo] = True
        return [todo[s:s + self.size] for s in range(0, todo.size, self.size)]

    def ready(self, count: int) -> bool:
        return bool(self.done[:count].all())

    def store(self, result) -> None:
        self.writer.write_chunk(result)
        self.done[np.asarray(result.indices, np.int64)] = True

    def values(self, names, count: int) -> dict[str, np.ndarray]:
        return _read(self.writer.group, names, count)


class _Cell:
    """The rounds of one precision run (one configuration): demands (n, N), then decides."""

    def __init__(self, cfg: dict, path: Path, dyn: _Fill, comp: _Fill, spec: PrecisionSpec, w: float, label: str = ""):
        self.cfg, self.path, self.dyn, self.comp, self.spec, self.w, self.label = cfg, path, dyn, comp, spec, w, label
        self.n = min(FIRST_DYNAMIC, spec.max_samples - spec.max_samples % LANE_GROUP)
        self.N = min(FIRST_COMPANION, spec.max_companion)
        self.rounds: list[dict] = []
        self.meta: dict | None = None

    def demand(self) -> tuple[tuple[_Fill, int], tuple[_Fill, int]]:
        return (self.dyn, self.n), (self.comp, max(self.n, self.N))

    def ready(self) -> bool:
        return all(f.ready(c) for f, c in self.demand())

    def step(self) -> bool:
        """Estimate from the stored samples and decide: True when the run is finished."""
        n, N, spec = self.n, self.N, self.spec
        dyn = self.dyn.values(list(TARGETS) + [QS_PREFIX + k for k in TARGETS], n)
        comp = self.comp.values([QS_PREFIX + k for k in TARGETS], max(n, N))
        est = estimates_from(dyn, comp, n, N)
        reached = max(half_width(d) for d in est.values())
        self.rounds.append({"n": n, "N": N, "precision": reached})
        at_cap = n >= spec.max_samples - spec.max_samples % LANE_GROUP and N >= spec.max_companion
        if not (reached <= spec.target or at_cap):
            n1, N1 = next_allocation(est, n, N, spec, self.w)
            if (n1, N1) == (n, N):
                if N < spec.max_companion:
                    N1 = min(spec.max_companion, 2 * N)
                elif n < spec.max_samples:
                    n1 = min(spec.max_samples, n + LANE_GROUP)
            if (n1, N1) != (n, N):
                self.n, self.N = n1, N1
                return False
        meta = _manifest(self.path)
        meta.update({"rounds": self.rounds, "n": n, "N": N, "precision_reached": reached,
                     "target_reached": bool(reached <= spec.target)})
        _write_manifest(self.path, meta)
        self.meta = meta
        return True


def _drive(pool, cells: list[_Cell], progress_bar=None) -> None:
    """Run the cells side by side until every one is finished.

    The chunks of all cells' current rounds share the executor (at most two per worker in
    flight; a cell's next round goes to the front of the queue), and a cell decides its next
    round as soon as its samples are stored, while the workers go on with the other cells. A
    chunk of a shared companion store is computed once for all its cells. Every decision is
    a function of the stored samples only, so the result does not depend on the order in
    which chunks finish."""
    from collections import deque
    from concurrent.futures import FIRST_COMPLETED, wait

    from ..mc.runner import ExecutorFailure, collect_result, evaluate_chunk, store_finished

    queue: deque = deque()
    in_flight: dict = {}
    limit = 2 * max(1, getattr(pool, "n_workers", 1))

    def request(cell, front: bool) -> None:
        new = [(fill, chunk) for fill, count in cell.demand() for chunk in fill.request(count)]
        if front:
            queue.extendleft(reversed(new))
        else:
            queue.extend(new)

    def store_one(fut) -> None:
        fill, chunk = in_flight.pop(fut)
        fill.store(collect_result(fut, chunk, fill.writer))

    for cell in cells:
        request(cell, front=False)
    waiting = list(cells)
    try:
        while waiting:
            for cell in [c for c in waiting if c.ready()]:
                if cell.step():
                    waiting.remove(cell)
                    if progress_bar is not None:
                        progress_bar.set_postfix_str(f"{cell.label} n={cell.n} N={cell.N} "
                                                     f"±{100 * cell.rounds[-1]['precision']:.1f} %")
                        progress_bar.update(1)
                else:
                    request(cell, front=True)
            if not waiting:
                break
            while queue and len(in_flight) < limit:
                fill, chunk = queue.popleft()
                fut = pool.submit(evaluate_chunk, fill.evaluate, fill.cfg, chunk, fill.seed, fill.n_cap, frozenset())
                in_flight[fut] = (fill, chunk)
            if not in_flight:
                if any(c.ready() for c in waiting):  # a resumed run: the next round is stored already
                    continue
                raise RuntimeError("precision run: cells wait for samples that were never requested")
            done, _ = wait(list(in_flight), return_when=FIRST_COMPLETED)
            for fut in done:
                store_one(fut)
    except (ExecutorFailure, KeyboardInterrupt):
        store_finished(in_flight, store_one)  # keep every finished chunk, then stop
        raise
    finally:
        for fut in in_flight:
            fut.cancel()


def _cost(cfg: dict, spec: PrecisionSpec, seed: int) -> float:
    from ..mc.evaluate import prepare

    return cost_ratio(prepare(cfg, spec.max_samples, seed).model)


def run_to_precision(cfg: dict, path, spec: PrecisionSpec, *, pool, seed: int = 0, chunk_size=None,
                     progress_bar=None, label: str = "") -> dict:
    """Run one configuration in rounds until the target; returns the manifest (with the rounds)."""
    from ..mc.evaluate import evaluate, evaluate_companion

    path = Path(path)
    dyn = _Fill(path / "dynamic", evaluate, cfg, spec.max_samples, seed, chunk_size or DYNAMIC_CHUNK)
    comp = _Fill(companion_store(path), evaluate_companion, cfg, spec.max_companion, seed,
                 chunk_size or COMPANION_CHUNK)
    cell = _Cell(cfg, path, dyn, comp, spec, _cost(cfg, spec, seed), label)
    _drive(pool, [cell], progress_bar)
    return cell.meta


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

    dyn = _values(path / "dynamic", [k for k in names if k not in COMPANION_OF], n, check=False)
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
    return meta


def run_study_precision(study, store, target: float, max_samples: int | None = None, *,
                        executor="processes", workers=None, scheduler=None, chunk_size=None, resume=False,
                        force=False, progress=True) -> Path:
    """Run every cell of ``study`` (a :class:`slabtrack.study.grid.Study`) to a precision target.

    Each cell is a precision-run folder ``cells/cell_<i>_<j>…`` with its dynamic store; the
    cells share the sample seeds (common random numbers, docs/theory.md §13.3). Cells whose
    configurations differ only in the speed (:func:`slabtrack.study.pairing.shares_companion`)
    share one companion-only store, ``companions/cell_<…>`` named after the first of them and
    computed with its configuration: their beds are the same per sample index and the
    observation-point companion does not depend on the speed. All cells run side by side,
    their chunks spread over all workers."""
    from tqdm import tqdm

    from ..config.loader import config_to_json
    from ..mc.evaluate import evaluate, evaluate_companion
    from ..mc.executors import make_executor
    from ..mc.store import check_resumable, create_store
    from .pairing import companion_groups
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
    seed = study.seed
    size_d, size_c = chunk_size or DYNAMIC_CHUNK, chunk_size or COMPANION_CHUNK
    fills: dict[Path, _Fill] = {}
    runs = []
    for group in companion_groups([c[2] for c in cells]):
        first = cells[group[0]]
        shared = store / "companions" / _cell_path(store, first[0]).name
        for k in group:
            idx, _, cfg = cells[k]
            path = _cell_path(store, idx)
            prepare_store(path, cfg, spec, seed, resume=True, force=False,
                          companion=os.path.relpath(shared, path))
            own = companion_store(path)  # a cell made before the sharing keeps its own store
            if own not in fills:
                use = first[2] if own == shared else cfg
                if not own.exists():
                    create_store(own, use, spec.max_companion, seed)
                else:
                    check_resumable(own, use, spec.max_companion, seed)
                fills[own] = _Fill(own, evaluate_companion, use, spec.max_companion, seed, size_c)
            dyn = _Fill(path / "dynamic", evaluate, cfg, spec.max_samples, seed, size_d)
            runs.append(_Cell(cfg, path, dyn, fills[own], spec, _cost(cfg, spec, seed),
                              "cell " + "_".join(map(str, idx))))
    with make_executor(executor, workers=workers, scheduler=scheduler, preload=("slabtrack.mc.evaluate",)) as pool:
        with tqdm(total=len(cells), unit="cell", desc="study", disable=not (progress and sys.stderr.isatty())) as bar:
            _drive(pool, runs, bar)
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
