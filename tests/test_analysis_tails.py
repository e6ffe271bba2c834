"""Maximum-likelihood tail fits against samples of known truncated distributions (NumPy)."""

import numpy as np
import pytest

from taichi_dem.analysis.forces import fit_exponential_tail
from taichi_dem.analysis.tails import (
    _exp_log_likelihood,
    beta_from_mean,
    compare_tails,
    fisher_interval,
    fit_exponential_mle,
    fit_stretched_mle,
)

A, B = 1.0, 4.0


def truncated_exponential(rng, beta, n, a=A, b=B):
    """Inverse-CDF samples of beta exp(-beta (f - a)) on [a, b]."""
    u = rng.random(n)
    return a - np.log1p(-u * -np.expm1(-beta * (b - a))) / beta


def truncated_stretched(rng, c, alpha, n, a=A, b=B):
    """Rejection samples of exp(-c f^alpha) on [a, b] (the density is largest at a)."""
    out = np.empty(0)
    while out.size < n:
        f = rng.uniform(a, b, 4 * n)
        keep = rng.random(f.size) < np.exp(-c * (f**alpha - a**alpha))
        out = np.concatenate([out, f[keep]])
    return out[:n]


@pytest.mark.parametrize("beta", [0.8, 1.2])
def test_mle_recovers_beta_within_two_percent(beta):
    f = truncated_exponential(np.random.default_rng(7), beta, 5000)
    fit = fit_exponential_mle(f, n_boot=200)
    assert fit.beta == pytest.approx(beta, rel=0.02)
    assert fit.n_samples == 5000
    assert fit.ci_low < fit.beta < fit.ci_high
    # the MLE is the likelihood's maximum
    for step in (-0.01, 0.01):
        assert _exp_log_likelihood(fit.beta + step, f, A, B) < fit.log_likelihood


def test_score_equation_is_solved_for_any_sign_of_beta():
    length = B - A
    for beta in (-2.0, -1e-6, 0.0, 1e-6, 0.5, 3.0):
        x = beta * length
        mean = length / 2 if beta == 0 else 1 / beta - length / np.expm1(x)
        assert float(beta_from_mean(mean, length)) == pytest.approx(beta, abs=1e-9)


def test_intervals_cover_the_truth_about_95_percent():
    """200 trials at N = 5000: the Fisher (Wald) interval; at N = 1000 with 200 resamples per
    trial, the percentile bootstrap (a cheaper check of the same property). Expected
    coverage 0.95; binomial sd over 200 trials 0.015."""
    rng = np.random.default_rng(11)
    beta = 0.8
    fisher, boot = 0, 0
    for k in range(200):
        f = truncated_exponential(rng, beta, 5000)
        lo, hi = fisher_interval(fit_exponential_mle(f, n_boot=0))
        fisher += lo <= beta <= hi
        fit = fit_exponential_mle(f[:1000], n_boot=200, seed=k)
        boot += fit.ci_low <= beta <= fit.ci_high
    assert 0.91 <= fisher / 200 <= 0.99
    assert 0.90 <= boot / 200 <= 0.99


def test_least_squares_on_histogram_counts_does_worse():
    """On the same samples (N = 5000 in range, 100 trials, beta = 1.2) the LS fit of log
    counts has a larger RMS error than the MLE (measured over 300 trials, rng 3: 0.031 against
    0.021; LS bias +0.007, MLE +0.000; at N = 1500, 0.065 against 0.037: docs_numbers.tails)."""
    rng = np.random.default_rng(3)
    beta = 1.2
    err_mle, err_ls = [], []
    for _ in range(100):
        f = truncated_exponential(rng, beta, 5000)
        err_mle.append(fit_exponential_mle(f, n_boot=0).beta - beta)
        err_ls.append(fit_exponential_tail(f, lo=A, hi=B).beta - beta)
    rms_mle, rms_ls = np.sqrt(np.mean(np.square(err_mle))), np.sqrt(np.mean(np.square(err_ls)))
    assert rms_ls > 1.2 * rms_mle


def test_bootstrap_is_reproducible_by_seed():
    f = truncated_exponential(np.random.default_rng(0), 1.0, 800)
    a, b = fit_exponential_mle(f, seed=5), fit_exponential_mle(f, seed=5)
    assert (a.ci_low, a.ci_high) == (b.ci_low, b.ci_high)
    assert fit_exponential_mle(f, seed=6).ci_low != a.ci_low


def test_stretched_mle_recovers_its_parameters():
    f = truncated_stretched(np.random.default_rng(2), c=0.5, alpha=1.8, n=5000)
    fit = fit_stretched_mle(f)
    assert fit.alpha == pytest.approx(1.8, abs=0.15)
    assert fit.c == pytest.approx(0.5, rel=0.2)


def test_likelihood_ratio_prefers_the_true_form():
    rng = np.random.default_rng(4)
    exp_data = truncated_exponential(rng, 0.8, 5000)
    verdict = compare_tails(exp_data, n_boot=0)
    assert verdict.preferred == "exponential" and verdict.p_value > 0.05
    assert verdict.stretched.alpha == pytest.approx(1.0, abs=0.3)  # alpha's sd ~ 0.1 here
    stretched = truncated_stretched(rng, c=0.5, alpha=1.8, n=5000)
    verdict = compare_tails(stretched, n_boot=0)
    assert verdict.preferred == "stretched" and verdict.p_value < 1e-6


def test_bad_input_says_what_is_wrong():
    with pytest.raises(ValueError, match="samples in"):
        fit_exponential_mle(np.array([0.1, 0.2, 5.0]))
    with pytest.raises(ValueError, match="hi > lo"):
        fit_exponential_mle(np.ones(100), lo=4.0, hi=1.0)
    with pytest.raises(ValueError, match="lo > 0"):
        fit_stretched_mle(np.ones(100), lo=0.0)
