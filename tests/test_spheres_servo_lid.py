"""A servo lid on a 3D pile, and spheres placed at random (docs/MODEL.md, sections 3.9 and 9).

- The lid holds its target: frictional spheres (mu 0.3, a drag of 10 1/s) poured into a box
  whose walls are frictionless, a servo lid (wall = "top") coming down on them to push with
  a force F of twice the pile's weight W. After 0.75 s, averaged over 0.05 s, the lid pushes
  with F within 1 % (the controller's job: a proportional servo behind a pile that still
  creeps lags a little) and the floor carries W plus the lid's force within 1e-3 (Newton: the
  frictionless side walls take no vertical force; what the mean leaves is the spheres' mean
  d p_z / dt).
- Random sequential placement in 3D: the spheres overlap neither each other nor the walls,
  fill the lattice's box, and a box asked to hold more than random sequential addition of
  equal spheres can reach (0.384: Talbot, Schaaf & Tarjus 1991) is refused in one line that
  names the fraction.
"""

from __future__ import annotations

import numpy as np
import pytest

from taichi_dem import config
from taichi_dem.core.errors import ConfigError
from taichi_dem.core.placement import random_sequential
from taichi_dem.engine.simulation import Simulation
from taichi_dem.setup.scene import seeded

N_SIDE = 6
SAMPLES, SAMPLE_EVERY = 50, 200  # the walls' loads averaged over 50 x 200 steps (0.05 s)


def _spheres(**packing):
    return config.from_dict({"preset": "small", "numerics": {"contact_slots": 26},
                             "packing": {"dim": 3, "n_columns": N_SIDE, "n_rows": N_SIDE,
                                         **packing}})


def test_a_servo_lid_holds_its_force_and_the_floor_carries_weight_and_lid(rt):
    base = _spheres().replace(material={"mu_wall": 0.0, "gamma_t": 10.0},
                              numerics={"steps_per_call": 25, "mode": "serial"})
    weight = float(Simulation(base, rt).props.mass.to_numpy().sum()) * 9.81
    target = 2.0 * weight
    top = N_SIDE * base.packing.pitch + 0.01
    # ~36 columns of 6 contacts in series, ~6e7 N/m: the loop's time constant 1 / (K gain)
    # is 3 ms, 24 controller updates of 25 steps (an integral term with T_i = 20 ms rang:
    # the lid pushed 112 N for its 11.9)
    lid = {"wall": "top", "motion": "servo", "position": top, "target_force": target,
           "gain": 5e-6, "max_speed": 0.2}
    sim = Simulation(base.replace(walls=[lid]), rt)
    sim.advance(150_000)
    loads = np.zeros(3)
    for _ in range(SAMPLES):
        sim.advance(SAMPLE_EVERY)
        f = sim.servo.forces(sim.table)
        loads += np.array([f[3], f[2], np.abs(sim.servo.force_vectors(sim.table)[[0, 1, 4, 5], 2]
                                              ).sum()]) / SAMPLES
    lid_force, floor_force, sides = loads
    print(f"step {sim.step}: lid {lid_force:.6g} N (target "
          f"{target:.6g}), floor {floor_force:.6g} N, W + F = {weight + target:.6g} N "
          f"(floor / (W + lid) - 1 = {floor_force / (weight + lid_force) - 1:+.2e}), "
          f"sides' vertical {sides:.2e} N, "
          f"lid at z = {sim.wall('top').position:.5f} m (from {top:.5f})")
    assert sim.wall("top").position < N_SIDE * base.packing.pitch  # down onto the pile
    assert lid_force == pytest.approx(target, rel=0.01)
    assert floor_force == pytest.approx(weight + lid_force, rel=1e-3)


def test_a_3d_lid_is_servoed_or_stopped_not_driven(rt):
    cfg = _spheres().replace(walls=[{"wall": "top", "motion": "servo", "position": 0.2,
                                     "target_force": 1.0}])
    lid = Simulation(cfg, rt).wall("top")
    with pytest.raises(ConfigError, match="servoed or stopped"):
        lid.move((0.0, -0.1))
    lid.stop()
    assert lid.servo_target is None and np.all(lid.velocity == 0.0)


def test_spheres_placed_at_random_overlap_nothing_and_fill_the_box():
    cfg = _spheres(placement="random", pitch_factor=1.3, n_depth=5)
    d = seeded(cfg)
    n = N_SIDE * 5 * N_SIDE
    p = cfg.packing
    box = np.array([N_SIDE * p.pitch, 5 * p.pitch, N_SIDE * p.pitch])
    assert d.pos.shape == (n, 3) and np.allclose(d.box[:2], box[:2])
    r = d.radius
    assert np.all(d.pos - r[:, None] >= 0.0) and np.all(d.pos + r[:, None] <= box)
    gap = np.linalg.norm(d.pos[:, None] - d.pos[None], axis=-1) - (r[:, None] + r[None])
    np.fill_diagonal(gap, np.inf)
    assert gap.min() >= -1e-12
    # random, not the lattice: the centres are spread over the box, not on its pitches
    assert np.std(d.pos[:, 2] / p.pitch % 1.0) > 0.2
    assert seeded(cfg).pos.tolist() == d.pos.tolist()  # the seed fixes it


def test_a_box_too_full_for_random_spheres_is_refused_in_one_line():
    with pytest.raises(ConfigError) as err:
        random_sequential(np.full(200, 0.1), 0.5, 1.0, np.random.default_rng(0), depth=0.5)
    msg = str(err.value)
    assert "equal spheres jams near 0.384" in msg and "\n" not in msg, msg
