"""Energy: restitution 1, no friction, no global damping conserves total energy."""

import numpy as np

from taichi_dem.engine.simulation import Simulation

from .helpers import disks, scene


def total_energy(sim, k_n, k_wall):
    s = sim.snapshot()
    ke = 0.5 * np.sum(s["mass"] * np.sum(s["vel"] ** 2, axis=1))
    pos, r = s["pos"], s["radius"]
    i, j = s["contact_i"], s["contact_j"]
    delta = r[i] + r[j] - np.linalg.norm(pos[j] - pos[i], axis=1)
    pe = 0.5 * k_n * np.sum(delta**2)
    w = s["box"][0]
    gaps = np.stack([pos[:, 0] - r, w - pos[:, 0] - r, pos[:, 1] - r], axis=1)
    pe += 0.5 * k_wall * np.sum(np.minimum(gaps, 0.0) ** 2)
    return ke + pe


def test_elastic_gas_conserves_energy(rt):
    rng = np.random.default_rng(7)
    cols, box = 14, 0.4
    g = (np.arange(cols) + 0.5) * box / cols
    pos = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    n = len(pos)
    vel = rng.normal(0, 1.0, (n, 2))
    cfg = scene(material={"zeta_n": 0.0, "zeta_t": 0.0, "mu": 0.0, "mu_wall": 0.0},
                run={"dt": 2e-6})
    sim = Simulation(cfg, rt, disks(pos, vel, radius=rng.uniform(0.007, 0.009, n),
                                    box=(box, 3 * box)))  # open top: room to fly
    e0 = total_energy(sim, cfg.material.k_n, cfg.material.k_wall)
    worst = 0.0
    for _ in range(20):
        sim.advance(2500)
        worst = max(worst, abs(total_energy(sim, cfg.material.k_n, cfg.material.k_wall) / e0 - 1))
    # 0.1 s at 1 m/s through a 10 mm mean gap: each disk collides ~10 times. Velocity Verlet
    # keeps energy within O((w dt)^2) of the start; at w dt ~ 0.18 the bound is 1e-3.
    assert worst < 1e-3
    assert np.abs(sim.state.omega.to_numpy()).max() == 0.0  # no friction: no spin
