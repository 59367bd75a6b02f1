"""Fit the random track bed to a measured stiffness record (docs/theory.md §9.6).

From a record k(x) of bed modulus (a track-stiffness record is converted first,
:mod:`slabtrack.model.trackstiffness`), :func:`fit_bed`

1. removes a linear trend if asked;
2. fits the marginal by maximum likelihood: normal, normal truncated at the floor of
   :class:`slabtrack.inputs.bed.StiffnessSpec` (1 % of its mean), lognormal, gamma (``scipy.stats``);
   ranks them by AIC;
3. maps the record to the Gaussian space of the selected marginal, g = Phi^-1(F(k)), the
   translation that :mod:`slabtrack.inputs.bed` inverts, and estimates the empirical variogram of g
   (GSTools: ``vario_estimate_axis`` on a regular record, ``vario_estimate`` otherwise);
4. fits exponential, Gaussian and Matern models to it (GSTools ``CovModel.fit_variogram``),
   converts GSTools' ``len_scale`` to the correlation length theta of ``bed.correlation`` and
   ranks the three by the AIC of the Gaussian likelihood of g;
5. gives intervals for the written mean, CoV and correlation length (and Matern nu) by a
   parametric bootstrap: records simulated from the fitted field at the record's positions,
   refitted by the same steps. The record is autocorrelated, so resampling its points as if
   independent would understate every interval; the parametric bootstrap keeps the
   correlation exactly (under the fitted model). Intervals are basic (pivotal) bootstrap
   intervals on the log scale, which correct the estimators' bias to first order (the
   variogram estimate of theta is biased low on short records). The same replicates give
   goodness-of-fit p-values of the Kolmogorov-Smirnov statistic that account for the
   autocorrelation (the textbook KS p-value assumes independent points and is far too small).

References: C. Berggren, *Railway track stiffness*, PhD thesis, KTH Stockholm (2009); E.
Vanmarcke, *Random Fields*, MIT Press (1983); S. Müller, L. Schüler, A. Zech, F. Heße, GSTools
v1.3, Geosci. Model Dev. 15 (2022) 3161-3182; A. C. Davison, D. V. Hinkley, *Bootstrap
Methods and their Application*, CUP (1997), ch. 5 (basic intervals); C. R. Dietrich, G. N.
Newsam, SIAM J. Sci. Comput. 18 (1997) 1088 (circulant embedding).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy import linalg, optimize, special, stats

from ..inputs.bed import FLOOR_FRACTION, _MAX_NU

__all__ = ["MARGINALS", "COVARIANCES", "MarginalFit", "CovarianceFit", "BedFit", "fit_marginal",
           "fit_covariance", "empirical_variogram", "gstools_model", "correlation_length",
           "simulate_gaussian", "fit_bed", "MIN_POINTS", "MIN_LENGTHS"]

MARGINALS = ("normal", "truncnormal", "lognormal", "gamma")
COVARIANCES = ("exponential", "gaussian", "matern")
#: Fewest points of a record that fit-bed accepts.
MIN_POINTS = 20
#: Record length in correlation lengths below which theta is reported as not identifiable.
MIN_LENGTHS = 10.0
_NU_BOUNDS = (0.2, _MAX_NU)
_WINDOW = 1000   # points per window of the Gaussian likelihood
_JITTER = 1e-6   # relative diagonal added to correlation matrices (numerically singular kernels)
_G_CLIP = 8.2    # |g| bound of the inverse translation (Phi(-8.2) ~ 1e-16)


# --------------------------------------------------------------------------- marginals
@dataclass(frozen=True)
class MarginalFit:
    """Maximum-likelihood fit of one marginal family.

    Attributes
    ----------
    name : {"normal", "truncnormal", "lognormal", "gamma"}
    dist : scipy frozen distribution
    mean, cov : float
        The ``mean`` (N/m^2) and ``cov`` that :class:`slabtrack.inputs.bed.StiffnessSpec` takes for
        this law (parameterisation ``fixed_mean``). For ``truncnormal`` they are the parent
        normal's, truncated at 1 % of that mean as bed.py does, so the table reproduces the
        fitted law; for ``normal`` bed.py truncates the fitted law at 1 % of its mean.
    loglik, aic : float
        Log-likelihood of the points taken as independent (a composite likelihood) and
        AIC = 2 * 2 - 2 loglik.
    ks : float
        Kolmogorov-Smirnov distance between the record's empirical CDF and the fitted CDF.
    """

    name: str
    dist: object
    mean: float
    cov: float
    loglik: float
    aic: float
    ks: float

    @property
    def distribution(self) -> str:
        """The ``[random].distribution`` value of this family."""
        return "normal" if self.name == "truncnormal" else self.name

    def to_gaussian(self, k) -> np.ndarray:
        """g = Phi^-1(F(k)), tail-accurate, clipped to |g| <= 8.2."""
        k = np.asarray(k, dtype=float)
        lo = special.ndtri(np.clip(self.dist.cdf(k), 1e-300, 1.0))
        hi = -special.ndtri(np.clip(self.dist.sf(k), 1e-300, 1.0))
        return np.clip(np.where(lo > 0, hi, lo), -_G_CLIP, _G_CLIP)

    def from_gaussian(self, g) -> np.ndarray:
        """k = F^-1(Phi(g))."""
        g = np.asarray(g, dtype=float)
        return np.where(g > 0, self.dist.isf(special.ndtr(-g)), self.dist.ppf(special.ndtr(g)))


def _truncnorm(m, s):
    a = (FLOOR_FRACTION * m - m) / s
    return stats.truncnorm(a, np.inf, loc=m, scale=s)


def fit_marginal(name: str, k) -> MarginalFit:
    """Maximum-likelihood fit of family ``name`` to the values ``k`` (N/m^2, all > 0)."""
    k = np.asarray(k, dtype=float)
    if name == "normal":
        m, s = float(k.mean()), float(k.std())
        dist, mean, cov = stats.norm(m, s), m, s / m
    elif name == "truncnormal":
        def nll(p):
            m, s = p[0], math.exp(p[1])
            if m <= 0:
                return np.inf
            return -float(np.sum(_truncnorm(m, s).logpdf(k)))
        m0, s0 = float(k.mean()), float(k.std())
        res = optimize.minimize(nll, [m0, math.log(s0)], method="Nelder-Mead",
                                options={"xatol": 1e-9 * m0, "fatol": 1e-10, "maxiter": 2000})
        m, s = float(res.x[0]), math.exp(res.x[1])
        dist, mean, cov = _truncnorm(m, s), m, s / m
    elif name == "lognormal":
        lk = np.log(k)
        mu, s = float(lk.mean()), float(lk.std())
        dist = stats.lognorm(s, scale=math.exp(mu))
        mean, cov = math.exp(mu + s * s / 2), math.sqrt(math.expm1(s * s))
    elif name == "gamma":
        a, _, scale = stats.gamma.fit(k, floc=0.0)
        dist, mean, cov = stats.gamma(a, scale=scale), a * scale, 1.0 / math.sqrt(a)
    else:
        raise ValueError(f"unknown marginal {name!r}; one of {MARGINALS}")
    loglik = float(np.sum(dist.logpdf(k)))
    ks = float(stats.kstest(k, dist.cdf).statistic)
    return MarginalFit(name, dist, float(mean), float(cov), loglik, 4.0 - 2.0 * loglik, ks)


# --------------------------------------------------------------------------- covariance
def gstools_model(name: str, len_scale: float = 1.0, var: float = 1.0, nu: float | None = None):
    """GSTools 1-D covariance model of family ``name``."""
    import gstools as gs

    if name == "exponential":
        return gs.Exponential(dim=1, var=var, len_scale=len_scale)
    if name == "gaussian":
        return gs.Gaussian(dim=1, var=var, len_scale=len_scale)
    if name == "matern":
        m = gs.Matern(dim=1, var=var, len_scale=len_scale, nu=1.0 if nu is None else nu)
        m.set_arg_bounds(nu=list(_NU_BOUNDS))
        return m
    raise ValueError(f"unknown covariance {name!r}; one of {COVARIANCES}")


def correlation_length(name: str, len_scale: float) -> float:
    """theta of :func:`slabtrack.inputs.bed.correlation` for GSTools' ``len_scale`` ell.

    GSTools: exponential exp(-r/ell); Gaussian exp(-(pi/4)(r/ell)^2); Matern with argument
    sqrt(nu) r/ell. bed.py: exp(-r/theta); exp(-(r/theta)^2); sqrt(2 nu) r/theta. Hence
    theta = ell, 2 ell/sqrt(pi) and sqrt(2) ell.
    """
    return {"exponential": 1.0, "gaussian": 2.0 / math.sqrt(math.pi), "matern": math.sqrt(2.0)}[name] * len_scale


def _regular(x: np.ndarray) -> bool:
    d = np.diff(x)
    return bool(np.all(np.abs(d - d[0]) <= 1e-6 * d[0]))


def empirical_variogram(x, g, max_fraction: float = 1.0 / 3.0) -> tuple[np.ndarray, np.ndarray]:
    """Empirical (Matheron) variogram of g along x at lags up to ``max_fraction`` of the length.

    A regular record uses ``gstools.vario_estimate_axis`` (every lag k dx) and keeps the lags
    1..20 and a geometric selection up to the largest; an irregular one uses
    ``gstools.vario_estimate`` on 40 geometric bins from half the smallest spacing.

    Returns
    -------
    (lag, gamma) : ndarrays, m and units of g squared.
    """
    import gstools as gs

    x, g = np.asarray(x, float), np.asarray(g, float)
    length = x[-1] - x[0]
    if _regular(x):
        dx = (x[-1] - x[0]) / (x.size - 1)
        kmax = max(2, int(max_fraction * (x.size - 1)))
        gam = gs.vario_estimate_axis(g)
        lags = np.unique(np.concatenate([np.arange(1, min(20, kmax) + 1),
                                         np.round(np.geomspace(1, kmax, 60)).astype(int)]))
        return lags * dx, np.asarray(gam)[lags]
    h0 = 0.5 * float(np.min(np.diff(x)))
    edges = np.concatenate([[0.0], np.geomspace(h0, max_fraction * length, 40)])
    centre, gam, count = gs.vario_estimate(x, g, edges, return_counts=True)
    keep = count > 0
    return np.asarray(centre)[keep], np.asarray(gam)[keep]


@dataclass(frozen=True)
class CovarianceFit:
    """Variogram fit of one covariance family.

    Attributes
    ----------
    name : {"exponential", "gaussian", "matern"}
    var, len_scale : float
        GSTools sill and length scale (m).
    nu : float or None
        Matern smoothness.
    correlation_length : float
        theta (m) in the convention of ``bed.correlation``.
    r2 : float
        Coefficient of determination of the variogram fit.
    loglik, aic : float
        Gaussian log-likelihood of g under the fitted covariance (zero mean, windows of up to
        1000 points taken as independent) and AIC = 2 p - 2 loglik (p = 2, Matern 3).
    """

    name: str
    var: float
    len_scale: float
    nu: float | None
    correlation_length: float
    r2: float
    loglik: float = float("nan")
    aic: float = float("nan")

    def model(self):
        return gstools_model(self.name, self.len_scale, self.var, self.nu)

    def table(self) -> dict:
        out = {"covariance": self.name, "correlation_length": self.correlation_length}
        if self.name == "matern":
            out["smoothness"] = self.nu
        return out


def fit_covariance(name: str, lag, gamma, init: CovarianceFit | None = None) -> CovarianceFit:
    """Fit family ``name`` to an empirical variogram (GSTools ``fit_variogram``, no nugget).

    ``init``: a previous fit of the same family to start from (the bootstrap's refits)."""
    model = gstools_model(name)
    guess = "default"
    if init is not None and np.isfinite(init.len_scale):
        guess = {"var": init.var, "len_scale": init.len_scale, **({"nu": init.nu} if init.nu is not None else {})}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            para, _, r2 = model.fit_variogram(np.asarray(lag), np.asarray(gamma), nugget=False, return_r2=True,
                                              init_guess=guess)
        except RuntimeError:
            return CovarianceFit(name, float("nan"), float("nan"), None, float("nan"), float("nan"))
    nu = float(para["nu"]) if name == "matern" else None
    ell = float(para["len_scale"])
    return CovarianceFit(name, float(para["var"]), ell, nu, correlation_length(name, ell), float(r2))


def gaussian_loglik(x, g, model) -> float:
    """Log-likelihood of zero-mean g under ``model`` (GSTools), in windows of <= 1000 points."""
    x, g = np.asarray(x, float), np.asarray(g, float)
    total, cache, regular = 0.0, {}, _regular(x)
    for start in range(0, x.size, _WINDOW):
        xs, gw = x[start:start + _WINDOW], g[start:start + _WINDOW]
        f = cache.get(xs.size) if regular else None
        if f is None:
            if regular:  # Toeplitz: the covariance at the n lags only
                c = linalg.toeplitz(model.covariance(xs - xs[0]))
            else:
                c = model.covariance(np.abs(xs[:, None] - xs[None, :]))
            c = c + _JITTER * model.var * np.eye(xs.size)
            try:
                f = linalg.cho_factor(c, lower=True)
            except linalg.LinAlgError:
                return -np.inf
            if regular:
                cache[xs.size] = f
        alpha = linalg.cho_solve(f, gw)
        total += -0.5 * (xs.size * math.log(2 * math.pi) + 2 * np.sum(np.log(np.diag(f[0]))) + gw @ alpha)
    return float(total)


def _n_params(name: str) -> int:
    return 3 if name == "matern" else 2


# --------------------------------------------------------------------------- simulation
def simulate_gaussian(x, model, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` realisations of the zero-mean Gaussian field with correlation ``model`` at ``x``.

    Regular records: circulant embedding (exact; the embedding is enlarged until its
    eigenvalues are non-negative to 1e-10 of the largest). Otherwise a Cholesky factor of the
    correlation matrix (eigen-decomposition if numerically singular). Unit variance.

    Returns
    -------
    ndarray, shape (n, x.size)
    """
    x = np.asarray(x, float)
    rho = lambda r: model.correlation(np.abs(r))  # noqa: E731
    if _regular(x) and x.size > 2:
        dx = (x[-1] - x[0]) / (x.size - 1)
        m = 1 << int(math.ceil(math.log2(2 * (x.size - 1))))
        for _ in range(6):
            j = np.arange(m)
            lam = np.fft.fft(rho(dx * np.minimum(j, m - j))).real
            if lam.min() >= -1e-10 * lam.max():
                break
            m *= 2
        root = np.sqrt(np.clip(lam, 0.0, None) / m)
        out = np.empty((n, x.size))
        for i in range(0, n, 2):
            z = rng.standard_normal((2, m))
            w = np.fft.fft(root * (z[0] + 1j * z[1]))
            out[i] = w.real[:x.size]
            if i + 1 < n:
                out[i + 1] = w.imag[:x.size]
        return out
    c = rho(x[:, None] - x[None, :])
    try:
        f = np.linalg.cholesky(c + 1e-12 * np.eye(x.size))
    except np.linalg.LinAlgError:
        lam, vec = np.linalg.eigh(c)
        f = vec * np.sqrt(np.clip(lam, 0.0, None))
    return rng.standard_normal((n, x.size)) @ f.T


# --------------------------------------------------------------------------- the whole fit
@dataclass
class BedFit:
    """Result of :func:`fit_bed`.

    Attributes
    ----------
    x, k : ndarray
        Record positions (m) and bed modulus after detrending (N/m^2).
    k_raw : ndarray
        Bed modulus before detrending (N/m^2).
    trend : (slope, intercept) or None
        Removed linear trend, N/m^3 and N/m^2 (k - slope (x - mean x) keeps the mean).
    marginals, covariances : dict
        Fits of every family (:class:`MarginalFit`, :class:`CovarianceFit`).
    marginal, covariance : str
        Selected families (least AIC).
    lag, gamma : ndarray
        Empirical variogram of g (m, 1).
    intervals : dict
        ``{"mean": (lo, hi), "cov": ..., "correlation_length": ..., ["smoothness": ...]}`` at
        ``level``; empty when ``n_boot == 0``.
    p_values : dict
        Bootstrap KS p-value of each marginal family (NaN when not computed).
    n_boot, level : int, float
    notes : list of str
        Undecided selections and identifiability warnings (also issued as warnings).
    """

    x: np.ndarray
    k: np.ndarray
    k_raw: np.ndarray
    trend: tuple | None
    marginals: dict
    covariances: dict
    marginal: str
    covariance: str
    lag: np.ndarray
    gamma: np.ndarray
    intervals: dict = field(default_factory=dict)
    p_values: dict = field(default_factory=dict)
    n_boot: int = 0
    level: float = 0.95
    notes: list = field(default_factory=list)

    @property
    def length(self) -> float:
        return float(self.x[-1] - self.x[0])

    def random_table(self) -> dict:
        """The ``[random]`` table (SI) that :class:`slabtrack.inputs.bed.StiffnessSpec` accepts."""
        mf = self.marginals[self.marginal]
        out = {"model": "field", "distribution": mf.distribution, "parameterisation": "fixed_mean",
               "mean": mf.mean, "cov": mf.cov}
        out.update(self.covariances[self.covariance].table())
        return out


def _ranked(fits: dict) -> list[str]:
    if len(fits) == 1:  # nothing to rank (a single covariance family carries no likelihood)
        (n, f), = fits.items()
        return [n] if np.isfinite(getattr(f, "len_scale", f.aic)) else []
    return sorted((n for n in fits if np.isfinite(fits[n].aic)), key=lambda n: fits[n].aic)


def _basic_interval(estimate: float, replicates: np.ndarray, level: float) -> tuple[float, float]:
    """Basic bootstrap interval on the log scale: (est^2 / q_hi, est^2 / q_lo)."""
    r = replicates[np.isfinite(replicates) & (replicates > 0)]
    if r.size < 2 or not estimate > 0:
        return float("nan"), float("nan")
    q_lo, q_hi = np.quantile(np.log(r), [(1 - level) / 2, (1 + level) / 2])
    le = math.log(estimate)
    return math.exp(2 * le - q_hi), math.exp(2 * le - q_lo)


def _fit_gaussian_part(x, g, names):
    lag, gam = empirical_variogram(x, g)
    fits = {}
    for name in names:
        f = fit_covariance(name, lag, gam)
        if np.isfinite(f.len_scale) and f.len_scale > 0 and len(names) > 1:  # the AIC only ranks
            ll = gaussian_loglik(x, g, f.model())
            f = CovarianceFit(f.name, f.var, f.len_scale, f.nu, f.correlation_length, f.r2,
                              ll, 2 * _n_params(name) - 2 * ll)
        fits[name] = f
    return lag, gam, fits


def fit_bed(x, k, *, detrend: str = "none", n_boot: int = 200, seed: int = 0, level: float = 0.95,
            gof: bool = True, marginals=MARGINALS, covariances=COVARIANCES) -> BedFit:
    """Fit the random bed to a record of bed modulus (module docstring).

    Parameters
    ----------
    x : array_like, shape (n,)
        Positions, m, strictly increasing, n >= 20.
    k : array_like, shape (n,)
        Bed modulus k2, N/m^2, > 0.
    detrend : {"none", "linear"}
        Remove a least-squares line (keeping the mean) before fitting.
    n_boot : int
        Parametric bootstrap replicates (0: no intervals, no p-values).
    seed : int
        Seed of the bootstrap.
    level : float
        Confidence level of the intervals.
    gof : bool
        Also compute the bootstrap KS p-values of every marginal family.
    marginals, covariances : sequence of str
        Families to consider.

    Returns
    -------
    BedFit
    """
    x, k = np.asarray(x, float), np.asarray(k, float)
    trend, kd = None, k.copy()
    if detrend == "linear":
        slope, intercept = np.polyfit(x, k, 1)
        kd = k - slope * (x - x.mean())
        trend = (float(slope), float(intercept))
        if np.any(kd <= 0):
            i = int(np.argmin(kd))
            from ..base.errors import ConfigError

            raise ConfigError("detrend", "linear", f"the detrended record is not positive at x = {x[i]:g} m")
    elif detrend != "none":
        raise ValueError(f"detrend must be 'none' or 'linear', got {detrend!r}")
    mfits = {n: fit_marginal(n, kd) for n in marginals}
    mrank = _ranked(mfits)
    best_m = mrank[0]
    g = mfits[best_m].to_gaussian(kd)
    lag, gam, cfits = _fit_gaussian_part(x, g, covariances)
    crank = _ranked(cfits)
    if not crank:
        from ..base.errors import ConfigError

        raise ConfigError("profile", f"{x.size} points", "no covariance model could be fitted to the variogram")
    best_c = crank[0]
    fit = BedFit(x, kd, k, trend, mfits, cfits, best_m, best_c, lag, gam, n_boot=int(n_boot), level=level)
    for what, fits, rank in (("marginal", mfits, mrank), ("covariance", cfits, crank)):
        if len(rank) > 1 and fits[rank[1]].aic - fits[rank[0]].aic < 2.0:
            fit.notes.append(f"{what}: undecided between {rank[0]} and {rank[1]} (AIC difference "
                             f"{fits[rank[1]].aic - fits[rank[0]].aic:.2g} < 2); {rank[0]} is written")
    if n_boot > 0:
        _bootstrap(fit, int(n_boot), np.random.default_rng(seed), gof)
    theta = cfits[best_c].correlation_length
    hi = fit.intervals.get("correlation_length", (theta, theta))[1]
    if fit.length < MIN_LENGTHS * max(theta, hi if np.isfinite(hi) else np.inf):
        fit.notes.append(f"the record ({fit.length:.4g} m) is shorter than {MIN_LENGTHS:g} correlation lengths "
                         f"(theta = {theta:.4g} m, upper bound {hi:.4g} m): the correlation length is not "
                         "identifiable from it")
    dx = float(np.median(np.diff(x)))
    if theta < dx:
        fit.notes.append(f"the correlation length ({theta:.3g} m) is below the point spacing ({dx:.3g} m): "
                         "it is not resolved by the record")
    return fit


def _bootstrap(fit: BedFit, n_boot: int, rng: np.random.Generator, gof: bool) -> None:
    """Parametric bootstrap: intervals of the written parameters and KS p-values."""
    x, mf, cf = fit.x, fit.marginals[fit.marginal], fit.covariances[fit.covariance]
    model = gstools_model(cf.name, cf.len_scale, 1.0, cf.nu)
    names = ["mean", "cov", "correlation_length"] + (["smoothness"] if cf.name == "matern" else [])
    reps = {n: np.full(n_boot, np.nan) for n in names}
    ks = {n: np.full(n_boot, np.nan) for n in fit.marginals} if gof else {}
    gsim = simulate_gaussian(x, model, n_boot, rng)
    for b in range(n_boot):
        kb = mf.from_gaussian(gsim[b])
        mb = fit_marginal(mf.name, kb)
        reps["mean"][b], reps["cov"][b] = mb.mean, mb.cov
        lag, gam = empirical_variogram(x, mb.to_gaussian(kb))
        cb = fit_covariance(cf.name, lag, gam, init=cf)
        reps["correlation_length"][b] = cb.correlation_length
        if cf.name == "matern":
            reps["smoothness"][b] = cb.nu if cb.nu is not None else np.nan
        for name in ks:
            other = fit.marginals[name]
            kj = kb if name == mf.name else other.from_gaussian(gsim[b])
            ks[name][b] = mb.ks if name == mf.name else fit_marginal(name, kj).ks
    est = {"mean": mf.mean, "cov": mf.cov, "correlation_length": cf.correlation_length, "smoothness": cf.nu}
    fit.intervals = {n: _basic_interval(est[n], reps[n], fit.level) for n in names}
    fit.p_values = {n: float((1 + np.sum(ks[n] >= fit.marginals[n].ks)) / (n_boot + 1)) for n in ks}


# --------------------------------------------------------------------------- from a file
@dataclass
class ProfileFit:
    """A fitted record with its provenance (:func:`fit_profile`).

    Attributes
    ----------
    fit : BedFit
    record : slabtrack.inputs.stiffness_record.StiffnessRecord
        The record as read (SI values of its own quantity).
    source, sha256 : str
        File path and digest of its bytes.
    layers : slabtrack.model.trackstiffness.TrackLayers or None
        The track that converted a track stiffness to k2 (None for a bed-modulus record).
    amplification : float or None
        d ln k2 / d ln S at the fitted mean (how a relative error of S grows in k2).
    """

    fit: BedFit
    record: object
    source: str
    sha256: str
    layers: object = None
    amplification: float | None = None


def fit_profile(path, *, unit: str | None = None, cfg: dict | None = None, detrend: str = "none",
                n_boot: int = 200, seed: int = 0, level: float = 0.95) -> ProfileFit:
    """Read a stiffness record (CSV), convert it to k2 if needed and fit it (:func:`fit_bed`).

    Parameters
    ----------
    path : str or Path
        CSV file (``slabtrack.inputs.stiffness_record``), at least 20 points.
    unit : str, optional
        Stiffness unit when the header has none.
    cfg : dict, optional
        Resolved configuration whose rail, pad and slab convert a track stiffness (default:
        the default configuration, the paper's track).
    detrend, n_boot, seed, level
        As in :func:`fit_bed`; ``n_boot`` >= 20.

    Warns
    -----
    UserWarning
        Undecided selections, a record too short for its correlation length, a marginal
        rejected at 5 % by the bootstrap KS test.
    """
    from pathlib import Path

    from ..config.loader import load_config, track_layers
    from ..base.errors import ConfigError
    from ..base.inputfiles import embed
    from ..inputs.stiffness_record import TRACK_STIFFNESS, parse_record
    from ..model.trackstiffness import TrackLayers, bed_modulus, sensitivity

    if int(n_boot) < 20:
        raise ConfigError("bootstrap", n_boot, "needs at least 20 replicates (every statistic gets an interval)")
    entry = embed("profile", str(path), None)
    name = Path(entry["path"]).name
    rec = parse_record(entry["text"], name, unit=unit, min_points=MIN_POINTS)
    layers = amp = None
    k2 = rec.values
    if rec.quantity == TRACK_STIFFNESS:
        layers = track_layers(cfg if cfg is not None else load_config(None))
        k2 = bed_modulus(rec.values, layers, where=name, rows=rec.rows)
    fit = fit_bed(rec.x, k2, detrend=detrend, n_boot=n_boot, seed=seed, level=level)
    if layers is not None:
        amp = sensitivity(fit.marginals[fit.marginal].mean, layers)
        fit.notes.append(f"a track stiffness was converted to k2: a relative error of the measured stiffness "
                         f"grows {amp:.3g}-fold in k2 at the fitted mean (d ln k2 / d ln S)")
    best = fit.p_values.get(fit.marginal)
    if best is not None and best < 0.05:
        fit.notes.append(f"the selected marginal ({fit.marginal}) is rejected at 5 % by the bootstrap KS test "
                         f"(p = {best:.3g})")
    for note in fit.notes:
        warnings.warn(f"{name}: {note}", stacklevel=2)
    return ProfileFit(fit, rec, entry["path"], entry["sha256"], layers, amp)


def _g(v: float) -> str:
    return f"{v:.6g}"


def summary_lines(pf: ProfileFit) -> list[str]:
    """Human-readable lines: record, every fitted family, intervals (also TOML comments)."""
    fit, rec = pf.fit, pf.record
    pct = f"{100 * fit.level:g} %"
    out = [f"record {pf.source} (sha256 {pf.sha256[:12]}): {rec.x.size} points, x {rec.x[0]:g} to {rec.x[-1]:g} m "
           f"({fit.length:.6g} m), {rec.quantity} [{rec.unit}]"]
    if pf.layers is not None:
        out.append(f"converted to k2 with the static double beam (docs/theory.md §9.6): {pf.layers.describe()}")
    if fit.trend is not None:
        out.append(f"linear trend removed: slope {fit.trend[0]:.4g} N/m^3 (mean kept)")
    out.append(f"marginal (maximum likelihood; AIC; KS distance; bootstrap KS p-value, B = {fit.n_boot}):")
    for n in MARGINALS:
        if n in fit.marginals:
            m = fit.marginals[n]
            p = fit.p_values.get(n, float("nan"))
            out.append(f"  {n:<12} mean {_g(m.mean)} N/m^2, CoV {m.cov:.4g}, AIC {m.aic:.6g}, KS {m.ks:.3g}, "
                       f"p {p:.3g}{'  <- selected' if n == fit.marginal else ''}")
    out.append("covariance of g = Phi^-1(F(k)) (GSTools variogram fit; AIC of the Gaussian likelihood):")
    for n in COVARIANCES:
        if n in fit.covariances:
            c = fit.covariances[n]
            nu = f", nu {c.nu:.3g}" if c.nu is not None else ""
            out.append(f"  {n:<12} theta {c.correlation_length:.4g} m (GSTools len_scale {c.len_scale:.4g} m){nu}, "
                       f"R^2 {c.r2:.3f}, AIC {c.aic:.6g}{'  <- selected' if n == fit.covariance else ''}")
    units = {"mean": "N/m^2", "cov": "", "correlation_length": "m", "smoothness": ""}
    out.append(f"{pct} intervals (parametric bootstrap, basic intervals on the log scale, B = {fit.n_boot}):")
    tab = fit.random_table()
    for n, (lo, hi) in fit.intervals.items():
        out.append(f"  {n} = {_g(tab[n])} [{_g(lo)}, {_g(hi)}] {units[n]}".rstrip())
    out += [f"note: {n}" for n in fit.notes]
    return out


def random_toml(pf: ProfileFit, comments: bool = True) -> str:
    """The ``[random]`` table as TOML text, with the fit summary as comments."""
    lines = []
    if comments:
        lines = ["# [random] table fitted by `slabtrack fit-bed` (docs/bed-from-measurements.md)"]
        lines += ["# " + ln for ln in summary_lines(pf)]
    lines.append("[random]")
    for k, v in pf.fit.random_table().items():
        lines.append(f'{k} = "{v}"' if isinstance(v, str) else f"{k} = {v!r}")
    return "\n".join(lines) + "\n"
