"""Grid binning finds exactly the contacts an O(N^2) search finds."""

import numpy as np
import pytest

from taichi_dem.core.errors import SimulationError
from taichi_dem.engine.simulation import Simulation

from .helpers import disks, scene


def brute_force(pos, r, width):
    d = pos[None, :, :] - pos[:, None, :]
    dist = np.linalg.norm(d, axis=2)
    i, j = np.nonzero((dist < r[:, None] + r[None, :]) & np.triu(np.ones_like(dist, bool), 1))
    walls = set()
    for k, gap in enumerate((pos[:, 0] - r, width - pos[:, 0] - r, pos[:, 1] - r)):
        walls |= {(int(a), k) for a in np.flatnonzero(gap < 0)}
    return set(zip(i.tolist(), j.tolist(), strict=True)), walls


@pytest.mark.parametrize("kind", ["dense", "edges", "bidisperse"])
def test_grid_matches_brute_force(rt, kind):
    rng = np.random.default_rng({"dense": 1, "edges": 2, "bidisperse": 3}[kind])
    w, h = 0.3, 0.3
    if kind == "dense":  # jittered square net: almost every neighbour overlaps a little
        g = 0.009 + 0.0165 * np.arange(17)
        pos = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2) + rng.normal(0, 1e-3, (289, 2))
        r = np.full(len(pos), 0.008)
    elif kind == "edges":  # hugging the walls and the floor, in the corner cells
        n = 120
        side = rng.integers(0, 3, n)
        t = rng.uniform(0.01, 0.29, n)
        off = rng.uniform(0.005, 0.009, n)
        pos = np.where(side[:, None] == 0, np.stack([off, t], 1),
                       np.where(side[:, None] == 1, np.stack([w - off, t], 1),
                                np.stack([t, off], 1)))
        r = np.full(n, 0.008)
    else:
        n = 400
        pos = rng.uniform(0.01, 0.29, (n, 2))
        r = rng.choice([0.008, 0.009], n)
    d = disks(pos, radius=r, box=(w, h))
    cfg = scene(numerics={"contact_slots": 24})
    sim = Simulation(cfg, rt, d)  # primed (binned, forces evaluated), not stepped
    s = sim.snapshot()
    pairs, walls = brute_force(pos, r, w)
    assert len(pairs) > 20
    assert set(zip(s["contact_i"].tolist(), s["contact_j"].tolist(), strict=True)) == pairs
    assert set(zip(s["wall_contact_i"].tolist(), s["wall_id"].tolist(), strict=True)) == walls


def test_disk_leaving_domain_raises(rt):
    d = disks([[0.1, 0.25]], [[0.0, 5.0]], box=(0.2, 0.3))
    sim = Simulation(scene(), rt, d)
    with pytest.raises(SimulationError, match="left the gridded domain.*box_height"):
        sim.advance(20_000)


def test_contact_slot_overflow_raises(rt):
    g = 0.009 + 0.0158 * np.arange(10)  # pitch under a diameter: 4 contacts, 2 with j > i
    pos = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    with pytest.raises(SimulationError, match="numerics.contact_slots"):
        Simulation(scene(numerics={"contact_slots": 1}), rt, disks(pos, box=(0.2, 0.2)))


@pytest.mark.parametrize("mode", ["serial", "team", "parallel"])
def test_neighbour_table_never_misses_a_contact(rt, mode):
    """A hot, dense gas (disks cross their skin in a few steps): at every check the contacts
    found through the neighbour table are exactly the brute-force ones."""
    rng = np.random.default_rng(11)
    g = 0.01 + 0.017 * np.arange(16)
    pos = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    n = len(pos)
    vel = rng.normal(0, 3.0, (n, 2))
    r = rng.choice([0.008, 0.009], n) * 0.95
    cfg = scene(material={"zeta_n": 0.05}, run={"dt": 2e-6}, numerics={"mode": mode})
    sim = Simulation(cfg, rt, disks(pos, vel, radius=r, box=(0.3, 0.6)))
    for _ in range(30):
        sim.advance(37)
        s = sim.snapshot()
        pairs, walls = brute_force(s["pos"], s["radius"], 0.3)
        assert set(zip(s["contact_i"].tolist(), s["contact_j"].tolist(), strict=True)) == pairs
        assert set(zip(s["wall_contact_i"].tolist(), s["wall_id"].tolist(), strict=True)) == walls
    assert int(sim.table.n_builds[None]) > 20  # rebuilt every ~40 steps


def test_a_column_one_disk_wide_is_one_column_of_cells(rt):
    """A box narrower than one grid cell (largest diameter plus skin): one column of cells,
    every contact found (against brute force), and the column settles under gravity with the
    floor carrying the weight (no side wall touched: the box is 1.05 diameters wide)."""
    r, n = 0.008, 6
    width = 2.1 * r  # narrower than a cell, 2 r + skin: the grid used to refuse it
    pos = np.stack([np.full(n, width / 2), r + 2 * r * np.arange(n) * (1 - 1e-7)], 1)
    cfg = scene(run={"gravity": 9.81}, material={"gamma_t": 5.0})
    sim = Simulation(cfg, rt, disks(pos, radius=r, box=(width, 0.3)))
    assert sim.grid.nx == 1 and sim.grid.cell_w < 2 * r * (1 + cfg.numerics.skin)
    pairs, walls = brute_force(pos, np.full(n, r), width)
    s = sim.snapshot()
    assert set(zip(s["contact_i"].tolist(), s["contact_j"].tolist(), strict=True)) == pairs
    assert len(pairs) == n - 1
    sim.advance(20_000)
    s = sim.snapshot()
    weight = 9.81 * s["mass"].sum()
    assert set(s["wall_id"].tolist()) == {2}
    assert s["wall_force"][:, 1].sum() == pytest.approx(weight, rel=1e-3)
