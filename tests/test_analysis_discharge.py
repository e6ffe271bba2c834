"""Discharge analysis on synthetic tables (NumPy only): the steady flow rate and its window,
the clog test, and Beverloo fits that recover known C, k and exponent."""

import math

import numpy as np
import pytest

from taichi_dem.analysis import discharge

D_MEAN, RHO_2D, G = 0.0165, 10.8, 9.81


def _table(rate=0.5, start=0.1, n_disks=2400, disk_mass=2.8e-3, t_end=6.0, dt=0.005):
    """Mass out growing at ``rate`` kg/s after a start-up delay, counted in whole disks."""
    t = np.arange(0.0, t_end, dt)
    n = np.floor(rate * np.maximum(t - start, 0.0) / disk_mass)
    return t, n * disk_mass, n, n_disks


def test_flow_rate_of_a_steady_table_is_its_slope_within_one_disk():
    t, m, n, n0 = _table()
    r = discharge.flow_rate(t, m, n, n0)
    assert r.complete and r.rate == pytest.approx(0.5, rel=5e-3)
    assert r.err < 1e-2 * 0.5  # whole-disk steps only
    # the window runs from 5 % to 25 % of the disks out
    assert n[np.searchsorted(t, r.t0)] >= 0.05 * n0 > n[np.searchsorted(t, r.t0) - 1]
    assert r.disks == pytest.approx(0.20 * n0, abs=2)


def test_flow_rate_window_skips_the_transient_and_a_short_table_says_so():
    t, m, n, n0 = _table()
    m = m * np.minimum(1.0, (t + 1e-9) / 0.35)  # slow start: not steady before t = 0.35 s
    r = discharge.flow_rate(t, m, n, n0, window=(0.12, 0.30))
    assert r.t0 > 0.35 and r.rate == pytest.approx(0.5, rel=5e-3)
    short = discharge.flow_rate(t[:500], m[:500], n[:500], n0)
    assert not short.complete and short.t1 == pytest.approx(t[499])
    none = discharge.flow_rate(t[:10], m[:10], n[:10], n0)
    assert math.isnan(none.rate)


def test_clogged_means_no_disk_out_for_the_quiet_time():
    t = np.arange(0, 1.0, 0.005)
    n = np.minimum(np.floor(t * 100), 40)  # stops at t = 0.4 s
    assert discharge.clogged(t, n, 0.3) and not discharge.clogged(t[:120], n[:120], 0.3)
    assert not discharge.clogged(t[:50], n[:50], 0.3)  # too short to tell


def test_areal_density_of_spheres_is_phi_four_thirds_rho_r():
    r = np.full(10, 0.008)
    m = 4.0 / 3.0 * np.pi * 1180.0 * r**3
    assert discharge.areal_density(0.8, m, r) == pytest.approx(0.8 * 4 / 3 * 1180 * 0.008)


WIDTHS = np.array([4.0, 5.0, 6.0, 7.0, 8.0, 10.0]) * D_MEAN
C, K, N = 0.9, 1.4, 1.5


def _rates(c=C, k=K, n=N):
    return c * RHO_2D * math.sqrt(G) * (WIDTHS - k * D_MEAN) ** n


def test_beverloo_fit_recovers_exact_data():
    w = _rates()
    for exponent in (1.5, None):
        f = discharge.fit_beverloo(WIDTHS, w, 0.01 * w, D_MEAN, RHO_2D, G, exponent=exponent)
        assert (f.c, f.k, f.n) == pytest.approx((C, K, N), rel=1e-7)
        assert f.chi2_red < 1e-10
    f = discharge.fit_beverloo(WIDTHS, _rates(n=1.8), 0.01 * w, D_MEAN, RHO_2D, G, exponent=None)
    assert f.n == pytest.approx(1.8, rel=1e-7) and f.k == pytest.approx(K, rel=1e-6)


def test_beverloo_fit_with_noise_lies_within_its_errors():
    """2 % noise on 6 widths, 200 seeded draws: the estimates scatter about the truth by
    about their stated errors (pulls of mean < 0.3 and sd 0.6 - 1.4; the errors are scaled
    by max(1, chi2_red), so somewhat conservative), and the fixed-exponent C and k land
    within 12 % and 0.3 (C and k are correlated: a larger k needs a larger C)."""
    rng = np.random.default_rng(5)
    w = _rates()
    pulls = {"c": [], "k": [], "n": []}
    for _ in range(200):
        noisy = w * (1 + 0.02 * rng.standard_normal(w.size))
        f = discharge.fit_beverloo(WIDTHS, noisy, 0.02 * w, D_MEAN, RHO_2D, G)
        assert f.c == pytest.approx(C, rel=0.12) and f.k == pytest.approx(K, abs=0.3)
        pulls["c"].append((f.c - C) / f.c_err)
        pulls["k"].append((f.k - K) / f.k_err)
        g = discharge.fit_beverloo(WIDTHS, noisy, 0.02 * w, D_MEAN, RHO_2D, G, exponent=None)
        pulls["n"].append((g.n - N) / g.n_err)
    for key, p in pulls.items():
        assert abs(np.mean(p)) < 0.3 and 0.6 < np.std(p) < 1.4, (key, np.mean(p), np.std(p))


def test_beverloo_fit_refuses_too_few_or_bad_points():
    w = _rates()
    with pytest.raises(ValueError, match="more than 3 widths"):
        discharge.fit_beverloo(WIDTHS[:3], w[:3], 0.01 * w[:3], D_MEAN, RHO_2D, G, exponent=None)
    with pytest.raises(ValueError, match="positive rates"):
        discharge.fit_beverloo(WIDTHS, -w, 0.01 * w, D_MEAN, RHO_2D, G)
