"""Tests of slabtrack.inputs.bed: spec validation, marginals, spatial models, seeding, designs.

Monte Carlo checks use 4 standard errors (SE) derived from the sample size N: the mean
has SE = sd/sqrt(N); a sample sd has SE ~ sd*sqrt((kurtosis - 1)/(4N)); a sample variance of
Gaussian data SE = var*sqrt(2/(N-1)); a sample correlation SE ~ (1 - r^2)/sqrt(N).
Seeds are fixed, so every test is deterministic; 4 SE keeps a correct implementation
failing with probability ~1e-4 per check over a change of seed.
"""

import json
import math
import pickle
import subprocess
import sys
import warnings

import numpy as np
import pytest
from scipy import stats

from slabtrack.inputs.bed import (StiffnessSampler, StiffnessSpec, _average_cov, correlation,
                           realised_moments, sample_array)
from slabtrack.base.errors import ConfigError

Z = 4.0  # standard errors allowed in every Monte Carlo check


def mesh(length, h):
    return np.linspace(0.0, length, int(round(length / h)) + 1)


def sd_se(sd, kurtosis, n):
    """Standard error of a sample sd (kurtosis = non-excess 4th standardised moment)."""
    return sd * math.sqrt((kurtosis - 1.0) / (4.0 * n))


# --------------------------------------------------------------------------- parameterisation
@pytest.mark.parametrize("cov, mean", [(0.1, 1.005e8), (0.2, 5.025e7), (0.3, 3.35e7),
                                       (0.4, 2.5125e7), (0.5, 2.01e7)])
def test_paper_mean_is_sd_over_cov(cov, mean):
    spec = StiffnessSpec(cov=cov)
    assert spec.target_mean == pytest.approx(mean, rel=1e-12), f"cov {cov}: mean {spec.target_mean}"
    assert spec.target_sd == 1.005e7


@pytest.mark.parametrize("cov", [0.1, 0.3, 0.5])
def test_fixed_mean_sd_is_cov_times_mean(cov):
    spec = StiffnessSpec(parameterisation="fixed_mean", mean=5.04e8, cov=cov)
    assert spec.target_mean == 5.04e8
    assert spec.target_sd == pytest.approx(cov * 5.04e8, rel=1e-12)


def test_defaults_are_the_paper_and_pad_defaults_apply():
    spec = StiffnessSpec.from_dict({})
    assert (spec.model, spec.distribution, spec.parameterisation, spec.cov) == ("iid", "normal", "paper", 0.1)
    assert (spec.sd, spec.mean, spec.sampling) == (1.005e7, 5.04e8, "mc")
    assert spec.resolved_floor == pytest.approx(0.01 * 1.005e8)
    pad = StiffnessSpec.from_dict({"cov": 0.2}, key="track.pad.random",
                                  defaults={"mean": 40e6, "parameterisation": "fixed_mean"})
    assert pad.target_mean == 40e6 and pad.target_sd == pytest.approx(8e6)


def test_units_and_to_dict_round_trip():
    spec = StiffnessSpec.from_dict({"sd": "10.05 MN/m^2", "correlation_length": "500 cm",
                                    "cov": "20 percent", "model": "field"})
    assert spec.sd == pytest.approx(1.005e7) and spec.correlation_length == pytest.approx(5.0)
    assert spec.cov == pytest.approx(0.2)
    d = json.loads(json.dumps(spec.to_dict()))
    assert d["mean"] == pytest.approx(5.025e7) and d["floor"] == pytest.approx(5.025e5)
    again = StiffnessSpec.from_dict(d)
    assert again.to_dict() == spec.to_dict()


# --------------------------------------------------------------------------- marginals
@pytest.mark.parametrize("cov, mean_ratio, cov_real, tol_mean", [
    (0.1, 1.000, 0.100, 5e-4), (0.2, 1.000, 0.200, 5e-4), (0.3, 1.0005, 0.299, 5e-5),
    (0.4, 1.007, 0.388, 5e-4), (0.5, 1.028, 0.458, 5e-4)])
def test_truncated_normal_table_physics_6_4(cov, mean_ratio, cov_real, tol_mean):
    """docs/theory.md §9.3: normal truncated at 0 (floor 1e-9 of the mean), printed digits."""
    spec = StiffnessSpec(cov=cov, floor=1e-9 * 1.005e7 / cov)
    m, s = realised_moments(spec)
    assert abs(m / spec.target_mean - mean_ratio) <= tol_mean, f"cov {cov}: mean ratio {m / spec.target_mean}"
    assert abs(s / m - cov_real) <= 5e-4, f"cov {cov}: realised CoV {s / m}"


@pytest.mark.parametrize("dist, cov", [("normal", 0.5), ("lognormal", 0.3), ("gamma", 0.3),
                                       ("lognormal", 1.0), ("gamma", 1.0)])
def test_iid_marginal_matches_realised_moments(dist, cov):
    spec = StiffnessSpec(distribution=dist, cov=cov)
    k = sample_array(spec, mesh(100.0, 0.5), range(250), root_seed=7, n_samples=250).ravel()
    n = k.size  # 50 000 independent values
    m, s = realised_moments(spec)
    if dist == "normal":
        a = (spec.resolved_floor - spec.target_mean) / spec.target_sd
        kurt = stats.truncnorm(a, np.inf).stats(moments="k") + 3.0
        assert k.min() >= spec.resolved_floor and np.count_nonzero(k == spec.resolved_floor) == 0, \
            "truncated normal must be sampled, not clipped (no atom at the floor)"
        assert m > spec.target_mean * 1.02, "cov 0.5 truncation raises the mean by ~2.9 %"
    else:
        assert (m, s) == (spec.target_mean, spec.target_sd)
        frozen = (stats.lognorm(math.sqrt(math.log1p(cov**2))) if dist == "lognormal"
                  else stats.gamma(1 / cov**2))
        kurt = frozen.stats(moments="k") + 3.0
    assert abs(k.mean() - m) < Z * s / math.sqrt(n), f"{dist} cov {cov}: mean {k.mean()} vs {m}"
    assert abs(k.std(ddof=1) - s) < Z * sd_se(s, kurt, n), f"{dist} cov {cov}: sd {k.std()} vs {s}"


@pytest.mark.parametrize("model", ["variable", "iid", "field"])
@pytest.mark.parametrize("dist", ["normal", "lognormal", "gamma"])
def test_all_values_positive(model, dist):
    spec = StiffnessSpec(model=model, distribution=dist, cov=0.5, correlation_length=2.0)
    k = sample_array(spec, mesh(25.0, 0.25), range(200), root_seed=3, n_samples=200)
    assert k.shape == (200, 100) and k.dtype == np.float64
    assert np.all(np.isfinite(k)) and k.min() > 0, f"{model}/{dist}: min {k.min()}"


def test_realised_moments_with_reduced_variance():
    normal = StiffnessSpec(cov=0.1)  # truncation negligible: translation is linear
    m, s = realised_moments(normal, 0.8)
    assert m == pytest.approx(normal.target_mean, rel=1e-10)
    assert s == pytest.approx(normal.target_sd * math.sqrt(0.8), rel=1e-8)
    gamma = StiffnessSpec(distribution="gamma", cov=0.4)
    assert np.allclose(realised_moments(gamma, 1 - 1e-12), (gamma.target_mean, gamma.target_sd), rtol=1e-6)


# --------------------------------------------------------------------------- spatial models
def test_variable_one_value_per_realisation():
    spec = StiffnessSpec(model="variable", distribution="lognormal", cov=0.3)
    k = sample_array(spec, mesh(50.0, 0.5), range(4000), root_seed=11, n_samples=4000)
    assert np.all(k == k[:, :1]), "all elements of a realisation must be equal"
    v = k[:, 0]
    assert abs(v.mean() - spec.target_mean) < Z * spec.target_sd / math.sqrt(v.size)


def test_iid_elements_uncorrelated():
    spec = StiffnessSpec(cov=0.2)
    k = sample_array(spec, mesh(20.0, 0.25), range(2000), root_seed=5, n_samples=2000)
    z = (k - k.mean()) / k.std()
    for lag in (1, 2, 5):
        r = np.mean(z[:, :-lag] * z[:, lag:])
        n_pairs = z.shape[0] * (z.shape[1] - lag)
        assert abs(r) < Z / math.sqrt(n_pairs), f"lag {lag}: pooled correlation {r}"


def _phi2(kind, t, theta):
    """int_0^|t| (|t| - tau) rho(tau) dtau in closed form (Vanmarcke 1983)."""
    t = np.abs(t)
    if kind == "exponential":
        return theta * t - theta**2 * (1 - np.exp(-t / theta))
    from scipy.special import erf
    return t * math.sqrt(math.pi) * theta / 2 * erf(t / theta) - theta**2 / 2 * (1 - np.exp(-(t / theta) ** 2))


def _closed_cov(kind, theta, a1, b1, a2, b2):
    f = lambda t: _phi2(kind, t, theta)  # noqa: E731
    return (f(b1 - a2) + f(a1 - b2) - f(b1 - b2) - f(a1 - a2)) / ((b1 - a1) * (b2 - a2))


@pytest.mark.parametrize("kind", ["exponential", "gaussian"])
@pytest.mark.parametrize("theta", [0.3, 5.0])
def test_local_average_covariance_quadrature(kind, theta):
    spec = StiffnessSpec(model="field", covariance=kind, correlation_length=theta)
    edges = mesh(10.0, 0.25)
    s = StiffnessSampler(spec, edges, 1, 0)
    a, b = edges[:-1], edges[1:]
    exact = _closed_cov(kind, theta, a[:, None], b[:, None], a[None, :], b[None, :])
    assert np.max(np.abs(s.covariance - exact)) < 1e-10
    edges_nu = np.cumsum(np.r_[0.0, np.tile([0.2, 0.3, 0.5], 10)])  # non-uniform mesh path
    s = StiffnessSampler(spec, edges_nu, 1, 0)
    a, b = edges_nu[:-1], edges_nu[1:]
    exact = _closed_cov(kind, theta, a[:, None], b[:, None], a[None, :], b[None, :])
    assert np.max(np.abs(s.covariance - exact)) < 1e-10


def test_matern_correlation():
    tau = np.linspace(0, 20, 201)
    exp = StiffnessSpec(model="field", covariance="exponential", correlation_length=3.0)
    m05 = StiffnessSpec(model="field", covariance="matern", smoothness=0.5, correlation_length=3.0)
    m15 = StiffnessSpec(model="field", covariance="matern", smoothness=1.5, correlation_length=3.0)
    assert np.allclose(correlation(m05, tau), correlation(exp, tau), rtol=1e-12, atol=1e-15)
    x = math.sqrt(3) * tau / 3.0
    assert np.allclose(correlation(m15, tau), (1 + x) * np.exp(-x), rtol=1e-10, atol=1e-15)
    c05 = _average_cov(m05, 0.0, 0.5, np.arange(10) * 0.5, np.arange(10) * 0.5 + 0.5)
    c_exp = _average_cov(exp, 0.0, 0.5, np.arange(10) * 0.5, np.arange(10) * 0.5 + 0.5)
    assert np.allclose(c05, c_exp, atol=1e-10)


def test_variance_reduction_vanmarcke_and_small_h_limit():
    theta, h = 5.0, 0.1
    s = StiffnessSampler(StiffnessSpec(model="field", correlation_length=theta), mesh(20.0, h), 1, 0)
    gamma_h = 2 * (theta / h) ** 2 * (h / theta - 1 + math.exp(-h / theta))
    assert np.allclose(s.variance_reduction, gamma_h, rtol=1e-12) and gamma_h < 1
    lags = np.arange(60)
    corr_avg = s.covariance[0, lags] / s.covariance[0, 0]
    assert np.max(np.abs(corr_avg - np.exp(-lags * h / theta))) < h / theta, "h/theta = 0.02: ~ rho"


def test_field_empirical_correlation_matches_local_average_covariance():
    theta, h, n = 2.0, 0.25, 3000
    spec = StiffnessSpec(model="field", correlation_length=theta, cov=0.05)  # ~Gaussian translation
    s = StiffnessSampler(spec, mesh(10.0, h), n, root_seed=21)
    k = np.stack([s.sample(i) for i in range(n)])
    c = s.covariance
    for lag in (1, 2, 4, 8, 16):  # tau = 0.25 ... 4 m
        target = c[0, lag] / c[0, 0]
        r = np.mean([np.corrcoef(k[:, i], k[:, i + lag])[0, 1] for i in range(k.shape[1] - lag)])
        assert abs(r - target) < Z * (1 - target**2) / math.sqrt(n), f"lag {lag * h} m: r {r} vs {target}"


def test_field_mesh_independence_over_a_5m_window():
    """Window average over [5, 10] m: exact variance sd^2 gamma(5 m) for any h; iid scales with h."""
    theta, n = 5.0, 3000
    res = {}
    for model in ("field", "iid"):
        spec = StiffnessSpec(model=model, correlation_length=theta, cov=0.1)
        for h in (0.25, 0.125):
            edges = mesh(15.0, h)
            centres = 0.5 * (edges[:-1] + edges[1:])
            win = (centres > 5.0) & (centres < 10.0)
            k = sample_array(spec, edges, range(n), root_seed=99, n_samples=n)
            w = k[:, win].mean(axis=1)
            res[model, h] = (w.mean(), w.var(ddof=1))
    spec = StiffnessSpec(cov=0.1)
    se_rel = math.sqrt(2 / (n - 1))
    gamma_5 = 2 * (theta / 5.0) ** 2 * (5.0 / theta - 1 + math.exp(-5.0 / theta))  # 0.7358
    for h in (0.25, 0.125):
        m, v = res["field", h]
        assert abs(m - spec.target_mean) < Z * math.sqrt(v / n), f"h {h}: window mean {m}"
        assert abs(v / (spec.target_sd**2 * gamma_5) - 1) < Z * se_rel, f"h {h}: var ratio"
    v1, v2 = res["field", 0.25][1], res["field", 0.125][1]
    assert abs(v1 / v2 - 1) < Z * math.sqrt(2) * se_rel, f"field h 0.25 vs 0.125: {v1 / v2}"
    ratio_iid = res["iid", 0.25][1] / res["iid", 0.125][1]
    assert abs(ratio_iid / 2 - 1) < Z * math.sqrt(2) * se_rel, f"iid window variance ~ h: {ratio_iid}"


def test_field_element_marginal_lognormal_local_average():
    theta, h, n = 5.0, 2.5, 4000
    spec = StiffnessSpec(model="field", distribution="lognormal", correlation_length=theta, cov=0.5)
    s = StiffnessSampler(spec, mesh(50.0, h), n, root_seed=4)
    gamma_h = s.variance_reduction[0]
    assert 0.7 < gamma_h < 0.9
    col = np.array([s.sample(i)[10] for i in range(n)])
    m, sd = realised_moments(spec, gamma_h)
    assert m < spec.target_mean and sd < spec.target_sd
    s_ln = math.sqrt(gamma_h * math.log1p(0.25))
    kurt = stats.lognorm(s_ln).stats(moments="k") + 3.0
    assert abs(col.mean() - m) < Z * sd / math.sqrt(n)
    assert abs(col.std(ddof=1) - sd) < Z * sd_se(sd, kurt, n)


def test_gaussian_kernel_falls_back_to_eigen_factor():
    s = StiffnessSampler(StiffnessSpec(model="field", covariance="gaussian"), mesh(50.0, 0.25), 2, 0)
    assert s.factorisation == "eigen"
    assert np.allclose(s._factor @ s._factor.T, s.covariance, atol=1e-8)
    s = StiffnessSampler(StiffnessSpec(model="field"), mesh(50.0, 0.25), 2, 0)
    assert s.factorisation == "cholesky"


# --------------------------------------------------------------------------- reproducibility
SPECS = [StiffnessSpec(model="iid"), StiffnessSpec(model="field", distribution="gamma", cov=0.3),
         StiffnessSpec(model="variable", sampling="lhs"), StiffnessSpec(model="variable")]


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: f"{s.model}-{s.sampling}")
def test_reproducible_and_order_independent(spec):
    edges = mesh(20.0, 0.25)
    s = StiffnessSampler(spec, edges, 16, root_seed=2024)
    again = StiffnessSampler(spec, edges, 16, root_seed=2024)
    assert np.array_equal(s.sample(3), again.sample(3)), "same (seed, index) must be bit-identical"
    assert not np.array_equal(s.sample(3), s.sample(4))
    assert not np.array_equal(s.sample(3), StiffnessSampler(spec, edges, 16, root_seed=2025).sample(3))
    assert not np.array_equal(s.sample(3), StiffnessSampler(spec, edges, 16, 2024, stream="pad").sample(3))
    order = np.random.default_rng(0).permutation(16)
    batch = sample_array(spec, edges, order, root_seed=2024, n_samples=16)
    for row, i in zip(batch, order):
        assert np.array_equal(row, s.sample(i))
    clone = pickle.loads(pickle.dumps(s))
    assert all(np.array_equal(clone.sample(i), s.sample(i)) for i in range(16))
    if spec.model == "field":  # covariance is not pickled but rebuilt identically
        assert clone._cov is None and np.array_equal(clone.covariance, s.covariance)


def test_fresh_process_gives_identical_arrays(tmp_path):
    edges = mesh(20.0, 0.25)
    samplers = [StiffnessSampler(spec, edges, 16, root_seed=77) for spec in SPECS]
    path = tmp_path / "samplers.pkl"
    path.write_bytes(pickle.dumps(samplers))
    script = (
        "import pickle, sys, numpy as np\n"
        "ss = pickle.loads(open(sys.argv[1], 'rb').read())\n"
        "np.save(sys.argv[2], np.stack([np.stack([s.sample(i) for i in range(15, -1, -1)]) for s in ss]))\n")
    subprocess.run([sys.executable, "-c", script, str(path), str(tmp_path / "out.npy")], check=True)
    out = np.load(tmp_path / "out.npy")
    for s, arr in zip(samplers, out):
        assert np.array_equal(arr[::-1], np.stack([s.sample(i) for i in range(16)]))


def test_index_out_of_range():
    s = StiffnessSampler(StiffnessSpec(), mesh(5.0, 0.5), 4, 0)
    with pytest.raises(IndexError):
        s.sample(4)


# --------------------------------------------------------------------------- LHS / Sobol designs
def _cdf(spec):
    if spec.distribution == "lognormal":
        s2 = math.log1p(spec.cov**2)
        return stats.lognorm(math.sqrt(s2), scale=math.exp(math.log(spec.target_mean) - s2 / 2)).cdf
    a = (spec.resolved_floor - spec.target_mean) / spec.target_sd
    return stats.truncnorm(a, np.inf, loc=spec.target_mean, scale=spec.target_sd).cdf


@pytest.mark.parametrize("sampling, n", [("lhs", 100), ("sobol", 128)])
@pytest.mark.parametrize("dist", ["normal", "lognormal"])
def test_design_fills_each_stratum_once(sampling, n, dist):
    spec = StiffnessSpec(model="variable", sampling=sampling, distribution=dist, cov=0.5)
    k = sample_array(spec, mesh(5.0, 0.5), range(n), root_seed=8, n_samples=n)[:, 0]
    strata = np.floor(_cdf(spec)(k) * n).astype(int)
    assert np.array_equal(np.sort(strata), np.arange(n)), f"{sampling} N {n}: strata not filled once"


@pytest.mark.parametrize("sampling", ["lhs", "sobol"])
def test_design_mean_error_smaller_than_mc(sampling):
    n, seeds, edges = 64, range(20), mesh(2.0, 1.0)
    err = {}
    for method in ("mc", sampling):
        spec = StiffnessSpec(model="variable", sampling=method, distribution="lognormal", cov=0.3)
        e = [sample_array(spec, edges, range(n), seed, n)[:, 0].mean() - spec.target_mean for seed in seeds]
        err[method] = math.sqrt(np.mean(np.square(e)))
    mc_theory = spec.target_sd / math.sqrt(n)
    assert 0.5 < err["mc"] / mc_theory < 1.6, "MC rms error ~ sd/sqrt(N) (chi^2_20 bounds)"
    assert err[sampling] < 0.25 * mc_theory, f"{sampling} rms {err[sampling]} vs MC {mc_theory}"


def test_design_deterministic_and_streams_independent():
    spec = StiffnessSpec(model="variable", sampling="sobol")
    edges = mesh(5.0, 0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no Sobol balance warning for N not a power of 2
        a = StiffnessSampler(spec, edges, 100, 5)
    assert np.array_equal(a.design, StiffnessSampler(spec, edges, 100, 5).design)
    assert not np.array_equal(a.design, StiffnessSampler(spec, edges, 100, 6).design)
    for sampling in ("sobol", "lhs"):  # sequence-ordered Sobol gave r = 0.98 here
        spec = StiffnessSpec(model="variable", sampling=sampling)
        bed = StiffnessSampler(spec, edges, 256, 5, "bed").design
        pad = StiffnessSampler(spec, edges, 256, 5, "pad").design
        r = np.corrcoef(bed, pad)[0, 1]
        assert abs(r) < Z / math.sqrt(256), f"{sampling}: bed and pad designs must be independent (r {r})"
        lag1 = np.corrcoef(bed[:-1], bed[1:])[0, 1]
        assert abs(lag1) < Z / math.sqrt(255), f"{sampling}: consecutive design rows correlated ({lag1})"


# --------------------------------------------------------------------------- config errors
BAD = [
    ({"covv": 0.2}, "random.covv", "'cov'"),
    ({"model": "fild"}, "random.model", "'field'"),
    ({"distribution": "lognorm"}, "random.distribution", "'lognormal'"),
    ({"parameterisation": "fixedmean"}, "random.parameterisation", "'fixed_mean'"),
    ({"covariance": "expo"}, "random.covariance", "'exponential'"),
    ({"sampling": "sobo", "model": "variable"}, "random.sampling", "'sobol'"),
    ({"sampling": "lhs"}, "random.sampling", "variable"),
    ({"cov": 0.0}, "random.cov", "> 0"),
    ({"cov": -0.1}, "random.cov", "> 0"),
    ({"cov": 3.0}, "random.cov", "absurd"),
    ({"cov": float("nan")}, "random.cov", "finite"),
    ({"sd": float("inf")}, "random.sd", "finite"),
    ({"sd": -1.0}, "random.sd", "> 0"),
    ({"mean": 0.0, "parameterisation": "fixed_mean"}, "random.mean", "> 0"),
    ({"correlation_length": 0.0}, "random.correlation_length", "> 0"),
    ({"correlation_length": "-5 m"}, "random.correlation_length", "> 0"),
    ({"correlation_length": "5 N"}, "random.correlation_length", "unit"),
    ({"sd": "10 m"}, "random.sd", "unit"),
    ({"smoothness": 0.0}, "random.smoothness", "nu"),
    ({"floor": 0.0}, "random.floor", "> 0"),
    ({"floor": 2e9}, "random.floor", "target mean"),
    ({"mean": 5.04e8}, "random.mean", "sd/cov"),
    ({"sd": 1e6, "parameterisation": "fixed_mean"}, "random.sd", "cov*mean"),
]


@pytest.mark.parametrize("table, key, hint", BAD, ids=[b[1] + "=" + repr(next(iter(b[0].values()))) for b in BAD])
def test_config_errors_name_key_and_value(table, key, hint):
    with pytest.raises(ConfigError) as info:
        StiffnessSpec.from_dict(table)
    msg = str(info.value)
    value = table[key.split(".")[-1]]
    assert msg.startswith(f"{key} = {value!r}:"), msg
    assert hint in msg and "\n" not in msg, msg


def test_config_error_other_key_and_direct_construction():
    with pytest.raises(ConfigError, match=r"^track\.pad\.random\.cov = 5\.0: absurd"):
        StiffnessSpec.from_dict({"cov": 5.0}, key="track.pad.random")
    with pytest.raises(ConfigError, match=r"^random = \[1, 2\]"):
        StiffnessSpec.from_dict([1, 2])
    with pytest.raises(ConfigError, match=r"^StiffnessSpec\.cov = -1"):
        StiffnessSpec(cov=-1)
