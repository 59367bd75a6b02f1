"""The analytical references of the track components checked against independent solutions.

Beam stack (rail/slab/base) against the double beam and equilibrium; Timoshenko beam on a
Winkler bed against direct quadrature and its Euler–Bernoulli limit; Hetényi's semi-infinite
beam against its differential equation; the periodically supported beam against an exact
slope-deflection solution of a long finite chain of spans and against the smeared Winkler limit.
"""

import numpy as np
import pytest
from scipy.integrate import quad

from slabtrack.analytical import DoubleBeam, moving_load_response, winkler_beam_static
from slabtrack.analytical.beams import (periodic_supports_static, semi_infinite_winkler_end_load,
                                        timoshenko_winkler_static)
from slabtrack.analytical.stack import BeamStack, stack_moving_load_response

S = np.linspace(-12.0, 12.0, 97)


@pytest.mark.parametrize("speed", [0.0, 22.2, 44.4, 150.0])
@pytest.mark.parametrize("k2", [5.04e8, 5.0e7])
def test_two_beam_stack_equals_double_beam_to_1e9(speed, k2):
    beam = DoubleBeam.paper(k2=k2)
    ref = moving_load_response(beam, S, speed, 80e3)
    got = stack_moving_load_response(BeamStack.from_double_beam(beam), S, speed, 80e3)
    for j, name in enumerate(("rail", "slab")):
        for q, key in (("displacement", f"{name}_displacement"), ("moment", f"{name}_moment")):
            scale = np.abs(ref[key]).max()
            assert np.abs(got[q][j] - ref[key]).max() <= 1e-9 * scale, (name, q)


def _triple(k3=5.0e7, k2=2.0e8):
    # rail (UIC60 one rail), slab 0.3 m, base layer (hydraulically bonded layer) on the bed
    return BeamStack(EI=(6.65e6, 98.4e6, 60.0e6), m=(60.34, 2625.0, 2100.0),
                     k=(40e6, k2, k3), c=(6.3e3, 20e3, 41.8e3))


@pytest.mark.parametrize("speed", [0.0, 44.4])
def test_triple_beam_bed_reaction_carries_the_load_within_1e6(speed):
    st = _triple()
    s = np.linspace(-80, 80, 16001)
    r = stack_moving_load_response(st, s, speed, 80e3)
    # vertical equilibrium of the whole stack in the steady state: the ground reaction
    # (spring part; the dashpot part integrates to zero for a steady travelling profile) = P
    total = st.k[-1] * np.trapezoid(r["displacement"][-1], s)
    assert abs(total / 80e3 - 1.0) < 1e-6
    # each layer transmits the load too
    for j in range(2):
        layer = st.k[j] * np.trapezoid(r["displacement"][j] - r["displacement"][j + 1], s)
        assert abs(layer / 80e3 - 1.0) < 1e-6


def test_triple_beam_with_rigid_connection_is_a_double_beam_with_merged_slab_within_1e4():
    st = _triple(k2=1e14)
    merged = DoubleBeam(EI1=6.65e6, m1=60.34, k1=40e6, c1=6.3e3, EI2=98.4e6 + 60.0e6,
                        m2=2625.0 + 2100.0, k2=5.0e7, c2=41.8e3)
    for speed in (0.0, 33.3):
        got = stack_moving_load_response(st, S, speed, 1.0)
        ref = moving_load_response(merged, S, speed, 1.0)
        for j, key in ((0, "rail_displacement"), (1, "slab_displacement"), (2, "slab_displacement")):
            assert np.abs(got["displacement"][j] - ref[key]).max() < 1e-4 * np.abs(ref[key]).max()
        # the slab and base moments share the merged slab's moment in proportion to EI
        share = got["moment"][1] + got["moment"][2]
        assert np.abs(share - ref["slab_moment"]).max() < 1e-3 * np.abs(ref["slab_moment"]).max()


def test_timoshenko_on_winkler_matches_direct_quadrature_within_1e8():
    EI, kGA, k, P = 6.65e6, 2.0e8, 40e6, 80e3
    r = timoshenko_winkler_static(EI, kGA, k, P, [0.0, 0.7, 2.0])
    for i, s in enumerate((0.0, 0.7, 2.0)):
        W = lambda xi: P * (EI * xi**2 + kGA) / (EI * kGA * xi**4 + k * EI * xi**2 + k * kGA)
        if s == 0.0:
            ref = quad(W, 0, np.inf, limit=400, epsabs=0, epsrel=1e-12)[0] / np.pi
        else:  # adaptive quadrature on [0, 50] 1/m, Fourier-cosine quadrature (QAWF) for the tail
            ref = (quad(lambda xi: W(xi) * np.cos(xi * s), 0, 50, limit=2000, epsabs=0, epsrel=1e-13)[0]
                   + quad(W, 50, np.inf, weight="cos", wvar=s)[0]) / np.pi
        assert abs(r["deflection"][i] - ref) < 1e-8 * abs(r["deflection"][0])


def test_timoshenko_shear_softens_and_tends_to_euler_bernoulli():
    EI, k, P = 6.65e6, 40e6, 80e3
    eb = winkler_beam_static(EI, k, P)
    w = [timoshenko_winkler_static(EI, kga, k, P, [0.0])["deflection"][0] for kga in (1e8, 1e9, 1e11, 1e14)]
    assert w[0] > w[1] > w[2] > w[3]
    assert abs(w[3] / eb["deflection"] - 1) < 1e-6
    m = timoshenko_winkler_static(EI, 1e14, k, P, [0.0])["moment"][0]
    assert abs(m / eb["moment"] - 1) < 1e-5


def test_semi_infinite_end_load_is_four_times_the_infinite_beam_and_solves_the_ode():
    EI, k, P = 233.3e6, 5.04e8, 80e3
    r = semi_infinite_winkler_end_load(EI, k, P, np.array([0.0]))
    assert abs(r["deflection"][0] / (4 * winkler_beam_static(EI, k, P)["deflection"]) - 1) < 1e-14
    x = np.linspace(0.0, 6.0, 601)
    w = semi_infinite_winkler_end_load(EI, k, P, x)["deflection"]
    h = x[1] - x[0]
    w4 = (w[4:] - 4 * w[3:-1] + 6 * w[2:-2] - 4 * w[1:-3] + w[:-4]) / h**4
    assert np.abs(EI * w4 + k * w[2:-2]).max() < 1e-4 * k * w[0]  # O((beta h)^2) truncation
    m = semi_infinite_winkler_end_load(EI, k, P, x)["moment"]
    assert m[0] == 0.0  # free end: no moment
    shear = np.gradient(m, h, edge_order=2)[0]  # V = dM/dx = -P at the loaded free end
    assert abs(abs(shear) / P - 1) < 1e-3  # second-order one-sided difference, h = 0.01 m


def _chain(EI, K, d, P, n_spans, at):
    """Exact static solution of a finite beam on n_spans+1 springs (slope-deflection per span).

    The load sits at the middle support or at the middle of the middle span (as an extra
    node); an Euler–Bernoulli span without distributed load is exactly cubic, so this is
    exact for the finite chain; a long chain approximates the infinite beam.
    """
    xs = list(np.arange(n_spans + 1) * d)
    mid = n_spans // 2
    load_x = xs[mid] if at == "support" else xs[mid] + d / 2
    nodes = sorted(set(xs) | {load_x})
    n = len(nodes)
    Kg = np.zeros((2 * n, 2 * n))
    for e in range(n - 1):
        L = nodes[e + 1] - nodes[e]
        ke = EI / L**3 * np.array([[12, 6 * L, -12, 6 * L], [6 * L, 4 * L * L, -6 * L, 2 * L * L],
                                   [-12, -6 * L, 12, -6 * L], [6 * L, 2 * L * L, -6 * L, 4 * L * L]])
        idx = [2 * e, 2 * e + 1, 2 * e + 2, 2 * e + 3]
        Kg[np.ix_(idx, idx)] += ke
    for x in xs:
        Kg[2 * nodes.index(x), 2 * nodes.index(x)] += K
    f = np.zeros(2 * n)
    f[2 * nodes.index(load_x)] = P
    return np.linalg.solve(Kg, f)[2 * nodes.index(load_x)]


@pytest.mark.parametrize("at", ["support", "midspan"])
@pytest.mark.parametrize("K", [25e6, 100e6, 1e9])
def test_periodic_supports_against_a_long_exact_chain_within_1e6(at, K):
    EI, d, P = 6.65e6, 0.65, 80e3
    ref = _chain(EI, K, d, P, 160, at)
    got = periodic_supports_static(EI, K, d, P, at)
    assert abs(got / ref - 1) < 1e-6


def test_dense_supports_tend_to_the_winkler_beam():
    EI, P, k = 6.65e6, 80e3, 40e6
    w_inf = winkler_beam_static(EI, k, P)["deflection"]
    errs = []
    for d in (0.6, 0.3, 0.15):
        w_s = periodic_supports_static(EI, k * d, d, P, "support")
        w_m = periodic_supports_static(EI, k * d, d, P, "midspan")
        assert w_s < w_inf < w_m  # a load on a support is stiffer than the smeared bed, mid-span softer
        errs.append(max(abs(w_s / w_inf - 1), abs(w_m / w_inf - 1)))
    # the discreteness error falls like d^4 (the first Bloch harmonic 2 pi/d of a beam of
    # flexibility 1/(EI xi^4)): halving d divides it by ~16
    assert errs[0] / errs[1] > 12 and errs[1] / errs[2] > 12
