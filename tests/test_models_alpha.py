"""alpha-model (taichi_dem.models.alpha_model): the invariants of every realisation.

Each check recomputes the balance of every site from the contact table (vectors and lever
arms), not from the solver's algebra. Tolerances: 1e-12 of the largest force (round-off of
sums over a few hundred rows is below 1e-14 here).
"""

import numpy as np
import pytest

from taichi_dem.core.errors import ConfigError
from taichi_dem.models import run_alpha_model
from taichi_dem.models.alpha_model import BOND, FLOOR_GRAIN, LATERAL, WALL_GRAIN, WALL_SIDE

TOL = 1e-12


def cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def site_balance(res):
    """(net force (S, 2), net torque (S,)) on the real sites, forces in grain weights,
    torques about the centres (diameter 1), weight included; and the contact table."""
    t = res.contacts()
    lat = res.lattice
    centre = lat.positions().reshape(-1, 2)
    force = np.zeros_like(centre)
    torque = np.zeros(len(centre))

    def lever(point, site):
        arm = point - centre[site]
        if res.period is not None:  # bonds across the periodic seam: nearest image
            arm[:, 0] -= res.period * np.round(arm[:, 0] / res.period)
        return arm

    np.add.at(force, t.a, t.force)
    np.add.at(torque, t.a, cross(lever(t.point, t.a), t.force))
    other = t.b >= 0
    np.add.at(force, t.b[other], -t.force[other])
    np.add.at(torque, t.b[other], cross(lever(t.point[other], t.b[other]), -t.force[other]))
    real = lat.mask.ravel()
    force[real, 1] -= 1.0  # unit weight
    return force[real], torque[real], t


def check_invariants(res):
    force, torque, t = site_balance(res)
    scale = np.abs(t.force).max()
    assert np.abs(force).max() <= TOL * scale, "force balance"
    assert np.abs(torque).max() <= TOL * scale, "torque balance"
    f_n = -np.sum(t.force * t.normal, axis=1)  # compressive normal part, >= 0
    f_t = np.abs(cross(t.normal, t.force))
    assert f_n.min() >= -TOL * scale, "no tension"
    assert np.all(f_t <= t.mu * f_n + TOL * scale), "Coulomb"
    assert np.all(f_t[(t.kind == LATERAL) | (t.kind == WALL_SIDE)] == 0.0)  # frictionless
    loads = res.support_loads()
    n = res.lattice.n_sites
    assert loads["floor"] + loads["walls"] == pytest.approx(n, rel=1e-12), "total weight"
    return loads


@pytest.mark.parametrize("sides", ["walls", "periodic"])
@pytest.mark.parametrize("mu", [0.0, 0.3, 1.0])
def test_every_site_balanced_compressive_and_within_coulomb(sides, mu):
    res = run_alpha_model(40, 30, mu=mu, sides=sides, seed=3)
    loads = check_invariants(res)
    if sides == "periodic":  # nothing but the floor carries the weight at depth D
        assert loads["walls"] == 0.0
        assert loads["floor"] == pytest.approx(res.lattice.n_sites, rel=1e-12)
        np.testing.assert_allclose(res.bottom_profile()[1].sum(), res.lattice.n_sites,
                                   rtol=1e-12)


def test_invariants_on_a_large_random_lattice():
    """300 x 300 with walls and mu = 0.3: 90,000 sites, loads up to ~10^3 grain weights."""
    res = run_alpha_model(300, 300, mu=0.3, mu_wall=0.5, sides="walls", seed=21)
    check_invariants(res)
    t = res.contacts()
    assert np.any(t.kind == WALL_GRAIN) and np.any(t.kind == FLOOR_GRAIN)
    f_t = np.abs(cross(t.normal, t.force))[t.kind == BOND]
    assert f_t.max() > 0.05 * np.abs(t.force).max()  # friction is really used


def test_frictionless_periodic_pile_is_the_exact_triangular_solution():
    """mu = 0, periodic: no tangential forces, no randomness left; by symmetry every lower
    contact of row d (0-based) carries N = (d + 1) / sqrt(3) and no same-row force."""
    a = run_alpha_model(16, 25, mu=0.0, sides="periodic", seed=1)
    b = run_alpha_model(16, 25, mu=0.0, sides="periodic", seed=2)
    expected = (np.arange(25)[:, None, None] + 1.0) / np.sqrt(3.0)
    np.testing.assert_allclose(a.normal, np.broadcast_to(expected, a.normal.shape),
                               rtol=1e-12)
    assert np.all(a.tangential == 0.0) and np.all(a.lateral[:, :16] == 0.0)
    np.testing.assert_array_equal(a.normal, b.normal)


def test_seeded_runs_repeat():
    a = run_alpha_model(30, 20, seed=8)
    b = run_alpha_model(30, 20, seed=8)
    c = run_alpha_model(30, 20, seed=9)
    for name in ("normal", "tangential", "lateral", "alpha"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.allclose(a.normal, c.normal)


def test_same_row_forces_are_rare_and_local():
    """Rule 4 picks the least lateral forces: at mu = 0.3 most same-row contacts are open and
    their total is a few per cent of the lower contacts' (measured 4 % at 60 x 45). Some are
    needed, though: without them those sites could not be balanced (rule 3 with h = 0)."""
    res = run_alpha_model(60, 45, mu=0.3, sides="walls", seed=7)
    H = res.lateral[np.isfinite(res.lateral)]
    assert 0.0 < np.mean(H > 0) < 0.3
    assert H.sum() < 0.1 * res.normal.sum()


def test_segments_and_profile():
    d = 0.016
    res = run_alpha_model(10, 8, seed=2)
    p0, p1, f = res.segments(grain_diameter=d)
    length = np.linalg.norm(p1 - p0, axis=1) / d
    assert np.all(np.isclose(length, 1.0) | np.isclose(length, 0.5))
    assert np.all(f > 0)
    x, fy = res.bottom_profile(grain_diameter=d)
    assert len(x) == res.lattice.row_size(7)
    assert fy.sum() == pytest.approx(res.support_loads()["floor"], rel=1e-12)
    f_inner, y_inner = res.forces()
    assert f_inner.size == np.sum(res.segments(include_supports=False)[2] > 0)


def test_bad_arguments_are_config_errors():
    with pytest.raises(ConfigError, match="mu"):
        run_alpha_model(10, 10, mu=2.0)
    with pytest.raises(ConfigError, match="sides"):
        run_alpha_model(10, 10, sides="open")
    with pytest.raises(ConfigError, match="alpha"):
        run_alpha_model(10, 10, alpha="beta")


def test_same_row_forces_are_the_least_solution():
    """Rule 4 against a plain sequential Bellman-Ford on random intervals (some excluding 0),
    walled and periodic rows: same H to 1e-9, all constraints met, H >= 0."""
    from taichi_dem.models.alpha_model import _least_lateral

    def reference(lo, hi, periodic):
        n = len(lo)
        m = n if periodic else n + 1
        H = np.zeros(m)
        for _ in range(4 * m):
            for k in range(n):
                right = (k + 1) % m
                H[k] = max(H[k], H[right] + lo[k])
                H[right] = max(H[right], H[k] - hi[k])
        return H

    rng = np.random.default_rng(0)
    for trial in range(100):
        n = int(rng.integers(3, 40))
        periodic = bool(trial % 2)
        centre = 5.0 * rng.normal(size=n) * (rng.random(n) < 0.3)
        half = 3.0 * rng.random(n)
        lo, hi = centre - half, centre + half
        if periodic:  # keep the ring solvable: sum lo <= 0 <= sum hi
            lo -= max(lo.sum(), 0.0) / n + 0.01
            hi -= min(hi.sum(), 0.0) / n - 0.01
        H = _least_lateral(lo, hi, periodic)
        np.testing.assert_allclose(H, reference(lo, hi, periodic), atol=1e-9)
        h = H - np.roll(H, -1) if periodic else H[:-1] - H[1:]
        assert H.min() >= 0.0
        assert np.all(h >= lo - 1e-9) and np.all(h <= hi + 1e-9)
