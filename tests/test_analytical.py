"""Reference solutions of slabtrack.analytical against the reference values of docs/theory.md §8.5 and
independent checks (equilibrium, finite differences, closed forms, quadrature vs residues)."""


import numpy as np
import pytest
from scipy.optimize import minimize_scalar
from scipy.sparse import diags
from scipy.sparse.linalg import spsolve

from slabtrack.analytical import (DoubleBeam, critical_speeds, cut_on_frequencies, dispersion,
                                  moving_load_response, static_response, winkler_beam_profile,
                                  winkler_beam_static)
from slabtrack.base.errors import ConfigError

P = 80e3  # N
KMH = 1 / 3.6


def trapz(y, x):
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))


def peak(beam, v, key="rail_displacement", lo=-6.0, hi=3.0):
    """Maximum of a response component over s and where it occurs (refined grid search)."""
    s = np.linspace(lo, hi, 9001)
    i = int(np.argmax(moving_load_response(beam, s, v, P)[key]))
    f = lambda x: -float(moving_load_response(beam, np.array([x]), v, P)[key][0])  # noqa: E731
    r = minimize_scalar(f, bounds=(s[i - 1], s[i + 1]), method="bounded", options={"xatol": 1e-9})
    return -r.fun, r.x


# docs/theory.md §8.5: k2, rail w1 (mm), slab w2 (mm), M1 (kNm), M2 (kNm); P = 80 kN, Table-2 track
TABLE_8_2 = [(5.04e8, 1.159, 0.057, 18.22, 8.17), (1.005e8, 1.309, 0.211, 18.47, 17.95),
             (5.025e7, 1.459, 0.363, 18.64, 24.02), (3.35e7, 1.593, 0.497, 18.75, 28.18),
             (2.51e7, 1.716, 0.621, 18.84, 31.43), (2.01e7, 1.831, 0.737, 18.92, 34.14)]


@pytest.mark.parametrize("k2,w1,w2,m1,m2", TABLE_8_2)
def test_static_reference_table_theory_8_5(k2, w1, w2, m1, m2):
    r = static_response(DoubleBeam.paper(k2), [0.0], P)
    got = (r["rail_displacement"][0] * 1e3, r["slab_displacement"][0] * 1e3,
           r["rail_moment"][0] / 1e3, r["slab_moment"][0] / 1e3)
    for name, g, ref in zip(("w1 mm", "w2 mm", "M1 kNm", "M2 kNm"), got, (w1, w2, m1, m2)):
        assert g == pytest.approx(ref, rel=0.01), f"k2={k2:g}: {name} {g:.4g}, theory §8.5: {ref}"


def test_static_response_is_the_peak_and_sagging_under_the_load():
    s = np.linspace(-5, 5, 2001)
    r = static_response(DoubleBeam.paper(5.025e7), s, P)
    for key in r:
        assert np.argmax(r[key]) == 1000 and r[key][1000] > 0, key
        assert np.allclose(r[key], r[key][::-1], rtol=0, atol=1e-12 * np.abs(r[key]).max()), key


def test_winkler_closed_form_numbers_1p107mm_18p06kNm():
    p = winkler_beam_static(6.65e6, 40e6, P)
    assert 1 / p["beta"] == pytest.approx(0.903, abs=5e-4), "1/beta = 0.90 m"
    assert p["deflection"] == pytest.approx(1.107e-3, rel=5e-4), "w0 = 1.107 mm"
    assert p["moment"] == pytest.approx(18.06e3, rel=5e-4), "M0 = 18.06 kNm"


@pytest.mark.parametrize("k2,EI2", [(1e14, 233.3e6), (5.04e8, 1e15)])
def test_rigid_slab_limit_gives_winkler_rail_1p107mm_18p06kNm(k2, EI2):
    b = DoubleBeam.paper(k2)
    b = DoubleBeam(b.EI1, b.m1, b.k1, b.c1, EI2, b.m2, b.k2, b.c2)
    r = static_response(b, [0.0], P)
    assert r["rail_displacement"][0] == pytest.approx(1.107e-3, rel=2e-3), "Winkler w0 = 1.107 mm"
    assert r["rail_moment"][0] == pytest.approx(18.06e3, rel=2e-3), "Winkler M0 = 18.06 kNm"
    assert r["slab_displacement"][0] < 0.02 * r["rail_displacement"][0], "slab nearly rigid"


def test_winkler_profile_vs_finite_differences_and_equilibrium():
    EI, k, h = 6.65e6, 40e6, 0.005
    s = np.arange(-4000, 4001) * h                       # +-20 m, load at node 4000
    ex = winkler_beam_profile(EI, k, P, s)
    n = s.size                                            # EI w'''' + k w = P delta, w = 0 far away
    A = diags([EI / h**4, -4 * EI / h**4, 6 * EI / h**4 + k, -4 * EI / h**4, EI / h**4],
              [-2, -1, 0, 1, 2], shape=(n, n), format="csc")
    f = np.zeros(n)
    f[4000] = P / h
    w = spsolve(A, f)
    M = -EI * np.gradient(np.gradient(w, h), h)
    assert np.max(np.abs(w - ex["deflection"])) < 1e-4 * ex["deflection"].max(), "FD deflection"
    err_m = np.abs(M - ex["moment"])[np.abs(s) > 0.1]
    assert np.max(err_m) < 1e-3 * ex["moment"].max(), "FD moment"
    assert trapz(k * ex["deflection"], s) == pytest.approx(P, rel=1e-4), "int k w ds = P"


@pytest.mark.parametrize("k2", [5.04e8, 5.025e7, 2.01e7])
@pytest.mark.parametrize("frac", [0.0, 0.8])
def test_double_beam_equilibrium_bed_and_pad_reactions_equal_load(k2, frac):
    b = DoubleBeam.paper(k2)
    v = frac * critical_speeds(b)[0]
    s = np.linspace(-150, 150, 120001)
    r = moving_load_response(b, s, v, P)
    w1, w2 = r["rail_displacement"], r["slab_displacement"]
    # the damper forces c w. = -c v w' integrate to zero over the line
    assert trapz(b.k2 * w2, s) == pytest.approx(P, rel=1e-4), "int k2 w2 ds = P"
    assert trapz(b.k1 * (w1 - w2), s) == pytest.approx(P, rel=1e-4), "int k1 (w1-w2) ds = P"


@pytest.mark.parametrize("v", [0.0, 44.4, 300.0])
def test_moment_equals_minus_EI_curvature(v):
    b, h = DoubleBeam.paper(5.025e7), 1e-3
    s = np.arange(-5000, 5001) * h
    r = moving_load_response(b, s, v, P)
    far = np.abs(s[1:-1]) > 0.01
    for w, m, EI in (("rail_displacement", "rail_moment", b.EI1),
                     ("slab_displacement", "slab_moment", b.EI2)):
        curv = -EI * (r[w][2:] - 2 * r[w][1:-1] + r[w][:-2]) / h**2
        assert np.max(np.abs(curv - r[m][1:-1])[far]) < 1e-4 * np.abs(r[m]).max(), m


def test_response_continuous_across_load_point():
    """s >= 0 uses the upper-half-plane poles, s < 0 the lower ones: both must meet at s = 0."""
    b = DoubleBeam.paper(5.025e7)
    for v in (0.0, 200.0, 300.0):
        r = moving_load_response(b, np.array([-1e-12, 0.0]), v, P)
        for key, val in r.items():
            assert val[0] == pytest.approx(val[1], rel=1e-9), (v, key)


# docs/theory.md §8.5: k2, v_lo, v_hi (m/s), f_lo, f_hi (Hz; None = not listed)
TABLE_1_3 = [(5.04e8, 442, 738, 59.7, 131), (1.005e8, 295, 738, 26.7, 131),
             (5.025e7, 248, 738, 18.9, 131), (3.35e7, 224, 738, None, None),
             (2.51e7, 209, 738, None, None), (2.01e7, 198, 738, 12.0, 131)]


@pytest.mark.parametrize("k2,vlo,vhi,flo,fhi", TABLE_1_3)
def test_critical_speeds_and_cut_on_frequencies(k2, vlo, vhi, flo, fhi):
    b = DoubleBeam.paper(k2)
    v = critical_speeds(b)
    assert v[0] == pytest.approx(vlo, rel=0.01), f"v_lo {v[0]:.1f}, theory §8.5: {vlo}"
    assert v[1] == pytest.approx(vhi, rel=0.01), f"v_hi {v[1]:.1f}, theory §8.5: {vhi}"
    # closed-form estimates of docs/theory.md §8.5
    est_lo = (4 * k2 * (b.EI1 + b.EI2) / (b.m1 + b.m2) ** 2) ** 0.25
    assert v[0] == pytest.approx(est_lo, rel=0.02)
    assert v[1] == pytest.approx((4 * b.k1 * b.EI1 / b.m1 ** 2) ** 0.25, rel=0.01)
    if flo is not None:
        f = cut_on_frequencies(b)
        assert f[0] == pytest.approx(flo, rel=0.01) and f[1] == pytest.approx(fhi, rel=0.01), f


def test_critical_speed_is_where_undamped_poles_reach_the_axis():
    b0 = DoubleBeam.paper(5.025e7)
    b = DoubleBeam(b0.EI1, b0.m1, b0.k1, 0.0, b0.EI2, b0.m2, b0.k2, 0.0)
    vlo = critical_speeds(b)[0]
    s = np.linspace(-4, 4, 801)
    w = moving_load_response(b, s, 0.99 * vlo, P)["rail_displacement"]
    assert np.allclose(w, w[::-1], rtol=0, atol=1e-9 * w.max()), "undamped response is symmetric"
    with pytest.raises(ValueError, match="critical"):
        moving_load_response(b, s, 1.01 * vlo, P)
    xi = np.linspace(0.01, 5, 5000)                         # dispersion: omega/xi >= v_lo
    assert np.min(dispersion(b, xi)[0] / xi) >= vlo * (1 - 1e-9)


# docs/theory.md §8.5: increase of the peak rail deflection over static (%), printed to 1 digit
AMPLIFICATION = [(5.04e8, 50, 0.02), (5.04e8, 80, 0.05), (5.04e8, 120, 0.1), (5.04e8, 160, 0.2),
                 (5.025e7, 50, 0.05), (5.025e7, 80, 0.1), (5.025e7, 120, 0.3), (5.025e7, 160, 0.6)]


@pytest.mark.parametrize("k2,kmh,pct", AMPLIFICATION)
def test_low_speed_amplification(k2, kmh, pct):
    b = DoubleBeam.paper(k2)
    w0 = static_response(b, [0.0], P)["rail_displacement"][0]
    w, s_pk = peak(b, kmh * KMH)
    got = 100 * (w / w0 - 1)
    half_unit = 0.005 if pct < 0.1 else 0.05               # half a unit of the printed digit
    assert abs(got - pct) <= half_unit, f"k2={k2:g} {kmh} km/h: +{got:.4f} %, theory §8.5: +{pct} %"
    assert -0.01 < s_pk < 0, "peak lags slightly behind the load"


@pytest.mark.parametrize("k2", [5.04e8, 5.025e7])
def test_low_speed_amplification_grows_like_v_squared(k2):
    b = DoubleBeam.paper(k2)
    w0 = static_response(b, [0.0], P)["rail_displacement"][0]
    a = [peak(b, kmh * KMH)[0] / w0 - 1 for kmh in (50, 100)]
    assert a[1] / a[0] == pytest.approx(4.0, rel=0.03)


@pytest.mark.parametrize("k2", [5.04e8, 5.025e7])
def test_response_grows_and_lags_near_critical_speed(k2):
    b = DoubleBeam.paper(k2)
    vlo = critical_speeds(b)[0]
    w0 = static_response(b, [0.0], P)["rail_displacement"][0]
    w08, s08 = peak(b, 0.8 * vlo)
    w10, s10 = peak(b, vlo, lo=-10.0)
    assert w08 > 1.15 * w0, f"peak at 0.8 v_cr {w08 / w0:.3f} x static"
    assert w10 > 1.4 * w0, f"peak at v_cr {w10 / w0:.3f} x static (finite: damped)"
    assert s10 < s08 < 0, "peak lags behind the load, more so at v_cr"
    r = moving_load_response(b, np.array([-1.0, 1.0]), 0.8 * vlo, P)["rail_displacement"]
    assert abs(r[0] - r[1]) > 0.02 * w0, "response asymmetric about the load"
    w12 = moving_load_response(b, np.linspace(-60, 20, 4001), 1.2 * vlo, P)["rail_displacement"]
    assert np.all(np.isfinite(w12)) and 0 < w12.max() < 3 * w0


@pytest.mark.parametrize("frac", [0.0, 0.8, 1.2])
def test_quadrature_convergence_and_agreement_with_residues(frac):
    b = DoubleBeam.paper(5.025e7)
    v = frac * critical_speeds(b)[0]
    s = np.linspace(-30, 10, 81)
    exact = moving_load_response(b, s, v, P)
    q1 = moving_load_response(b, s, v, P, xi_max=100.0, n_xi=20000)
    q2 = moving_load_response(b, s, v, P, xi_max=200.0, n_xi=40000)
    for key, ref in exact.items():
        scale = np.abs(ref).max()
        assert np.max(np.abs(q2[key] - q1[key])) < 1e-4 * scale, f"doubling changes {key}"
        assert np.max(np.abs(q2[key] - ref)) < 1e-5 * scale, f"trapezoid vs residues, {key}"


def test_input_validation():
    with pytest.raises(ValueError):
        moving_load_response(DoubleBeam.paper(), [0.0], -1.0)
    with pytest.raises(ConfigError):
        DoubleBeam(6.65e6, 60.34, -40e6, 6.3e3, 233.3e6, 3500, 5e8, 41.8e3)
    assert DoubleBeam.paper().k2 == 5.04e8 and DoubleBeam.paper(5e7).EI2 == 233.3e6
    r = moving_load_response(DoubleBeam.paper(), np.zeros((2, 3)), 10.0)
    assert all(v.shape == (2, 3) for v in r.values())
