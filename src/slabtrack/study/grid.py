"""Parameter studies: a grid of Monte Carlo cells over configuration keys, in one store.

A study file (TOML)::

    [study]
    base = "paper"                 # a preset name or a config file (relative to this file)
    n_samples = 200
    seed = 0
    [study.grid]                   # dotted config keys and their values (numbers or with units)
    "track.slab.thickness" = [0.2, 0.3, 0.4]
    "random.cov" = [0.1, 0.2, 0.3, 0.4, 0.5]
    "vehicle.speed" = ["50 km/h", "80 km/h", "120 km/h", "160 km/h"]
    [study.dims]                   # optional dimension names (default: see DIM_NAMES)
    [base.random]                  # any config table under [base] overrides the base config
    parameterisation = "paper"

The store is a directory: ``study.json`` (the resolved definition) and one Monte Carlo store
per cell under ``cells/``. All cells share one executor: their chunks are queued together,
so every worker stays busy until the whole grid is done. ``open_study`` assembles one
``xarray.Dataset`` with the grid dimensions and ``sample``.
"""

from __future__ import annotations

import copy
import difflib
import itertools
import json
import math
import shutil
import sys
import tomllib
from collections import deque
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from ..config.loader import PRESET_NAMES, SCHEMA, Field, config_to_json, embed_files, flatten, load_config, preset_text, read_toml
from ..base.errors import ConfigError

__all__ = ["Study", "load_study", "run_study", "open_study", "STUDY_PRESETS", "DIM_NAMES"]

#: Default dimension names of common grid keys.
DIM_NAMES = {
    "track.slab.thickness": "thickness", "random.cov": "cov", "vehicle.speed": "speed",
    "track.element_length": "element_length", "random.correlation_length": "correlation_length",
    "vehicle.preset": "preset", "random.parameterisation": "parameterisation",
    "random.model": "model", "random.distribution": "distribution",
}
STUDY_PRESETS = ("paper-table3", "paper-table3-fixed-mean", "paper-table3-field")
_STUDY_KEYS = {"base", "n_samples", "seed", "grid", "dims"}
_MARK = "slabtrack-study"


@dataclass(frozen=True)
class Study:
    """A resolved study: base config, grid axes, samples per cell and root seed."""

    base: dict
    keys: tuple[str, ...]
    dims: tuple[str, ...]
    values: tuple[tuple, ...]  # raw values per axis as given (for the cell configs)
    coords: tuple[tuple, ...]  # coordinate values per axis (SI; speeds in km/h)
    units: tuple[str, ...]
    n_samples: int
    seed: int

    def cells(self):
        """(index tuple, label dict, resolved config) of every grid cell."""
        for idx in itertools.product(*(range(len(v)) for v in self.values)):
            label = {d: self.coords[a][i] for a, (d, i) in enumerate(zip(self.dims, idx))}
            cfg = copy.deepcopy(self.base)
            for a, i in enumerate(idx):
                _set(cfg, self.keys[a], self.values[a][i])
            where = ", ".join(f"{d} = {v}" for d, v in label.items())
            try:
                resolved = load_config(cfg)
            except ConfigError as exc:
                raise ConfigError(exc.key, exc.value, f"{exc.constraint} (study cell {where})") from None
            yield idx, label, resolved

    def definition(self) -> dict:
        return {"base": self.base, "grid": dict(zip(self.keys, [list(v) for v in self.values])),
                "dims": dict(zip(self.keys, self.dims)), "n_samples": self.n_samples, "seed": self.seed}

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(v) for v in self.values)


def _set(cfg: dict, key: str, value) -> None:
    parts = key.split(".")
    node = cfg
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = _merge(out.get(k, {}), v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
    return out


def _schema_unit(key: str) -> str:
    node = SCHEMA
    for p in key.split("."):
        node = node.get(p) if isinstance(node, dict) else None
        if node is None:
            break
    if isinstance(node, Field):
        return node.unit or ""
    from ..inputs.bed import UNITS

    return UNITS.get(key.split(".")[-1], "") if key.startswith("random.") else ""


#: Most samples per cell (the store holds one row of inputs per sample and element).
MAX_SAMPLES = 10_000_000
#: Most values per grid key and most cells per study.
MAX_AXIS, MAX_CELLS = 1000, 10_000
#: Largest root seed (it is stored as a 64-bit integer).
MAX_SEED = 2**63 - 1


def load_study(source) -> Study:
    """Read and validate a study (TOML path, preset name or dict).

    Files named in the configuration (``config.FILE_KEYS``) are resolved against the folder of
    the file that names them: the base config's own files against the base config's folder,
    those of a ``[base.*]`` override table of the study file against the study file's folder (a
    dict from Python: the working directory), and embedded (:mod:`slabtrack.base.inputfiles`).
    """
    base_dir = Path(".").resolve()
    if isinstance(source, dict):
        raw = source
    elif str(source) in STUDY_PRESETS:
        raw = tomllib.loads(preset_text(str(source)))
    else:
        base_dir = Path(source).resolve().parent
        raw = read_toml(source, "study")
    st = raw.get("study")
    if not isinstance(st, dict):
        if st is None and any(k in raw for k in SCHEMA):
            raise ConfigError("study", str(source) if not isinstance(source, dict) else "<dict>",
                              "this is a configuration, not a study file (no [study] table): run it with "
                              "`slabtrack run` or `slabtrack mc`")
        raise ConfigError("study", st, "a study file needs a [study] table")
    for k in raw:
        if k not in ("study", "base"):
            close = difflib.get_close_matches(k, ("study", "base"), n=1)
            raise ConfigError(k, f"[{k}] table" if isinstance(raw[k], dict) else raw[k],
                              "unknown table of a study file (known: study, base)"
                              + (f" (did you mean '{close[0]}'?)" if close else ""))
    for k in st:
        if k not in _STUDY_KEYS:
            close = difflib.get_close_matches(k, _STUDY_KEYS, n=1)
            raise ConfigError(f"study.{k}", st[k], "unknown key" + (f" (did you mean '{close[0]}'?)" if close else ""))
    base_name = st.get("base", "paper")
    if not isinstance(base_name, str):
        raise ConfigError("study.base", base_name, "must be a preset name or a config file name (a string)")
    config_presets = [n for n in PRESET_NAMES if n not in STUDY_PRESETS]
    if base_name in config_presets:
        base = tomllib.loads(preset_text(base_name))
    else:
        p = base_dir / str(base_name)
        if not p.exists():
            raise ConfigError("study.base", base_name, f"neither a preset ({', '.join(config_presets)}) nor a file")
        base = embed_files(read_toml(p, "study.base"), p.resolve().parent)
        if "study" in base:
            raise ConfigError("study.base", base_name, "is a study file; the base must be a configuration")
    over = raw.get("base", {})
    if not isinstance(over, dict):
        raise ConfigError("base", over, "must be a table of config overrides")
    base = _merge(base, embed_files(over, base_dir))
    resolved = load_config(base)
    grid = st.get("grid", {})
    if not isinstance(grid, dict) or not grid:
        raise ConfigError("study.grid", grid, "must name at least one config key with a list of values")
    known = flatten({k: v for k, v in resolved.items() if isinstance(v, dict)})
    keys, dims, values, coords, units = [], [], [], [], []
    names = st.get("dims", {})
    if not isinstance(names, dict):
        raise ConfigError("study.dims", names, "must be a table of grid key = dimension name")
    for key, vals in grid.items():
        if key not in known:
            close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise ConfigError(f"study.grid.{key}", vals, f"not a key of the base config{hint}")
        vals = vals if isinstance(vals, list) else [vals]
        if not vals:
            raise ConfigError(f"study.grid.{key}", vals, "empty list of values")
        if len(vals) > MAX_AXIS:
            raise ConfigError(f"study.grid.{key}", f"list of {len(vals)} values", f"at most {MAX_AXIS} values per grid key")
        unit = _schema_unit(key)
        cvals = []
        for v in vals:
            if isinstance(v, (int, float, str)) and unit and not isinstance(v, bool):
                from ..base.units import to_si

                x = to_si(f"study.grid.{key}", v, unit)
                cvals.append(round(x * 3.6, 9) if unit == "m/s" else x)
            else:
                cvals.append(v)
        keys.append(key)
        dims.append(names.get(key, DIM_NAMES.get(key, key.split(".")[-1])))
        values.append(tuple(vals))
        coords.append(tuple(cvals))
        units.append("km/h" if unit == "m/s" else unit)
    if math.prod(len(v) for v in values) > MAX_CELLS:
        raise ConfigError("study.grid", f"{math.prod(len(v) for v in values)} cells", f"at most {MAX_CELLS} cells per study")
    if len(set(dims)) != len(dims):
        raise ConfigError("study.dims", dims, "dimension names must be distinct")
    n = st.get("n_samples", 100)
    if isinstance(n, bool) or not isinstance(n, int) or not 0 < n <= MAX_SAMPLES:
        raise ConfigError("study.n_samples", n, f"must be an integer in 1 … {MAX_SAMPLES}")
    seed = st.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise ConfigError("study.seed", seed, "must be an integer in 0 … 2^63 − 1")
    study = Study(base, tuple(keys), tuple(dims), tuple(values), tuple(coords), tuple(units), n, seed)
    for _ in study.cells():  # every cell validates (errors name the cell)
        pass
    return study


def _cell_path(store: Path, idx: tuple) -> Path:
    return store / "cells" / ("cell_" + "_".join(str(i) for i in idx))


def run_study(study: Study, store, *, executor="processes", workers=None, scheduler=None,
              chunk_size=None, resume=False, force=False, progress=True, n_samples=None) -> Path:
    """Run every cell of ``study`` into ``store``; returns the store path.

    Chunks of all cells go through one executor with a bounded number in flight, so all
    workers stay busy; every finished chunk is written at once (resumable with ``resume``).
    """
    from dataclasses import replace

    from tqdm import tqdm

    from ..mc.evaluate import evaluate
    from ..mc.executors import make_executor
    from ..mc.runner import ExecutorFailure, collect_result, default_chunk_size, evaluate_chunk, store_finished
    from ..mc.store import StoreWriter, check_resumable, consolidate, create_store, repair_store

    if n_samples is not None:
        if isinstance(n_samples, bool) or not isinstance(n_samples, int) or not 0 < n_samples <= MAX_SAMPLES:
            raise ConfigError("--samples", n_samples, f"must be an integer in 1 … {MAX_SAMPLES}")
        study = replace(study, n_samples=int(n_samples))
    from ..mc.evaluate import is_random

    store = Path(store)
    if store.exists() and not store.is_dir():
        raise ConfigError("store", str(store), "exists and is not a folder (not a slabtrack study store); nothing was changed")
    for idx, label, cfg in study.cells():
        if not is_random(cfg):
            where = ", ".join(f"{d} = {v}" for d, v in label.items())
            raise ConfigError("study.base", "no random input", f"study cell {where} has nothing random, so every sample "
                              "would be the same: add a [base.random] table (or [base.random.pad], or a random "
                              "[base.irregularity] spectrum)")
    definition = json.loads(config_to_json(study.definition()))
    index = store / "study.json"
    if store.exists() and any(store.iterdir()):
        if not index.exists():
            raise ConfigError("store", str(store), "exists and is not a slabtrack study store; nothing was changed")
        stored = json.loads(index.read_text())
        if resume:
            refuse_changed_definition(stored["definition"], definition, store)
        elif force:
            shutil.rmtree(store)
        else:
            raise ConfigError("store", str(store), "exists; use --force to overwrite or --resume to continue")
    store.mkdir(parents=True, exist_ok=True)
    if not index.exists():
        index.write_text(json.dumps({"format": _MARK, "version": 1, "definition": definition,
                                     "dims": list(study.dims), "coords": [list(c) for c in study.coords],
                                     "units": list(study.units), "keys": list(study.keys)}, indent=1))
    cells = list(study.cells())
    writers = {}
    for idx, _, cfg in cells:
        path = _cell_path(store, idx)
        if path.exists():
            check_resumable(path, cfg, study.n_samples, study.seed)
            repaired = repair_store(path)
            if repaired:
                import warnings

                warnings.warn(f"study cell {path.name} was damaged ({repaired[0]}); the samples whose results "
                              "could not be read are run again", stacklevel=2)
        else:
            create_store(path, cfg, study.n_samples, study.seed)
        writers[idx] = StoreWriter(path)
    with make_executor(executor, workers=workers, scheduler=scheduler, preload=("slabtrack.mc.evaluate",)) as pool:
        n_workers = getattr(pool, "n_workers", 1)
        queue = deque()
        for idx, _, cfg in cells:
            todo = writers[idx].pending()
            size = chunk_size or default_chunk_size(max(len(todo), 1), n_workers)
            for s in range(0, len(todo), size):
                queue.append((idx, cfg, todo[s:s + size]))
        total = len(cells) * study.n_samples
        left = sum(len(q[2]) for q in queue)
        bar = tqdm(total=total, initial=total - left, unit="sample", desc="study",
                   disable=not (progress and sys.stderr.isatty()), smoothing=0.1)
        limit = 1 if executor == "serial" else 2 * n_workers
        in_flight = {}

        def store_one(fut):
            idx, chunk = in_flight.pop(fut)
            writers[idx].write_chunk(collect_result(fut, chunk, writers[idx]))
            bar.update(len(chunk))

        try:
            while queue or in_flight:
                while queue and len(in_flight) < limit:
                    idx, cfg, chunk = queue.popleft()
                    fut = pool.submit(evaluate_chunk, evaluate, cfg, chunk, study.seed, study.n_samples, frozenset())
                    in_flight[fut] = (idx, chunk)
                done, _ = wait(list(in_flight), return_when=FIRST_COMPLETED)
                for fut in done:
                    store_one(fut)
        except (ExecutorFailure, KeyboardInterrupt):
            store_finished(in_flight, store_one)  # keep every finished chunk, then stop
            raise
        finally:
            for fut in in_flight:
                fut.cancel()
            bar.close()
            for idx in writers:
                consolidate(_cell_path(store, idx))
    return store


def refuse_changed_definition(stored: dict, definition: dict, store, extra=()) -> None:
    """``--resume`` of a study store whose stored definition differs from this run's: a
    one-line error naming the differing keys (and the ``extra`` ones the caller found)."""
    a, b = flatten(stored), flatten(definition)
    diff = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k)) + list(extra)
    if diff:
        raise ConfigError("--resume", str(store), f"the stored study differs in {', '.join(diff[:6])}; nothing was changed")


def open_study(path) -> xr.Dataset:
    """One Dataset of a study store: grid dimensions + ``sample`` (NaN where not done)."""
    from ..mc.store import open_store

    path = Path(path)
    index = path / "study.json"
    if not index.exists():
        raise ConfigError("store", str(path), "not a slabtrack study store (no study.json)")
    meta = json.loads(index.read_text())
    dims, coords, units = meta["dims"], meta["coords"], meta["units"]
    shape = tuple(len(c) for c in coords)
    parts = {}
    for idx in itertools.product(*(range(n) for n in shape)):
        p = _cell_path(path, idx)
        if meta.get("mode") == "precision":  # a precision-run folder: its dynamic samples
            p = p / "dynamic"
        if p.exists():
            parts[idx] = open_store(p)
    if not parts:
        raise ConfigError("store", str(path), "has no cells yet")
    # cells that have not written a chunk yet hold only done/error: take each variable from
    # the cells that have it, NaN (False, "") elsewhere. Kept instead of xarray.combine_nested
    # (the same Dataset, checked by benchmarks/bench_open_study.py, which measures both on 120
    # cells x 200 samples: combine_nested 0.83-0.91 s and 12.6 MiB peak, this 0.14-0.16 s and 4.9 MiB;
    # docs/performance.md)
    first = next(iter(parts.values()))
    n = first.sizes["sample"]
    data = assemble_cells(parts, shape, dims)
    ds = xr.Dataset(data.data_vars, coords={d: (d, np.asarray(c), {"units": u}) for d, c, u in zip(dims, coords, units)})
    ds = ds.assign_coords(sample=np.arange(n))
    if "done" not in ds:
        ds["done"] = (tuple(dims) + ("sample",), np.zeros(shape + (n,), bool))
    missing = [idx for idx in itertools.product(*(range(k) for k in shape)) if idx not in parts]
    ds.attrs.update({"study": json.dumps(meta["definition"]), "n_samples": n,
                     "seed": meta["definition"]["seed"], "slabtrack_version": first.attrs.get("slabtrack_version", ""),
                     "missing_cells": len(missing), "store_path": str(path)})
    if meta.get("mode") == "precision":
        ds.attrs["precision_store"] = str(path)
    return ds


def assemble_cells(parts: dict, shape: tuple, dims) -> xr.Dataset:
    """The per-sample variables of the cell stores ``parts`` ({grid index: Dataset}) on the grid
    ``shape`` (``dims`` + ``sample``); a variable a cell lacks is NaN / False / "" there."""
    n = next(iter(parts.values())).sizes["sample"]
    source = {}
    for ds in parts.values():
        for k, v in ds.data_vars.items():
            if v.dims == ("sample",) and k not in source:
                source[k] = v
    data = {}
    for name, ref in source.items():
        dtype = ref.dtype
        text = dtype.kind in "OUST"
        fill = False if dtype == bool else ("" if text else np.nan)
        arr = np.full(shape + (n,), fill, dtype=object if text else (bool if dtype == bool else float))
        for idx, ds in parts.items():
            if name in ds:
                arr[idx] = ds[name].values
        data[name] = (tuple(dims) + ("sample",), arr.astype(str) if text else arr, dict(ref.attrs))
    return xr.Dataset(data)
