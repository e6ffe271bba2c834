"""Rolling resistance (material.rolling = "epsd") against closed-form motions.

Once the rolling spring is at its cap mu_roll R* f_n, the contact rolls against a constant
torque (docs/MODEL.md, section 3.8), and each motion below is uniformly decelerated:

- a disk rolling on the floor (R* = R, f_n = m g, friction sticking): with c = 1 + I/(m R^2),
  a = -mu_roll g / c, so it stops after s = c v0^2 / (2 mu_roll g);
- a disk on a slope of angle theta (gravity tilted, the floor as the slope) stays at rest
  below tan(theta) = mu_roll, and above it rolls down at a = g (sin theta - mu_roll cos theta)
  / c;
- two equal disks pressed together by opposite forces F and spinning at +w0 and -w0 (their
  contact points move together: no slip, pure rolling): each spin falls at
  mu_roll (R/2) F / I and stops at t = w0 I / (mu_roll (R/2) F). This runs the pair path of
  both table kinds (serial: half table, the other disk's share by reaction; parallel: full
  table, each disk its own slot).

The disks start at their static overlap, so f_n is constant from the first step; velocity
Verlet integrates a constant force exactly. Tolerances: the elastic part of the rolling spring
before it reaches its cap moves a disk by ~1e-8 m, and the stop is found to 5 steps: 1 % on
the distance and the time (measured: 4e-8 on the distance, 0.4 % on the slope, 0.6 % on the
pair's stop, whose spin creeps the last bit elastically).
"""

import math

import numpy as np
import pytest

from taichi_dem.engine.simulation import Simulation
from taichi_dem.setup.scene import mass_and_inertia

from .helpers import disks, scene

R = 0.008
G = 9.81
MU_ROLL = 0.1


def _floor_scene(rt, angle_deg: float, v0: float, mode: str = "auto"):
    cfg = scene(material={"rolling": "epsd", "mu_roll": MU_ROLL, "mu_wall": 0.8, "mu": 0.8},
                run={"gravity": G, "gravity_angle": angle_deg},
                numerics={"mode": mode})
    m, inertia = (float(a[0]) for a in mass_and_inertia(np.array([R]), cfg.material))
    g_n = G * math.cos(math.radians(angle_deg))
    y_rest = R - m * g_n / cfg.material.k_wall
    d = disks([[0.5, y_rest]], [[v0, 0.0]], radius=R, omega=[-v0 / R], box=(1.0, 0.1))
    return Simulation(cfg, rt, d), m, inertia


def test_disk_rolling_on_the_floor_stops_where_the_torque_says(rt):
    """Serial mode only: the parallel mode's wall contacts are the same function
    (forces.body_and_wall_forces), and its pair path is the pair test's below."""
    v0 = 0.1
    sim, m, inertia = _floor_scene(rt, 0.0, v0, "serial")
    c = 1.0 + inertia / (m * R * R)
    s_want = c * v0 * v0 / (2.0 * MU_ROLL * G)
    t_stop = v0 / (MU_ROLL * G / c)
    x0 = float(sim.state.pos.to_numpy()[0, 0])
    xs, vs = [], []
    while sim.time < 1.3 * t_stop:
        sim.advance(50)
        xs.append(float(sim.state.pos.to_numpy()[0, 0]))
        vs.append(float(sim.state.vel.to_numpy()[0, 0]))
    xs, vs = np.array(xs), np.array(vs)
    first_stop = int(np.argmax(vs <= 0.0))
    s_got = xs[first_stop] - x0
    print("stopping distance", s_got, "theory", s_want, "rel", s_got / s_want - 1)
    assert vs[first_stop] <= 0.0
    assert s_got == pytest.approx(s_want, rel=0.01)
    # then it stays (the spring holds it: rest within the elastic angle)
    assert np.ptp(xs[first_stop:]) < 1e-3 * s_want


@pytest.mark.parametrize("angle", [0.8, 1.2])
def test_disk_on_a_slope(rt, angle):
    """``angle`` in units of the rolling-resistance angle atan(mu_roll)."""
    theta = angle * math.atan(MU_ROLL)
    sim, m, inertia = _floor_scene(rt, math.degrees(theta), 0.0)
    sim.run(steps=40_000)  # 0.2 s
    dx = float(sim.state.pos.to_numpy()[0, 0]) - 0.5
    c = 1.0 + inertia / (m * R * R)
    a = G * (math.sin(theta) - MU_ROLL * math.cos(theta)) / c
    print("angle", angle, "dx", dx, "theory", 0.5 * a * sim.time**2 if a > 0 else 0.0)
    if angle < 1.0:
        # At rest but for the rolling spring's elastic give: the torque m g sin(theta) R
        # turns it by m g sin(theta) R / k_r (~1e-6 rad here), k_r = 2.25 mu_roll^2 R^2 k.
        k_r = 2.25 * MU_ROLL**2 * R * R * sim.cfg.material.k_wall
        give = m * G * math.sin(theta) * R / k_r * R
        assert abs(dx) < 3.0 * give
        assert abs(float(sim.state.vel.to_numpy()[0, 0])) < 1e-6
    else:
        assert dx == pytest.approx(0.5 * a * sim.time**2, rel=0.01)


@pytest.mark.parametrize("mode", ["serial", "parallel"])
def test_counter_rotating_pair_stops_at_the_rolling_cap(rt, mode):
    force, w0 = 0.5, 20.0
    cfg = scene(material={"rolling": "epsd", "mu_roll": MU_ROLL, "mu": 0.5},
                numerics={"mode": mode})
    m, inertia = (float(a[0]) for a in mass_and_inertia(np.array([R]), cfg.material))
    gap = force / cfg.material.k_n  # the static overlap under F
    d = disks([[0.5 - R + gap / 2, 0.5], [0.5 + R - gap / 2, 0.5]], radius=R,
              omega=[w0, -w0])
    sim = Simulation(cfg, rt, d)
    sim.state.ext_force.from_numpy(np.array([[force, 0.0], [-force, 0.0]]))
    t_want = w0 * inertia / (MU_ROLL * (R / 2.0) * force)
    ts, ws = [], []
    while sim.time < 1.3 * t_want:
        sim.advance(5)
        ts.append(sim.time)
        ws.append(sim.state.omega.to_numpy().copy())
    ts, ws = np.array(ts), np.array(ws)
    np.testing.assert_allclose(ws[:, 0], -ws[:, 1], rtol=1e-9, atol=1e-9 * w0)
    t_got = ts[int(np.argmax(ws[:, 0] <= 0.0))]
    print(mode, "stop time", t_got, "theory", t_want)
    assert t_got == pytest.approx(t_want, rel=0.01)
