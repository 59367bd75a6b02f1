"""Report of a Monte Carlo study: one self-contained HTML file (or Markdown), plus CSVs.

:func:`build_report` turns a study dataset (see :func:`slabtrack.study.open_study`) into

* a run summary (grid, samples, seed, version, failed / missing samples; at the top, a
  list of the cells that are not complete),
* the resolved study definition (pretty JSON),
* the tables: the paper's Table 4 for a representative cell and the CoV of the four paper
  quantities in every cell, with confidence intervals,
* the figures (analogues of the paper's Figs. 6-10 and 12-13, plus any given ones),
* "The paper's findings": each stated finding of Mehrali et al. (Conclusion bullets and
  the §5.2.1 / §5.2.2 statements) next to what this dataset measured, with a verdict
  ("reproduced", "not reproduced", "not tested") under a stated rule,
* optionally the verification table (:func:`slabtrack.verify.run_verification` rows).

The HTML embeds every figure as a base64 PNG data URI and uses inline CSS only: no script,
no external resource, nothing fetched from a network. Every table is also written as CSV
next to the report (``<stem>_table4.csv``, ``<stem>_cov.csv``, ``<stem>_findings.csv``,
and ``<stem>_missing.csv`` / ``<stem>_verification.csv`` when present).
"""

from __future__ import annotations

import base64
import csv
import html
import io
import json
import math
import warnings
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from . import study_plots as sp
from .study_plots import BED_COV, PAPER_QUANTITIES, QUANTITY_LABELS, SAMPLE, SPEED, THICKNESS
from .plots import _file_stem
from .stats import fit_distributions

__all__ = ["Report", "build_report", "study_summary", "missing_cells", "default_cell",
           "cov_table", "evaluate_findings", "FINDING_RULES"]

#: Verdict labels.
REPRODUCED, NOT_REPRODUCED, NOT_TESTED = "reproduced", "not reproduced", "not tested"

#: Tolerance in percentage points for a quantitative claim (a percentage).
PP_TOLERANCE = 10.0
#: Fraction of cells in which normality must be accepted.
NORMAL_FRACTION = 0.8
#: Smallest number of samples in a cell for a normality test.
NORMAL_MIN_N = 8

FINDING_RULES = {
    "change": (
        "Relative change of the CoV between two cells, c2/c1 - 1, with a conservative "
        "interval [lo2/hi1 - 1, hi2/lo1 - 1] from the CoV confidence bounds of both cells. "
        "Reproduced if the change has the paper's sign, is significant (the interval "
        f"excludes 0) and lies within {PP_TOLERANCE:g} percentage points of the paper's "
        "value or has the paper's value inside the interval."),
    "trend": (
        "For every line of the grid (all other grid values fixed) the statistic at the "
        "smallest and the largest value of the varied parameter are compared; a change is "
        "significant when the two confidence intervals do not overlap. Reproduced if "
        "significant changes in the claimed direction occur in at least half of the lines "
        "and outnumber significant changes in the opposite direction."),
    "ratio": (
        "Per cell r = CoV(slab displacement)/CoV(rail displacement) - 1. Reproduced if the "
        f"median of r over the cells is within {PP_TOLERANCE:g} percentage points of +45 %."),
    "normal": (
        "Normal fit of stats.fit_distributions (Anderson-Darling and Shapiro-Wilk, alpha = "
        f"0.05) in every cell with at least {NORMAL_MIN_N} samples. Reproduced if normality "
        f"is accepted in at least {100 * NORMAL_FRACTION:g} % of the cells (requiring both "
        "tests rejects up to 10 % of truly normal samples)."),
}

_NOTE_SPEED_SIGN = ("physics.md §0.5: the paper prints an increase after listing decreases; "
                    "its figures and conclusions say the CoV decreases with speed, so this "
                    "is probably a decrease ({alt:+g} %).")
_NOTE_THICKNESS = ("physics.md §0.6: a static Monte Carlo gives the opposite trend (a thicker "
                   "slab averages the bed, so the output CoV falls); the paper's trend is a "
                   "claim to question, not ground truth.")
_NOTE_MEAN = ("physics.md §0.2: with the paper's parameterisation the bed mean is sd/CoV, so "
              "a larger bed CoV also means a softer bed; compare parameterisation = "
              "fixed_mean where the study has it.")


# --------------------------------------------------------------------------------------
# small helpers
# --------------------------------------------------------------------------------------
def _py(v):
    return sp._py(v)


def _num(x, fmt="{:.4g}") -> str:
    try:
        xf = float(x)
    except (TypeError, ValueError):
        return str(x)
    if math.isnan(xf):
        return "n/a"
    if math.isinf(xf):
        return "inf" if xf > 0 else "-inf"
    return fmt.format(xf)


def _pct(x) -> str:
    return _num(100.0 * x, "{:+.1f} %") if x is not None and np.isfinite(x) else "n/a"


def _units_text(u: str) -> str:
    return "-" if u in ("", "1", "-") else u


def _grid(ds) -> list[tuple[str, list, str]]:
    """(dim, values, units) of each grid dimension."""
    out = []
    for d in sp.grid_dims(ds):
        vals = [_py(v) for v in ds[d].values] if d in ds.coords else list(range(ds.sizes[d]))
        out.append((d, vals, sp._coord_units(ds, d)))
    return out


def _cells(ds, dims: Sequence[str]):
    """Iterate (index tuple, {dim: value}) over the cells of ``dims``."""
    shape = [ds.sizes[d] for d in dims]
    coords = [[_py(v) for v in ds[d].values] if d in ds.coords else list(range(ds.sizes[d]))
              for d in dims]
    for idx in np.ndindex(*shape):
        yield idx, {d: coords[k][i] for k, (d, i) in enumerate(zip(dims, idx))}


def _done_array(ds, dims) -> np.ndarray:
    if "done" in ds.data_vars:
        return np.asarray(ds["done"].transpose(*dims, SAMPLE).values, dtype=bool)
    shape = [ds.sizes[d] for d in dims] + [ds.sizes[SAMPLE]]
    return np.ones(shape, dtype=bool)


def _error_array(ds, dims) -> np.ndarray | None:
    if "error" not in ds.data_vars:
        return None
    e = np.asarray(ds["error"].transpose(*dims, SAMPLE).values, dtype=object)
    return np.vectorize(lambda s: "" if s is None or (isinstance(s, float) and math.isnan(s))
                        else (s.decode() if isinstance(s, bytes) else str(s)),
                        otypes=[object])(e)


# --------------------------------------------------------------------------------------
# summary, missing cells, representative cell
# --------------------------------------------------------------------------------------
def _failed_array(ds, dims, done) -> np.ndarray:
    """Done samples with an error message or a non-finite paper quantity."""
    failed = np.zeros(done.shape, dtype=bool)
    err = _error_array(ds, dims)
    if err is not None:
        failed |= err != ""
    for v in PAPER_QUANTITIES:
        if v in ds.data_vars:
            failed |= ~np.isfinite(np.asarray(ds[v].transpose(*dims, SAMPLE).values, float))
    return failed & done


def study_summary(ds) -> dict:
    """Run summary: grid, sample counts, seed, version, errors, the study definition."""
    dims = sp.grid_dims(ds)
    done = _done_array(ds, dims)
    failed = _failed_array(ds, dims, done)
    err = _error_array(ds, dims)
    errors = Counter()
    if err is not None:
        errors = Counter(str(e).strip().splitlines()[0][:200] for e in err[done & (err != "")])
    raw = ds.attrs.get("study", "")
    try:
        config = json.loads(raw) if isinstance(raw, str) and raw.strip() else raw
        config_text = json.dumps(config, indent=2, sort_keys=False, default=str)
    except (TypeError, ValueError):
        config, config_text = raw, str(raw)
    n_cells = int(np.prod([ds.sizes[d] for d in dims])) if dims else 1
    n_samples = ds.attrs.get("n_samples", ds.sizes.get(SAMPLE, 0))
    return {
        "grid": _grid(ds), "n_cells": n_cells, "n_samples": _py(n_samples),
        "seed": _py(ds.attrs.get("seed", "n/a")),
        "slabtrack_version": str(ds.attrs.get("slabtrack_version", "n/a")),
        "n_total": int(done.size), "n_done": int(done.sum()),
        "n_missing": int((~done).sum()), "n_failed": int(failed.sum()),
        "n_ok": int((done & ~failed).sum()),
        "errors": errors.most_common(10), "config": config, "config_text": config_text,
    }


def missing_cells(ds) -> list[dict]:
    """Cells that are not complete: coordinates, samples done, not done, failed."""
    dims = sp.grid_dims(ds)
    done = _done_array(ds, dims)
    failed = _failed_array(ds, dims, done)
    rows = []
    for idx, coords in _cells(ds, dims):
        n_miss = int((~done[idx]).sum())
        if n_miss:
            rows.append({**coords, "n_done": int(done[idx].sum()), "n_missing": n_miss,
                         "n_failed": int(failed[idx].sum())})
    return rows


def default_cell(ds) -> dict:
    """A representative cell for Table 4 and the distribution figure.

    Speed nearest 80 km/h (the speed of the paper's reference run, §5.2), the smallest bed
    CoV (Table 4 is most likely the CoV ~ 0.02 baseline, physics.md §0.3), thickness nearest
    0.2 m (the reference case of §5.2.1), ``parameterisation = "paper"`` when present and the
    first value of any other dimension.
    """
    cell = {}
    for d, vals, _ in _grid(ds):
        if d == SPEED:
            cell[d] = min(vals, key=lambda v: abs(float(v) - 80.0))
        elif d == THICKNESS:
            cell[d] = min(vals, key=lambda v: abs(float(v) - 0.2))
        elif d == BED_COV:
            cell[d] = min(vals)
        elif d == "parameterisation" and "paper" in [str(v) for v in vals]:
            cell[d] = "paper"
        else:
            cell[d] = vals[0]
    return cell


# --------------------------------------------------------------------------------------
# CoV table
# --------------------------------------------------------------------------------------
def cov_table(ds, stats: Mapping[str, object]) -> list[dict]:
    """One row per cell: coordinates, and per paper quantity n, CoV, its CI and CoV in dB.

    Where the dataset has them, the realised bed-stiffness mean and CoV (mean over the
    cell's samples) are added, so that the coupling of physics.md §0.2 is visible.
    """
    dims = sp.grid_dims(ds)
    arrays = {}
    for v, st in stats.items():
        for k in ("n", "cov", "cov_lo", "cov_hi", "cov_db"):
            arrays[(v, k)] = np.asarray(sp.stat(st, k, v).transpose(*dims).values)
    done = _done_array(ds, dims)
    bed = {}
    for v in ("bed_stiffness_mean", "bed_stiffness_cov"):
        if v in ds.data_vars:
            x = np.asarray(ds[v].transpose(*dims, SAMPLE).values, float)
            x = np.where(done, x, np.nan)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN cells
                bed[v] = np.nanmean(x, axis=-1)
    rows = []
    for idx, coords in _cells(ds, dims):
        row = dict(coords)
        for v in stats:
            short = v.removeprefix("obs_")
            row[f"{short}_n"] = int(arrays[(v, "n")][idx])
            for k in ("cov", "cov_lo", "cov_hi", "cov_db"):
                row[f"{short}_{k}"] = float(arrays[(v, k)][idx])
        for v, a in bed.items():
            row[f"{v}_realised"] = float(a[idx])
        rows.append(row)
    return rows


# --------------------------------------------------------------------------------------
# findings
# --------------------------------------------------------------------------------------
def _lookup(st, want: Mapping) -> tuple[object | None, str]:
    """The 0-d cell of stats ``st`` at ``want``, or None and the reason."""
    sel = {}
    for dim, value in want.items():
        if dim in st.dims:
            m = sp._match(st[dim].values, value)
            if m is None:
                vals = ", ".join(sp._fmt_num(v) for v in st[dim].values)
                return None, f"{dim} = {sp._fmt_num(value)} not in this study ({dim}: {vals})"
            sel[dim] = m
        elif dim in st.coords and st[dim].ndim == 0:
            if not sp._same(st[dim].values, value):
                return None, (f"{dim} = {sp._fmt_num(value)} not in this study ({dim} fixed at "
                              f"{sp._fmt_num(st[dim].values)})")
        else:
            return None, f"{dim} is not a grid dimension of this study"
    cell = st.sel(sel)
    c = sp.stat(cell, "cov")
    if c.ndim != 0:
        return None, f"the cell is not unique (remaining dims {list(c.dims)})"
    return cell, ""


def _row(fid, source, claim, paper, selection, kind, *, verdict=NOT_TESTED,
         measured="not in this study", value=math.nan, lo=math.nan, hi=math.nan,
         value_kind="", note="") -> dict:
    return {"id": fid, "source": source, "claim": claim, "paper": paper,
            "selection": selection, "measured": measured, "value": value, "lo": lo, "hi": hi,
            "value_kind": value_kind, "verdict": verdict, "rule": kind, "note": note}


def _change_finding(st, fid, source, claim, paper_pct, v_from, v_to, selection, *,
                    note="", alt_pct=None) -> dict:
    """Relative CoV change between speeds v_from and v_to at bed CoV 0.1, d = 0.2 m."""
    base = {THICKNESS: 0.2, BED_COV: 0.1}
    paper = f"{paper_pct:+g} %"
    a, why_a = _lookup(st, {**base, SPEED: v_from})
    b, why_b = _lookup(st, {**base, SPEED: v_to})
    row = _row(fid, source, claim, paper, selection, "change",
               value_kind="relative change of the CoV (lo/hi: conservative interval)", note=note)
    if a is None or b is None:
        row["measured"] = "not in this study: " + (why_a or why_b)
        return row
    c1, l1, h1 = (float(sp.stat(a, k)) for k in ("cov", "cov_lo", "cov_hi"))
    c2, l2, h2 = (float(sp.stat(b, k)) for k in ("cov", "cov_lo", "cov_hi"))
    if not (np.isfinite(c1) and np.isfinite(c2)):
        row["measured"] = "no CoV in one of the cells (too few finite samples)"
        return row
    ch = c2 / c1 - 1.0
    row["value"] = ch
    cis = all(np.isfinite([l1, h1, l2, h2])) and l1 > 0
    text = f"CoV {c1:.4g} -> {c2:.4g}: {_pct(ch)}"
    if not cis:
        row["measured"] = text + " (no confidence interval: too few samples)"
        return row
    lo, hi = l2 / h1 - 1.0, h2 / l1 - 1.0
    row.update(lo=lo, hi=hi, measured=f"{text} (interval {_pct(lo)} to {_pct(hi)})")
    sign_ok = np.sign(ch) == np.sign(paper_pct)
    signif = lo > 0 or hi < 0
    mag_ok = (abs(100 * ch - paper_pct) <= PP_TOLERANCE) or (100 * lo <= paper_pct <= 100 * hi)
    row["verdict"] = REPRODUCED if (sign_ok and signif and mag_ok) else NOT_REPRODUCED
    extra = []
    if not signif:
        extra.append("change not significant (interval includes 0)")
    elif sign_ok and not mag_ok:
        extra.append("direction agrees, magnitude differs")
    elif not sign_ok:
        extra.append("measured change has the opposite sign" +
                     (" to the printed value" if alt_pct is not None else ""))
    if alt_pct is not None:
        alt_sign = np.sign(ch) == np.sign(alt_pct)
        alt_mag = (abs(100 * ch - alt_pct) <= PP_TOLERANCE) or (100 * lo <= alt_pct <= 100 * hi)
        alt = REPRODUCED if (alt_sign and signif and alt_mag) else NOT_REPRODUCED
        extra.append(f"against the probable reading {alt_pct:+g} %: {alt}")
    row["note"] = "; ".join(p.rstrip(". ") for p in [note] + extra if p)
    return row


def _trend_finding(st, fid, source, claim, along, sign, selection, *, stat="cov",
                   note="") -> dict:
    """Significant changes of ``stat`` from the smallest to the largest value of ``along``."""
    word = "increase" if sign > 0 else "decrease"
    row = _row(fid, source, claim, f"{stat if stat != 'cov' else 'CoV'} {word}s with "
               f"{sp.DIM_LABELS.get(along, along)}", selection, "trend",
               value_kind="median relative change over the lines (lo/hi: min/max)", note=note)
    if along not in st.dims:
        row["measured"] = f"not in this study: {along} is not a grid dimension"
        return row
    if st.sizes[along] < 2:
        row["measured"] = f"not in this study: only one value of {along}"
        return row
    s = st.sortby(along)
    first, last = s.isel({along: 0}), s.isel({along: -1})
    get = lambda o, k: np.asarray(sp.stat(o, k).values, dtype=float).ravel()  # noqa: E731
    c1, l1, h1 = get(first, stat), get(first, f"{stat}_lo"), get(first, f"{stat}_hi")
    c2, l2, h2 = get(last, stat), get(last, f"{stat}_lo"), get(last, f"{stat}_hi")
    ok = np.isfinite(c1) & np.isfinite(c2) & np.isfinite(l1) & np.isfinite(h1) \
        & np.isfinite(l2) & np.isfinite(h2) & (c1 != 0)
    n = int(ok.sum())
    if n == 0:
        row["measured"] = "no pair of cells with confidence intervals (too few samples)"
        return row
    up = (l2 > h1) & ok
    down = (h2 < l1) & ok
    agree, opp = (up, down) if sign > 0 else (down, up)
    ch = (c2[ok] / c1[ok]) - 1.0
    med = float(np.median(ch))
    a0 = sp._fmt_num(s[along].values[0])
    a1 = sp._fmt_num(s[along].values[-1])
    u = sp._coord_units(st, along)
    u = "" if u in ("", "1") else f" {u}"
    row.update(value=med, lo=float(ch.min()), hi=float(ch.max()))
    row["measured"] = (f"{along} {a0} -> {a1}{u}: {int(agree.sum())}/{n} lines significant "
                       f"{word}, {int(opp.sum())} significant opposite, "
                       f"{n - int(agree.sum()) - int(opp.sum())} not significant; median "
                       f"change {_pct(med)} (range {_pct(ch.min())} to {_pct(ch.max())})")
    reproduced = agree.sum() >= n / 2 and agree.sum() > opp.sum()
    row["verdict"] = REPRODUCED if reproduced else NOT_REPRODUCED
    return row


def _ratio_finding(st_rail, st_slab, selection) -> dict:
    row = _row("C4", "Conclusion bullet 4; §5.2.1",
               "Overall, the CoV of slab displacement is 45 % more than the CoV of rail "
               "displacement.", "+45 %", selection, "ratio",
               value_kind="median over cells of CoV(slab)/CoV(rail) - 1 (lo/hi: min/max)")
    if st_rail is None or st_slab is None:
        row["measured"] = "not in this study: rail or slab displacement missing"
        return row
    cr, lr, hr = (np.asarray(sp.stat(st_rail, k).values, float).ravel()
                  for k in ("cov", "cov_lo", "cov_hi"))
    cs, ls, hs = (np.asarray(sp.stat(st_slab, k).values, float).ravel()
                  for k in ("cov", "cov_lo", "cov_hi"))
    ok = np.isfinite(cr) & np.isfinite(cs) & (cr > 0)
    if not ok.any():
        row["measured"] = "no cell with both CoVs"
        return row
    r = cs[ok] / cr[ok] - 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        sig = (ls[ok] / hr[ok] - 1.0) > 0
    med = float(np.median(r))
    row.update(value=med, lo=float(r.min()), hi=float(r.max()))
    row["measured"] = (f"median {_pct(med)} over {int(ok.sum())} cells (range {_pct(r.min())} "
                       f"to {_pct(r.max())}); slab CoV significantly above rail CoV in "
                       f"{int(np.sum(sig))} of {int(ok.sum())} cells")
    row["verdict"] = REPRODUCED if abs(100 * med - 45.0) <= PP_TOLERANCE else NOT_REPRODUCED
    return row


def _normal_finding(ds, var, sel, selection, fid) -> dict:
    name = QUANTITY_LABELS.get(var, var)
    row = _row(fid, "Conclusion bullet 6; §5.3, Figs. 12-13",
               "The outputs of the system, such as rail and slab displacement and bending "
               f"moment, have a normal distribution ({name}).", "normal", selection, "normal",
               value_kind="fraction of cells with normality accepted")
    if var not in ds.data_vars:
        row["measured"] = f"not in this study: {var} missing"
        return row
    da = sp._squeeze_extras(sp._select(ds[var], sel), "finding")
    dims = [d for d in da.dims if d != SAMPLE]
    x = np.asarray(da.transpose(*dims, SAMPLE).values, float)
    if "done" in ds.data_vars:
        dn = sp._squeeze_extras(sp._select(ds["done"], sel), "finding")
        done = np.asarray(dn.broadcast_like(da).transpose(*dims, SAMPLE).values, bool)
    else:
        done = np.ones(x.shape, bool)
    x = x.reshape(-1, x.shape[-1])
    done = done.reshape(-1, done.shape[-1])
    accepted = tested = 0
    p_min = math.inf
    for i in range(x.shape[0]):
        v = x[i][done[i]]
        v = v[np.isfinite(v)]
        if v.size < NORMAL_MIN_N:
            continue
        f = fit_distributions(v)["normal"]
        if f["accepted"] is None:
            continue
        tested += 1
        accepted += bool(f["accepted"])
        p_min = min(p_min, f["ad_pvalue"], f["shapiro_pvalue"])
    if tested == 0:
        row["measured"] = f"no cell with at least {NORMAL_MIN_N} samples"
        return row
    frac = accepted / tested
    row.update(value=frac, lo=math.nan, hi=math.nan)
    row["measured"] = (f"normality accepted in {accepted} of {tested} cells "
                       f"({100 * frac:.0f} %); smallest p-value {p_min:.2g}")
    row["verdict"] = REPRODUCED if frac >= NORMAL_FRACTION else NOT_REPRODUCED
    return row


def evaluate_findings(ds, stats: Mapping[str, object]) -> list[dict]:
    """The paper's findings next to what ``ds`` measured, with verdicts.

    Parameters
    ----------
    ds : xarray.Dataset
        Study dataset (used for the normality checks).
    stats : mapping
        :func:`slabtrack.study_plots.cell_statistics` of each paper quantity, keyed by the
        variable name (missing quantities give "not tested" rows).

    Returns
    -------
    list of dict
        One row per finding and selection of extra dims (e.g. per parameterisation) with
        ``id, source, claim, paper, selection, measured, value, lo, hi, value_kind,
        verdict, rule, note``; ``rule`` names an entry of :data:`FINDING_RULES`.
    """
    rows: list[dict] = []
    rail, slab = "obs_rail_displacement", "obs_slab_displacement"
    rm, smo = "obs_rail_moment", "obs_slab_moment"
    for sel in sp.selections(ds):
        label = ", ".join(f"{k} = {sp._fmt_num(v)}" for k, v in sel.items()) or "all cells"

        def S(var):
            st = stats.get(var)
            return None if st is None else sp._squeeze_extras(sp._select(st, sel), "finding")

        def missing(fid, source, claim, paper, kind, var):
            return _row(fid, source, claim, paper, label, kind,
                        measured=f"not in this study: {var} missing")

        speed_claims = [
            ("S1", rail, -15, 50, 80, None), ("S2", rail, -34, 50, 120, None),
            ("S3", rail, +49, 50, 160, -49), ("S4", slab, -10, 50, 80, None),
            ("S5", slab, -23, 50, 120, None), ("S6", slab, +31, 50, 160, -31)]
        for fid, var, pct, v0, v1, alt in speed_claims:
            name = QUANTITY_LABELS[var]
            word = "increase" if pct > 0 else "decrease"
            claim = (f"Speed {v0} -> {v1} km/h at bed CoV 0.1 and d = 0.2 m: a {abs(pct)} % "
                     f"{word} of the CoV of {name}" + (" (printed)" if alt is not None else "")
                     + ".")
            source = "§5.2.1, Figs. 6-7" if var == rail else "§5.2.1, Fig. 8"
            note = _NOTE_SPEED_SIGN.format(alt=alt) if alt is not None else ""
            if fid == "S5":
                note = ("the paper's sentence says 'rail displacement' here; the context "
                        "(Fig. 8) is the slab")
            st = S(var)
            if st is None:
                rows.append(missing(fid, source, claim, f"{pct:+g} %", "change", var))
            else:
                rows.append(_change_finding(st, fid, source, claim, pct, v0, v1, label,
                                            note=note, alt_pct=alt))

        trend_claims = [
            ("S7", "§5.2.1, Figs. 6-7", "By increasing slab thickness, the CoV of rail "
             "displacement is increased.", rail, THICKNESS, +1, "cov", _NOTE_THICKNESS),
            ("S8", "§5.2.2, Fig. 9", "By increasing the vehicle speed, CVRB (CoV of the rail "
             "bending moment) decreases.", rm, SPEED, -1, "cov", ""),
            ("S9", "§5.2.2, Fig. 10", "Due to the increase in vehicle speed, CVSB (CoV of the "
             "slab bending moment) is decreased.", smo, SPEED, -1, "cov", ""),
            ("C1a", "Conclusion bullet 1; §5.2.1", "The CoV of the rail displacement has a "
             "direct dependency on the CoV of the track bed stiffness.", rail, BED_COV, +1,
             "cov", _NOTE_MEAN),
            ("C1b", "Conclusion bullet 1; §5.2.1, Fig. 8", "The CoV of the slab displacement "
             "has a direct dependency on the CoV of the track bed stiffness.", slab, BED_COV,
             +1, "cov", _NOTE_MEAN),
            ("C2", "Conclusion bullet 2", "By increasing vehicle speed, the CoV of rail "
             "displacement is decreased.", rail, SPEED, -1, "cov", ""),
            ("C3a", "Conclusion bullet 3", "By increasing the uncertainty in track bed "
             "stiffness, the rail is confronted by more displacement variation (tested on the "
             "sd of rail displacement).", rail, BED_COV, +1, "sd", _NOTE_MEAN),
            ("C3b", "Conclusion bullet 3", "By increasing the uncertainty in track bed "
             "stiffness, the slab is confronted by more displacement variation (tested on the "
             "sd of slab displacement).", slab, BED_COV, +1, "sd", _NOTE_MEAN),
            ("C5a", "Conclusion bullet 5; §5.2.2, Fig. 9", "By increasing the CoV of track bed "
             "stiffness, CVRB is increased.", rm, BED_COV, +1, "cov", _NOTE_MEAN),
            ("C5b", "Conclusion bullet 5; §5.2.2, Fig. 10", "By increasing the CoV of track "
             "bed stiffness, CVSB is increased.", smo, BED_COV, +1, "cov", _NOTE_MEAN),
        ]
        for fid, source, claim, var, along, sign, stat, note in trend_claims:
            st = S(var)
            if st is None:
                rows.append(missing(fid, source, claim, "trend", "trend", var))
            else:
                rows.append(_trend_finding(st, fid, source, claim, along, sign, label,
                                           stat=stat, note=note))
        rows.append(_ratio_finding(S(rail), S(slab), label))
        for k, var in zip("abcd", PAPER_QUANTITIES):
            rows.append(_normal_finding(ds, var, sel, label, f"C6{k}"))
    order = {r["id"]: i for i, r in enumerate(rows)}
    rows.sort(key=lambda r: (_id_key(r["id"]), order[r["id"]]))
    return rows


def _id_key(fid: str) -> tuple:
    return (0 if fid.startswith("S") else 1, int("".join(c for c in fid if c.isdigit())), fid)


# --------------------------------------------------------------------------------------
# report
# --------------------------------------------------------------------------------------
@dataclass
class Report:
    """What :func:`build_report` wrote.

    Attributes
    ----------
    path : pathlib.Path
        The HTML or Markdown file.
    fmt : str
    figures : list of dict
        ``{"key", "title", "file"}`` per figure in the report, in order (``file`` is the
        PNG written for ``fmt="md"``, the given path for extra figures, else None).
    csv : dict
        Table name -> CSV path.
    findings, missing, table4 : list of dict
        The rows of those tables.
    cell : dict
        The representative cell of Table 4 and the distribution figure.
    summary : dict
        :func:`study_summary`.
    """

    path: Path
    fmt: str
    figures: list = field(default_factory=list)
    csv: dict = field(default_factory=dict)
    findings: list = field(default_factory=list)
    missing: list = field(default_factory=list)
    table4: list = field(default_factory=list)
    cell: dict = field(default_factory=dict)
    summary: dict = field(default_factory=dict)


def _write_csv(path: Path, rows: list[dict], columns: Sequence[str] | None = None) -> Path:
    columns = list(columns) if columns is not None else (list(rows[0]) if rows else [])
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        for r in rows:
            w.writerow([repr(float(r.get(c))) if isinstance(r.get(c), (float, np.floating))
                        else r.get(c, "") for c in columns])
    return path


def _fig_png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def _make_figures(ds, stats, cell) -> list[tuple[str, str, object]]:
    """(key, title, Figure) of the study figures."""
    out = []
    has_thickness = THICKNESS in ds.coords  # a grid dimension or a fixed scalar value
    for sel in (sp.selections(ds) if has_thickness else []):
        suffix = "".join(f"_{k}-{sp._fmt_num(v)}" for k, v in sel.items())
        lab = ", ".join(f"{k} = {sp._fmt_num(v)}" for k, v in sel.items())
        lab = f" ({lab})" if lab else ""
        specs = [("fig6_7_rail_displacement", "obs_rail_displacement", "cov_db",
                  "Figs. 6-7 analogue: CoV of rail displacement [dB] vs slab thickness"),
                 ("fig8_slab_displacement", "obs_slab_displacement", "cov_db",
                  "Fig. 8 analogue: CoV of slab displacement [dB] vs slab thickness"),
                 ("fig9_rail_moment", "obs_rail_moment", "cov",
                  "Fig. 9 analogue: CoV of rail bending moment (CVRB) vs slab thickness"),
                 ("fig10_slab_moment", "obs_slab_moment", "cov",
                  "Fig. 10 analogue: CoV of slab bending moment (CVSB) vs slab thickness")]
        for key, var, kind, title in specs:
            if var not in stats:
                continue
            if kind == "cov_db":
                fig = sp.plot_cov_vs_thickness(ds, var, select=sel, stats=stats[var])
            else:
                fig = sp.plot_moment_cov(ds, var, select=sel, stats=stats[var])
            out.append((key + suffix, title + lab, fig))
    if any(v in ds.data_vars for v in PAPER_QUANTITIES):
        fig = sp.plot_distributions(ds, cell)
        out.append(("fig12_13_distributions",
                    f"Figs. 12-13 analogue: distributions in the cell {sp.cell_label(ds, cell)}",
                    fig))
    return out


def build_report(ds, outpath, *, fmt: str = "html", verification: Sequence[Mapping] | None = None,
                 extra_figures: Iterable = (), cell: Mapping | None = None, n_boot: int = 500,
                 seed: int = 0, confidence: float = 0.95, title: str | None = None) -> Report:
    """Write the study report and its CSV tables.

    Parameters
    ----------
    ds : xarray.Dataset
        Study dataset (``open_study``); may be incomplete (``done == False`` samples).
    outpath : str or os.PathLike
        The report file (``.html`` or ``.md``); CSVs go next to it as
        ``<stem>_table4.csv``, ``<stem>_cov.csv``, ``<stem>_findings.csv`` (and
        ``<stem>_missing.csv``, ``<stem>_verification.csv`` when there are such rows).
    fmt : {"html", "md"}
        ``"html"``: one self-contained file (figures as base64 PNG data URIs, inline CSS,
        no script, no external resource). ``"md"``: Markdown with the figures as PNG files
        in ``<stem>_figures/``.
    verification : sequence of dict, optional
        Rows of :func:`slabtrack.verify.run_verification` (``case, quantity, unit, fe,
        reference, rel_error, tolerance, passed``, optional ``settings``).
    extra_figures : iterable
        PNG files to include (paths, or ``(title, path)`` pairs), e.g. the Fig. 5 analogue
        of the verification; shown in the verification section when ``verification`` is
        given, else in their own section.
    cell : mapping, optional
        Cell for Table 4 and the distribution figure (default :func:`default_cell`).
    n_boot, seed, confidence
        Bootstrap settings of the per-cell statistics.
    title : str, optional

    Returns
    -------
    Report
    """
    if fmt not in ("html", "md"):
        raise ValueError(f"fmt must be 'html' or 'md', got {fmt!r}")
    outpath = Path(outpath)
    outpath.parent.mkdir(parents=True, exist_ok=True)
    stem = outpath.stem
    outdir = outpath.parent

    summary = study_summary(ds)
    missing = missing_cells(ds)
    stats = {v: sp.cell_statistics(ds, v, n_boot=n_boot, seed=seed, confidence=confidence)
             for v in PAPER_QUANTITIES if v in ds.data_vars}
    cell = dict(cell) if cell is not None else default_cell(ds)
    t4 = sp.table4(ds, cell, n_boot=0, confidence=confidence) if stats else []
    cov_rows = cov_table(ds, stats)
    findings = evaluate_findings(ds, stats)
    figs = _make_figures(ds, stats, cell)

    extras = []
    for item in extra_figures:
        if isinstance(item, (tuple, list)):
            t, p = item
        else:
            t, p = Path(item).stem.replace("_", " "), item
        extras.append((str(t), Path(p)))

    report = Report(path=outpath, fmt=fmt, findings=findings, missing=missing, table4=t4,
                    cell=cell, summary=summary)

    # ---- CSV exports
    report.csv["table4"] = _write_csv(outdir / f"{stem}_table4.csv", t4, [
        "cell", "element", "quantity", "variable", "unit", "n", "n_missing", "mean", "mean_lo",
        "mean_hi", "sd", "sd_lo", "sd_hi", "cov", "paper_mean", "paper_sd"])
    report.csv["cov"] = _write_csv(outdir / f"{stem}_cov.csv", cov_rows)
    report.csv["findings"] = _write_csv(outdir / f"{stem}_findings.csv", findings, [
        "id", "source", "claim", "paper", "selection", "measured", "value", "lo", "hi",
        "value_kind", "verdict", "rule", "note"])
    if missing:
        report.csv["missing"] = _write_csv(outdir / f"{stem}_missing.csv", missing)
    ver_cols = ["case", "quantity", "unit", "fe", "reference", "rel_error", "tolerance",
                "passed", "settings"]
    ver_rows = [dict(r) for r in verification] if verification else []
    if ver_rows:
        if not any("settings" in r for r in ver_rows):
            ver_cols.remove("settings")
        report.csv["verification"] = _write_csv(outdir / f"{stem}_verification.csv",
                                                ver_rows, ver_cols)

    # ---- figures
    fig_items = []  # (key, title, src for the document)
    if fmt == "md":
        figdir = outdir / f"{stem}_figures"
        figdir.mkdir(parents=True, exist_ok=True)
    for key, ftitle, fig in figs:
        if fmt == "html":
            src = "data:image/png;base64," + base64.b64encode(_fig_png(fig)).decode("ascii")
            file = None
        else:
            file = figdir / f"{key}.png"
            fig.savefig(file, format="png")
            src = f"{figdir.name}/{file.name}"
        fig.clear()
        fig_items.append((key, ftitle, src))
        report.figures.append({"key": key, "title": ftitle, "file": file})
    extra_items = []
    for i, (t, p) in enumerate(extras):
        if fmt == "html":
            src = "data:image/png;base64," + base64.b64encode(p.read_bytes()).decode("ascii")
        else:
            dest = figdir / f"extra_{i}_{_file_stem(p.stem)}.png"
            dest.write_bytes(p.read_bytes())
            src = f"{figdir.name}/{dest.name}"
        extra_items.append((f"extra_{i}", t, src))
        report.figures.append({"key": f"extra_{i}", "title": t, "file": p})

    ctx = dict(title=title or "slabtrack study report", summary=summary, missing=missing,
               table4=t4, cell=cell, cov_rows=cov_rows, stats=stats, findings=findings,
               figures=fig_items, extras=extra_items, verification=ver_rows,
               ver_cols=ver_cols, confidence=confidence, n_boot=n_boot, ds=ds)
    text = _render_html(ctx) if fmt == "html" else _render_md(ctx)
    outpath.write_text(text, encoding="utf-8")
    return report


# --------------------------------------------------------------------------------------
# rendering: shared content
# --------------------------------------------------------------------------------------
def _summary_rows(ctx) -> list[tuple[str, str]]:
    s = ctx["summary"]
    rows = []
    for d, vals, u in s["grid"]:
        unit = "" if u in ("", "1") else f" [{u}]"
        rows.append((f"grid: {d}{unit}", ", ".join(sp._fmt_num(v) for v in vals)))
    rows += [("grid cells", str(s["n_cells"])), ("samples per cell (n_samples)", str(s["n_samples"])),
             ("seed", str(s["seed"])), ("slabtrack version", s["slabtrack_version"]),
             ("samples in the store", str(s["n_total"])), ("samples done", str(s["n_done"])),
             ("samples missing (not done)", str(s["n_missing"])),
             ("samples failed (done, with an error or a non-finite output)", str(s["n_failed"])),
             ("statistics", f"stats.describe per cell; {100 * ctx['confidence']:g} % intervals; "
                            f"CoV intervals: BCa bootstrap, {ctx['n_boot']} resamples"),
             ("report written", datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC"))]
    return rows


def _table4_rows(ctx):
    head = ["element", "quantity", "unit", "n", "mean", "mean 95 % CI", "sd", "sd 95 % CI",
            "CoV", "paper mean", "paper sd"]
    body = [[r["element"], r["quantity"], r["unit"], str(r["n"]), _num(r["mean"]),
             f"{_num(r['mean_lo'])} – {_num(r['mean_hi'])}", _num(r["sd"]),
             f"{_num(r['sd_lo'])} – {_num(r['sd_hi'])}", _num(r["cov"]), r["paper_mean"],
             r["paper_sd"]] for r in ctx["table4"]]
    return head, body


def _table4_caption(ctx) -> str:
    where = sp.cell_label(ctx["ds"], ctx["cell"]) if ctx["table4"] else ""
    return (f"Table 4 analogue: mean and standard deviation of the outputs in the cell "
            f"{where}. Paper values as printed; physics.md §0.3: they are presumably in mm "
            "and most likely the bed CoV ≈ 0.02 baseline of Table 1 (not one of the CoV "
            "0.1–0.5 cases), and §0.4: the printed moments are garbled, so the paper columns "
            "are not like-for-like targets.")


_SHORT_NAMES = {"rail_displacement": "rail displ.", "slab_displacement": "slab displ.",
                "rail_moment": "rail moment", "slab_moment": "slab moment"}


def _cov_table_rows(ctx):
    ds = ctx["ds"]
    dims = sp.grid_dims(ds)
    head = []
    for d in dims:
        u = sp._coord_units(ds, d)
        head.append(d if u in ("", "1") else f"{d} [{u}]")
    shorts = [v.removeprefix("obs_") for v in ctx["stats"]]
    head.append("n")
    for s in shorts:
        name = _SHORT_NAMES.get(s, s.replace("_", " "))
        head += [f"CoV {name} (95 % CI)", f"{name} [dB]"]
    bed = [k for k in ("bed_stiffness_mean_realised", "bed_stiffness_cov_realised")
           if ctx["cov_rows"] and k in ctx["cov_rows"][0]]
    labels = {"bed_stiffness_mean_realised": "bed mean, realised [N/m^2]",
              "bed_stiffness_cov_realised": "bed CoV, realised [-]"}
    head += [labels[k] for k in bed]
    body = []
    for r in ctx["cov_rows"]:
        line = [sp._fmt_num(r[d]) for d in dims]
        ns = sorted({r[f"{s}_n"] for s in shorts})
        line.append(str(ns[0]) if len(ns) == 1 else f"{ns[0]}-{ns[-1]}")
        for s in shorts:
            line += [f"{_num(r[f'{s}_cov'], '{:.3g}')} ({_num(r[f'{s}_cov_lo'], '{:.3g}')}–"
                     f"{_num(r[f'{s}_cov_hi'], '{:.3g}')})",
                     _num(r[f"{s}_cov_db"], "{:.1f}")]
        line += [_num(r[k], "{:.3g}") for k in bed]
        body.append(line)
    return head, body


def _findings_rows(ctx):
    head = ["id", "source", "paper's finding", "paper", "selection", "this study", "verdict",
            "rule", "note"]
    body = [[f["id"], f["source"], f["claim"], f["paper"], f["selection"], f["measured"],
             f["verdict"], f["rule"], f["note"]] for f in ctx["findings"]]
    return head, body


def _missing_rows(ctx):
    ds = ctx["ds"]
    dims = sp.grid_dims(ds)
    head = dims + ["samples done", "samples missing", "samples failed"]
    body = [[sp._fmt_num(r[d]) for d in dims] + [str(r["n_done"]), str(r["n_missing"]),
                                                 str(r["n_failed"])] for r in ctx["missing"]]
    return head, body


def _verification_rows(ctx):
    cols = ctx["ver_cols"]
    body = []
    for r in ctx["verification"]:
        line = []
        for c in cols:
            v = r.get(c, "")
            if c == "passed":
                v = "yes" if v else "NO"
            elif c == "rel_error":
                v = _num(v, "{:+.2e}")
            elif c in ("fe", "reference", "tolerance"):
                v = _num(v, "{:.6g}")
            line.append(str(v))
        body.append(line)
    return cols, body


def _missing_text(ctx) -> str:
    s = ctx["summary"]
    cells = ctx["missing"]
    full = sum(1 for r in cells if r["n_done"] == 0)
    return (f"Incomplete study: {s['n_missing']} of {s['n_total']} samples are missing (not "
            f"done) in {len(cells)} of {s['n_cells']} cells ({full} cells without any sample). "
            "Everything below uses the samples that are done; the missing ones are listed here.")


def _verdict_counts(findings) -> str:
    c = Counter(f["verdict"] for f in findings)
    return ", ".join(f"{c.get(k, 0)} {k}" for k in (REPRODUCED, NOT_REPRODUCED, NOT_TESTED))


_NOTES = [
    "CoV in dB is 20 log10(CoV) (physics.md §0.8: the paper gives no reference value).",
    "physics.md §0.2: Table 1's CoV is 0.020, far below the studied 0.1–0.5; the paper sets the "
    "bed mean to sd/CoV, which couples more uncertainty with a softer bed "
    "(parameterisation = paper). parameterisation = fixed_mean keeps the mean fixed.",
    "physics.md §0.3: the bed stiffness is a Winkler modulus in N/m^2 (Table 1 says N/m, "
    "Table 3 MPa); Table 4 is most likely the CoV ≈ 0.02 baseline.",
    "physics.md §0.5: the printed '+49 %' (rail) and '+31 %' (slab) for 50 -> 160 km/h are "
    "probably decreases; both readings are evaluated.",
    "physics.md §0.6: the paper's 'CoV of rail displacement increases with slab thickness' is "
    "the opposite of what a static Monte Carlo gives.",
]


# --------------------------------------------------------------------------------------
# HTML
# --------------------------------------------------------------------------------------
_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Helvetica,Arial,sans-serif;margin:1.5em auto;
max-width:1250px;padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.6em;border-bottom:2px solid #446;padding-bottom:.2em}
h2{font-size:1.25em;margin-top:1.6em;border-bottom:1px solid #bbc}
table{border-collapse:collapse;margin:.6em 0;font-size:.86em}
th,td{border:1px solid #bbb;padding:.2em .45em;vertical-align:top;text-align:left}
th{background:#e8eaf2}
tr:nth-child(even) td{background:#f7f7fa}
caption{caption-side:top;text-align:left;font-size:.95em;padding:.3em 0;color:#333}
pre{background:#f4f4f6;border:1px solid #ccc;padding:.6em;overflow:auto;font-size:.82em;
max-height:32em}
figure{margin:1em 0;border:1px solid #ddd;padding:.5em;background:#fff}
figure img{max-width:100%;height:auto;display:block}
figcaption{font-size:.9em;color:#333;margin-top:.3em}
.warning{background:#fff4d6;border:1px solid #d9a400;padding:.6em 1em;margin:1em 0}
.v-reproduced{background:#dff3df!important;font-weight:bold}
.v-not-reproduced{background:#f8dada!important;font-weight:bold}
.v-not-tested{background:#ececec!important;color:#555}
.small{font-size:.85em;color:#444}
.wide{overflow-x:auto}
#cov-table td{white-space:nowrap}
"""


def _h(x) -> str:
    return html.escape(str(x), quote=True)


def _html_table(head, body, *, tid: str, caption: str = "", verdict_col: int | None = None) -> str:
    out = [f'<table id="{tid}">']
    if caption:
        out.append(f"<caption>{_h(caption)}</caption>")
    out.append("<thead><tr>" + "".join(f"<th>{_h(c)}</th>" for c in head) + "</tr></thead>")
    out.append("<tbody>")
    for row in body:
        cells = []
        for j, c in enumerate(row):
            cls = ""
            if verdict_col is not None and j == verdict_col:
                cls = f' class="v-{str(c).replace(" ", "-")}"'
            cells.append(f"<td{cls}>{_h(c)}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</tbody></table>")
    return "\n".join(out)


def _render_html(ctx) -> str:
    s = ctx["summary"]
    p = []
    p.append("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">")
    p.append(f"<title>{_h(ctx['title'])}</title><style>{_CSS}</style></head><body>")
    p.append(f"<h1>{_h(ctx['title'])}</h1>")
    p.append('<p class="small">Monte Carlo study of a vehicle on a slab track with random '
             'track-bed stiffness, compared with Mehrali et al., "Investigating vehicle-slab '
             'track interaction considering random track bed stiffness" (§5.2–5.3, Figs. 6–13, '
             'Table 4, Conclusion).</p>')
    if ctx["missing"]:
        p.append(f'<div class="warning" id="incomplete"><strong>{_h(_missing_text(ctx))}'
                 "</strong>")
        head, body = _missing_rows(ctx)
        p.append(_html_table(head, body, tid="missing", caption="Cells with missing samples"))
        p.append("</div>")

    p.append('<h2 id="summary-section">Run summary</h2>')
    p.append(_html_table(["item", "value"], [list(r) for r in _summary_rows(ctx)],
                         tid="summary"))
    if s["errors"]:
        p.append(_html_table(["error (first line)", "samples"],
                             [[e, str(n)] for e, n in s["errors"]], tid="errors",
                             caption="Errors of failed samples (most common first)"))

    p.append('<h2 id="config-section">Study definition (resolved)</h2>')
    p.append(f'<pre id="config">{_h(s["config_text"])}</pre>')

    p.append('<h2 id="tables-section">Tables</h2>')
    if ctx["table4"]:
        head, body = _table4_rows(ctx)
        p.append(_html_table(head, body, tid="table4", caption=_table4_caption(ctx)))
    head, body = _cov_table_rows(ctx)
    p.append('<div class="wide">' + _html_table(head, body, tid="cov-table", caption=(
        "CoV of the paper's four quantities (maxima over time at mid-track) in every cell, "
        f"with {100 * ctx['confidence']:g} % bootstrap intervals; dB = 20 log10(CoV); n = "
        "finite samples used; realised bed values: mean over the cell's samples "
        "(physics.md §0.2).")) + "</div>")

    p.append('<h2 id="figures-section">Figures</h2>')
    if not ctx["figures"]:
        p.append("<p>No study figure: the study has no slab-thickness dimension or none of "
                 "the paper's quantities.</p>")
    for key, t, src in ctx["figures"]:
        p.append(f'<figure id="{_h(key)}"><img src="{src}" alt="{_h(t)}">'
                 f"<figcaption>{_h(t)}</figcaption></figure>")

    p.append('<h2 id="findings-section">The paper\'s findings</h2>')
    p.append(f"<p>Each finding stated by the paper next to what this study measured "
             f"({_h(_verdict_counts(ctx['findings']))}). Rules:</p><ul>")
    for k, r in FINDING_RULES.items():
        p.append(f"<li><strong>{_h(k)}</strong>: {_h(r)}</li>")
    p.append("<li><strong>not tested</strong>: the grid values the claim needs are not in "
             "this study (\"not in this study\") or the cells have too few samples.</li></ul>")
    head, body = _findings_rows(ctx)
    p.append(_html_table(head, body, tid="findings", verdict_col=6,
                         caption="The paper's findings and this study"))

    if ctx["verification"] or ctx["extras"]:
        title = "Verification" if ctx["verification"] else "Additional figures"
        p.append(f'<h2 id="verification-section">{title}</h2>')
        if ctx["verification"]:
            n_ok = sum(bool(r.get("passed")) for r in ctx["verification"])
            head, body = _verification_rows(ctx)
            p.append(_html_table(head, body, tid="verification", verdict_col=None, caption=(
                f"FE against reference solutions: {n_ok} of {len(ctx['verification'])} "
                "checks passed (rel. error = (FE - reference)/|reference|).")))
        for key, t, src in ctx["extras"]:
            p.append(f'<figure id="{_h(key)}"><img src="{src}" alt="{_h(t)}">'
                     f"<figcaption>{_h(t)}</figcaption></figure>")

    p.append('<h2 id="notes-section">Notes on the paper</h2><ul>')
    p += [f"<li>{_h(n)}</li>" for n in _NOTES]
    p.append("</ul></body></html>\n")
    return "\n".join(p)


# --------------------------------------------------------------------------------------
# Markdown
# --------------------------------------------------------------------------------------
def _md_cell(x) -> str:
    return str(x).replace("|", "\\|").replace("\n", " ")


def _md_alt(text: str) -> str:
    return str(text).replace("[", "\\[").replace("]", "\\]")


def _md_table(head, body) -> str:
    lines = ["| " + " | ".join(_md_cell(c) for c in head) + " |",
             "|" + "|".join(" --- " for _ in head) + "|"]
    lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in body]
    return "\n".join(lines)


def _render_md(ctx) -> str:
    s = ctx["summary"]
    p = [f"# {ctx['title']}", "",
         "Monte Carlo study of a vehicle on a slab track with random track-bed stiffness, "
         "compared with Mehrali et al. (§5.2–5.3, Figs. 6–13, Table 4, Conclusion).", ""]
    if ctx["missing"]:
        p += [f"> **{_missing_text(ctx)}**", ""]
        head, body = _missing_rows(ctx)
        p += ["Cells with missing samples:", "", _md_table(head, body), ""]
    p += ["## Run summary", "", _md_table(["item", "value"], _summary_rows(ctx)), ""]
    if s["errors"]:
        p += ["Errors of failed samples:", "",
              _md_table(["error (first line)", "samples"], [[e, n] for e, n in s["errors"]]), ""]
    p += ["## Study definition (resolved)", "", "```json", s["config_text"], "```", ""]
    p += ["## Tables", ""]
    if ctx["table4"]:
        head, body = _table4_rows(ctx)
        p += [_table4_caption(ctx), "", _md_table(head, body), ""]
    head, body = _cov_table_rows(ctx)
    p += [f"CoV of the paper's four quantities in every cell ({100 * ctx['confidence']:g} % "
          "bootstrap intervals; dB = 20 log10(CoV)):", "", _md_table(head, body), ""]
    p += ["## Figures", ""]
    for _, t, src in ctx["figures"]:
        p += [f"![{_md_alt(t)}]({src})", "", f"*{t}*", ""]
    p += ["## The paper's findings", "",
          f"Each finding stated by the paper next to what this study measured "
          f"({_verdict_counts(ctx['findings'])}). Rules:", ""]
    p += [f"* **{k}**: {r}" for k, r in FINDING_RULES.items()]
    p += ["* **not tested**: the grid values the claim needs are not in this study or the "
          "cells have too few samples.", ""]
    head, body = _findings_rows(ctx)
    p += [_md_table(head, body), ""]
    if ctx["verification"] or ctx["extras"]:
        p += ["## " + ("Verification" if ctx["verification"] else "Additional figures"), ""]
        if ctx["verification"]:
            head, body = _verification_rows(ctx)
            p += [_md_table(head, body), ""]
        for _, t, src in ctx["extras"]:
            p += [f"![{_md_alt(t)}]({src})", "", f"*{t}*", ""]
    p += ["## Notes on the paper", ""] + [f"* {n}" for n in _NOTES] + [""]
    return "\n".join(p)
