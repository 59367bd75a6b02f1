"""The quasi-static companion model (docs/theory.md §13.1).

The low-speed test uses a short track (6 m zone) at 1 m/s with dt = 2 ms: 1 mm per step, so
the time-step positions are as fine as the companion's candidate positions, and the passage
costs 6 000 (moving loads) / 15 000 (ten-DOF vehicle) steps on a 72 / 144-element mesh.
"""

import numpy as np
import pytest
import scipy.linalg as sla

from slabtrack.mc.evaluate import evaluate, evaluate_companion
from slabtrack.solve.quasistatic import COMPANION_OF, QS_PREFIX, Companion
from slabtrack.solve.results import summaries
from slabtrack.solve.solver import _factor, _stiffness, build_model, run_batch


def _short_config(vehicle: dict, extension: float) -> dict:
    return {"track": {"length": 6.0, "extension": extension, "element_length": 0.25, "bed": {"stiffness": 1e8}},
            "vehicle": dict(vehicle, speed=1.0, clearance=1.0), "solver": {"dt": 2e-3},
            "output": {"record_every": 1000}}


@pytest.mark.parametrize("vehicle, extension", [
    ({"type": "moving_load", "load": [80e3, 60e3], "load_offsets": [0.0, 2.5]}, 6.0),
    ({"type": "ten_dof"}, 24.0),
])
def test_low_speed_dynamic_equals_quasistatic(vehicle, extension):
    model = build_model(_short_config(vehicle, extension))
    rng = np.random.default_rng(3)
    k_bed = 1e8 * np.exp(0.3 * rng.standard_normal((2, model.mesh.n_elements)))
    k_pad = 4e7 * np.exp(0.2 * rng.standard_normal((2, model.mesh.n_elements)))
    dyn = summaries(run_batch(model, k_bed, k_pad, record=False))
    qs = Companion(model).evaluate(k_bed, k_pad)
    assert set(qs) == set(COMPANION_OF)
    for name, value in qs.items():
        np.testing.assert_allclose(value, dyn[name], rtol=5e-3, err_msg=name)
    # and the random stiffness matters: the two samples differ by far more than the tolerance
    assert abs(qs["max_slab_moment"][0] / qs["max_slab_moment"][1] - 1) > 0.02


def test_companion_equals_brute_force_static_solutions():
    """Influence lines and zone ranking give the maxima of the full static solutions at every
    candidate position (one LAPACK solve per position)."""
    cfg = {"track": {"length": 10.0, "extension": 25.0}, "random": {"model": "iid", "cov": 0.4, "mean": 1e8, "parameterisation": "fixed_mean"}}
    model = build_model(cfg)
    comp = Companion(model)
    rng = np.random.default_rng(0)
    k_bed = 1e8 * np.clip(1 + 0.4 * rng.standard_normal((3, model.mesh.n_elements)), 0.1, None)
    got = comp.evaluate(k_bed)
    for s in range(3):
        cb = _factor(_stiffness(model, k_bed[s], model.props.k_pad))
        U = sla.cho_solve_banded((cb, True), comp.A.toarray().T)
        obs = comp.C_obs.T @ U
        zone = (comp.Z @ U).reshape(4, comp.zone_nodes.size, -1)
        for name, (kind, q) in COMPANION_OF.items():
            ref = {"obs": obs[q].max(), "max": zone[q].max(), "min": zone[q].min()}[kind]
            assert got[name][s] == pytest.approx(ref, rel=2e-3), name
        assert got["obs_rail_displacement"][s] == pytest.approx(obs[0].max(), rel=1e-12)


def test_evaluate_returns_companion_and_companion_only_worker_matches():
    cfg = _short_config({"type": "moving_load", "load": [80e3], "load_offsets": [0.0]}, 6.0)
    cfg["solver"]["dt"] = 0.01  # coarse: this test is about inputs, not dynamics
    cfg["vehicle"]["speed"] = 10.0
    cfg["random"] = {"model": "iid", "cov": 0.3, "mean": 1e8, "parameterisation": "fixed_mean"}
    full = evaluate(cfg, [0, 1, 2], root_seed=5, n_samples=10)
    only = evaluate_companion(cfg, [1, 2, 7], root_seed=5, n_samples=10)
    assert only.errors == ["", "", ""]
    for k in COMPANION_OF:
        assert np.all(np.isfinite(full.summaries[QS_PREFIX + k]))
    for k in ("obs_rail_displacement", "obs_slab_moment"):
        np.testing.assert_array_equal(only.summaries[QS_PREFIX + k][:2], full.summaries[QS_PREFIX + k][1:])
        assert only.summaries[QS_PREFIX + k][2] != only.summaries[QS_PREFIX + k][1]
