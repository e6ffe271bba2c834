"""Stress of a real settled pile: the ``small`` scene with frictionless walls, run once.

The pile is the small preset's (400 disks, the same kernels as the other tests; mu_wall is a
run-time value, so no new kernel variant compiles) with material.mu_wall = 0: its side walls
can carry no weight, so the floor carries all of it and the width-averaged vertical stress
is exactly the weight above (docs/ANALYSIS.md, sections 2 and 5)."""

import math

import numpy as np
import pytest

from taichi_dem import config
from taichi_dem.analysis import janssen, stress


@pytest.fixture(scope="module")
def pile():
    import taichi as ti

    from taichi_dem.engine.backend import runtime
    from taichi_dem.engine.simulation import Simulation

    rt = runtime.init("cpu", "f64", threads=2)
    try:
        cfg = config.preset("small").replace(material={"mu_wall": 0.0})
        sim = Simulation(cfg, rt)
        assert sim.run(400_000, settle_ke=1e-14).settled
        # The settle test passes while the pile still creeps (the floor carries 99.8 % of
        # the weight); 20,000 steps more damp that to 1e-4 (measured: 3e-5).
        sim.advance(20_000)
        return sim.snapshot()
    finally:
        ti.reset()


def test_frictionless_walls_carry_no_weight(pile):
    share = janssen.wall_share(pile)
    assert abs(share.side_share) < 1e-3
    assert share.floor / share.weight == pytest.approx(1.0, abs=1e-3)


def test_love_weber_sum_is_the_branch_force_sum(pile):
    a = stress.disk_areas(pile)
    total = np.einsum("k,kab->ab", a, stress.love_weber(pile))
    ref = stress.love_weber_total(pile)
    np.testing.assert_allclose(total, ref, rtol=0, atol=1e-12 * np.abs(ref).max())


def test_stress_at_the_floor_is_the_floor_force_per_width(pile):
    d = stress.mean_diameter(pile)
    y = np.linspace(4 * d, 8 * d, 17)
    prof = stress.stress_profile(pile, y, width=1.0)
    slope, at_floor = np.polyfit(y, prof.sigma[:, 1, 1], 1)
    floor = janssen.wall_share(pile).floor / pile["box"][0]
    assert at_floor == pytest.approx(floor, rel=0.02)
    # ... and the slope is the weight density rho_b g of the bulk, within 5 %
    b = stress.bulk(pile)
    assert -slope == pytest.approx(b.rho_b * 9.81, rel=0.05)


def test_profile_is_the_weight_above(pile):
    """d sigma_yy / dy = -rho g exactly for the width average when no wall shears: the
    profile is the smeared weight above (floor's reaction smeared about y = 0 subtracted)."""
    d = stress.mean_diameter(pile)
    y = np.linspace(0.0, 12 * d, 25)
    prof = stress.stress_profile(pile, y, width=1.0)
    erf = np.vectorize(math.erf)
    cdf = 0.5 * (1 + erf((pile["pos"][None, :, 1] - y[:, None]) / (prof.width * math.sqrt(2))))
    floor = janssen.wall_share(pile).floor
    expected = (9.81 * cdf @ pile["mass"]
                - floor * 0.5 * (1 + erf(-y / (prof.width * math.sqrt(2))))) / pile["box"][0]
    np.testing.assert_allclose(prof.sigma[:, 1, 1], expected, rtol=0,
                               atol=1e-3 * floor / pile["box"][0])


def test_field_integral_and_divergence(pile):
    d = stress.mean_diameter(pile)
    box_w = float(pile["box"][0])
    top = float((pile["pos"][:, 1] + pile["radius"]).max())
    m = 6 * 0.5 * d
    f = stress.coarse_grained_stress(pile, 0.5, 0.5, extent=(-m, box_w + m, -m, top + m))
    total = stress.love_weber_total(pile)
    np.testing.assert_allclose(f.sigma.sum(axis=(0, 1)) * f.cell_area, total, rtol=0,
                               atol=1e-6 * np.abs(total).max())
    # In the bulk (3 d from the walls, the floor and the surface) div sigma = rho g
    xx, yy = np.meshgrid(f.x, f.y)
    b = stress.bulk(pile)
    inside = (xx > 3 * d) & (xx < box_w - 3 * d) & (yy > 3 * d) & (yy < b.y_top - 3 * d)
    rho_g = f.rho[inside] * 9.81
    residual = np.abs(f.div[inside, 1] + rho_g)
    assert residual.mean() < 1e-3 * rho_g.mean()
    assert np.abs(f.div[inside, 0]).mean() < 1e-3 * rho_g.mean()
