"""A periodic 3D gas of spheres: conservation, Newton's third law for forces and torques, and the
neighbour table against brute force, in every mode.

The box is periodic in x and y (no side walls), closed by the floor and a lid in z, both
frictionless: so the momentum in x and y is conserved exactly (pair forces are equal and
opposite, and no wall pushes sideways), and, with an elastic frictionless law, so is the
energy, kinetic plus the springs' (1/2 k delta^2 of every touching pair and wall), to the
integrator's error. The spheres start on a jittered lattice that straddles both seams, with
random velocities of 2 m/s, dense enough (packing 0.3) that a few hundred collisions happen.

- Energy: frictionless, elastic: conserved within 1e-3 over 4000 steps (velocity Verlet's
  error is of order (omega dt)^2 ~ 4e-4 at the contact's peak; at the end most spheres are
  in free flight).
- Momentum in x, y: with friction on (mu = 0.5), to round-off (1e-12 of the sum of |m v|).
- Newton's third law: the total pair force is zero to round-off in x and y, and every
  sphere's torque is the sum over its contacts of R_i n x f recomputed in NumPy from the
  contact list (both spheres of a pair turn the same way: the torque on j is R_j n x f,
  as on i), in the serial, team and parallel modes.
- Neighbours: every pair closer than R_i + R_j by the minimum image, found by brute force
  over all N (N - 1) / 2 pairs, is a touching contact of the engine's table, and no other.
"""

from __future__ import annotations

import numpy as np
import pytest
import taichi as ti

from taichi_dem.engine.simulation import Simulation
from taichi_dem.setup.scene import disks_from_arrays

from .helpers import scene

R = 0.01
K = 1.0e5  # N/m: soft, so a few hundred steps resolve a contact
BOX = (0.3, 0.3, 0.2)
N_SIDE = (8, 8, 5)  # lattice cells per axis: 320 spheres, packing fraction ~ 0.30
SPEED = 2.0


def gas(seed: int = 1):
    rng = np.random.default_rng(seed)
    cells = np.stack(np.meshgrid(*[np.arange(k) for k in N_SIDE], indexing="ij"),
                     axis=-1).reshape(-1, 3)
    pitch = np.array(BOX) / np.array(N_SIDE)
    # jitter within each cell, kept clear of its neighbours; x and y shifted by a third of
    # a cell so that a row sits on each periodic seam (wrapped back into [0, W))
    jitter = rng.uniform(-1, 1, (len(cells), 3)) * (0.5 * pitch - 1.05 * R)
    pos = (cells + 0.5) * pitch + jitter
    pos[:, :2] = np.mod(pos[:, :2] + pitch[:2] / 2.0 + 0.45 * pitch[:2], BOX[:2])
    vel = rng.normal(size=pos.shape)
    vel *= SPEED / np.linalg.norm(vel, axis=1)[:, None]
    return disks_from_arrays(pos, R, BOX, vel=vel)


def gas_scene(mode: str, mu: float):
    return scene(material={"k_n": K, "k_wall": K, "k_t": 2.0 / 3.0 * K, "zeta_n": 0.0,
                           "zeta_t": 0.0, "mu": mu, "mu_wall": 0.0, "density": 2500.0},
                 packing={"dim": 3, "n_columns": 1, "n_rows": 1, "periodic_x": True,
                          "periodic_y": True},
                 numerics={"mode": mode, "contact_slots": 26},
                 run={"dt": 5e-6},
                 ).replace(walls=[{"wall": "top", "motion": "fixed", "position": BOX[2]}])


def energy(sim) -> float:
    """Kinetic energy plus the linear springs' 1/2 k delta^2 (pairs and walls), J."""
    snap = sim.snapshot()
    v, w, m = snap["vel"], snap["omega"], snap["mass"]
    ke = 0.5 * np.sum(m * np.sum(v * v, axis=1)) + 0.5 * np.sum(
        0.4 * m * R * R * np.sum(w * w, axis=1))
    pos = snap["pos"]
    d = pos[snap["contact_j"]] - pos[snap["contact_i"]]
    d[:, :2] -= np.round(d[:, :2] / BOX[:2]) * BOX[:2]
    delta = 2 * R - np.linalg.norm(d, axis=1)
    z = pos[snap["wall_contact_i"], 2]
    wall_delta = np.where(snap["wall_id"] == 2, R - z, z + R - BOX[2])
    return ke + 0.5 * K * (np.sum(delta[delta > 0] ** 2) + np.sum(wall_delta[wall_delta > 0]
                                                                  ** 2))


def brute_force_pairs(pos) -> set:
    d = pos[None, :, :] - pos[:, None, :]
    d[..., :2] -= np.round(d[..., :2] / BOX[:2]) * BOX[:2]
    dist = np.linalg.norm(d, axis=-1)
    i, j = np.nonzero(np.triu(dist < 2 * R, k=1))
    return set(zip(i.tolist(), j.tolist(), strict=True))


def test_elastic_gas_conserves_energy_and_momentum():
    from taichi_dem.engine.backend import runtime

    rt = runtime.init("cpu", "f64", threads=2)
    try:
        sim = Simulation(gas_scene("serial", mu=0.0), rt, gas())
        e0 = energy(sim)
        p0 = (sim.snapshot()["mass"][:, None] * sim.snapshot()["vel"]).sum(axis=0)
        sim.advance(4000)
        snap = sim.snapshot()
        e1 = energy(sim)
        p1 = (snap["mass"][:, None] * snap["vel"]).sum(axis=0)
        scale = np.sum(snap["mass"]) * SPEED
        builds = sim.n_builds
    finally:
        ti.reset()
    print(f"energy {e0:.6e} -> {e1:.6e} J ({e1 / e0 - 1:+.2e}); momentum x, y "
          f"{(p1 - p0)[:2] / scale}; {builds} table builds")
    assert abs(e1 / e0 - 1.0) < 1e-3
    assert np.all(np.abs((p1 - p0)[:2]) < 1e-12 * scale)
    assert builds > 10  # the spheres moved across cells: the table was rebuilt


@pytest.mark.parametrize("mode", ["serial", "team", "parallel"])
def test_newton_and_neighbours_in_every_mode(mode):
    from taichi_dem.engine.backend import runtime

    rt = runtime.init("cpu", "f64", threads=2)
    try:
        sim = Simulation(gas_scene(mode, mu=0.5), rt, gas(seed=2))
        assert sim.mode == mode
        snap0 = sim.snapshot()
        p0 = (snap0["mass"][:, None] * snap0["vel"]).sum(axis=0)
        checked = 0
        for _ in range(20):
            sim.advance(100)
            snap = sim.snapshot()
            force = sim.by_id(sim.state.force.to_numpy())
            torque = sim.by_id(sim.state.torque.to_numpy())
            pos = snap["pos"]
            listed = set(zip(snap["contact_i"].tolist(), snap["contact_j"].tolist(),
                             strict=True))
            assert listed == brute_force_pairs(pos), f"{mode}: the table missed a pair"
            # Newton: the walls are frictionless, so x and y hold the pair forces only
            scale = np.abs(force).sum() + 1e-30
            assert np.all(np.abs(force[:, :2].sum(axis=0)) < 1e-12 * scale)
            # torques from the contact list: R n x f on both spheres of each pair
            i, j, f = snap["contact_i"], snap["contact_j"], snap["contact_force"]
            d = pos[j] - pos[i]
            d[:, :2] -= np.round(d[:, :2] / BOX[:2]) * BOX[:2]
            tau = R * np.cross(d / np.linalg.norm(d, axis=1)[:, None], f)
            want = np.zeros_like(torque)
            np.add.at(want, i, tau)
            np.add.at(want, j, tau)
            assert np.allclose(torque, want, rtol=1e-9, atol=1e-12 * np.abs(want).max())
            checked += len(listed)
        p1 = (snap["mass"][:, None] * snap["vel"]).sum(axis=0)
        scale = np.sum(snap["mass"]) * SPEED
    finally:
        ti.reset()
    print(f"{mode}: {checked} contacts checked; momentum x, y {(p1 - p0)[:2] / scale}")
    assert checked > 50
    assert np.all(np.abs((p1 - p0)[:2]) < 1e-12 * scale)
