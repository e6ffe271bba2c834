"""Parked slots: disks poured in fall and land; parked disks touch nothing."""

import numpy as np
import pytest

from taichi_dem.core.errors import ConfigError
from taichi_dem.core.walls import WALL_BOTTOM
from taichi_dem.engine.simulation import Simulation

from .helpers import disks, scene


def test_pour_and_park(rt):
    r = 0.008
    cfg = scene(run={"gravity": 9.81})
    sim = Simulation(cfg, rt, disks([[0.05, r]], box=(0.2, 0.3)), spare=3)
    assert sim.snapshot()["pos"].shape == (1, 2)
    slots = sim.free_slots()
    assert len(slots) == 3
    sim.activate(slots[:2], [[0.05, 0.1], [0.12, 0.1]])
    sim.advance(200_000)  # 1 s: both fall 0.1 m (0.14 s), bounce (e ~ 0.57) and rest
    s = sim.snapshot()
    assert s["pos"].shape == (3, 2)
    # Disk 1 fell straight onto disk 0 (same x, nothing to tip it) and stays balanced on top;
    # disk 2 landed on the floor. At rest every contact carries the weight above it, so the
    # heights are set by the static overlaps m g / k (~2.5e-9 m): checked to 1e-11 m, well
    # under one overlap, so a disk that bounced away, sank, rolled off or was never poured in
    # fails.
    m, g, mat = s["mass"][0], 9.81, cfg.material
    np.testing.assert_allclose(s["mass"], m)
    np.testing.assert_allclose(s["pos"][0], [0.05, r - 2 * m * g / mat.k_wall], rtol=0, atol=1e-11)
    np.testing.assert_allclose(s["pos"][1], [0.05, 3 * r - 2 * m * g / mat.k_wall
                                             - m * g / mat.k_n], rtol=0, atol=1e-11)
    np.testing.assert_allclose(s["pos"][2], [0.12, r - m * g / mat.k_wall], rtol=0, atol=1e-11)
    assert np.abs(s["vel"]).max() < 1e-9
    assert list(zip(s["contact_i"], s["contact_j"], strict=True)) == [(0, 1)]
    np.testing.assert_allclose(s["contact_force"], [[0.0, -m * g]], rtol=1e-9, atol=1e-12)
    floor = dict(zip(s["wall_contact_i"], s["wall_force"][:, 1], strict=True))
    assert sorted(floor) == [0, 2] and set(s["wall_id"]) == {WALL_BOTTOM}
    assert floor[0] == pytest.approx(2 * m * g, rel=1e-9)  # carries disk 1 too
    assert floor[2] == pytest.approx(m * g, rel=1e-9)
    sim.park([0])
    sim.advance(10)
    s = sim.snapshot()
    assert s["pos"].shape == (2, 2)
    assert set(s["contact_i"]) | set(s["contact_j"]) <= {0, 1}
    with pytest.raises(ConfigError, match="radius must lie in"):
        sim.activate(sim.free_slots()[:1], [[0.1, 0.2]], radius=[0.02])


def test_a_held_disk_stays_put_and_carries_what_lands_on_it(rt):
    """Simulation.hold: a disk held in mid-air does not fall (nor turn, nor move by a bit)
    when another lands on it; the one on top rests at the static overlap m g / k_n."""
    r = 0.008
    cfg = scene(run={"gravity": 9.81})
    sim = Simulation(cfg, rt, disks([[0.05, 0.1], [0.05, 0.15]], radius=r, box=(0.2, 0.3)))
    with pytest.raises(ValueError, match="indices"):
        sim.hold([2])
    sim.hold([0])
    start = sim.snapshot()["pos"][0].copy()
    sim.advance(100_000)  # 0.5 s: disk 1 falls 0.034 m, bounces and rests on disk 0
    s = sim.snapshot()
    m, g = s["mass"][1], 9.81
    np.testing.assert_array_equal(s["pos"][0], start)
    assert s["vel"][0].tolist() == [0.0, 0.0] and s["omega"][0] == 0.0
    np.testing.assert_allclose(s["pos"][1], [0.05, 0.1 + 2 * r - m * g / cfg.material.k_n],
                               rtol=0, atol=1e-11)
    np.testing.assert_allclose(s["contact_force"], [[0.0, -m * g]], rtol=1e-9, atol=1e-12)
    # the hold lives in the disks' properties, which checkpoints save with the state
    assert sim.fields()["props.inv_mass"].to_numpy()[0] == 0.0


def test_the_orifice_edges_are_corners_continuous_with_the_floor(rt):
    """Walls.edge_contact over a gap (docs/MODEL.md 3.5): the nearer edge is a point; its overlap
    is R - |corner - x| along the line to it, and equals the plane's where the centre crosses
    the edge (no jump in force for a disk that leaves the gap sideways)."""
    import taichi as ti

    from taichi_dem.engine.walls.fields import Walls

    walls = Walls((0.4, 0.3), ti.f64, ti.f64, edges=True)
    walls.origin.from_numpy(walls.home_origins())
    walls.set_gap(WALL_BOTTOM, 0.1, 0.2)
    r = 0.01
    pts = np.array([[0.105, 0.004], [0.195, -0.002], [0.15, 0.004], [0.1, 0.004],
                    [0.0999999, 0.004], [0.106, 0.009]])
    n_pts = len(pts)
    xs = ti.Vector.field(2, ti.f64, shape=n_pts)
    out = ti.Vector.field(3, ti.f64, shape=n_pts)
    xs.from_numpy(pts)

    @ti.kernel
    def probe():
        for k in range(n_pts):
            n, delta = walls.contact(WALL_BOTTOM, xs[k], r)  # the plane; -1 over the gap
            if delta < 0:
                n, delta = walls.edge_contact(WALL_BOTTOM, xs[k], r)
            out[k] = ti.Vector([n[0], n[1], delta])

    probe()
    got = out.to_numpy()
    for k, corner in ((0, (0.1, 0.0)), (1, (0.2, 0.0))):
        d = np.array(corner) - pts[k]
        np.testing.assert_allclose(got[k, :2], d / np.linalg.norm(d), rtol=0, atol=1e-12)
        assert got[k, 2] == pytest.approx(r - np.linalg.norm(d), abs=1e-15)
    assert got[2, 2] < 0  # mid-gap: no edge within reach
    # across the edge: corner (just inside) and plane (just outside) give the same overlap
    assert got[3, 2] == pytest.approx(r - 0.004, abs=1e-12)
    assert got[4, 2] == pytest.approx(r - 0.004, abs=1e-12)
    np.testing.assert_allclose(got[4, :2], [0.0, -1.0])
    assert got[5, 2] < 0  # over the gap, the corner out of reach, though the plane is not
