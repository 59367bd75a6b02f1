"""Element matrices, assembly, vehicle matrices, contact law and kernel building blocks."""

import numpy as np
import pytest
import scipy.linalg as sla

from slabtrack.model import fem

from slabtrack.solve import kernel
from slabtrack.model.contact import hertz_coefficient, static_compression
from slabtrack.solve.solver import build_model, _factor, _stiffness
from slabtrack.model.track import band_matvec
from slabtrack.model.vehicle import PRESETS, TenDofVehicle


def test_beam_stiffness_has_two_rigid_body_modes_and_exact_bending_energy():
    K = fem.beam_stiffness(6.65e6, 0.25)
    ev = np.linalg.eigvalsh(K)
    assert np.sum(np.abs(ev) < 1e-6 * ev.max()) == 2
    # constant curvature w = x²/2 (w'' = 1): energy EI L / 2
    L = 0.25
    u = np.array([0.0, 0.0, L**2 / 2, L])
    assert u @ K @ u / 2 == pytest.approx(6.65e6 * L / 2, rel=1e-12)


def test_consistent_mass_integrates_to_total_mass():
    M = fem.consistent_mass(60.34, 0.5)
    rigid = np.array([1.0, 0.0, 1.0, 0.0])  # unit translation
    assert rigid @ M @ rigid == pytest.approx(60.34 * 0.5, rel=1e-12)


def test_shape_functions_interpolate_cubics_exactly():
    L = 0.3
    xi = np.linspace(0, 1, 7)
    f = lambda x: 2 + x - 3 * x**2 + 5 * x**3
    df = lambda x: 1 - 6 * x + 15 * x**2
    d2f = lambda x: -6 + 30 * x
    dofs = np.array([f(0), df(0), f(L), df(L)])
    assert np.allclose(fem.shape_functions(xi, L) @ dofs, f(xi * L))
    assert np.allclose(fem.shape_second_derivative(xi, L) @ dofs, d2f(xi * L))


def test_stencil_rhs_equals_band_products():
    model = build_model({"track": {"length": 5.0, "extension": 1.0}, "vehicle": {"type": "moving_load", "clearance": 0.5}})
    n = model.mesh.n_dof
    rng = np.random.default_rng(0)
    u, v, a = rng.normal(size=(3, n))
    c = model.coef
    r = np.zeros(n)
    kernel.track_rhs(u, v, a, c, model.props.rail_mass, model.props.slab_mass, model.props.c_pad,
                     model.props.c_bed, model.mesh.element_length, np.zeros(n // 2), np.zeros(n // 2), r)
    ref = band_matvec(model.M, c[0] * u + c[2] * v + c[3] * a) + band_matvec(model.C, c[1] * u + c[4] * v + c[5] * a)
    assert np.allclose(r, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


def test_band_solve_matches_lapack():
    model = build_model({"track": {"length": 5.0, "extension": 1.0}, "vehicle": {"type": "moving_load", "clearance": 0.5}})
    n = model.mesh.n_dof
    Kh = _stiffness(model, model.props.k_bed, model.props.k_pad) + model.coef[1] * model.C + model.coef[0] * model.M
    cb = _factor(Kh)
    b = np.random.default_rng(1).normal(size=n)
    x = np.zeros(n)
    kernel.band_solve(kernel.factor_arrays(cb), b, x)
    ref = sla.cho_solve_banded((cb, True), b)
    assert np.allclose(x, ref, rtol=1e-12, atol=1e-14 * np.abs(ref).max())


def test_total_bed_reaction_equals_load_in_static_fe():
    from slabtrack.solve.solver import static_solution

    model = build_model({"vehicle": {"type": "moving_load", "load": 80e3}, "track": {"length": 20.0, "extension": 10.0}})
    u, _, F = static_solution(model, model.props.k_bed, model.props.k_pad, np.zeros(1), 1e-6)
    from slabtrack.model.track import TrackProperties, assemble

    p = model.props
    bed_only = TrackProperties(p.rail_EI, p.rail_mass, p.slab_EI, p.slab_mass, p.k_pad * 0, 0.0, p.k_bed, 0.0)
    _, _, Kb = assemble(model.mesh, bed_only)
    Kbed = Kb - assemble(model.mesh, TrackProperties(p.rail_EI, p.rail_mass, p.slab_EI, p.slab_mass, p.k_pad * 0, 0.0, p.k_bed * 0, 0.0))[2]
    reaction = band_matvec(Kbed, u)
    # sum of the w-DOF reactions = total bed force (rotational rows carry moments)
    assert reaction[2::4].sum() == pytest.approx(80e3, rel=1e-9), "bed reaction 80 kN"


def test_vehicle_matrices_symmetric_and_static_load_76kN():
    v = TenDofVehicle.build(PRESETS["ice3"])
    assert np.allclose(v.K, v.K.T) and np.allclose(v.C, v.C.T)
    assert v.static_wheel_load == pytest.approx(76.0e3, rel=1e-3), "theory §3.2: P0 = 76.0 kN"
    assert v.span == pytest.approx(2 * (8.6875 + 1.25))


def test_vehicle_eigenfrequencies_match_physics_md_sanity_values():
    """docs/theory.md §3.2: full 2D ICE3 with wheels on 120 MN/m supports: car body 0.80 Hz bounce,
    1.09 Hz pitch, bogies 6.3 / 10.4 Hz, wheelsets ≈ 41.5 Hz."""
    v = TenDofVehicle.build(PRESETS["ice3"], single_rail=False)
    K = v.K.copy()
    K[v.wheel_dofs, v.wheel_dofs] += 120e6
    f = np.sqrt(np.abs(sla.eigh(K, v.M, eigvals_only=True))) / (2 * np.pi)
    for target in (0.80, 1.09, 6.3, 10.4):
        assert np.min(np.abs(f - target) / target) < 0.03, f"{target} Hz in {np.round(f, 2)}"
    assert np.any(np.abs(f - 41.5) / 41.5 < 0.05), f"wheelset ≈ 41.5 Hz in {np.round(f, 2)}"


@pytest.mark.parametrize("R,CH", [(0.42, 8.43e10), (0.46, 8.61e10), (0.50, 8.77e10)])
def test_hertz_coefficient_conical_matches_table(R, CH):
    assert hertz_coefficient(R, "conical") == pytest.approx(CH, rel=2e-3)


def test_hertz_static_compression_95um_at_80kN():
    assert static_compression(80e3, hertz_coefficient(0.46)) == pytest.approx(95.3e-6, rel=2e-3)


def test_kernel_nodal_moments_equal_the_documented_recovery():
    """Envelope moments (closed form in the kernel) = −EI w'' from the shape functions, mean of
    the two adjacent elements at interior nodes, the one element at the mesh ends."""
    from slabtrack.solve.solver import _point_operator

    model = build_model({"track": {"length": 5.0, "extension": 1.0}, "vehicle": {"type": "moving_load", "clearance": 0.5}})
    u = np.random.default_rng(3).normal(size=model.mesh.n_dof)
    last = model.mesh.n_nodes - 1
    for node in (0, 1, 7, last):
        for beam, EI in ((0, model.props.rail_EI), (2, model.props.slab_EI)):
            idx, coef = _point_operator(model.mesh, float(model.mesh.nodes[node]), beam, "M", EI)
            got = kernel._node_moment(u, 4 * node + beam, node, last, model.mesh.element_length, EI)
            assert got == pytest.approx(coef @ u[idx], rel=1e-12), (node, beam)
