"""Tangential history: kept through rebinning, dropped when a contact opens."""

import numpy as np
import pytest

from taichi_dem.engine.simulation import Simulation

from .helpers import disks, scene

DT = 1e-5
V_T = 1e-3  # relative tangential speed, m/s


def spring_of(sim, i, j):
    """The spring of touching pair (i < j), or None (not listed, or listed but apart)."""
    t = sim.table
    for k in range(t.count[i]):
        if t.partner[i, k] == j and t.touching[i, k]:
            return t.xi[i, k].to_numpy()
    return None


def heavy_pair(rt):
    """Two touching disks so heavy that contact forces do not change their velocities:
    both cross many cells at 10 m/s while j slides past i at V_T."""
    # density 1e16: the spring's reaction changes v_t (and spins the disks) by < 1e-4.
    cfg = scene(material={"density": 1e16, "mu": 10.0, "zeta_t": 0.0},
                run={"dt": DT}, numerics={"check_every": 100})
    r = 0.008
    d = disks([[0.05, 0.5], [0.05 + 2 * r - 1e-4, 0.5]], [[10.0, 0.0], [10.0, V_T]],
              box=(1.5, 1.0))
    return Simulation(cfg, rt, d)


def test_spring_survives_rebinning(rt):
    sim = heavy_pair(rt)
    cells_before = sim.grid.particle_cell.to_numpy().copy()
    steps = 5000  # 0.5 m: the pair crosses ~20 cells
    sim.advance(steps)
    assert (sim.grid.particle_cell.to_numpy() != cells_before).all()
    xi = spring_of(sim, 0, 1)
    # xi grew by v_t dt each step (priming adds none); the tangent barely turns (2e-5 rad).
    assert xi[1] == pytest.approx(steps * V_T * DT, rel=1e-3)
    assert int(sim.table.n_builds[None]) > 100  # the table was rebuilt all along the way


def test_reopened_contact_starts_from_zero(rt):
    sim = heavy_pair(rt)
    sim.advance(2000)
    assert np.linalg.norm(spring_of(sim, 0, 1)) > 1e-6
    vel = sim.state.vel.to_numpy()
    vel[1, 0] += 1.0  # j moves away (2e-4 m in 20 steps; the overlap was 1e-4 m)...
    sim.state.vel.from_numpy(vel)
    sim.advance(20)
    assert spring_of(sim, 0, 1) is None
    vel[1, 0] -= 2.0  # ...and comes back
    sim.state.vel.from_numpy(vel)
    for _ in range(100):
        sim.advance(1)
        xi = spring_of(sim, 0, 1)
        if xi is not None:
            break
    assert xi is not None
    pos, v = sim.state.pos.to_numpy(), sim.state.vel.to_numpy()
    n = (pos[1] - pos[0]) / np.linalg.norm(pos[1] - pos[0])
    v_rel = v[1] - v[0]
    v_t = v_rel - v_rel.dot(n) * n  # the approach along a slightly tilted normal adds to V_T
    # One step's growth, |v_t| dt (about 2e-8 m), not the 2000 steps' 2e-5 m it had before.
    assert np.linalg.norm(xi) == pytest.approx(np.linalg.norm(v_t) * DT, rel=1e-2)
