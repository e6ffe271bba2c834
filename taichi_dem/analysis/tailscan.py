"""A chosen cut-off for the exponential tail: the Clauset-Shalizi-Newman (2009) scan.

Clauset, Shalizi & Newman, "Power-law distributions in empirical data", SIAM Review 51, 661
(2009), section 3.3 and 4.1, applied to the exponential tail P(f) ~ exp(-beta (f - f_min))
for f >= f_min (their "exponential" alternative, here the model itself):

* for each candidate f_min the MLE of the untruncated exponential above it is
  beta = 1 / (mean(f | f >= f_min) - f_min), and the Kolmogorov-Smirnov distance D between
  the empirical CDF of those samples and 1 - exp(-beta (f - f_min)) measures the fit;
* f_min is the candidate with the smallest D (CSN's KS-minimising choice); the curve
  beta(f_min) over all candidates shows how much the exponent hangs on the cut-off;
* the goodness-of-fit p-value is CSN's semi-parametric bootstrap: each synthetic set has the
  observed size n; each sample comes, with probability n_tail / n, from the fitted
  exponential above f_min, otherwise uniformly from the observed samples below f_min; the
  whole scan (f_min chosen again) is repeated on it, and p is the fraction of synthetic sets
  whose best D is at least the observed one. CSN rule: p <= 0.1 rules the exponential out.

The candidates are a grid of sample quantiles (not every distinct value, as CSN do: with
thousands of forces the KS curve is smooth on that scale, and the scan is repeated in every
bootstrap set). NumPy in, NumPy out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

N_CANDIDATES = 60  # quantile grid of f_min candidates
MAX_QUANTILE = 0.95  # the highest candidate leaves at least 5 % of the samples in the tail
MIN_TAIL = 50  # candidates with fewer tail samples are skipped (beta and D too noisy)


@dataclass(frozen=True)
class TailScan:
    """f_min candidates with beta, KS distance D and tail size n of each; the chosen one.

    f_min, beta, ks, n_tail: the KS-minimising candidate; curve_*: (K,) arrays over all
    candidates (the beta(f_min) curve); p_value: CSN's goodness of fit (NaN when not
    bootstrapped), from n_boot synthetic sets; n: all finite samples.
    """

    f_min: float
    beta: float
    ks: float
    n_tail: int
    n: int
    curve_f_min: np.ndarray
    curve_beta: np.ndarray
    curve_ks: np.ndarray
    curve_n: np.ndarray
    p_value: float = float("nan")
    n_boot: int = 0


def candidates(f_sorted: np.ndarray, n_candidates: int = N_CANDIDATES,
               min_tail: int = MIN_TAIL) -> np.ndarray:
    """Indices k into the sorted samples: f_min = f_sorted[k], a quantile grid from the
    smallest positive sample to MAX_QUANTILE, keeping at least ``min_tail`` samples above."""
    n = f_sorted.size
    start = int(np.searchsorted(f_sorted, 0.0, side="right"))  # f_min > 0
    stop = min(int(MAX_QUANTILE * n), n - min_tail)
    if stop <= start:
        return np.zeros(0, dtype=np.int64)
    return np.unique(np.linspace(start, stop, n_candidates).astype(np.int64))


def _scan_sorted(f_sorted: np.ndarray, ks_idx: np.ndarray):
    """(beta, D, n_tail) for each candidate start index (the samples sorted ascending)."""
    n = f_sorted.size
    suffix = np.cumsum(f_sorted[::-1])[::-1]  # sum of f_sorted[k:]
    beta = np.empty(ks_idx.size)
    ks = np.empty(ks_idx.size)
    for j, k in enumerate(ks_idx):
        tail = f_sorted[k:]
        m = tail.size
        excess = suffix[k] / m - f_sorted[k]
        b = 1.0 / excess if excess > 0 else np.inf
        model = -np.expm1(-b * (tail - f_sorted[k]))
        upper = np.arange(1, m + 1) / m  # the empirical CDF just after each sample
        ks[j] = max(np.max(upper - model), np.max(model - (upper - 1.0 / m)))
        beta[j] = b
    return beta, ks, n - ks_idx


def scan(f, n_candidates: int = N_CANDIDATES, min_tail: int = MIN_TAIL) -> TailScan:
    """The KS-minimising f_min of the samples ``f`` and the beta(f_min) curve (no p-value).

    Raises ValueError with fewer than 2 * ``min_tail`` finite samples."""
    f = np.asarray(f, dtype=float).ravel()
    f = np.sort(f[np.isfinite(f)])
    if f.size < 2 * min_tail:
        raise ValueError(f"the f_min scan needs >= {2 * min_tail} samples; got {f.size}: "
                         f"use more contacts or a smaller min_tail")
    idx = candidates(f, n_candidates, min_tail)
    if idx.size == 0:
        raise ValueError(f"no f_min candidate keeps {min_tail} samples above it")
    beta, ks, n_tail = _scan_sorted(f, idx)
    best = int(np.argmin(ks))
    return TailScan(f_min=float(f[idx[best]]), beta=float(beta[best]), ks=float(ks[best]),
                    n_tail=int(n_tail[best]), n=int(f.size), curve_f_min=f[idx],
                    curve_beta=beta, curve_ks=ks, curve_n=n_tail)


def synthetic(f_sorted: np.ndarray, fit: TailScan, rng: np.random.Generator) -> np.ndarray:
    """One of CSN's semi-parametric synthetic sets of size fit.n (see the module docstring)."""
    n = fit.n
    n_tail = int(rng.binomial(n, fit.n_tail / n))
    body = f_sorted[f_sorted < fit.f_min]
    tail = fit.f_min + rng.exponential(1.0 / fit.beta, n_tail)
    if body.size == 0:
        return np.concatenate([tail, fit.f_min + rng.exponential(1.0 / fit.beta, n - n_tail)])
    return np.concatenate([tail, body[rng.integers(0, body.size, n - n_tail)]])


def scan_with_p_value(f, n_boot: int = 200, seed: int = 0,
                      n_candidates: int = N_CANDIDATES, min_tail: int = MIN_TAIL) -> TailScan:
    """:func:`scan` and CSN's bootstrap p-value over ``n_boot`` synthetic sets (seeded).

    The p-value's own Monte-Carlo error is sqrt(p (1 - p) / n_boot) (0.035 at p = 0.5 with
    200 sets): enough to tell p <= 0.1 from p ~ 0.5."""
    fit = scan(f, n_candidates, min_tail)
    if n_boot <= 0:
        return fit
    f = np.asarray(f, dtype=float).ravel()
    f = np.sort(f[np.isfinite(f)])
    rng = np.random.default_rng(seed)
    worse = 0
    for _ in range(n_boot):
        g = np.sort(synthetic(f, fit, rng))
        idx = candidates(g, n_candidates, min_tail)
        worse += int(idx.size == 0 or np.min(_scan_sorted(g, idx)[1]) >= fit.ks)
    return TailScan(**{**fit.__dict__, "p_value": worse / n_boot, "n_boot": int(n_boot)})
