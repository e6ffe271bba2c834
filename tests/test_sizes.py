"""Size distributions, random placement and the contact table's packing bound (NumPy only;
docs/MODEL.md, sections 1.1, 1.2 and 1.7).

The references are independent of taichi_dem.core.sizes: the normal CDF from math.erf, the
truncated lognormal's mean by numerical integration, overlaps and neighbour counts by brute
force over all pairs."""

import math

import numpy as np
import pytest

from taichi_dem import config
from taichi_dem.config import Numerics, Packing, from_dict, loads_toml, to_toml
from taichi_dem.core.errors import ConfigError
from taichi_dem.core.placement import random_sequential
from taichi_dem.core.sizes import draw_diameters, neighbour_bound, scene_bound
from taichi_dem.setup.scene import initial_disks, seeded

N_SAMPLE = 20_000
# Kolmogorov's distribution: P(sqrt(n) D_n > 1.95) = 0.001 for a correct sampler. The draws
# are seeded, so the statistic is one fixed number; a wrong sampler (a 2 % shift of the
# median, say) gives sqrt(n) D_n = 4.4 here.
KS_LIMIT = 1.95 / math.sqrt(N_SAMPLE)


def _phi(z):
    return 0.5 * (1.0 + math.erf(z / math.sqrt(2.0)))


def _lognormal_cdf(d, median, sigma, lo, hi):
    a, b = _phi(math.log(lo / median) / sigma), _phi(math.log(hi / median) / sigma)
    return np.array([(_phi(math.log(x / median) / sigma) - a) / (b - a) for x in d])


def _ks(sample, cdf):
    x = np.sort(sample)
    f = cdf(x)
    k = np.arange(1, len(x) + 1) / len(x)
    return float(max(np.max(k - f), np.max(f - (k - 1.0 / len(x)))))


def _brute_force_neighbours(pos, radius, gap):
    """Neighbours of each disk whose surface is within ``gap`` of its own (all pairs)."""
    dist = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    near = dist - radius[:, None] - radius[None, :] < gap
    np.fill_diagonal(near, False)
    return near.sum(axis=1)


def test_uniform_diameters_follow_the_requested_distribution():
    p = Packing(sizes="uniform", d_min=0.010, d_max=0.020)
    d = draw_diameters(p, N_SAMPLE, np.random.default_rng(1))
    assert d.min() >= 0.010 and d.max() <= 0.020
    assert _ks(d, lambda x: (x - 0.010) / 0.010) < KS_LIMIT
    # mean 0.015 m, standard error 0.01 / sqrt(12 n) = 2.0e-5 m: within 4 of them
    assert abs(d.mean() - 0.015) < 4 * 0.010 / math.sqrt(12 * N_SAMPLE)


def test_truncated_lognormal_follows_the_requested_distribution():
    median, sigma, lo, hi = 0.015, 0.25, 0.010, 0.030
    p = Packing(sizes="lognormal", d_median=median, sigma_ln=sigma, d_min=lo, d_max=hi)
    d = draw_diameters(p, N_SAMPLE, np.random.default_rng(2))
    assert d.min() >= lo and d.max() <= hi
    assert _ks(d, lambda x: _lognormal_cdf(x, median, sigma, lo, hi)) < KS_LIMIT
    # the mean: numerical integration of the truncated density
    x = np.linspace(lo, hi, 200_001)
    pdf = np.exp(-0.5 * (np.log(x / median) / sigma) ** 2) / x
    mean = np.trapezoid(x * pdf, x) / np.trapezoid(pdf, x)
    assert abs(d.mean() - mean) < 4 * d.std() / math.sqrt(N_SAMPLE)
    # a wrong median is caught: the same draws against a 2 % larger one
    assert _ks(d, lambda x: _lognormal_cdf(x, 1.02 * median, sigma, lo, hi)) > 2 * KS_LIMIT


def test_lognormal_default_cut_offs_are_three_sigma():
    p = Packing(sizes="lognormal", d_median=0.02, sigma_ln=0.1)
    lo, hi = p.diameter_range
    assert (lo, hi) == pytest.approx((0.02 * math.exp(-0.3), 0.02 * math.exp(0.3)))
    assert p.pitch == pytest.approx(1.1 * hi)


@pytest.mark.parametrize("n", [1, 7, 400, 3600, 3601])
def test_bidisperse_and_table_counts_are_exact(n):
    rng = np.random.default_rng(n)
    d = draw_diameters(Packing(large_fraction=0.37), n, rng)
    assert np.count_nonzero(d == 0.018) == round(0.37 * n)
    assert np.count_nonzero(d == 0.016) == n - round(0.37 * n)
    rows = [[0.010, 0.5], [0.015, 0.3], [0.020, 0.2]]
    d = draw_diameters(Packing(sizes="table", size_table=rows), n, rng)
    counts = [np.count_nonzero(d == di) for di, _ in rows]
    assert sum(counts) == n
    assert all(abs(c - f * n) < 1 for c, (_, f) in zip(counts, rows, strict=True))


def test_the_paper_lattice_draws_are_unchanged():
    """The bidisperse lattice makes the draws it made before the other distributions existed:
    one shuffle, then the speeds, then the directions, from one generator."""
    cfg = config.preset("paper").replace(packing={"n_columns": 10, "n_rows": 12},
                                         run={"seed": 7})
    rng = np.random.default_rng(7)
    diameters = np.full(120, 0.016)
    diameters[:30] = 0.018
    rng.shuffle(diameters)
    speed, angle = rng.uniform(0.0, 1.0, 120), rng.uniform(0.0, 2 * math.pi, 120)
    d = seeded(cfg)
    assert np.array_equal(d.radius, diameters / 2)
    assert np.array_equal(d.vel[:, 0], speed * np.cos(angle))
    assert np.array_equal(d.pos[:11, 0], (np.r_[np.arange(10), 0] + 0.5) * (1.1 * 0.018))


def test_random_placement_has_no_overlaps_and_stays_in_the_box():
    p = Packing(sizes="lognormal", sigma_ln=0.2, d_min=0.010, d_max=0.028)
    d = draw_diameters(p, 900, np.random.default_rng(3))
    height = 0.5
    width = np.sum(np.pi * d**2 / 4) / (0.5 * height)  # a packing fraction of 0.5: near
    # jamming (about 0.55), the placement has to search
    pos = random_sequential(d, width, height, np.random.default_rng(4))
    r = d / 2
    assert np.all(pos - r[:, None] >= 0) and np.all(pos[:, 0] + r <= width)
    assert np.all(pos[:, 1] + r <= height)
    dist = np.linalg.norm(pos[:, None] - pos[None], axis=2) + np.eye(len(d))
    assert np.all(dist >= r[:, None] + r[None, :])


def test_random_placement_is_seeded():
    cfg = config.preset("small").replace(packing={"sizes": "uniform", "d_min": 0.012,
                                                  "d_max": 0.018, "placement": "random"})
    a, b, c = seeded(cfg), seeded(cfg), seeded(cfg.replace(run={"seed": 1}))
    assert np.array_equal(a.pos, b.pos) and np.array_equal(a.vel, b.vel)
    assert not np.array_equal(a.pos, c.pos)
    assert a.box == pytest.approx((20 * 1.1 * 0.018, 1.5 * 20 * 1.1 * 0.018 + 1.0 / 9.81))
    assert np.all(a.pos[:, 1] + a.radius <= 20 * 1.1 * 0.018)  # in the lattice's rows


def test_an_overfull_random_placement_names_the_packing_fraction():
    # equal disks at pitch_factor 1.0: pi / 4 = 0.785, far above random jamming (0.547)
    cfg = config.preset("small").replace(packing={"sizes": "uniform", "d_min": 0.016,
                                                  "d_max": 0.016, "placement": "random",
                                                  "pitch_factor": 1.0})
    with pytest.raises(ConfigError, match=r"packing fraction asked for is 0\.785.*"
                                          r"pitch_factor"):
        initial_disks(cfg)
    with pytest.raises(ConfigError, match=r"0\.95.*more than any packing"):
        random_sequential(np.full(100, 0.1), 1.0, 100 * math.pi * 0.0025 / 0.95, None)


def test_neighbour_bound_numbers():
    """The bound for skin = 0.1 largest diameter and overlap ratio 0.1 (docs/MODEL.md 1.7)."""
    ratios = [1.0, 18 / 16, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0]
    got = [neighbour_bound(1.0, q, 0.2 * q, 0.1) for q in ratios]
    assert got == [7, 7, 9, 11, 15, 20, 26, 34]
    assert scene_bound(Packing(), Numerics()) == 7  # the paper's disks


def _zigzag(q, ratio=0.1):
    """Disks of radius 1 around one of radius q, alternately as close as the guard allows
    (overlap ratio x 1) and at the skin's edge, neighbours overlapping by ratio x 1: the
    arrangement that beats a ring at the skin's edge above a size ratio of about 4.5."""
    skin = 0.2 * q
    a, dd, s = q + (1 - ratio), q + 1 + 0.999 * skin, 2 - ratio
    theta = math.acos((a * a + dd * dd - (s + 1e-9) ** 2) / (2 * a * dd))
    k = 2 * int(math.pi / theta)
    ang = np.arange(k) * 2 * math.pi / k
    rad = np.where(np.arange(k) % 2 == 0, a + 1e-9, dd)
    pos = np.vstack([[0.0, 0.0], np.stack([rad * np.cos(ang), rad * np.sin(ang)], 1)])
    radius = np.r_[q, np.ones(k)]
    dist = np.linalg.norm(pos[:, None] - pos[None], axis=2) + 1e9 * np.eye(k + 1)
    overlap = radius[:, None] + radius[None, :] - dist
    assert np.all(overlap <= ratio * np.minimum(radius[:, None], radius[None, :]) + 1e-6)
    return _brute_force_neighbours(pos, radius, skin)[0]


@pytest.mark.parametrize("q, count", [(2.0, 10), (4.0, 18), (5.5, 28), (6.0, 34), (7.0, 46)])
def test_the_bound_holds_for_a_zigzag_ring(q, count):
    assert _zigzag(q) == count <= neighbour_bound(1.0, q, 0.2 * q, 0.1)
    ring_only = math.floor(math.pi / math.asin(0.9 / (1.2 * q + 1)))
    if q >= 5.5:  # where the ring term alone would be too small (6 and 7: the bound is tight)
        assert count > ring_only


PACKINGS = {
    "uniform": {"sizes": "uniform", "d_min": 0.010, "d_max": 0.020},
    "lognormal": {"sizes": "lognormal", "d_median": 0.015, "sigma_ln": 0.2, "d_min": 0.009,
                  "d_max": 0.027},
    "table": {"sizes": "table", "size_table": [[0.010, 0.6], [0.020, 0.1], [0.030, 0.3]]},
}


@pytest.mark.parametrize("name", list(PACKINGS))
def test_dense_random_packings_stay_within_the_bound(name):
    """Two dense packings of each distribution: drop and roll (a stable pile, ~0.8), squeezed
    so that the tightest pairs overlap by the guard's limit; and the neighbours of the
    largest disk filled in at random, smallest sizes first, at the guard's limits."""
    from taichi_dem.bench.piles import drop_and_roll

    p = Packing(**PACKINGS[name])
    lo, hi = (0.5 * d for d in p.diameter_range)
    skin, ratio = 0.1 * 2 * hi, 0.1
    bound = neighbour_bound(lo, hi, skin, ratio)
    rng = np.random.default_rng(5)
    radius = draw_diameters(p, 600, rng) / 2
    pos = drop_and_roll(radius, 0.3, rng) * (1.0 - ratio * lo / (lo + hi))
    most = _brute_force_neighbours(pos, radius, skin).max()
    assert 4 <= most <= bound
    crowd = _crowd_the_largest(hi, lo, hi, skin, ratio, rng)
    assert crowd <= bound


def _crowd_the_largest(r0, lo, hi, skin, ratio, rng, tries=6000):
    """Random insertion of neighbours (radius lo, or uniform in [lo, hi] one time in three)
    around a disk of radius r0, each overlapping the others by at most ratio x min radius."""
    pos, rad = np.zeros((0, 2)), np.zeros(0)
    for _ in range(tries):
        r = lo if rng.random() < 2 / 3 else rng.uniform(lo, hi)
        dist = rng.uniform(r0 + r - ratio * r, r0 + r + 0.999 * skin)
        ang = rng.uniform(0, 2 * math.pi)
        x = dist * np.array([math.cos(ang), math.sin(ang)])
        gap = np.linalg.norm(pos - x, axis=1) - (rad + r) + ratio * np.minimum(rad, r)
        if np.all(gap >= 0):
            pos, rad = np.vstack([pos, x]), np.r_[rad, r]
    return len(rad)


def test_the_config_refuses_too_few_contact_slots():
    wide = {"sizes": "uniform", "d_min": 0.005, "d_max": 0.025}
    with pytest.raises(ConfigError, match=r"numerics.contact_slots = 16.*ratio 5.*up to 26 "
                                          r"neighbours.*raise numerics.contact_slots to 26"):
        from_dict({"packing": wide})
    assert from_dict({"packing": wide, "numerics": {"contact_slots": 26}})


@pytest.mark.parametrize("packing, words", [
    ({"sizes": "lognormall"}, ["packing.sizes", "did you mean 'lognormal'"]),
    ({"sizes": 2}, ["packing.sizes = 2", "must be one of bidisperse, uniform"]),
    ({"sigma": 0.2}, ["unknown key 'sigma'", "did you mean 'sigma_ln'"]),
    ({"sizes": "table", "size_tabel": []}, ["unknown key 'size_tabel'", "'size_table'"]),
    ({"placement": "randon"}, ["packing.placement", "did you mean 'random'"]),
    ({"sizes": "uniform"}, ["packing.d_min = 0.0", "> 0 m", "[d_min, d_max]"]),
    ({"sizes": "uniform", "d_min": 0.02, "d_max": 0.01}, ["packing.d_min = 0.02", "<= "
                                                          "packing.d_max = 0.01"]),
    ({"sizes": "lognormal", "sigma_ln": 0.0}, ["packing.sigma_ln", "(0.0, 1.0]"]),
    ({"sizes": "lognormal", "d_min": 0.018}, ["packing.d_median = 0.017", "between"]),
    ({"sizes": "lognormal", "d_max": -1.0}, ["packing.d_max = -1.0", ">= 0 m"]),
    ({"sizes": "table"}, ["packing.size_table", "is empty"]),
    ({"sizes": "table", "size_table": [0.016, 1.0]}, ["size_table[0]", "pair"]),
    ({"sizes": "table", "size_table": [[0.016, 0.5], [0.018, 0.4]]}, ["sum to 0.9"]),
    ({"sizes": "table", "size_table": [[0.016, 0.5], [0.016, 0.5]]}, ["diameter twice"]),
    ({"sizes": "table", "size_table": [[-0.016, 1.0]]}, ["size_table[0][0] (diameter)"]),
    ({"sizes": "table", "size_table": [[0.016, "1"]]}, ["size_table[0][1]", "number"]),
    ({"sizes": "table", "size_table": "0.016"}, ["size_table", "list of"]),
    ({"d_min": 0.01}, ["packing.d_min", "key of sizes = 'uniform' or 'lognormal'",
                       "not of packing.sizes = 'bidisperse'"]),
    ({"sizes": "uniform", "d_min": 0.01, "d_max": 0.02, "d_small": 0.01},
     ["packing.d_small", "key of sizes = 'bidisperse'", "set sizes = 'bidisperse'"]),
    ({"sizes": "uniform", "d_min": 0.01, "d_max": 0.02, "sigma_ln": 0.2},
     ["packing.sigma_ln", "'lognormal'"]),
])
def test_bad_size_keys_name_key_and_range(packing, words):
    with pytest.raises(ConfigError) as err:
        from_dict({"packing": packing})
    for w in words:
        assert w in str(err.value)


def test_size_table_survives_toml():
    cfg = config.preset("small").replace(packing={
        "sizes": "table", "size_table": [[0.012, 0.5], [0.016, 0.25], [0.018, 0.25]],
        "placement": "random"})
    assert cfg.packing.size_table == ((0.012, 0.5), (0.016, 0.25), (0.018, 0.25))
    assert "size_table = [[0.012, 0.5], [0.016, 0.25], [0.018, 0.25]]" in to_toml(cfg)
    assert loads_toml(to_toml(cfg)) == cfg and hash(loads_toml(to_toml(cfg))) == hash(cfg)
    # an integer fraction is a float too
    one = loads_toml('[packing]\nsizes = "table"\nsize_table = [[0.016, 1]]\n')
    assert one.packing.size_table == ((0.016, 1.0),)
