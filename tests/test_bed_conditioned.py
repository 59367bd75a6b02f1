"""A bed conditioned on measured points (random.conditioning_file, measurement_noise).

Monte Carlo checks use 4 standard errors as in test_bed.py: a sample mean has SE = sd/sqrt(N),
a sample variance of Gaussian data SE = var sqrt(2/(N-1)). Seeds are fixed.
"""

import math
import pickle

import numpy as np
import pytest

from slabtrack.inputs.bed import (StiffnessSampler, StiffnessSpec, _inverse_translate, _translate, conditioning_elements,
                           realised_moments)
from slabtrack.config.loader import config_to_json, load_config, track_layers
from slabtrack.base.errors import ConfigError
from slabtrack.base.inputfiles import embed

Z = 4.0
EDGES = np.linspace(0.0, 100.0, 401)  # h = 0.25 m


def spec_with(tmp_path, points, dist="lognormal", noise=None, **kw):
    f = tmp_path / "points.csv"
    f.write_text("x [m], k2 [N/m^2]\n" + "".join(f"{x!r}, {k!r}\n" for x, k in points))
    d = dict(model="field", distribution=dist, parameterisation="fixed_mean", mean=5e8, cov=0.3,
             covariance="exponential", correlation_length=5.0, conditioning_file=str(f))
    d.update(kw)
    if noise is not None:
        d["measurement_noise"] = noise
    return StiffnessSpec.from_dict(d)


POINTS = [(20.1, 3.1e8), (20.6, 7.0e8), (60.0, 5.5e8)]


@pytest.mark.parametrize("dist", ["normal", "lognormal", "gamma"])
def test_every_realisation_honours_the_measurements_exactly_without_noise(tmp_path, dist):
    spec = spec_with(tmp_path, POINTS, dist)
    s = StiffnessSampler(spec, EDGES, 50, 3)
    obs = conditioning_elements([p[0] for p in POINTS], EDGES)
    k = np.stack([s.sample(i) for i in range(50)])
    np.testing.assert_allclose(k[:, obs], np.broadcast_to([p[1] for p in POINTS], (50, 3)), rtol=1e-9)
    assert np.std(k[:, 200]) > 0.1 * 5e8 * 0.3  # and the field varies elsewhere


def test_inverse_translation_inverts_the_translation():
    for dist in ("normal", "lognormal", "gamma"):
        spec = StiffnessSpec(model="field", distribution=dist, parameterisation="fixed_mean", mean=5e8, cov=0.4)
        # from g = -6: below it the truncated normal's k lies within ~1e-9 relative of its floor
        # and k itself, in double precision, no longer determines g
        g = np.linspace(-6.0, 7.5, 55)
        np.testing.assert_allclose(_inverse_translate(spec, _translate(spec, g)), g, rtol=1e-8, atol=1e-8)


def test_far_from_the_points_mean_and_variance_return_to_the_unconditional(tmp_path):
    """An element 12 correlation lengths from the nearest point: N = 4000 realisations."""
    spec = spec_with(tmp_path, [(20.1, 3.0e8), (25.0, 3.2e8)], "lognormal")
    s = StiffnessSampler(spec, EDGES, 4000, 11)
    k = np.stack([s.sample(i) for i in range(4000)])
    far, near = 340, 82  # x = 85.1 m; x = 20.6 m (0.5 m from a point)
    m, sd = realised_moments(spec, s.variance_reduction[far])
    n = k.shape[0]
    assert abs(k[:, far].mean() - m) < Z * sd / math.sqrt(n)
    # in Gaussian space the element variance is exactly gamma(h); its sample variance has SE var sqrt(2/(N-1))
    g = _inverse_translate(spec, k[:, far])
    var = s.variance_reduction[far]
    assert abs(g.var(ddof=1) - var) < Z * var * math.sqrt(2 / (n - 1))
    assert s.conditional_variance[far] == pytest.approx(var, rel=1e-6)
    assert g.mean() == pytest.approx(0.0, abs=Z * math.sqrt(var / n))
    assert k[:, near].std() < 0.5 * k[:, far].std()  # close to a point the field is pinned


def test_measurement_noise_lets_the_measured_elements_vary_within_the_noise(tmp_path):
    r = 0.05
    spec = spec_with(tmp_path, [(50.1, 6e8)], "lognormal", noise=r)
    s = StiffnessSampler(spec, EDGES, 2000, 5)
    e = conditioning_elements([50.1], EDGES)[0]
    k = np.array([s.sample(i)[e] for i in range(2000)])
    # posterior of g_e: precision 1/gamma + 1/sd_y^2, so its sd is below the noise's (r in ln k)
    assert 0.5 * r < np.log(k).std() < r
    assert 5e8 < np.exp(np.log(k).mean()) < 6e8  # pulled from the prior median (~4.8e8) towards 6e8
    assert abs(np.log(k).mean() - math.log(6e8)) < Z * r


def test_conditioned_samples_reproducible_independent_of_order_and_pickle(tmp_path):
    spec = spec_with(tmp_path, POINTS)
    a, b = StiffnessSampler(spec, EDGES, 20, 7), StiffnessSampler(spec, EDGES, 20, 7)
    first = [a.sample(i) for i in range(20)]
    backwards = [b.sample(i) for i in reversed(range(20))][::-1]
    c = pickle.loads(pickle.dumps(a))
    for i in range(20):
        assert np.array_equal(first[i], backwards[i]) and np.array_equal(first[i], c.sample(i))
    assert not np.array_equal(first[0], first[1])


def test_unconditioned_spec_dict_is_unchanged():
    d = StiffnessSpec(model="field").to_dict()
    assert not any(k.startswith("conditioning") or k == "measurement_noise" for k in d)


@pytest.mark.parametrize("extra, key, constraint", [
    ({"model": "iid"}, "random.conditioning_file", "needs model = 'field'"),
    ({"measurement_noise": -0.1}, "random.measurement_noise", "[0, 1]"),
])
def test_bad_conditioning_options(tmp_path, extra, key, constraint):
    with pytest.raises(ConfigError) as info:
        spec_with(tmp_path, POINTS, **extra)
    assert str(info.value).startswith(key) and constraint in str(info.value), str(info.value)


def test_noise_without_file_and_points_outside_or_crowded_are_errors(tmp_path):
    with pytest.raises(ConfigError, match=r"^random\.measurement_noise = 0\.1: only used with conditioning_file"):
        StiffnessSpec.from_dict({"model": "field", "measurement_noise": 0.1})
    with pytest.raises(ConfigError, match=r"outside the mesh"):
        StiffnessSampler(spec_with(tmp_path, [(120.0, 5e8)]), EDGES, 1, 0)
    with pytest.raises(ConfigError, match=r"two measured points in element 80"):
        StiffnessSampler(spec_with(tmp_path, [(20.05, 5e8), (20.2, 5e8)]), EDGES, 1, 0)
    with pytest.raises(ConfigError, match=r"below the truncation floor"):
        StiffnessSampler(spec_with(tmp_path, [(20.1, 1e6)], "normal"), EDGES, 1, 0)


SHORT = {"track": {"length": 10.0, "extension": 5.0}, "vehicle": {"type": "moving_load", "speed": 20.0}}


def test_config_resolves_the_file_next_to_the_config_and_hashes_its_content(tmp_path, monkeypatch):
    from slabtrack.mc.evaluate import Realisation

    proj = tmp_path / "proj"
    proj.mkdir()
    (proj / "pts.csv").write_text("x [m], k2 [MN/m^2]\n2.1, 350\n8.0, 650\n")
    (proj / "run.toml").write_text('[track]\nlength = 10.0\nextension = 5.0\n[vehicle]\ntype = "moving_load"\n'
                                   'speed = 20.0\n[random]\nmodel = "field"\nparameterisation = "fixed_mean"\n'
                                   'mean = 5e8\ncov = 0.2\nconditioning_file = "pts.csv"\n')
    monkeypatch.chdir(tmp_path)  # not the config's folder
    cfg = load_config(proj / "run.toml")
    assert cfg["random"]["conditioning_points"] == [[2.1, 3.5e8], [8.0, 6.5e8]]
    assert config_to_json(load_config(cfg)) == config_to_json(cfg)
    real = Realisation(cfg, n_samples=4, root_seed=1)  # the Monte Carlo machinery, unchanged
    obs = conditioning_elements([2.1, 8.0], real.model.mesh.edges)
    for i in range(4):
        np.testing.assert_allclose(real.inputs(i)[0][obs], [3.5e8, 6.5e8], rtol=1e-9)
    (proj / "pts.csv").write_text("x [m], k2 [MN/m^2]\n2.1, 350\n8.0, 651\n")
    assert config_to_json(load_config(proj / "run.toml")) != config_to_json(cfg)


def test_config_converts_a_track_stiffness_file_with_the_configured_track(tmp_path):
    from slabtrack.model.trackstiffness import TrackLayers, track_stiffness

    layers = track_layers(load_config(SHORT))
    s = track_stiffness(4e8, layers)
    (tmp_path / "pts.csv").write_text(f"x [m], S [kN/mm]\n3.0, {s / 1e6!r}\n")
    raw = {**SHORT, "random": {"model": "field", "conditioning_file": "pts.csv"}}
    cfg = load_config(raw, base_dir=tmp_path)
    assert cfg["random"]["conditioning_points"][0][1] == pytest.approx(4e8, rel=1e-7)
    with pytest.raises(ConfigError, match=r"two measured points in element"):
        (tmp_path / "two.csv").write_text(f"x [m], S [kN/mm]\n3.0, 60\n3.1, 61\n")
        load_config({**SHORT, "random": {"model": "field", "conditioning_file": "two.csv"}}, base_dir=tmp_path)
    e = embed("k", str(tmp_path / "pts.csv"), None)
    with pytest.raises(ConfigError, match="load_config"):  # a track stiffness needs the track
        StiffnessSpec.from_dict({"model": "field", "conditioning_file": e})
