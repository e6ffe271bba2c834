"""Force-PDF tails by maximum likelihood, with confidence intervals and a model test.

The paper's Fig. 9b result (docs/MODEL.md, 7.3) is an exponential tail P(f) ~ exp(-beta f)
for f = |F| / <|F|> above the mean. A least-squares line through log histogram counts
(:func:`taichi_dem.analysis.forces.fit_exponential_tail`) depends on the binning, drops
empty bins and has no error bar. Here the forces inside the fit range [a, b] are treated as
samples of the density truncated to that range, and fitted by maximum likelihood:

* exponential: p(f) = beta exp(-beta (f - a)) / (1 - exp(-beta (b - a))) on [a, b]. The MLE
  depends on the samples only through their mean: the score equation is
  mean(f) - a = 1/beta - L / (exp(beta L) - 1), L = b - a, whose right side falls
  monotonically from L (beta -> -inf) through L/2 (beta = 0) to 0, so bisection always
  finds the root. Error bars: the percentile bootstrap (seeded) and the Fisher interval.
* stretched exponential: p(f) ~ exp(-c f^alpha) on [a, b], normalised numerically
  (Gauss-Legendre). For each alpha the best c solves a monotone 1-D score equation (bisection),
  and alpha maximises that profile likelihood (golden section on a bounded interval).
* likelihood ratio: alpha = 1 is the exponential, so 2 (log L_stretched - log L_exp) is
  chi^2 with one degree of freedom under the exponential (Wilks).

NumPy in, NumPy out; no SciPy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

DEFAULT_RANGE = (1.0, 4.0)  # in units of the mean force, as the paper's Fig. 9b fit
_BETA_BRACKET = 200.0  # |beta L| beyond this: all samples sit at one end of the range
_BISECT_ITERATIONS = 80  # halves the bracket to ~1e-22 of its width
_GL_NODES = 96  # Gauss-Legendre nodes on [a, b]: exact to ~1e-15 for these smooth integrands
_ALPHA_RANGE = (0.2, 4.0)  # stretched-exponent search interval
_C_BRACKET = 400.0  # |c| search bound of the stretched form (c b^alpha beyond it is empty)


@dataclass(frozen=True)
class ExponentialMLE:
    """Truncated-exponential tail fit on [lo, hi].

    beta: MLE of the decay rate; ci_low, ci_high: percentile-bootstrap interval at
    ``confidence`` (NaN when no bootstrap was asked for); fisher_se: 1 / sqrt(n I(beta)), the
    asymptotic standard error; n_samples: samples inside [lo, hi]; log_likelihood at beta.
    """

    beta: float
    ci_low: float
    ci_high: float
    confidence: float
    fisher_se: float
    n_samples: int
    log_likelihood: float
    lo: float
    hi: float


@dataclass(frozen=True)
class StretchedMLE:
    """p(f) ~ exp(-c f^alpha) truncated to [lo, hi], maximum likelihood (c, alpha)."""

    c: float
    alpha: float
    n_samples: int
    log_likelihood: float
    lo: float
    hi: float


@dataclass(frozen=True)
class TailComparison:
    """Exponential against stretched exponential on the same samples.

    statistic: 2 (log L_stretched - log L_exponential) >= 0; p_value: chi^2 (1 dof) tail
    probability of it; preferred: "stretched" if p_value < level, else "exponential" (the
    simpler model is kept unless the data reject it).
    """

    exponential: ExponentialMLE
    stretched: StretchedMLE
    statistic: float
    p_value: float
    level: float
    preferred: str


def in_range(f_norm: np.ndarray, lo: float = DEFAULT_RANGE[0],
             hi: float = DEFAULT_RANGE[1]) -> np.ndarray:
    """The finite samples inside [lo, hi], 1-D; ValueError for an empty or reversed range."""
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise ValueError(f"tail range needs finite hi > lo; got lo={lo}, hi={hi}")
    f = np.asarray(f_norm, dtype=float).ravel()
    return f[np.isfinite(f) & (f >= lo) & (f <= hi)]


def _mean_offset(beta: np.ndarray, length: float) -> np.ndarray:
    """E[f - a] of the exponential truncated to [a, a + length], vectorised over beta."""
    beta = np.asarray(beta, dtype=float)
    x = beta * length
    small = np.abs(x) < 1e-4
    safe = np.where(small, 1.0, x)
    exact = length * (1.0 / safe - 1.0 / np.expm1(safe))
    series = length * (0.5 - x / 12.0)  # Taylor expansion at beta = 0
    return np.where(small, series, exact)


def _variance(beta: float, length: float) -> float:
    """Var[f] of the truncated exponential (the Fisher information per sample)."""
    x = beta * length
    if abs(x) < 1e-4:
        return length**2 * (1.0 / 12.0 - x**2 / 720.0)
    # 1/beta^2 - L^2 e^x / (e^x - 1)^2, written with e^-|x| to stay finite for large |x|
    e = math.exp(-abs(x))
    return 1.0 / beta**2 - length**2 * e / (1.0 - e) ** 2


def beta_from_mean(mean_offset: np.ndarray, length: float) -> np.ndarray:
    """Solve _mean_offset(beta) = mean_offset for beta (vectorised bisection).

    ``mean_offset`` = mean(f) - a, in (0, length). Values at or beyond the ends (all samples
    at one end) give +-_BETA_BRACKET / length: the likelihood has no interior maximum there.
    """
    m = np.asarray(mean_offset, dtype=float)
    lo = np.full(m.shape, -_BETA_BRACKET / length)
    hi = np.full(m.shape, _BETA_BRACKET / length)
    for _ in range(_BISECT_ITERATIONS):
        mid = 0.5 * (lo + hi)
        too_small_beta = _mean_offset(mid, length) > m  # mean falls as beta grows
        lo = np.where(too_small_beta, mid, lo)
        hi = np.where(too_small_beta, hi, mid)
    return 0.5 * (lo + hi)


def _exp_log_likelihood(beta: float, f: np.ndarray, lo: float, hi: float) -> float:
    length = hi - lo
    x = beta * length
    if abs(x) < 1e-12:
        log_norm = -math.log(length)
    elif x > 0:
        log_norm = math.log(beta) - math.log(-math.expm1(-x))
    else:  # beta < 0: density grows towards hi
        # p = |beta| e^{-beta (f - a)} / (e^{|beta| L} - 1), and -x = |beta| L
        log_norm = math.log(-beta) - math.log(math.expm1(-x))
    return float(f.size * log_norm - beta * np.sum(f - lo))


def fit_exponential_mle(
    f_norm: np.ndarray,
    lo: float = DEFAULT_RANGE[0],
    hi: float = DEFAULT_RANGE[1],
    n_boot: int = 1000,
    confidence: float = 0.95,
    seed: int = 0,
    min_samples: int = 10,
) -> ExponentialMLE:
    """MLE of beta for the samples of ``f_norm`` inside [lo, hi] (see the module docstring).

    ``n_boot`` resamples (with replacement, of the in-range samples, ``seed``-ed) give the
    percentile interval at ``confidence``; ``n_boot=0`` skips it (NaN bounds). The number of
    samples in range is taken as given (conditional on it), as in a fit of the tail shape.
    Raises ValueError with fewer than ``min_samples`` samples in range.
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1); got {confidence}")
    f = in_range(f_norm, lo, hi)
    if f.size < min_samples:
        raise ValueError(
            f"tail MLE needs >= {min_samples} samples in [{lo}, {hi}]; got {f.size} of "
            f"{np.size(f_norm)}: use more contacts or a wider range")
    length = hi - lo
    beta = float(beta_from_mean(f.mean() - lo, length))
    var = _variance(beta, length)
    se = 1.0 / math.sqrt(f.size * var) if var > 0 else float("nan")
    ci_low = ci_high = float("nan")
    if n_boot > 0:
        rng = np.random.default_rng(seed)
        # The MLE is a function of the sample mean alone: resample means, then invert once.
        means = np.empty(n_boot)
        chunk = max(1, 2_000_000 // f.size)  # bounded memory for the index draws
        for start in range(0, n_boot, chunk):
            idx = rng.integers(0, f.size, size=(min(chunk, n_boot - start), f.size))
            means[start:start + idx.shape[0]] = f[idx].mean(axis=1) - lo
        boot = beta_from_mean(means, length)
        tail = 0.5 * (1.0 - confidence)
        ci_low, ci_high = (float(v) for v in np.quantile(boot, [tail, 1.0 - tail]))
    return ExponentialMLE(
        beta=beta, ci_low=ci_low, ci_high=ci_high, confidence=confidence, fisher_se=se,
        n_samples=int(f.size), log_likelihood=_exp_log_likelihood(beta, f, lo, hi),
        lo=float(lo), hi=float(hi))


def fisher_interval(fit: ExponentialMLE, z: float = 1.959964) -> tuple[float, float]:
    """beta -+ z * fisher_se: the asymptotic (Wald) interval, 95 % for the default z."""
    return fit.beta - z * fit.fisher_se, fit.beta + z * fit.fisher_se


def _gauss_legendre(lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(_GL_NODES)
    half = 0.5 * (hi - lo)
    return lo + half * (x + 1.0), half * w


def _stretched_profile(alpha: float, f: np.ndarray, nodes, weights) -> tuple[float, float]:
    """(best c, log-likelihood) at fixed alpha: the c with E_c[f^alpha] = mean(f^alpha).

    E_c[u] falls monotonically in c (its derivative is -Var_c[u]), so a Newton step kept
    inside a shrinking bisection bracket converges in a handful of iterations.
    """
    u, un = f**alpha, nodes**alpha
    target = u.mean()
    shift = un.min()  # exp(-c (u - shift)) keeps the integrand's largest value near 1

    def moments(c):
        e = -c * (un - shift)
        top = e.max()
        w = weights * np.exp(e - top)
        z = w.sum()
        mean = float(np.dot(w, un) / z)
        var = float(np.dot(w, (un - mean) ** 2) / z)
        return math.log(z) + top - c * shift, mean, var  # log of the integral of exp(-c u)

    lo_c, hi_c = -_C_BRACKET / un.max(), _C_BRACKET / un.max()
    c = 0.0
    tol = 1e-13 * (un.max() - un.min())
    for _ in range(_BISECT_ITERATIONS):
        _, mean, var = moments(c)
        if abs(mean - target) <= tol:
            break
        if mean > target:  # c too small
            lo_c = c
        else:
            hi_c = c
        step = c + (mean - target) / var if var > 0 else lo_c - 1.0
        c = step if lo_c < step < hi_c else 0.5 * (lo_c + hi_c)
    log_z = moments(c)[0]
    return c, float(-c * u.sum() - f.size * log_z)


def fit_stretched_mle(
    f_norm: np.ndarray, lo: float = DEFAULT_RANGE[0], hi: float = DEFAULT_RANGE[1],
    min_samples: int = 10,
) -> StretchedMLE:
    """MLE of (c, alpha) for p(f) ~ exp(-c f^alpha) truncated to [lo, hi] (lo > 0).

    alpha is searched in _ALPHA_RANGE: a coarse grid, then golden section around its best
    point (the profile likelihood is smooth and, on tail data, single-peaked).
    """
    if not lo > 0:
        raise ValueError(f"the stretched form needs lo > 0 (f^alpha); got lo={lo}")
    f = in_range(f_norm, lo, hi)
    if f.size < min_samples:
        raise ValueError(f"tail MLE needs >= {min_samples} samples in [{lo}, {hi}]; "
                         f"got {f.size}")
    nodes, weights = _gauss_legendre(lo, hi)

    def neg(alpha):
        return -_stretched_profile(alpha, f, nodes, weights)[1]

    grid = np.linspace(*_ALPHA_RANGE, 20)
    values = [neg(a) for a in grid]
    k = int(np.argmin(values))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    x1, x2 = b - ratio * (b - a), a + ratio * (b - a)
    f1, f2 = neg(x1), neg(x2)
    for _ in range(50):  # bracket shrinks by 0.618^50 ~ 1e-10
        if f1 < f2:
            b, x2, f2 = x2, x1, f1
            x1 = b - ratio * (b - a)
            f1 = neg(x1)
        else:
            a, x1, f1 = x1, x2, f2
            x2 = a + ratio * (b - a)
            f2 = neg(x2)
    alpha = 0.5 * (a + b)
    c, ll = _stretched_profile(alpha, f, nodes, weights)
    return StretchedMLE(c=float(c), alpha=float(alpha), n_samples=int(f.size),
                        log_likelihood=ll, lo=float(lo), hi=float(hi))


def chi2_1dof_sf(x: float) -> float:
    """P(chi^2_1 > x) = erfc(sqrt(x / 2))."""
    return 1.0 if x <= 0 else math.erfc(math.sqrt(0.5 * x))


def compare_tails(
    f_norm: np.ndarray, lo: float = DEFAULT_RANGE[0], hi: float = DEFAULT_RANGE[1],
    level: float = 0.05, n_boot: int = 1000, seed: int = 0,
) -> TailComparison:
    """Both fits on the samples in [lo, hi] and the likelihood-ratio verdict at ``level``."""
    exp_fit = fit_exponential_mle(f_norm, lo, hi, n_boot=n_boot, seed=seed)
    st_fit = fit_stretched_mle(f_norm, lo, hi)
    # the profile search includes alpha = 1 only approximately: never report a negative LR
    stat = max(0.0, 2.0 * (st_fit.log_likelihood - exp_fit.log_likelihood))
    p = chi2_1dof_sf(stat)
    return TailComparison(exponential=exp_fit, stretched=st_fit, statistic=float(stat),
                          p_value=float(p), level=float(level),
                          preferred="stretched" if p < level else "exponential")
