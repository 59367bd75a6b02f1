"""Statistics of Monte Carlo outputs: summaries, confidence intervals, convergence, fits.

Every realisation ("sample") of a Monte Carlo run yields scalar summaries such as the
maximum rail deflection or the peak car-body acceleration. This module reduces such
samples to the quantities reported by Mehrali et al. (§5.3, Figs. 6-13): mean, standard
deviation, coefficient of variation (CoV, also in decibel, ``20 log10(CoV)``),
percentiles, each with a confidence interval, plus running (convergence) estimates and
normal / lognormal goodness-of-fit checks.

Conventions
-----------
* Non-finite values (NaN, +-inf) mark failed samples: they are dropped and counted as
  ``n_failed``; the statistics use the ``n`` finite values only.
* ``sd`` is the sample standard deviation with ``ddof=1``.
* ``cov = sd / |mean|``. The magnitude of the mean is used so that the CoV of a quantity
  stored with a sign (a downward deflection, a hogging moment) is still a positive measure
  of dispersion and ``cov_db`` is defined. For positive data this is the usual
  ``sigma / mu`` of the paper's Eq. (6).
* Confidence intervals are two-sided at level ``confidence``:

  - mean: Student-t interval ``mean +- t_{1-a/2, n-1} sd / sqrt(n)`` (exact for normal
    data, asymptotically valid otherwise);
  - sd: chi-square interval ``[sd sqrt((n-1)/chi2_{1-a/2, n-1}),
    sd sqrt((n-1)/chi2_{a/2, n-1})]`` (exact for normal data only; it is sensitive to
    heavy tails);
  - cov, cov_db and percentiles: nonparametric bootstrap with ``n_boot`` resamples drawn
    from ``numpy.random.default_rng(seed)`` (deterministic), bias-corrected and
    accelerated (BCa, Efron 1987) by default or plain percentile. The BCa acceleration is
    computed from exact leave-one-out (jackknife) values. Because ``cov_db`` is a
    monotone function of ``cov`` and both bootstrap methods are transformation
    respecting, ``cov_db_lo = 20 log10(cov_lo)`` and likewise for the upper bound.
"""

from __future__ import annotations

import csv
import math
import warnings
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

__all__ = [
    "cov_to_db",
    "describe",
    "running_convergence",
    "fit_distributions",
    "describe_dataset",
    "format_table",
    "to_csv",
    "statistic_names",
    "statistic_units",
]

#: Significance level of the distribution verdicts.
ALPHA = 0.05

#: Largest sample size for which scipy documents the Shapiro-Wilk p-value as accurate.
SHAPIRO_MAX_N = 5000

#: Soft limit on the number of elements of one block of bootstrap resamples.
_BOOT_BLOCK_ELEMENTS = 2_000_000


# --------------------------------------------------------------------------------------
# small helpers
# --------------------------------------------------------------------------------------
def cov_to_db(cov):
    """Coefficient of variation in decibel, ``20 log10(cov)``.

    Parameters
    ----------
    cov : float or array_like
        Coefficient(s) of variation (dimensionless, >= 0).

    Returns
    -------
    float or numpy.ndarray
        ``20 log10(cov)``; ``-inf`` for ``cov == 0`` and NaN for negative or NaN input.
    """
    c = np.asarray(cov, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = 20.0 * np.log10(c)
    return float(out) if out.ndim == 0 else out


def _percentile_key(q: float) -> str:
    """Name of a percentile statistic: 5 -> "p5", 2.5 -> "p2.5"."""
    return f"p{float(q):g}"


def _finite(values) -> tuple[np.ndarray, int]:
    """Flattened finite values (float64) and the number of non-finite entries dropped."""
    x = np.asarray(values, dtype=float).ravel()
    ok = np.isfinite(x)
    return x[ok], int(x.size - ok.sum())


def statistic_names(percentiles: Sequence[float] = (5, 50, 95)) -> list[str]:
    """Ordered names of the statistics produced by :func:`describe_dataset`.

    Parameters
    ----------
    percentiles : sequence of float
        Percentiles (0-100) that are reported.

    Returns
    -------
    list of str
        ``["mean", "mean_lo", "mean_hi", "sd", ..., "p95_hi"]``.
    """
    bases = ["mean", "sd", "cov", "cov_db"] + [_percentile_key(q) for q in percentiles]
    return [f"{b}{s}" for b in bases for s in ("", "_lo", "_hi")]


def _unit_of_statistic(stat: str, units: str) -> str:
    base = stat.removesuffix("_lo").removesuffix("_hi")
    if base == "cov":
        return "1"
    if base == "cov_db":
        return "dB"
    return units


# --------------------------------------------------------------------------------------
# bootstrap machinery
# --------------------------------------------------------------------------------------
# Kept instead of scipy.stats.bootstrap(method="BCa", vectorized=True), measured with
# benchmarks/bench_bootstrap.py (docs/performance.md): both draw the same resamples and give
# the same interval (tests/test_stats_scipy.py), but scipy's BCa jackknife evaluates the
# statistic on an n x (n-1) array, so it is 34x slower at n = 2000 and 16x at n = 5000
# (500 resamples); here the leave-one-out CoV and percentiles are exact O(n) formulas, and
# one set of resamples serves the CoV and every percentile.
def _loo_cov(x: np.ndarray) -> np.ndarray:
    """Exact leave-one-out CoV values ``sd_(i) / |mean_(i)|`` (needs ``n >= 3``).

    Removing ``x_i`` from a sample with mean ``m`` and sum of squared deviations ``M2``
    leaves mean ``(n m - x_i)/(n-1)`` and sum of squares ``M2 - n (x_i - m)^2 / (n-1)``.
    """
    n = x.size
    m = x.mean()
    d = x - m
    m2 = np.sum(d * d)
    mean_i = m - d / (n - 1)
    m2_i = np.maximum(m2 - d * d * n / (n - 1), 0.0)
    sd_i = np.sqrt(m2_i / (n - 2))
    with np.errstate(divide="ignore", invalid="ignore"):
        return sd_i / np.abs(mean_i)


def _loo_percentile(sorted_x: np.ndarray, q: float) -> np.ndarray:
    """Exact leave-one-out values of the ``q``-th percentile (numpy's "linear" rule).

    Entry ``r`` is the percentile of the sample with its ``r``-th smallest element
    removed. Without element ``r`` the sorted remainder is ``t[j] = s[j]`` for ``j < r``
    and ``s[j+1]`` otherwise, so only two neighbouring order statistics are needed.
    """
    n = sorted_x.size
    m = n - 1  # size of each leave-one-out sample
    h = (m - 1) * q / 100.0
    lo = min(int(math.floor(h)), m - 1)
    hi = min(lo + 1, m - 1)
    frac = h - lo
    r = np.arange(n)
    v_lo = sorted_x[np.where(lo < r, lo, lo + 1)]
    v_hi = sorted_x[np.where(hi < r, hi, hi + 1)]
    return v_lo + frac * (v_hi - v_lo)


def _bootstrap_replicates(x: np.ndarray, percentiles: Sequence[float], n_boot: int, seed: int):
    """Bootstrap replicates of CoV and of each percentile.

    Returns
    -------
    cov_b : ndarray, shape (n_boot,)
    pct_b : ndarray, shape (len(percentiles), n_boot)
    """
    n = x.size
    rng = np.random.default_rng(seed)
    rows = max(1, min(n_boot, _BOOT_BLOCK_ELEMENTS // max(n, 1)))
    cov_b = np.empty(n_boot)
    pct_b = np.empty((len(percentiles), n_boot))
    q = np.asarray(percentiles, dtype=float)
    for start in range(0, n_boot, rows):
        stop = min(start + rows, n_boot)
        xb = x[rng.integers(0, n, size=(stop - start, n))]
        mb = xb.mean(axis=1)
        sb = xb.std(axis=1, ddof=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            cov_b[start:stop] = sb / np.abs(mb)
        if q.size:
            pct_b[:, start:stop] = np.percentile(xb, q, axis=1)
    return cov_b, pct_b


def _bootstrap_interval(theta_hat: float, reps: np.ndarray, jack: np.ndarray | None,
                        confidence: float, method: str) -> tuple[float, float]:
    """Percentile or BCa bootstrap interval from replicates ``reps``.

    BCa (Efron 1987; Efron & Tibshirani 1993, ch. 14): with bias correction
    ``z0 = Phi^-1(#{theta* < theta_hat} + #{theta* == theta_hat}/2) / B)`` and acceleration
    ``a = sum(d^3) / (6 (sum d^2)^{3/2})``, ``d = mean(theta_(i)) - theta_(i)`` over the
    jackknife values, the bounds are the ``Phi(z0 + (z0 + z_b)/(1 - a (z0 + z_b)))``
    quantiles of the replicates for ``z_b = Phi^-1(alpha/2), Phi^-1(1 - alpha/2)``.
    The proportion in ``z0`` is clipped to ``[1/(2B), 1 - 1/(2B)]`` so that an extremely
    lopsided bootstrap distribution gives a finite (if crude) bound.
    """
    from scipy.special import ndtr, ndtri

    reps = reps[np.isfinite(reps)]
    if reps.size < 2 or not np.isfinite(theta_hat):
        return math.nan, math.nan
    alpha = 1.0 - confidence
    probs = np.array([alpha / 2.0, 1.0 - alpha / 2.0])
    if method == "bca":
        b = reps.size
        prop = (np.sum(reps < theta_hat) + 0.5 * np.sum(reps == theta_hat)) / b
        z0 = ndtri(np.clip(prop, 0.5 / b, 1.0 - 0.5 / b))
        a = 0.0
        if jack is not None:
            jack = jack[np.isfinite(jack)]
            d = jack.mean() - jack if jack.size else np.zeros(0)
            den = 6.0 * np.sum(d * d) ** 1.5
            a = float(np.sum(d**3) / den) if den > 0 else 0.0
        zb = ndtri(probs)
        probs = ndtr(z0 + (z0 + zb) / (1.0 - a * (z0 + zb)))
    elif method != "percentile":
        raise ValueError(f"boot_method must be 'bca' or 'percentile', got {method!r}")
    lo, hi = np.quantile(reps, probs)
    return float(lo), float(hi)


# --------------------------------------------------------------------------------------
# describe
# --------------------------------------------------------------------------------------
def describe(values, *, confidence: float = 0.95, percentiles: Sequence[float] = (5, 50, 95),
             n_boot: int = 2000, seed: int = 0, boot_method: str = "bca") -> dict:
    """Summary statistics of one Monte Carlo output with confidence intervals.

    Parameters
    ----------
    values : array_like
        Sample values (any shape, flattened). NaN / inf entries are failed samples:
        dropped and counted in ``n_failed``.
    confidence : float, default 0.95
        Two-sided confidence level of every interval, in (0, 1).
    percentiles : sequence of float, default (5, 50, 95)
        Percentiles (0-100) to report, computed with numpy's linear interpolation.
    n_boot : int, default 2000
        Number of bootstrap resamples for the CoV and percentile intervals; ``0`` skips
        the bootstrap (those intervals are then NaN).
    seed : int, default 0
        Seed of the bootstrap generator (``numpy.random.default_rng(seed)``); the result
        is a deterministic function of ``(values, seed, n_boot, ...)``.
    boot_method : {"bca", "percentile"}, default "bca"
        Bootstrap interval type.

    Returns
    -------
    dict
        ``n``, ``n_failed``, ``mean``, ``sd``, ``cov``, ``cov_db`` and ``p<q>`` for each
        percentile (``p5``, ``p50``, ...), each of the latter with ``<key>_lo`` and
        ``<key>_hi``; also ``confidence``, ``n_boot``, ``boot_method``, ``degenerate``
        (bool: the data do not allow some statistic or interval) and ``flag`` (``"ok"`` or a ``"; "``-separated list of reasons why some
        values are NaN: ``"no finite values"``, ``"n < 2"``, ``"n < 3: no bootstrap"``,
        ``"zero sd"``, ``"zero mean"``, ``"bootstrap skipped"``).

    Notes
    -----
    Mean interval: ``mean +- t_{1-alpha/2, n-1} sd/sqrt(n)``. SD interval (normal
    theory): ``(n-1) s^2 / sigma^2 ~ chi2_{n-1}``, hence
    ``[s sqrt((n-1)/chi2_{1-alpha/2}), s sqrt((n-1)/chi2_{alpha/2})]``. CoV, ``cov_db`` and
    percentile intervals are bootstrap intervals (see the module docstring). With a zero
    standard deviation every interval is NaN (there is no sampling variability to
    assess) and ``cov_db = -inf``.
    """
    from scipy import stats as sps

    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    percentiles = [float(q) for q in percentiles]
    if any(not 0.0 <= q <= 100.0 for q in percentiles):
        raise ValueError(f"percentiles must lie in [0, 100], got {percentiles!r}")
    if n_boot < 0:
        raise ValueError(f"n_boot must be >= 0, got {n_boot!r}")
    if boot_method not in ("bca", "percentile"):
        raise ValueError(f"boot_method must be 'bca' or 'percentile', got {boot_method!r}")

    x, n_failed = _finite(values)
    n = int(x.size)
    nan = math.nan
    out: dict = {"n": n, "n_failed": n_failed}
    keys = ["mean", "sd", "cov", "cov_db"] + [_percentile_key(q) for q in percentiles]
    for k in keys:
        out[k] = out[k + "_lo"] = out[k + "_hi"] = nan
    out.update(confidence=float(confidence), n_boot=int(n_boot), boot_method=boot_method)
    flags: list[str] = []

    if n == 0:
        flags.append("no finite values")
        out.update(degenerate=True, flag="; ".join(flags))
        return out

    mean = float(np.mean(x))
    out["mean"] = mean
    pct = np.percentile(x, percentiles) if percentiles else np.zeros(0)
    for q, v in zip(percentiles, pct):
        out[_percentile_key(q)] = float(v)
    if n < 2:
        flags.append("n < 2")
        out.update(degenerate=True, flag="; ".join(flags))
        return out

    sd = float(np.std(x, ddof=1))
    out["sd"] = sd
    if mean == 0.0:
        flags.append("zero mean")
        cov = math.inf if sd > 0 else nan
    else:
        cov = sd / abs(mean)
    out["cov"] = cov
    out["cov_db"] = cov_to_db(cov)
    if sd == 0.0:
        flags.append("zero sd")
        out.update(degenerate=True, flag="; ".join(flags))
        return out

    alpha = 1.0 - confidence
    dof = n - 1
    half = float(sps.t.ppf(1.0 - alpha / 2.0, dof)) * sd / math.sqrt(n)
    out["mean_lo"], out["mean_hi"] = mean - half, mean + half
    out["sd_lo"] = sd * math.sqrt(dof / sps.chi2.ppf(1.0 - alpha / 2.0, dof))
    out["sd_hi"] = sd * math.sqrt(dof / sps.chi2.ppf(alpha / 2.0, dof))

    if n < 3:
        flags.append("n < 3: no bootstrap")
    elif n_boot == 0:
        flags.append("bootstrap skipped")
    else:
        cov_b, pct_b = _bootstrap_replicates(x, percentiles, n_boot, seed)
        need_jack = boot_method == "bca"
        if math.isfinite(cov):
            jack = _loo_cov(x) if need_jack else None
            lo, hi = _bootstrap_interval(cov, cov_b, jack, confidence, boot_method)
            out["cov_lo"], out["cov_hi"] = lo, hi
            out["cov_db_lo"], out["cov_db_hi"] = cov_to_db(lo), cov_to_db(hi)
        xs = np.sort(x) if need_jack else None
        for i, q in enumerate(percentiles):
            k = _percentile_key(q)
            jack = _loo_percentile(xs, q) if need_jack else None
            out[k + "_lo"], out[k + "_hi"] = _bootstrap_interval(
                out[k], pct_b[i], jack, confidence, boot_method)

    data_flags = [f for f in flags if f != "bootstrap skipped"]
    out.update(degenerate=bool(data_flags), flag="; ".join(flags) if flags else "ok")
    return out


# --------------------------------------------------------------------------------------
# convergence
# --------------------------------------------------------------------------------------
def running_convergence(values, *, confidence: float = 0.95) -> dict:
    """Running mean, SD and CoV over the first ``N = 1..n`` finite samples.

    Parameters
    ----------
    values : array_like
        Sample values in the order they were drawn; non-finite entries are dropped (the
        remaining order is kept) and counted in ``n_failed``.
    confidence : float, default 0.95
        Level of the approximate confidence half-widths.

    Returns
    -------
    dict
        ``N`` (int array 1..n), ``mean``, ``sd`` (ddof=1; NaN at N=1), ``cov``
        (``sd/|mean|``), the half-widths ``mean_hw``, ``sd_hw``, ``cov_hw`` (arrays of the
        same length), and the scalars ``n``, ``n_failed``, ``confidence``.

    Notes
    -----
    Half-widths, with ``z = Phi^-1(1 - alpha/2)``:

    * mean: ``t_{1-alpha/2, N-1} sd_N / sqrt(N)`` (Student t, so at ``N = n`` it equals
      the half-width of :func:`describe`'s mean interval; tends to ``z sd/sqrt(N)``);
    * sd: ``z sd_N / sqrt(2 (N-1))``, the normal-theory standard error of ``s``;
    * cov: ``z cov_N sqrt((1 + 2 cov_N^2) / (2N))``. Delta method for ``c = s / xbar``:
      for normal data ``Var(s) ~ sigma^2/(2N)``, ``Var(xbar) = sigma^2/N`` and ``s``,
      ``xbar`` are independent, so ``Var(c) ~ c^2/(2N) + c^4/N``. This assumes
      approximately normal data and a mean well away from zero (small ``c``); for skewed
      or heavy-tailed outputs it is only indicative.

    The running moments use shifted cumulative sums (shift = the full-sample mean), which
    avoids the cancellation of naive sums when the CoV is small.
    """
    from scipy import stats as sps

    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    x, n_failed = _finite(values)
    n = x.size
    N = np.arange(1, n + 1)
    out = {"N": N, "n": int(n), "n_failed": n_failed, "confidence": float(confidence)}
    if n == 0:
        for k in ("mean", "sd", "cov", "mean_hw", "sd_hw", "cov_hw"):
            out[k] = np.zeros(0)
        return out
    shift = float(np.mean(x))
    d = x - shift
    s1 = np.cumsum(d)
    s2 = np.cumsum(d * d)
    mean = shift + s1 / N
    m2 = np.maximum(s2 - s1 * s1 / N, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        sd = np.where(N > 1, np.sqrt(m2 / np.maximum(N - 1, 1)), np.nan)
        cov = sd / np.abs(mean)
        alpha = 1.0 - confidence
        z = float(sps.norm.ppf(1.0 - alpha / 2.0))
        tq = np.where(N > 1, sps.t.ppf(1.0 - alpha / 2.0, np.maximum(N - 1, 1)), np.nan)
        mean_hw = tq * sd / np.sqrt(N)
        sd_hw = np.where(N > 1, z * sd / np.sqrt(2.0 * np.maximum(N - 1, 1)), np.nan)
        cov_hw = z * cov * np.sqrt((1.0 + 2.0 * cov * cov) / (2.0 * N))
    out.update(mean=mean, sd=sd, cov=cov, mean_hw=mean_hw, sd_hw=sd_hw, cov_hw=cov_hw)
    return out


# --------------------------------------------------------------------------------------
# distribution fits
# --------------------------------------------------------------------------------------
def _anderson_darling_normal(y: np.ndarray) -> float:
    """Anderson-Darling statistic ``A^2`` for normality, mean and sd (ddof=1) estimated
    (``scipy.stats.anderson``)."""
    from scipy import stats as sps

    try:  # scipy >= 1.17 wants a p-value method; only the statistic is used here
        return float(sps.anderson(y, dist="norm", method="interpolate").statistic)
    except TypeError:  # older scipy: no method argument
        return float(sps.anderson(y, dist="norm").statistic)


def _ad_pvalue_stephens(a2: float, n: int) -> float:
    """Approximate p-value of the AD normality test with estimated mean and variance.

    Kept although scipy has AD p-values: ``scipy.stats.anderson(method="interpolate")``
    clips the p-value to [0.01, 0.15] and ``goodness_of_fit`` needs a Monte Carlo
    simulation per call (slow per cell); this closed form is continuous and instant.

    D'Agostino & Stephens (1986), *Goodness-of-Fit Techniques*, Table 4.9: with the
    small-sample correction ``A* = A^2 (1 + 0.75/n + 2.25/n^2)``, a piecewise exponential
    fit of the null distribution of ``A*``. It reproduces the tabulated critical values
    (e.g. ``A* = 0.752`` at 5 %) and, unlike a table lookup, is not clipped.
    """
    a = a2 * (1.0 + 0.75 / n + 2.25 / n**2)
    if a >= 0.6:
        p = math.exp(1.2937 - 5.709 * a + 0.0186 * a * a)
    elif a >= 0.34:
        p = math.exp(0.9177 - 4.279 * a - 1.38 * a * a)
    elif a >= 0.2:
        p = 1.0 - math.exp(-8.318 + 42.796 * a - 59.938 * a * a)
    else:
        p = 1.0 - math.exp(-13.436 + 101.14 * a - 223.73 * a * a)
    return float(min(max(p, 0.0), 1.0))


def _normality_checks(y: np.ndarray, alpha: float, ad_method: str, mc_samples: int,
                      seed: int) -> dict:
    """AD and Shapiro-Wilk normality tests on ``y`` and a verdict at ``alpha``."""
    from scipy import stats as sps

    n = y.size
    res = {"ad_statistic": math.nan, "ad_pvalue": math.nan, "shapiro_statistic": math.nan,
           "shapiro_pvalue": math.nan, "accepted": None, "verdict": "n/a", "notes": []}
    if n < 3 or not np.std(y) > 0:
        res["notes"].append("too few distinct values for goodness-of-fit tests")
        return res
    a2 = _anderson_darling_normal(y)
    res["ad_statistic"] = a2
    if ad_method == "stephens":
        res["ad_pvalue"] = _ad_pvalue_stephens(a2, n)
    elif ad_method == "interpolate":
        # scipy >= 1.17: p-value interpolated in the critical-value table; it is clipped
        # to [0.01, 0.15] (the table's range), so 0.15 means "0.15 or more".
        r = sps.anderson(y, dist="norm", method="interpolate")
        res["ad_pvalue"] = float(r.pvalue)
        res["notes"].append("AD p-value interpolated in a table, clipped to [0.01, 0.15]")
    elif ad_method == "monte-carlo":
        try:
            r = sps.goodness_of_fit(sps.norm, y, statistic="ad", n_mc_samples=mc_samples,
                                    rng=np.random.default_rng(seed))
        except TypeError:  # scipy < 1.15 spells the generator argument random_state
            r = sps.goodness_of_fit(sps.norm, y, statistic="ad", n_mc_samples=mc_samples,
                                    random_state=np.random.default_rng(seed))
        res["ad_pvalue"] = float(r.pvalue)
    else:
        raise ValueError(f"ad_method must be 'stephens', 'interpolate' or 'monte-carlo', "
                         f"got {ad_method!r}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the N > 5000 accuracy warning
        sw = sps.shapiro(y)
    res["shapiro_statistic"] = float(sw.statistic)
    res["shapiro_pvalue"] = float(sw.pvalue)
    use_sw = n <= SHAPIRO_MAX_N
    if not use_sw:
        res["notes"].append(f"n = {n} > {SHAPIRO_MAX_N}: Shapiro-Wilk p-value may be "
                            f"inaccurate and is left out of the verdict")
    rejected = res["ad_pvalue"] <= alpha or (use_sw and res["shapiro_pvalue"] <= alpha)
    res["accepted"] = not rejected
    res["verdict"] = "rejected" if rejected else "accepted"
    return res


def fit_distributions(values, *, alpha: float = ALPHA, ad_method: str = "stephens",
                      mc_samples: int = 999, seed: int = 0) -> dict:
    """Fit normal and lognormal distributions and check each fit.

    Parameters
    ----------
    values : array_like
        Sample values; non-finite entries are dropped.
    alpha : float, default 0.05
        Significance level of the verdicts.
    ad_method : {"stephens", "interpolate", "monte-carlo"}, default "stephens"
        How the Anderson-Darling p-value is obtained: the closed-form approximation of
        D'Agostino & Stephens (1986) (fast, any scipy); ``scipy.stats.anderson(...,
        method="interpolate")`` (scipy >= 1.17; clipped to [0.01, 0.15]); or a parametric
        bootstrap with ``scipy.stats.goodness_of_fit`` (``mc_samples`` draws, seeded).
    mc_samples : int, default 999
        Monte Carlo draws for ``ad_method="monte-carlo"``.
    seed : int, default 0
        Seed for ``ad_method="monte-carlo"``.

    Returns
    -------
    dict
        ``n``, ``alpha`` and two sub-dicts:

        ``"normal"``: ``mu`` (sample mean), ``sigma`` (sd, ddof=1), and the checks
        ``ad_statistic``, ``ad_pvalue``, ``shapiro_statistic``, ``shapiro_pvalue``,
        ``accepted`` (bool, or None when the tests could not run), ``verdict``
        (``"accepted"``, ``"rejected"`` or ``"n/a"``) and ``notes`` (list of str).

        ``"lognormal"``: ``mu_ln``, ``sigma_ln`` (mean and sd of ``log(x)``), the scipy
        parameters ``shape = sigma_ln``, ``scale = exp(mu_ln)`` (``loc = 0``),
        ``reflected`` (True when all values are negative and ``-x`` was fitted), and the
        same checks applied to ``log(x)`` (a lognormal sample has normal logarithms).
        For data of mixed sign the lognormal entries are NaN and the verdict ``"n/a"``.

    Notes
    -----
    "accepted" means *not rejected at level alpha* by the Anderson-Darling test and, for
    ``n <= 5000``, by the Shapiro-Wilk test (requiring both keeps each test's power but
    raises the false-rejection rate under the null to at most ``2 alpha``). With the
    thousands of samples of a Monte Carlo study these tests detect small departures from
    the model, so a rejection says "detectably not exactly normal", not "useless fit".
    """
    x, _ = _finite(values)
    n = int(x.size)
    out: dict = {"n": n, "alpha": float(alpha)}
    nan = math.nan
    normal = {"mu": float(np.mean(x)) if n else nan,
              "sigma": float(np.std(x, ddof=1)) if n > 1 else nan}
    normal.update(_normality_checks(x, alpha, ad_method, mc_samples, seed))
    out["normal"] = normal

    logn: dict = {"mu_ln": nan, "sigma_ln": nan, "shape": nan, "scale": nan, "reflected": False}
    if n and np.all(x > 0):
        y = np.log(x)
    elif n and np.all(x < 0):
        y = np.log(-x)
        logn["reflected"] = True
    else:
        y = None
    if y is not None:
        logn["mu_ln"] = float(y.mean())
        logn["sigma_ln"] = float(y.std(ddof=1)) if n > 1 else nan
        logn["shape"], logn["scale"] = logn["sigma_ln"], float(np.exp(logn["mu_ln"]))
        logn.update(_normality_checks(y, alpha, ad_method, mc_samples, seed))
        if logn["reflected"]:
            logn["notes"].append("all values negative: lognormal fitted to -x")
    else:
        logn.update(ad_statistic=nan, ad_pvalue=nan, shapiro_statistic=nan,
                    shapiro_pvalue=nan, accepted=None, verdict="n/a",
                    notes=["values of mixed sign (or none): lognormal not applicable"])
    out["lognormal"] = logn
    return out


# --------------------------------------------------------------------------------------
# datasets and tables
# --------------------------------------------------------------------------------------
def _default_variables(ds, dim: str) -> list[str]:
    """Numeric, non-boolean data variables whose only dimension is ``dim``."""
    names = []
    for name, da in ds.data_vars.items():
        if name == "failed" or da.dims != (dim,):
            continue
        if np.issubdtype(da.dtype, np.number) and not np.issubdtype(da.dtype, np.bool_):
            names.append(str(name))
    return names


def describe_dataset(ds, variables: Iterable[str] | None = None, dim: str = "sample", **kw):
    """Apply :func:`describe` to each summary variable of a Monte Carlo dataset.

    Parameters
    ----------
    ds : xarray.Dataset
        One data variable per output summary, each with the single dimension ``dim``;
        ``attrs["units"]`` gives its unit. A boolean variable ``failed`` (dims ``dim``),
        when present, marks failed samples: they are excluded even if a value is stored.
    variables : iterable of str, optional
        Variables to describe; by default every numeric variable with dims ``(dim,)``
        except ``failed``.
    dim : str, default "sample"
        The dimension reduced over.
    **kw
        Passed to :func:`describe` (``confidence``, ``percentiles``, ``n_boot``,
        ``seed``, ``boot_method``).

    Returns
    -------
    xarray.Dataset
        The same variable names, each with dims ``("statistic",)`` and coordinate
        ``statistic`` = :func:`statistic_names` (``mean, mean_lo, mean_hi, sd, ...,
        p95_hi``). Variable attrs: ``units`` (of the input; applies to mean, sd and
        percentiles), ``statistic_units`` (one string, the units aligned with ``statistic``
        joined by ``"; "``, so that every netCDF engine can store it: ``"1"`` for cov,
        ``"dB"`` for cov_db; :func:`statistic_units` returns it as a dict), ``n``, ``n_failed``, ``flag`` and ``long_name`` when
        given. Dataset attrs: ``n_samples`` (size of ``dim``), ``n_failed`` (samples marked
        in ``failed``, or else with a non-finite value in any described variable),
        ``confidence``, ``n_boot``, ``seed``, ``boot_method``, ``percentiles``.
    """
    import xarray as xr

    if dim not in ds.dims:
        raise ValueError(f"dataset has no dimension {dim!r} (dims: {list(ds.dims)})")
    names = _default_variables(ds, dim) if variables is None else [str(v) for v in variables]
    for v in names:
        if v not in ds.data_vars:
            raise KeyError(f"no data variable {v!r} in dataset")
        if ds[v].dims != (dim,):
            raise ValueError(f"variable {v!r} has dims {ds[v].dims}; describe_dataset reduces "
                             f"1-D variables over {dim!r}: select or stack other dims first")
    percentiles = tuple(kw.get("percentiles", (5, 50, 95)))
    stats_names = statistic_names(percentiles)
    failed_mask = None
    if "failed" in ds.data_vars:
        failed_mask = np.asarray(ds["failed"].values, dtype=bool)

    data_vars = {}
    any_bad = np.zeros(ds.sizes[dim], dtype=bool)
    for v in names:
        vals = np.asarray(ds[v].values, dtype=float).copy()
        if failed_mask is not None:
            vals[failed_mask] = np.nan
        any_bad |= ~np.isfinite(vals)
        d = describe(vals, **kw)
        units = str(ds[v].attrs.get("units", ""))
        attrs = {"units": units,
                 "statistic_units": "; ".join(_unit_of_statistic(s, units)
                                              for s in stats_names),
                 "n": d["n"], "n_failed": d["n_failed"], "flag": d["flag"]}
        if "long_name" in ds[v].attrs:
            attrs["long_name"] = str(ds[v].attrs["long_name"])
        data_vars[v] = xr.DataArray(np.array([d[s] for s in stats_names], dtype=float),
                                    dims=("statistic",), attrs=attrs)
    n_failed = int(failed_mask.sum()) if failed_mask is not None else int(any_bad.sum())
    attrs = {"n_samples": int(ds.sizes[dim]), "n_failed": n_failed,
             "confidence": float(kw.get("confidence", 0.95)),
             "n_boot": int(kw.get("n_boot", 2000)), "seed": int(kw.get("seed", 0)),
             "boot_method": str(kw.get("boot_method", "bca")),
             "percentiles": [float(q) for q in percentiles], "dim": dim}
    return xr.Dataset(data_vars, coords={"statistic": stats_names}, attrs=attrs)


def statistic_units(stats_ds, variable: str) -> dict[str, str]:
    """Mapping statistic name -> unit for one variable of a :func:`describe_dataset` result."""
    da = stats_ds[variable]
    units = da.attrs.get("statistic_units")
    names = [str(s) for s in stats_ds["statistic"].values]
    if isinstance(units, str):
        units = units.split("; ")
    if units is None or len(units) != len(names):
        base = str(da.attrs.get("units", ""))
        units = [_unit_of_statistic(s, base) for s in names]
    return dict(zip(names, [str(u) for u in units]))


def _rows(stats_ds):
    """(variable, statistic, estimate, lo, hi, unit, n, n_failed) rows of a stats dataset."""
    names = [str(s) for s in stats_ds["statistic"].values]
    bases = [s for s in names if not s.endswith(("_lo", "_hi"))]
    for v in stats_ds.data_vars:
        da = stats_ds[v]
        vals = dict(zip(names, np.asarray(da.values, dtype=float)))
        units = statistic_units(stats_ds, str(v))
        for b in bases:
            yield (str(v), b, vals[b], vals.get(b + "_lo", math.nan),
                   vals.get(b + "_hi", math.nan), units[b],
                   int(da.attrs.get("n", -1)), int(da.attrs.get("n_failed", -1)))


def format_table(stats_ds) -> str:
    """Fixed-width text table of a :func:`describe_dataset` result, for a terminal.

    One block per variable, one line per statistic: estimate, confidence bounds, unit.
    Units are spelled as in the stores (``1`` for dimensionless, :mod:`slabtrack.base.units`).

    Parameters
    ----------
    stats_ds : xarray.Dataset
        Output of :func:`describe_dataset`.

    Returns
    -------
    str
    """
    conf = stats_ds.attrs.get("confidence", math.nan)
    level = f"{100 * conf:g}%" if np.isfinite(conf) else "CI"
    rows = list(_rows(stats_ds))
    wv = max([len("variable")] + [len(r[0]) for r in rows])
    ws = max([len("statistic")] + [len(r[1]) for r in rows])
    wu = max([len("unit")] + [len(r[5]) for r in rows])
    head = (f"{'variable':<{wv}}  {'statistic':<{ws}}  {'estimate':>12}  "
            f"{'lo ' + level:>12}  {'hi ' + level:>12}  {'unit':<{wu}}")
    lines = [head, "-" * len(head)]

    def num(x: float) -> str:
        return f"{x:>12.5g}" if not math.isnan(x) else f"{'nan':>12}"

    prev = None
    for v, s, est, lo, hi, unit, n, nf in rows:
        if v != prev and prev is not None:
            lines.append("")
        label = v if v != prev else ""
        if v != prev:
            info = f"n = {n}, failed = {nf}"
            flag = stats_ds[v].attrs.get("flag", "ok")
            if flag and flag != "ok":
                info += f", {flag}"
        shown = unit
        lines.append(f"{label:<{wv}}  {s:<{ws}}  {num(est)}  {num(lo)}  {num(hi)}  "
                     f"{shown:<{wu}}" + (f"  ({info})" if v != prev else ""))
        prev = v
    lines.append("")
    lines.append(f"samples: {stats_ds.attrs.get('n_samples', '?')}, failed: "
                 f"{stats_ds.attrs.get('n_failed', '?')}; intervals: mean t, sd chi-square, "
                 f"others bootstrap ({stats_ds.attrs.get('boot_method', '?')}, "
                 f"{stats_ds.attrs.get('n_boot', '?')} resamples, "
                 f"seed {stats_ds.attrs.get('seed', '?')})")
    return "\n".join(lines)


def to_csv(stats_ds, path) -> Path:
    """Write a :func:`describe_dataset` result as CSV, one row per (variable, statistic).

    Columns: ``variable, statistic, estimate, lo, hi, unit, n, n_failed``. Numbers are
    written with ``repr`` (round-trip exact); NaN as ``nan``, infinities as ``inf``.

    Parameters
    ----------
    stats_ds : xarray.Dataset
        Output of :func:`describe_dataset`.
    path : str or os.PathLike
        Destination file (parent directories are created).

    Returns
    -------
    pathlib.Path
        The path written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["variable", "statistic", "estimate", "lo", "hi", "unit", "n", "n_failed"])
        for v, s, est, lo, hi, unit, n, nf in _rows(stats_ds):
            w.writerow([v, s, repr(float(est)), repr(float(lo)), repr(float(hi)), unit, n, nf])
    return path
