"""Physics switches: what is switched off is absent from the results."""

import numpy as np

from taichi_dem import config
from taichi_dem.engine.simulation import Simulation

from .helpers import fresh_runtime


def small(n=8, **model):
    return config.preset("small").replace(packing={"n_columns": n, "n_rows": n},
                                          model=model, run={"steps": 40_000})


def test_friction_off_gives_no_tangential_force_and_no_spin(rt):
    cfg = small(friction=False)
    sim = Simulation(cfg, rt)
    sim.advance(100_000)  # 0.5 s: landed and packed
    s = sim.snapshot()
    assert len(s["contact_i"]) > 50
    pos, i, j = s["pos"], s["contact_i"], s["contact_j"]
    n = (pos[j] - pos[i]) / np.linalg.norm(pos[j] - pos[i], axis=1)[:, None]
    f = s["contact_force"]
    tangential = f - np.sum(f * n, axis=1)[:, None] * n
    assert np.abs(tangential).max() <= 1e-12 * np.abs(f).max()  # round-off of the projection
    walls = s["wall_force"]
    side = s["wall_id"] < 2
    assert np.all(walls[side, 1] == 0.0) and np.all(walls[~side, 0] == 0.0)
    assert np.all(s["omega"] == 0.0) and np.all(sim.state.torque.to_numpy() == 0.0)


def test_rotation_off_keeps_friction_but_never_spins(rt):
    sim = Simulation(small(rotation=False), rt)
    sim.advance(40_000)
    s = sim.snapshot()
    assert np.all(s["omega"] == 0.0)
    pos, i, j = s["pos"], s["contact_i"], s["contact_j"]
    n = (pos[j] - pos[i]) / np.linalg.norm(pos[j] - pos[i], axis=1)[:, None]
    f = s["contact_force"]
    assert np.abs(f - np.sum(f * n, axis=1)[:, None] * n).max() > 1e-6  # friction acts


def test_switched_runs_are_reproducible_with_a_seed(rt):
    cfg = small(global_damping=False, tangential_damping=False).replace(run={"seed": 5})
    a = Simulation(cfg, rt)
    a.advance(10_000)
    first = a.snapshot()["pos"]
    b = Simulation(cfg, fresh_runtime())  # loads the kernels a compiled
    b.advance(10_000)
    np.testing.assert_array_equal(first, b.snapshot()["pos"])


def test_frictionless_preset_compiles_friction_out():
    cfg = config.preset("frictionless")
    assert cfg.material.mu == 0.0 and not cfg.model.friction and not cfg.model.rotation
    assert cfg.packing == config.preset("paper").packing
