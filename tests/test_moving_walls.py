"""Moving and servo walls ([[walls]]; docs/MODEL.md, section 3.9).

- A moving wall's contacts see its velocity: a disk meeting the left wall while the wall
  moves at u rebounds, in the wall's frame, as from a fixed wall at the same relative speed
  (the moving-wall analogue of the restitution test): v_after = u - e (v_before - u) with the
  e measured on a fixed wall (the linear law's e does not depend on the speed), within 1e-3
  of v_before. (The plane must be where it belongs at every force evaluation: a lag of one
  step, u dt, changed e by 4 % at the paper's dt, 10 steps a contact.) Its plane moves by u t
  exactly.
- A servo wall holds its target: a block of disks between the fixed left wall and a servo
  right wall, no gravity: once steady, the servo wall's force is within 1 % of its target,
  and the left wall carries the same force (nothing else pushes along x).
- A servo floor asked to carry less than the pile's weight sinks without end: the run stops
  with a message that names the wall and the target.
"""

import numpy as np
import pytest

from taichi_dem.core.errors import ConfigError, SimulationError
from taichi_dem.core.walls import WALL_BOTTOM, WALL_LEFT, WALL_RIGHT
from taichi_dem.engine.simulation import Simulation

from .helpers import disks, scene

R = 0.008


def _bounce(rt, u: float, v: float) -> tuple[float, float]:
    """A disk 0.2 mm from the left wall (at x = 0, moving at u), moving at -v towards it.
    Returns (disk velocity after, wall x at the end - start - u t)."""
    walls = [{"wall": "left", "motion": "velocity", "velocity": [u, 0.0]}] if u else []
    dt, gap = 5e-7, 2e-4  # 100 steps a contact: e no longer depends on its first step's phase
    cfg = scene(material={"mu_wall": 0.0}, packing={"box_width": 0.3}, run={"dt": dt})
    cfg = cfg.replace(walls=walls)
    sim = Simulation(cfg, rt, disks([[R + gap, 0.1]], [[-v, 0.0]], radius=R, box=(0.3, 0.3)))
    x0 = float(sim.walls.origin[WALL_LEFT][0])
    sim.advance(int(2 * gap / (v + u) / dt) + 400)
    moved = float(sim.walls.origin[WALL_LEFT][0]) - x0 - u * sim.time
    return float(sim.state.vel.to_numpy()[0, 0]), moved


@pytest.mark.parametrize("u", [0.2, -0.1])
def test_moving_wall_rebounds_as_a_fixed_wall_in_its_frame(rt, u):
    v = 0.5
    v_fixed, _ = _bounce(rt, 0.0, v + u)  # the same approach speed on a fixed wall
    e = v_fixed / (v + u)
    v_after, moved = _bounce(rt, u, v)
    want = u + e * (v + u)
    print("u", u, "e", e, "v_after", v_after, "want", want)
    assert v_after == pytest.approx(want, abs=1e-3 * v)
    assert abs(moved) < 1e-12


def test_servo_wall_holds_its_target_force(rt):
    target = 20.0
    pitch = 2.0 * R * (1 + 1e-6)  # touching: the servo closes a gap of 1e-5 m
    col, row = np.meshgrid(np.arange(6), np.arange(4))
    pos = np.stack([(col.ravel() + 0.5) * pitch, (row.ravel() + 0.5) * pitch], axis=1)
    # 6 contacts in series, ~2e6 N/m: the loop's time constant 1 / (K gain) = 0.025 s is
    # 20 controller updates (one per 250-step call)
    walls = [{"wall": "right", "motion": "servo", "target_force": target, "gain": 2e-5,
              "max_speed": 0.01}]
    cfg = scene(material={"gamma_t": 5.0, "gamma_r": 5.0})
    cfg = cfg.replace(walls=walls)
    box = (6 * pitch + 1e-5, 0.3)
    sim = Simulation(cfg, rt, disks(pos, radius=R, box=box))
    sim.run(steps=60_000)
    f = sim.servo.forces(sim.table)
    print("servo force", f[WALL_RIGHT], "left wall", f[WALL_LEFT])
    assert f[WALL_RIGHT] == pytest.approx(target, rel=0.01)
    assert f[WALL_LEFT] == pytest.approx(target, rel=0.01)
    assert float(sim.walls.origin[WALL_RIGHT][0]) < box[0]  # it closed in


def test_servo_wall_that_cannot_reach_its_target_stops_the_run(rt):
    pos = [[0.05 + 2.1 * R * k, R] for k in range(5)]
    cfg = scene(run={"gravity": 9.81})
    weight = 5 * float(Simulation(cfg, rt, disks(pos, radius=R, box=(0.2, 0.2)))
                        .props.mass.to_numpy()[0]) * 9.81
    cfg = cfg.replace(walls=[{"wall": "bottom", "motion": "servo", "target_force":
                              0.5 * weight, "gain": 1e-2, "max_speed": 0.2}])
    sim = Simulation(cfg, rt, disks(pos, radius=R, box=(0.2, 0.2)))
    with pytest.raises(SimulationError, match="servo wall 'bottom' cannot reach its target"):
        sim.run(steps=200_000)
    assert float(sim.walls.origin[WALL_BOTTOM][1]) < 0.0


def test_the_lid_is_a_wall_like_the_floor(rt):
    """A disk flying up into a fixed lid rebounds as one flying down onto the floor does (the
    same law, the mirrored normal): the same restitution to round-off, and the lid's force
    is reported as the fourth wall's."""
    v, gap, box = 0.5, 2e-4, (0.2, 0.2)
    cfg = scene(material={"mu_wall": 0.0})
    down = Simulation(cfg, rt, disks([[0.1, R + gap]], [[0.0, -v]], radius=R, box=box))
    down.advance(600)
    lid = cfg.replace(walls=[{"wall": "top", "motion": "fixed", "position": 0.1}])
    up = Simulation(lid, rt, disks([[0.1, 0.1 - R - gap]], [[0.0, v]], radius=R, box=box))
    assert up.walls.n == 4
    peak = 0.0
    for _ in range(60):
        up.advance(10)
        peak = max(peak, float(up.servo.forces(up.table)[3]))
    e_floor = float(down.state.vel.to_numpy()[0, 1]) / v
    e_lid = -float(up.state.vel.to_numpy()[0, 1]) / v
    assert e_lid == pytest.approx(e_floor, rel=1e-9)
    assert 0.3 < e_floor < 1.0 and peak > 1.0  # it bounced, and the lid felt it (N)


def _chase(rt, integral_time: float) -> float:
    """The block of test_servo_wall_holds_its_target_force pushed by the left wall moving
    right at u: the servo right wall must back off at u for ever. Returns its force error
    (N) once steady."""
    target, gain, u = 20.0, 2e-5, 2e-5
    pitch = 2.0 * R * (1 + 1e-6)
    col, row = np.meshgrid(np.arange(6), np.arange(4))
    pos = np.stack([(col.ravel() + 0.5) * pitch, (row.ravel() + 0.5) * pitch], axis=1)
    walls = [{"wall": "left", "motion": "velocity", "velocity": [u, 0.0]},
             {"wall": "right", "motion": "servo", "target_force": target, "gain": gain,
              "max_speed": 0.01, "integral_time": integral_time}]
    cfg = scene(material={"gamma_t": 5.0, "gamma_r": 5.0}).replace(walls=walls)
    sim = Simulation(cfg, rt, disks(pos, radius=R, box=(6 * pitch + 1e-5, 0.3)))
    sim.run(steps=120_000)  # 0.6 s: 24 loop time constants, 6 of the PI loop's T_i
    return float(sim.servo.forces(sim.table)[WALL_RIGHT]) - target, sim


def test_a_proportional_servo_lags_by_v_over_gain_and_an_integral_term_removes_it(
        rt, tmp_path):
    """docs/MODEL.md 3.9: a wall that must keep moving at v = 2e-5 m/s holds, under a
    proportional servo, a force v / gain = 1 N above its 20 N target (the speed needs that
    error); with an integral term (T_i = 0.1 s, four loop time constants 1 / (K gain):
    critically damped) the steady error is gone, the integral holding the speed's demand
    I = v T_i / gain, which a checkpoint carries."""
    from taichi_dem.engine.checkpoint import save_checkpoint
    from taichi_dem.files import io

    lag, plain = _chase(rt, 0.0)
    assert lag == pytest.approx(2e-5 / 2e-5, rel=0.02)
    assert not plain.walls.integral  # nothing compiled in without an integral term
    with pytest.raises(ConfigError, match="integral_time = 0.05 s needs the servo integral "
                                          "compiled in"):
        plain.wall("right").servo(20.0, integral_time=0.05)
    held, sim = _chase(rt, 0.1)
    assert abs(held) < 1e-3 * 20.0, held
    integral = float(sim.walls.servo_integral[WALL_RIGHT])
    # the wall backs off at v: gain (e + I / T_i) = v, so I = (v / gain - e) T_i, ~0.1 N s
    assert integral == pytest.approx((2e-5 / 2e-5 - held) * 0.1, rel=1e-3)
    ck = io.load_checkpoint(save_checkpoint(tmp_path / "ck.npz", sim))
    assert ck["field.walls.servo_integral"][WALL_RIGHT] == integral


@pytest.mark.parametrize("entry, words", [
    ({"motion": "servo", "target_force": 1.0, "integral_time": -1.0},
     "walls.integral_time = -1.0: must be >= 0 s (0: a proportional servo)"),
    ({"motion": "velocity", "integral_time": 0.1},
     "walls.integral_time = 0.1: is read only with motion = \"servo\""),
])
def test_a_bad_integral_time_is_refused_in_one_line(entry, words):
    with pytest.raises(ConfigError) as err:
        scene().replace(walls=[{"wall": "right", **entry}])
    assert str(err.value) == words

