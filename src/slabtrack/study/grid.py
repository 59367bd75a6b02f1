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

import itertools
import json
import shutil
import sys
from collections import deque
from concurrent.futures import FIRST_COMPLETED, wait
from pathlib import Path

import numpy as np
import xarray as xr

from ..config.loader import config_to_json, flatten
from ..base.errors import ConfigError
# a study file is validated and resolved in the config layer (config/study.py): one place
from ..config.study import (DIM_NAMES, MAX_AXIS, MAX_CELLS, MAX_SAMPLES, MAX_SEED, STUDY_PRESETS,  # noqa: F401
                            StudySpec as Study, resolve_study as load_study)

__all__ = ["Study", "load_study", "run_study", "open_study", "STUDY_PRESETS", "DIM_NAMES"]

_MARK = "slabtrack-study"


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
