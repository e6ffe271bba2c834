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
pair's stop, whose spin creeps the last bit elastically). The floor disk and the pair run in
both senses (rolling right and left, w_rel of both signs): the cap acts on |M + D|.

Two tests leave the uniform deceleration:

- below the cap (the elastic EPSD spring): a disk rocking on the floor at a spin far too small
  to reach the cap is a damped oscillator in its rotation about the contact point, of inertia
  I + m R^2 = I_r (the wall's rolling inertia), stiffness k_r = 2.25 mu_roll^2 R^2 k_wall and
  dashpot 2 zeta_roll sqrt(I_r k_r): w(t) = w0 e^(-zeta_roll w_n t) (cos w_d t -
  zeta_roll w_n / w_d sin w_d t), w_n^2 = k_r / I_r;
- the cap is mu_roll R* |f_n|: a spinning disk bouncing off the floor with an unclamped normal
  force (which pulls late in the contact) and no friction rolls plastically throughout, so its
  spin falls by mu_roll R integral |f_n| dt / I (a cap on the signed f_n would turn the
  torque round while the contact pulls).
"""

import math

import numpy as np
import pytest

from taichi_dem.core.walls import WALL_BOTTOM
from taichi_dem.engine.simulation import Simulation
from taichi_dem.setup.scene import mass_and_inertia

from .helpers import disks, scene

R = 0.008
G = 9.81
MU_ROLL = 0.1


def _floor_scene(rt, angle_deg: float, v0: float, mode: str = "auto", mu_roll: float = MU_ROLL,
                 dt: float = 5e-6):
    cfg = scene(material={"rolling": "epsd", "mu_roll": mu_roll, "mu_wall": 0.8, "mu": 0.8},
                run={"gravity": G, "gravity_angle": angle_deg, "dt": dt},
                numerics={"mode": mode})
    m, inertia = (float(a[0]) for a in mass_and_inertia(np.array([R]), cfg.material))
    g_n = G * math.cos(math.radians(angle_deg))
    y_rest = R - m * g_n / cfg.material.k_wall
    d = disks([[0.5, y_rest]], [[v0, 0.0]], radius=R, omega=[-v0 / R], box=(1.0, 0.1))
    return Simulation(cfg, rt, d), m, inertia


@pytest.mark.parametrize("sense", [1.0, -1.0], ids=["right", "left"])
def test_disk_rolling_on_the_floor_stops_where_the_torque_says(rt, sense):
    """Serial mode only: the parallel mode's wall contacts are the same function
    (forces.body_and_wall_forces), and its pair path is the pair test's below. ``sense``:
    rolling right (clockwise spin, w_rel < 0) or left (w_rel > 0)."""
    v0 = 0.1 * sense
    sim, m, inertia = _floor_scene(rt, 0.0, v0, "serial")
    c = 1.0 + inertia / (m * R * R)
    s_want = c * v0 * v0 / (2.0 * MU_ROLL * G)
    t_stop = abs(v0) / (MU_ROLL * G / c)
    x0 = float(sim.state.pos.to_numpy()[0, 0])
    xs, vs = [], []
    while sim.time < 1.3 * t_stop:
        sim.advance(50)
        xs.append(sense * float(sim.state.pos.to_numpy()[0, 0]))  # along the motion
        vs.append(sense * float(sim.state.vel.to_numpy()[0, 0]))
    xs, vs = np.array(xs), np.array(vs)
    first_stop = int(np.argmax(vs <= 0.0))
    s_got = xs[first_stop] - sense * x0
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


@pytest.mark.parametrize("sense", [1.0, -1.0], ids=["ccw-cw", "cw-ccw"])
@pytest.mark.parametrize("mode", ["serial", "parallel"])
def test_counter_rotating_pair_stops_at_the_rolling_cap(rt, mode, sense):
    """``sense``: disk 0 turns anticlockwise (w_rel = w_0 - w_1 > 0 in its slot, the one the
    serial mode's half table evaluates) or clockwise (w_rel < 0)."""
    force, w0 = 0.5, 20.0
    cfg = scene(material={"rolling": "epsd", "mu_roll": MU_ROLL, "mu": 0.5},
                numerics={"mode": mode})
    m, inertia = (float(a[0]) for a in mass_and_inertia(np.array([R]), cfg.material))
    gap = force / cfg.material.k_n  # the static overlap under F
    d = disks([[0.5 - R + gap / 2, 0.5], [0.5 + R - gap / 2, 0.5]], radius=R,
              omega=[sense * w0, -sense * w0])
    sim = Simulation(cfg, rt, d)
    sim.state.ext_force.from_numpy(np.array([[force, 0.0], [-force, 0.0]]))
    t_want = w0 * inertia / (MU_ROLL * (R / 2.0) * force)
    ts, ws = [], []
    while sim.time < 1.3 * t_want:
        sim.advance(5)
        ts.append(sim.time)
        ws.append(sense * sim.state.omega.to_numpy())
    ts, ws = np.array(ts), np.array(ws)
    np.testing.assert_allclose(ws[:, 0], -ws[:, 1], rtol=1e-9, atol=1e-9 * w0)
    t_got = ts[int(np.argmax(ws[:, 0] <= 0.0))]
    print(mode, "stop time", t_got, "theory", t_want)
    assert t_got == pytest.approx(t_want, rel=0.01)


def test_disk_rocking_below_the_cap_is_the_damped_rolling_spring(rt):
    """The elastic regime (docs/MODEL.md 3.8), which the tests above pass through in a few
    steps: a disk on the floor at its static overlap, set rolling at w0 = 3e-3 rad/s, rocks
    about its contact point against the rolling spring and comes to rest, as the damped
    oscillator of the module docstring (I_r = I + m R^2, the wall's rolling inertia;
    zeta_roll = 0.3; the tangential spring sticks: the contact point does not slip).

    mu_roll = 0.02: k_r = 0.58 N m, w_n = 1.59e3 rad/s, a period of 4100 steps of 1e-6 s. The
    largest spring torque, k_r w0 / w_n ~ 1e-6 N m, is a fifth of the cap mu_roll R m g
    (checked: the spring stays below half the cap, so this is the elastic law). The reference
    is the exact solution of the linear system the law makes of it (the rolling spring and
    dashpot, the stuck tangential spring k_t and its dashpot, states v, w, xi, M:
    eigen-decomposition); its slow mode is the oscillator above (checked to 3e-3: the
    tangential spring's compliance shifts it by a few (w_n / w_t)^2 = 2.8e-4, measured 1.1e-3
    on the decay rate), and the fast one is the tangential spring's
    start-up ringing (w_t = 9e4 rad/s, decayed in 30 steps), which shifts the slow one's
    phase by 4e-3 w0. Tolerance 1e-3 w0 on the whole trace over 1.5 periods: velocity
    Verlet's dashpots see the half-step velocity, an error first order in dt (measured:
    3.3e-4 w0 at dt = 1e-6 s, 1.7e-3 at 5e-6 s). A rolling inertia without the m R^2
    (I_r = I) has its damping ratio sqrt(I / I_r) = 0.53 times too small."""
    mu_roll, w0, dt = 0.02, -3.0e-3, 1e-6  # w0 < 0: rolling right, as _floor_scene launches
    sim, m, inertia = _floor_scene(rt, 0.0, -w0 * R, "serial", mu_roll=mu_roll, dt=dt)
    mat = sim.cfg.material
    i_r = inertia + m * R * R
    k_r = 2.25 * mu_roll**2 * R * R * mat.k_wall
    c_r = 2.0 * mat.zeta_roll * math.sqrt(i_r * k_r)
    w_n = math.sqrt(k_r / i_r)
    w_d = w_n * math.sqrt(1.0 - mat.zeta_roll**2)
    # the linear system: m dv/dt = F, I dw/dt = R F - M - c_r w, dxi/dt = -(v + w R),
    # dM/dt = k_r w, with the floor's tangential force F = k_t xi - b_t (v + w R) on the disk
    b_t = 2.0 * mat.zeta_t * math.sqrt(mat.k_t * m)
    a = np.array([[-b_t / m, -b_t * R / m, mat.k_t / m, 0.0],
                  [-b_t * R / inertia, -(b_t * R * R + c_r) / inertia, mat.k_t * R / inertia,
                   -1.0 / inertia],
                  [-1.0, -R, 0.0, 0.0],
                  [0.0, k_r, 0.0, 0.0]])
    lam, vec = np.linalg.eig(a)
    slow = lam[np.argmin(np.abs(lam))]
    print(f"slow mode {slow:.2f} 1/s, the oscillator's {-mat.zeta_roll * w_n:.2f} +- {w_d:.2f}i")
    assert slow.real == pytest.approx(-mat.zeta_roll * w_n, rel=3e-3)
    assert abs(slow.imag) == pytest.approx(w_d, rel=3e-3)
    amp = np.linalg.solve(vec, np.array([-w0 * R, w0, 0.0, 0.0]))
    cap = mu_roll * R * m * G
    ts, ws, springs = [0.0], [float(sim.state.omega.to_numpy()[0])], []
    while sim.time < 1.5 * 2.0 * math.pi / w_d:
        sim.advance(50)
        ts.append(sim.time)
        ws.append(float(sim.state.omega.to_numpy()[0]))
        springs.append(float(sim.table.wall_roll.to_numpy()[0, WALL_BOTTOM]))
    ts, ws = np.array(ts), np.array(ws)
    want = np.real((vec[1] * amp * np.exp(lam * ts[:, None])).sum(axis=1))
    worst = np.abs(ws - want).max() / abs(w0)
    crossings = ts[1:][np.diff(np.sign(ws)) != 0]
    print(f"rocking: worst |w - theory| = {worst:.2e} w0; half periods {np.diff(crossings)} s, "
          f"theory {math.pi / w_d:.4e}; spring torque at most "
          f"{np.abs(springs).max() / cap:.2f} of the cap")
    assert np.abs(springs).max() < 0.5 * cap  # elastic throughout
    assert len(crossings) >= 3
    assert worst < 1e-3


def test_a_spinning_bounce_pulling_at_its_end_is_capped_by_the_pull_too(rt):
    """A disk spinning at 2000 rad/s hits the floor head on at 0.5 m/s with an unclamped
    normal force (zeta_n = 0.5: it pulls for the last part of the contact), without friction
    and without gravity. The dashpot torque 2 zeta_roll sqrt(I_r k_r) w (2 N m) exceeds the
    cap mu_roll R |f_n| (<= 0.05 N m) at every step, so the contact rolls plastically
    throughout and the spin falls by mu_roll R integral |f_n| dt / I, with the integral over
    the damped oscillator's closed form (delta = v/w_d e^(-zeta w0 t) sin(w_d t) until it
    returns to 0 at pi / w_d; quadrature on 2e5 points). 1000 steps per contact: the
    discrete impact differs from the closed form by O(dt / t_c), 1e-3; tolerance 1 %
    (measured: 2.7e-4). A cap on the signed f_n goes negative while the contact pulls and
    turns the torque round there, from step to step as the reset spring changes sign: the
    spin falls 9.5 % less (by integral f_n dt, 19 % less, were it turned round throughout)."""
    w0, v_in, zeta_n = 2000.0, 0.5, 0.5
    cfg = scene(material={"rolling": "epsd", "mu_roll": MU_ROLL, "clamp_normal": False,
                          "zeta_n": zeta_n, "mu": 0.0, "mu_wall": 0.0},
                numerics={"mode": "serial"}).replace(model={"friction": False})
    m, inertia = (float(a[0]) for a in mass_and_inertia(np.array([R]), cfg.material))
    k = cfg.material.k_wall
    w_0 = math.sqrt(k / m)
    w_d = w_0 * math.sqrt(1.0 - zeta_n**2)
    t_c = math.pi / w_d
    dt = t_c / 1000.0
    cfg = cfg.replace(run={"dt": dt})
    t = np.linspace(0.0, t_c, 200_001)
    delta = v_in / w_d * np.exp(-zeta_n * w_0 * t) * np.sin(w_d * t)
    ddelta = v_in / w_d * np.exp(-zeta_n * w_0 * t) * (w_d * np.cos(w_d * t)
                                                       - zeta_n * w_0 * np.sin(w_d * t))
    f_n = k * delta + 2.0 * zeta_n * math.sqrt(k * m) * ddelta
    assert f_n.min() < -0.1 * f_n.max()  # it pulls: the test is not vacuous
    dw_want = -MU_ROLL * R * np.trapezoid(np.abs(f_n), t) / inertia
    d = disks([[0.5, R + 0.5 * v_in * dt]], [[0.0, -v_in]], radius=R, omega=[w0])
    sim = Simulation(cfg, rt, d)
    sim.advance(round(1.2 * t_c / dt))
    assert float(sim.state.pos.to_numpy()[0, 1]) > R  # off the floor again
    dw = float(sim.state.omega.to_numpy()[0]) - w0
    print(f"spin change {dw:.6f} rad/s, theory {dw_want:.6f}, rel {dw / dw_want - 1:.2e}")
    assert dw == pytest.approx(dw_want, rel=0.01)
