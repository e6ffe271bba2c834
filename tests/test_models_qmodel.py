"""q-model (taichi_dem.models.qmodel): analytic results of Coppersmith et al. (1996)."""

import time

import numpy as np
import pytest

from taichi_dem.core.errors import ConfigError
from taichi_dem.models import BrickLattice, mean_field_pdf, run_qmodel


def gamma_cdf(v, n):
    """CDF of the mean-field law N^N/(N-1)! v^(N-1) exp(-N v) (a Gamma(N, 1/N) law)."""
    x = n * np.asarray(v, dtype=float)
    term = np.ones_like(x)
    total = np.ones_like(x)
    for k in range(1, n):
        term = term * x / k
        total = total + term
    return 1.0 - np.exp(-x) * total


def ks_distance(samples, cdf):
    v = np.sort(samples)
    F = cdf(v)
    i = np.arange(1, v.size + 1)
    return max(np.max(i / v.size - F), np.max(F - (i - 1) / v.size))


def test_uniform_q_deep_row_follows_mean_field():
    """Uniform q, N = 2, periodic: v = w / <w> in row 600 follows P(v) = 4 v exp(-2 v).

    Bound 0.035 on the KS distance over 10^4 sites: the 99 % sampling bound is
    1.63 / sqrt(10^4) = 0.016, and the finite-depth bias is about 0.016 at D = 600 (it falls
    like D^-1/2: 0.025 at D = 200, 0.014 at D = 1000, measured with 2 x 10^4 sites); measured
    0.014-0.019 over three seeds. The N = 3 law is 0.073 from it and a plain exponential
    0.14, so the bound tells them apart (the sample is checked to be > 0.045 from both).
    """
    res = run_qmodel(10_000, 600, q="uniform", sides="periodic", seed=11)
    v = res.loads[-1] / res.loads[-1].mean()
    assert ks_distance(v, lambda x: gamma_cdf(x, 2)) < 0.035
    assert ks_distance(v, lambda x: gamma_cdf(x, 3)) > 0.045
    assert ks_distance(v, lambda x: gamma_cdf(x, 1)) > 0.045


def test_uniform_q_bond_forces_per_depth_follow_exp_minus_f():
    """The law compare's pdfs.png draws for the q-model per depth: a bond carries a uniform
    fraction q of a site load v ~ 4 v exp(-2 v), so f = q v has density 2 exp(-2 f), and
    f / <f> at one depth follows exp(-f), not the site-load law. Same lattice and bound as
    above (the 2 x 10^4 bonds below row 600, 0.035; measured 0.0097); the site-load law must
    be > 0.1 away (measured 0.13)."""
    res = run_qmodel(10_000, 600, q="uniform", sides="periodic", seed=11)
    f = np.concatenate([res.to_left[-1], res.to_right[-1]])
    f = f / f.mean()
    assert ks_distance(f, lambda x: gamma_cdf(x, 1)) < 0.035
    assert ks_distance(f, lambda x: gamma_cdf(x, 2)) > 0.1


@pytest.mark.parametrize("q", ["uniform", "singular", lambda rng, n: rng.beta(2.0, 5.0, n)])
def test_mean_load_at_depth_d_is_d(q):
    """Periodic sides lose nothing: the mean load of row d (1-based) is exactly d."""
    res = run_qmodel(64, 200, q=q, sides="periodic", seed=5)
    depth = np.arange(1, 201)
    np.testing.assert_allclose(res.loads.mean(axis=1), depth, rtol=1e-12)
    assert res.wall_load == 0.0


def test_singular_q_gives_the_4_3_power_law():
    """q in {0, 1}: loads are river-network areas, P(w) ~ w^(-4/3). Log-binned PDF of the
    loads of rows 1000..2000 of a 2000 x 2000 lattice, fitted over 10 <= w <= 1000 (above
    10 the lattice scale is gone; below 1000 the depth cut-off d^(3/2) >= 3 x 10^4 is far):
    slope -4/3 within 0.06 (measured -1.34)."""
    res = run_qmodel(2000, 2000, q="singular", sides="periodic", seed=4)
    w = res.loads[1000:].ravel()
    assert np.all(w == np.round(w))  # whole grains: every site passes all its load on
    edges = np.unique(np.round(np.geomspace(1, 1e5, 40)))
    counts, _ = np.histogram(w, bins=edges)
    centres = np.sqrt(edges[1:] * edges[:-1])
    density = counts / np.diff(edges) / w.size
    fit = (centres >= 10) & (centres <= 1000) & (counts > 0)
    slope = np.polyfit(np.log(centres[fit]), np.log(density[fit]), 1)[0]
    assert abs(slope + 4.0 / 3.0) < 0.06


def test_walls_keep_or_take_the_weight():
    """Smooth walls carry nothing (the floor takes every grain), rough walls take their part:
    floor + walls = number of grains, exactly."""
    smooth = run_qmodel(30, 40, sides="walls", wall="smooth", seed=2)
    rough = run_qmodel(30, 40, sides="walls", wall="rough", seed=2)
    n = smooth.lattice.n_sites
    assert n == 20 * 30 + 20 * 29
    assert smooth.wall_load == 0.0
    np.testing.assert_allclose(smooth.bottom_profile()[1].sum(), n, rtol=1e-12)
    assert rough.wall_load > 0.0
    np.testing.assert_allclose(rough.bottom_profile()[1].sum() + rough.wall_load, n,
                               rtol=1e-12)
    assert np.all(np.isnan(smooth.loads[1::2, -1]))  # odd rows have L - 1 sites


def test_segments_are_bonds_scaled_to_the_grain():
    """Site-site bonds are one diameter long, bonds to the floor half of one; forces are the
    transmitted loads, and each row passes on exactly what it carries."""
    d = 0.018
    res = run_qmodel(12, 9, sides="walls", seed=1)
    p0, p1, f = res.segments(grain_diameter=d)
    length = np.linalg.norm(p1 - p0, axis=1) / d
    assert np.all(np.isclose(length, 1.0) | np.isclose(length, 0.5))
    assert np.all(f > 0)
    np.testing.assert_allclose(f.sum(), np.nansum(res.loads), rtol=1e-12)
    inner = res.segments(grain_diameter=d, include_supports=False)
    assert np.allclose(np.linalg.norm(inner[1] - inner[0], axis=1) / d, 1.0)
    pos = res.lattice.positions(d)
    assert np.nanmin(pos[..., 0]) == pytest.approx(0.5 * d)  # touching the wall at x = 0
    assert np.nanmin(pos[..., 1]) == pytest.approx(0.5 * d)  # resting on the floor at y = 0


def test_mean_field_pdf_has_unit_mass_and_mean():
    v = np.linspace(0.0, 40.0, 400_001)
    for n in (2, 3, 5):
        p = mean_field_pdf(v, n)
        assert np.trapezoid(p, v) == pytest.approx(1.0, abs=1e-8)
        assert np.trapezoid(v * p, v) == pytest.approx(1.0, abs=1e-8)
    np.testing.assert_allclose(mean_field_pdf(v[:5], 2), 4 * v[:5] * np.exp(-2 * v[:5]))


def test_seeded_runs_repeat_and_big_lattice_is_fast():
    a = run_qmodel(50, 50, seed=9)
    b = run_qmodel(50, 50, seed=9)
    c = run_qmodel(50, 50, seed=10)
    np.testing.assert_array_equal(a.loads, b.loads)
    assert not np.array_equal(a.q, c.q)
    t0 = time.perf_counter()
    run_qmodel(1000, 1000, seed=1)
    assert time.perf_counter() - t0 < 5.0  # about 0.2 s here: the issue asks for "seconds"


def test_bad_arguments_are_config_errors():
    with pytest.raises(ConfigError, match="q distribution"):
        run_qmodel(10, 10, q="gaussian")
    with pytest.raises(ConfigError, match="in \\[0, 1\\]"):
        run_qmodel(10, 10, q=lambda rng, n: 2.0 * rng.random(n))
    with pytest.raises(ConfigError, match="sides"):
        run_qmodel(10, 10, sides="open")
    with pytest.raises(ConfigError, match="width >= 2"):
        BrickLattice(1, 5)
