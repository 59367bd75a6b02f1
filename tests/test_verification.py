"""Verification of the FE solver against analytical solutions (slabtrack.verify).

The tolerances are the project's acceptance criteria (docs/theory.md §7.2, §8.4, §8.5):
moving constant load peak 1 % / shape 3 %; at 0.8 v_cr peak 2 % / shape 5 %; rail on a rigid
slab vs the Winkler beam 0.5 %; static table of docs/theory.md §8.5 1 %; 10-DOF vehicle: halving
dt and h changes the peak rail deflection < 0.5 %, mean contact force = static load within 0.5 %.
"""

from __future__ import annotations

import csv
import functools

import numpy as np
import pytest

from slabtrack import analytical, verify
from slabtrack.config.loader import load_config, slab_properties


# the parametrized moving-load test and the sign-convention test share runs
_moving_load_case = functools.lru_cache(maxsize=None)(verify.moving_load_case)


def _assert_rows(rows):
    bad = [f"{r['case']}: {r['quantity']}: FE {r['fe']:.6g} vs reference {r['reference']:.6g}, "
           f"error {r['rel_error']:+.2e} > tolerance {r['tolerance']:g} ({r['settings']})"
           for r in rows if not r["passed"]]
    assert not bad, "\n".join(bad)
    for r in rows:  # `passed` is consistent with the numbers
        assert abs(r["rel_error"]) <= r["tolerance"]


def test_config_defaults_are_the_table2_track():
    """The moving-load cases use the config defaults; they must be Table 2 (DoubleBeam.paper)."""
    beam = verify.beam_from_config({"track": {"bed": {"stiffness": 5e7}}})
    assert beam == analytical.DoubleBeam.paper(5e7)
    assert slab_properties(load_config(None)) == (233.3e6, 3500.0)


@pytest.mark.parametrize("k2", verify.BED_STIFFNESSES, ids=lambda k: f"k2={k:.3g}")
@pytest.mark.parametrize("speed_kmh", verify.SPEEDS_KMH, ids=lambda v: f"{v:g}kmh")
def test_moving_load_peak_1pct_shape_3pct(k2, speed_kmh):
    res = _moving_load_case(k2, speed_kmh)
    assert len(res["rows"]) == 4
    for q in ("rail_displacement", "slab_displacement"):
        assert abs(res["peak_error"][q]) <= 0.01, f"{q} peak error {res['peak_error'][q]:+.2e} > 1 %"
        assert res["shape_error"][q] <= 0.03, f"{q} shape error {res['shape_error'][q]:.2e} > 3 %"
    _assert_rows(res["rows"])
    # the comparison covers the whole window: the FE samples span ξ ∈ [-5, 5] m
    assert res["xi_fe"].min() <= -verify.WINDOW and res["xi_fe"].max() >= verify.WINDOW


def test_moving_load_sign_convention_and_dynamic_amplification():
    """ξ > 0 is ahead of the load (analytical s > 0); the peak grows slightly with speed."""
    slow = _moving_load_case(5e7, 50.0)
    fast = _moving_load_case(5e7, 160.0)
    q = "rail_displacement"
    amp = fast["peak_fe"][q] / slow["peak_fe"][q] - 1
    # docs/theory.md §8.5: +0.05 % → +0.6 % between 50 and 160 km/h at k2 = 5e7
    assert 0.0 < amp < 0.01, f"dynamic amplification 50→160 km/h = {amp:+.2e}"
    # mirror check: comparing with the analytical shape flipped in ξ is worse at high speed
    flipped = np.interp(-fast["xi"], fast["xi"], fast["analytical_grid"][q])
    err_flip = np.linalg.norm(fast["fe_grid"][q] - flipped) / np.linalg.norm(flipped)
    assert err_flip > 3 * fast["shape_error"][q]


@pytest.mark.slow
@pytest.mark.parametrize("k2", verify.BED_STIFFNESSES, ids=lambda k: f"k2={k:.3g}")
def test_near_critical_0p8vcr_peak_2pct_shape_5pct(k2):
    res = verify.near_critical_case(k2, 0.8)
    v_cr = analytical.critical_speeds(analytical.DoubleBeam.paper(k2))[0]
    assert res["speed"] == pytest.approx(0.8 * v_cr)
    for q in ("rail_displacement", "slab_displacement"):
        assert abs(res["peak_error"][q]) <= 0.02, f"{q} peak error {res['peak_error'][q]:+.2e} > 2 % at {res['speed']:.1f} m/s"
        assert res["shape_error"][q] <= 0.05, f"{q} shape error {res['shape_error'][q]:.2e} > 5 % at {res['speed']:.1f} m/s"
    _assert_rows(res["rows"])


def test_rigid_slab_vs_winkler_beam_0p5pct():
    res = verify.rigid_slab_case()
    assert res["reference"]["deflection"] == pytest.approx(1.107e-3, rel=1e-3)  # docs/theory.md §8.5
    assert res["reference"]["moment"] == pytest.approx(18.06e3, rel=1e-3)
    _assert_rows(res["rows"])


def test_static_table_8_2_within_1pct():
    res = verify.static_cases()
    assert len(res["rows"]) == 4 * len(verify.STATIC_TABLE)
    _assert_rows(res["rows"])
    # the table itself is the exact solution rounded to its printed digits (half a unit of the
    # last digit; 5e-4 relative slack: the table prints 31.43 kNm for the exact 31.443 at 2.51e7)
    for k2, table in verify.STATIC_TABLE.items():
        ex = res["exact"][k2]
        exact = (ex["rail_displacement"] * 1e3, ex["slab_displacement"] * 1e3,
                 ex["rail_moment"] / 1e3, ex["slab_moment"] / 1e3)
        for t, e in zip(table, exact):
            digits = len(repr(t).split(".")[1])
            assert abs(t - e) <= 0.5 * 10.0**-digits + 5e-4 * abs(e), f"k2={k2:.3g}: table {t} vs exact {e:.5g}"


def test_static_rail_moment_converges_with_h():
    """docs/theory.md §7.2: load at a node, rail moment 18.00/18.19 kNm at h = 0.25/0.1 m (exact 18.22)."""
    m = {h: verify._static_fe(5.04e8, h)["rail_moment"] for h in (0.25, 0.1)}
    assert m[0.25] == pytest.approx(18.00e3, rel=2e-3)
    assert m[0.1] == pytest.approx(18.19e3, rel=1e-3)
    assert m[0.25] < m[0.1] < 18.2246e3


@pytest.mark.slow
def test_ten_dof_convergence_0p5pct_and_mean_contact_force_0p5pct():
    res = verify.convergence_case()
    b, r = res["runs"]["base"], res["runs"]["refined"]
    change = b["peak_rail_displacement"] / r["peak_rail_displacement"] - 1
    assert abs(change) < 0.005, f"peak rail deflection changes by {change:+.2e} when halving h and dt"
    for run in (b, r):
        dev = run["mean_contact_force"] / run["static_wheel_load"] - 1
        assert abs(dev) < 0.005, f"mean contact force {run['mean_contact_force']:.1f} N vs static {run['static_wheel_load']:.1f} N"
        assert run["static_wheel_load_solver"] == pytest.approx(run["static_wheel_load"], rel=1e-9)
    _assert_rows(res["rows"])


def test_run_verification_quick_writes_report(tmp_path):
    rows = verify.run_verification(tmp_path / "report", quick=True)
    assert rows and all(r["passed"] for r in rows)
    keys = {"case", "quantity", "unit", "fe", "reference", "rel_error", "tolerance", "passed", "settings"}
    assert all(keys <= set(r) for r in rows)
    out = tmp_path / "report"
    for name in ("verification.csv", "verification.md", "verification.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    with open(out / "verification.csv", newline="", encoding="utf-8") as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == len(rows)
    assert float(table[0]["fe"]) == rows[0]["fe"]
    md = (out / "verification.md").read_text(encoding="utf-8")
    assert md.count("\n| ") == len(rows) + 2  # header, separator, one line per row
    assert all(line.count(" | ") == 8 for line in md.splitlines() if line.startswith("| "))
    assert (out / "verification.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "verification.png").stat().st_size > 10_000
