"""Assembly of a study's cells into one Dataset: xarray.combine_nested against the
hand-made assembly of ``slabtrack.study.grid.open_study`` (kept there because of this measurement:
the same Dataset, combine_nested about 5x slower with 2.5x the peak memory).

Synthetic in-memory cells shaped like ``mc.store.open_store`` results (the 21 summaries, 5
inputs, ``done``, ``error``), 120 cells (2 x 6 x 10, the paper study's grid size) x 200
samples, two cells not created and two with only done/error. Reports the best of 5 wall times
and the peak of traced Python memory. Run: ``.venv/bin/python benchmarks/bench_open_study.py``.
"""

from __future__ import annotations

import itertools
import time
import tracemalloc

import numpy as np
import xarray as xr

from slabtrack.solve.results import SUMMARY_UNITS

SHAPE, DIMS, N = (2, 6, 10), ("parameterisation", "slab_thickness", "bed_cov"), 200


def _cells():
    rng = np.random.default_rng(0)
    names = list(SUMMARY_UNITS) + ["bed_stiffness_mean", "bed_stiffness_cov", "seed", "irregularity_rms", "x"]
    parts = {}
    for i, idx in enumerate(itertools.product(*(range(k) for k in SHAPE))):
        if i in (3, 50):
            continue  # not created yet
        data = {"done": ("sample", np.ones(N, bool)), "error": ("sample", np.array([""] * N, dtype=object))}
        if i not in (7, 90):  # created, nothing written yet: done/error only
            for k in names:
                data[k] = ("sample", rng.normal(size=N), {"units": "1", "role": "summary"})
        parts[idx] = xr.Dataset(data)
    return parts


def _fill(dtype) -> object:
    """Value of a sample a cell has not written: NaN, False or ""."""
    if dtype == bool:
        return False
    return "" if dtype.kind in "OUST" else np.nan


def _combine_cells(parts: dict, shape: tuple[int, ...], dims) -> xr.Dataset:
    """The per-sample variables of the cells as one Dataset (dims ``dims + ("sample",)``).

    Cells that have not written a chunk yet hold only done/error, and cells not yet created
    hold nothing: every variable is taken from the cells that have it and filled with NaN
    (False, "") elsewhere, then the grid is assembled by :func:`xarray.combine_nested`.
    """
    template = {}
    for cell in parts.values():
        for k, v in cell.data_vars.items():
            if v.dims == ("sample",) and k not in template:
                template[k] = v
    n = next(iter(parts.values())).sizes["sample"]

    def full(idx):
        cell = parts.get(idx)
        out = {}
        for k, ref in template.items():
            if cell is not None and k in cell.data_vars:
                v = cell[k]
                out[k] = (("sample",), v.values.astype(str) if ref.dtype.kind in "OUST" else v.values,
                          dict(ref.attrs))
            else:
                kind = object if ref.dtype.kind in "OUST" else (bool if ref.dtype == bool else float)
                out[k] = (("sample",), np.full(n, _fill(ref.dtype), dtype=kind), dict(ref.attrs))
        return xr.Dataset(out)

    def nested(prefix):
        if len(prefix) == len(shape):
            return full(prefix)
        return [nested(prefix + (i,)) for i in range(shape[len(prefix)])]

    ds = xr.combine_nested(nested(()), concat_dim=list(dims), data_vars="all", coords="minimal",
                           compat="override", combine_attrs="override")
    for k, ref in template.items():
        if ref.dtype.kind in "OUST":
            ds[k] = ds[k].astype(str)
        elif ref.dtype != bool:
            ds[k] = ds[k].astype(float)
    return ds.transpose(*dims, "sample")


def _hand_made(parts, shape, dims):
    """The assembly of open_study."""
    from slabtrack.study.grid import assemble_cells

    return assemble_cells(parts, shape, dims)


def _measure(fn, parts):
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        out = fn(parts, SHAPE, DIMS)
        times.append(time.perf_counter() - t0)
    tracemalloc.start()
    fn(parts, SHAPE, DIMS)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return out, min(times), peak


def main():
    parts = _cells()
    new, t_new, m_new = _measure(_combine_cells, parts)
    old, t_old, m_old = _measure(_hand_made, parts)
    xr.testing.assert_identical(new, old)
    print(f"{len(parts)} cells x {N} samples")
    print(f"combine_nested: {t_new * 1e3:8.1f} ms, peak {m_new / 2**20:6.1f} MiB")
    print(f"hand-made:      {t_old * 1e3:8.1f} ms, peak {m_old / 2**20:6.1f} MiB")


if __name__ == "__main__":
    main()
