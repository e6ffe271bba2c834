"""The estimators a referee asked for (issue 27): per-depth normalisation, the CSN f_min scan
and its p-value, the depth-stratified block bootstrap, the LR test corrected for correlation,
the layered fractal null and the fabric's isotropic noise floor. NumPy only, seeded; each on
synthetic data with a known answer, the correlated ones built like a pile (clusters of
correlated forces on a plane, a depth trend)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from taichi_dem.analysis.blocks import beta_block_interval, corrected_lr, make_blocks
from taichi_dem.analysis.fabric import fabric_of_normals, isotropic_quantile
from taichi_dem.analysis.forces import (
    normalise_by_bands,
    normalise_by_depth_profile,
    normalise_global,
)
from taichi_dem.analysis.fractal import box_counting, null_networks
from taichi_dem.analysis.network import strong_network
from taichi_dem.analysis.tails import fit_exponential_mle
from taichi_dem.analysis.tailscan import scan, scan_with_p_value

_PHI = np.vectorize(lambda z: 0.5 * math.erfc(-z / math.sqrt(2.0)))  # standard normal CDF


def truncated_exponential_quantile(u, beta, lo=1.0, hi=4.0):
    """Inverse CDF of the exponential of rate beta truncated to [lo, hi]."""
    return lo - np.log1p(-u * -np.expm1(-beta * (hi - lo))) / beta


def correlated_plane(rng, width=72, height=56, tile=4, rho=0.6):
    """(x, y, u) on a width x height grid of unit spacing: u uniform on (0, 1) at every point,
    correlated within tiles of tile x tile points (a Gaussian copula: z = rho z_tile +
    sqrt(1 - rho^2) e), independent between tiles. The 8-unit cells of the block bootstrap
    hold whole tiles, so the cells are independent, as the method assumes."""
    x, y = (a.ravel().astype(float) for a in np.meshgrid(np.arange(width), np.arange(height)))
    tiles = (y // tile) * (width // tile + 1) + x // tile
    shared = rng.standard_normal(int(tiles.max()) + 1)[tiles.astype(np.int64)]
    z = rho * shared + math.sqrt(1.0 - rho**2) * rng.standard_normal(x.size)
    return x, y, _PHI(z)


def test_bands_remove_a_depth_trend_whatever_the_width():
    # Forces exponential at every depth with a mean growing linearly with depth (a pile):
    # per band the normalised forces are close to Exp(1), so beta on [1, 4] is ~1 for bands
    # of 2, 4 and 8 (the within-band gradient leaves a bias < 1 % at 8 of ~60); the global
    # normalisation mixes scales: beta well below 1 (measured 0.89; bands: 1.001, 1.000,
    # 1.004). Tolerance 0.05: the
    # MLE's sampling error at ~9000 samples in range is 0.012 (4 sd).
    rng = np.random.default_rng(3)
    y = rng.uniform(0.0, 60.0, 40_000)
    f = (10.0 + 60.0 - y) * rng.exponential(1.0, y.size)
    betas = [fit_exponential_mle(normalise_by_bands(f, y, w), n_boot=0).beta for w in (2, 4, 8)]
    assert max(abs(b - 1.0) for b in betas) < 0.05, betas
    assert fit_exponential_mle(normalise_global(f), n_boot=0).beta < 0.9
    with pytest.raises(ValueError, match="band"):
        normalise_by_bands(f, y, 0.0)
    # the interpolated profile of band means as well (measured 1.007, 1.007, 1.006)
    betas = [fit_exponential_mle(normalise_by_depth_profile(f, y, w), n_boot=0).beta
             for w in (2, 4, 8)]
    assert max(abs(b - 1.0) for b in betas) < 0.05, betas


def test_profile_is_exact_for_a_piecewise_linear_mean():
    # Forces equal to a mean profile linear in y (no noise): band means at the bands' mean
    # heights lie on that line, so the interpolated profile is exact inside the outer band
    # centres and every normalised force there is 1 (to round-off).
    y = np.linspace(0.0, 40.0, 4001)
    f = 3.0 + 0.5 * y
    fn = normalise_by_depth_profile(f, y, 4.0)
    inner = (y > 2.0) & (y < 38.0)
    np.testing.assert_allclose(fn[inner], 1.0, rtol=1e-12)
    assert not np.allclose(normalise_by_bands(f, y, 4.0)[inner], 1.0, rtol=1e-3)


def test_csn_scan_recovers_fmin_and_beta():
    # A body uniform on [0, 1.5] below an exponential tail (beta 1.3) above f_min = 1.5, 40 %
    # of 5000 samples in the tail: the KS minimum lies at the kink. Tolerances: f_min within
    # 0.25 (about 4 grid steps of the 60-quantile candidate grid there); beta within 8 % (the
    # MLE's relative error at 2000 tail samples is 2.2 %: 3.5 sd). Measured: f_min 1.42,
    # beta 1.264.
    rng = np.random.default_rng(11)
    n, f_min, beta = 5000, 1.5, 1.3
    tail = rng.random(n) < 0.4
    f = np.where(tail, f_min + rng.exponential(1.0 / beta, n), rng.uniform(0.0, f_min, n))
    fit = scan(f)
    assert abs(fit.f_min - f_min) < 0.25, fit.f_min
    assert abs(fit.beta - beta) / beta < 0.08, fit.beta
    assert fit.curve_beta.shape == fit.curve_f_min.shape == fit.curve_ks.shape


def test_csn_p_value_is_uniform_on_exponential_tails_and_rejects_a_gaussian_tail():
    # Under the model the CSN p-value is uniform on [0, 1]: over 16 exponential data sets
    # (40 synthetic sets each) its mean must lie in [0.3, 0.7] (the mean of 16 uniforms has
    # sd 0.072: about 3 sd; measured 0.52); a half-Gaussian (log-PDF curved everywhere) must
    # give p < 0.05 (measured 0: no synthetic set fits worse).
    rng = np.random.default_rng(5)
    ps = [scan_with_p_value(rng.exponential(1.0, 600), n_boot=40, seed=k,
                            n_candidates=20).p_value for k in range(16)]
    assert 0.3 < float(np.mean(ps)) < 0.7, ps
    gauss = np.abs(rng.standard_normal(3000))
    assert scan_with_p_value(gauss, n_boot=40, seed=1, n_candidates=20).p_value < 0.05


def test_block_bootstrap_covers_on_correlated_forces_where_the_naive_one_does_not():
    # 120 correlated planes (4032 samples each, truncated exponential beta 1 on [1, 4]):
    # the 95 % block interval (8-unit cells, 63 cells) must cover beta = 1 in 87-99 % of
    # the trials (binomial sd 2.5 % at 120 trials; a block bootstrap of ~60 cells may
    # under-cover by a few %: measured 91.7 %, and 87.5 % drawing m_s cells per band instead
    # of m_s - 1); the naive contact bootstrap, blind to the
    # correlation (its interval is 2.4 times narrower here), must cover less than 85 %
    # (measured 55 %).
    rng = np.random.default_rng(7)
    block_hits = naive_hits = 0
    trials = 120
    for k in range(trials):
        x, y, u = correlated_plane(rng)
        f = truncated_exponential_quantile(u, 1.0)
        iv = beta_block_interval(f, x, y, cell=8.0, n_boot=200, seed=k)
        block_hits += iv.ci_low <= 1.0 <= iv.ci_high
        naive_hits += iv.naive_low <= 1.0 <= iv.naive_high
    assert 0.87 <= block_hits / trials <= 0.99, block_hits
    assert naive_hits / trials < 0.85, naive_hits


def test_corrected_lr_rejects_a_true_exponential_near_five_percent():
    # Correlated exponential planes of 48 x 40 (30 cells, design effect 2.6 +- 0.9): the
    # plain LR test (independent samples) rejects far above 5 % (measured 22.7 %), LR / deff
    # against F(1, cells - bands) near 5 % (measured 6.7 %). Tolerance for 150 trials:
    # 1-11 % (binomial sd 1.8 %: 3 sd); the plain test must reject more than 12 %.
    rng = np.random.default_rng(13)
    trials, plain, corrected = 150, 0, 0
    for _ in range(trials):
        x, y, u = correlated_plane(rng, width=48, height=40)
        f = truncated_exponential_quantile(u, 1.0)
        lr = corrected_lr(f, x, y, cell=8.0)
        plain += lr.comparison.p_value < 0.05
        corrected += lr.p_value < 0.05
    assert 0.01 <= corrected / trials <= 0.11, (corrected, plain)
    assert plain / trials > 0.12, plain


def test_corrected_lr_still_sees_a_stretched_tail():
    # Independent stretched-exponential samples (alpha 1.8, as in test_analysis_tails):
    # the design effect is ~1 and the corrected test rejects the exponential (p < 1e-4).
    rng = np.random.default_rng(2)
    grid = np.linspace(1.0, 4.0, 20001)
    cdf = np.cumsum(np.exp(-0.6 * grid**1.8))
    f = np.interp(rng.random(6000) * cdf[-1], cdf, grid)
    x, y = rng.uniform(0, 70, f.size), rng.uniform(0, 50, f.size)
    lr = corrected_lr(f, x, y, cell=8.0)
    assert 0.7 < lr.design_effect < 1.4 and lr.p_value < 1e-4, lr


def lattice_network(rng, nx=60, ny=40):
    """Horizontal and vertical unit bonds of an nx x ny square lattice, forces exponential
    with a mean growing with depth (steeply: the strong set sits in the lower part)."""
    x, y = (a.ravel().astype(float) for a in np.meshgrid(np.arange(nx), np.arange(ny)))
    p0 = np.concatenate([np.column_stack([x, y]), np.column_stack([x, y])])
    p1 = np.concatenate([np.column_stack([x + 1, y]), np.column_stack([x, y + 1])])
    depth = ny - 0.5 * (p0[:, 1] + p1[:, 1])
    f = np.exp(depth / 10.0) * rng.exponential(1.0, depth.size)
    return p0, p1, f


def test_layered_null_recovers_the_dimension_of_a_layered_network():
    # Forces drawn independently within each layer, their mean set by depth alone: the
    # network is itself a draw from the layered null (layers 2 units), so its D must lie
    # within 4 null sd (floor 0.01) of the null mean; the global shuffle puts strong bonds
    # everywhere and must lie further off (more than 0.03 above). Measured: real 1.719,
    # layered 1.739 +- 0.016, shuffled 1.815 +- 0.003.
    rng = np.random.default_rng(4)
    p0, p1, f = lattice_network(rng)
    s0, s1, _ = strong_network(p0, p1, f)
    real = box_counting(s0, s1, min_box=1.0, max_box=15.0).dimension
    dims = {"shuffled": [], "layered": [], "random": []}
    for kind, _, q0, q1 in null_networks(p0, p1, f, n_seeds=5, layer=2.0):
        dims[kind].append(box_counting(q0, q1, min_box=1.0, max_box=15.0).dimension)
    layered = np.array(dims["layered"])
    assert abs(real - layered.mean()) < max(4 * layered.std(ddof=1), 0.01), (real, layered)
    assert np.mean(dims["shuffled"]) - real > 0.03, (real, dims["shuffled"])


def test_isotropic_floor_matches_a_simulation_of_isotropic_contacts():
    # 4000 simulated sets of M isotropic normals: their anisotropy's 95th percentile against
    # the chi^2_2 (Rayleigh) formula, within 5 % (the Monte-Carlo sd of a 95th percentile
    # from 4000 draws is 1.2-1.6 %, measured over 5 repeats; their means were within 0.6 %
    # of the formula at M = 50 and 700).
    rng = np.random.default_rng(9)
    for m in (50, 700):
        theta = rng.uniform(0.0, np.pi, (4000, m))
        a = 2.0 * np.hypot(np.cos(2 * theta).mean(axis=1), np.sin(2 * theta).mean(axis=1))
        sim = float(np.quantile(a, 0.95))
        assert abs(isotropic_quantile(m) - sim) / sim < 0.05, (m, sim, isotropic_quantile(m))
    one = np.column_stack([np.cos(theta[0]), np.sin(theta[0])])
    assert fabric_of_normals(one).anisotropy == pytest.approx(a[0], rel=1e-9)


def test_blocks_keep_each_band_whole():
    x = np.array([0.0, 1.0, 9.0, 17.0, 0.5, 8.5])
    y = np.array([0.0, 0.0, 0.0, 0.0, 9.0, 9.0])
    b = make_blocks(x, y, cell=8.0)
    assert b.n_cells == 5 and list(b.band_of_cell) == [0, 0, 0, 1, 1]
    assert b.cell[0] == b.cell[1] != b.cell[2]
