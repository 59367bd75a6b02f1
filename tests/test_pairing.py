"""Common random numbers across study cells (docs/theory.md §13.3)."""

import numpy as np
from scipy import special

from slabtrack.mc.evaluate import Realisation
from slabtrack.study.pairing import pairing
from slabtrack.study.grid import load_study

STUDY = """
[study]
base = "paper"
n_samples = 6
seed = 3
[study.grid]
"vehicle.speed" = ["50 km/h", "160 km/h"]
"random.cov" = [0.1, 0.4]
"track.slab.thickness" = [0.2, 0.4]
[base.random]
model = "iid"
distribution = "normal"
parameterisation = "paper"
sd = 1.005e7
"""


def _cells(tmp_path):
    (tmp_path / "s.toml").write_text(STUDY)
    st = load_study(tmp_path / "s.toml")
    return {idx: cfg for idx, _, cfg in st.cells()}, st


def test_cells_differing_in_speed_draw_identical_beds(tmp_path):
    cells, st = _cells(tmp_path)
    a, b = cells[(0, 1, 0)], cells[(1, 1, 0)]
    assert a["vehicle"]["speed"] != b["vehicle"]["speed"]
    ra, rb = Realisation(a, st.n_samples, st.seed), Realisation(b, st.n_samples, st.seed)
    for i in range(st.n_samples):
        np.testing.assert_array_equal(ra.inputs(i)[0], rb.inputs(i)[0])
    assert not np.array_equal(ra.inputs(0)[0], ra.inputs(1)[0])
    assert pairing(a, b)[0] == "identical"
    assert pairing(cells[(0, 1, 0)], cells[(0, 1, 1)])[0] == "identical"  # thickness


def test_cells_differing_in_cov_share_the_standard_normal_draws(tmp_path):
    cells, st = _cells(tmp_path)
    a, b = cells[(0, 0, 0)], cells[(0, 1, 0)]
    ra, rb = Realisation(a, st.n_samples, st.seed), Realisation(b, st.n_samples, st.seed)
    for i in range(3):
        ka, kb = ra.inputs(i)[0], rb.inputs(i)[0]
        assert not np.allclose(ka, kb)
        np.testing.assert_array_equal(np.argsort(ka), np.argsort(kb))  # same ranks along the track
        # back-transform both through their truncated-normal marginals: the same z per element
        za, zb = (_z(r.bed.spec, k) for r, k in ((ra, ka), (rb, kb)))
        np.testing.assert_allclose(za, zb, atol=1e-7)
    assert pairing(a, b)[0] == "transformed"


def _z(spec, k):
    from slabtrack.inputs.bed import _truncnorm_args

    a, m, s = _truncnorm_args(spec)
    u = (special.ndtr((k - m) / s) - special.ndtr(a)) / special.ndtr(-a)
    return special.ndtri(u)


def test_pairing_kinds_for_mesh_and_field_changes(tmp_path):
    cells, _ = _cells(tmp_path)
    a = cells[(0, 0, 0)]
    b = {**a, "track": {**a["track"], "element_length": 0.5}}
    kind, reason = pairing(a, b)
    assert kind == "lost" and "element_length" in reason
    fa = {**a, "random": {**a["random"], "model": "field", "correlation_length": 2.0}}
    fb = {**a, "random": {**a["random"], "model": "field", "correlation_length": 4.0}}
    kind, reason = pairing(fa, fb)
    assert kind == "correlated" and "correlation_length" in reason


def test_cells_differing_only_in_speed_share_the_companion_bit_for_bit(tmp_path):
    """The observation-point companion of the paper case does not depend on the speed: the
    companion-only values of 50 and 160 km/h are equal bit for bit, and equal to the companions
    the dynamic passages store; cells differing in thickness or CoV do not share."""
    from slabtrack.mc.evaluate import evaluate, evaluate_companion
    from slabtrack.study.pairing import companion_groups, shares_companion
    from slabtrack.solve.quasistatic import QS_PREFIX

    cells, st = _cells(tmp_path)
    a, b = cells[(0, 1, 0)], cells[(1, 1, 0)]
    assert shares_companion(a, b)
    assert not shares_companion(a, cells[(0, 0, 0)]) and not shares_companion(a, cells[(0, 1, 1)])
    order = sorted(cells)
    groups = companion_groups([cells[i] for i in order])
    assert [[order[k] for k in g] for g in groups] == [[(0, j, k), (1, j, k)] for j in range(2) for k in range(2)]
    idx = np.arange(64)
    ca = evaluate_companion(a, idx, st.seed, 64).summaries
    cb = evaluate_companion(b, idx, st.seed, 64).summaries
    assert ca.keys() == cb.keys() and len(ca) == 4
    for k in ca:
        np.testing.assert_array_equal(ca[k], cb[k], err_msg=k)
        assert np.all(np.isfinite(ca[k])) and np.std(ca[k]) > 0
    dyn = evaluate(b, idx[:4], st.seed, 64).summaries  # the dynamic passages' own companions
    for k in ca:
        np.testing.assert_array_equal(dyn[k][:4], ca[k][:4], err_msg=k)
