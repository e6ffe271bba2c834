"""Rolling resistance of spheres (material.rolling = "epsd" in 3D) against the closed form.

A sphere rolling on the floor without slip, once its rolling spring is at the cap mu_roll R f_n
(docs/MODEL.md 3.8 and 9: the spring a vector in the tangent plane, the rate the part of the
spin normal to the contact), rolls against a constant torque: with c = 1 + I / (m R^2) = 7/5,
it decelerates at mu_roll g / c and stops after s = c v0^2 / (2 mu_roll g), as a disk does
(tests/test_rolling_resistance.py). Three spheres in one box, far apart, roll along +x, -x
and the diagonal of x and y (the cap acts on the vector's length, whatever its direction);
each starts at its static overlap, spinning at w = z x v / R. 1 % on the distance, as in 2D
(the elastic spring before the cap moves a sphere by ~1e-8 m); a sphere at rest stays (the
spring holds it).

Then twisting resistance (material.twisting = "marshall"): a sphere spinning about z on the
floor stops at the time the model gives. Both tests compile both models (one compile for the
file: the same shapes, the materials' values are run-time): a rolling sphere's spin is normal
to its contact, so twisting does not touch it, and a twisting sphere's spin is along its
contact normal, so rolling resistance does not (a rolling cap that resisted twisting would
stop it early: the twisting test runs with mu_roll > 0).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from taichi_dem.engine.simulation import Simulation
from taichi_dem.setup.scene import disks_from_arrays, mass_and_inertia

from .helpers import scene

R = 0.008
G = 9.81
MU_ROLL = 0.1
V0 = 0.1
DIRECTIONS = {"+x": (1.0, 0.0), "-x": (-1.0, 0.0), "diagonal": (math.sqrt(0.5), math.sqrt(0.5))}


BOX = (1.0, 1.0, 0.1)


def spinning_scene(dt: float, **material):
    """Four spheres' scene with rolling and twisting resistance compiled in."""
    return scene(material={"rolling": "epsd", "mu_roll": MU_ROLL, "twisting": "marshall",
                           **material},
                 run={"gravity": G, "dt": dt}, packing={"dim": 3, "n_columns": 1, "n_rows": 1},
                 numerics={"mode": "serial", "contact_slots": 8})


def test_spheres_rolling_on_the_floor_stop_where_the_torque_says(rt):
    cfg = spinning_scene(5e-6, mu_wall=0.8, mu=0.8)
    m, inertia = (float(a[0]) for a in mass_and_inertia(np.array([R]), cfg.material))
    z_rest = R - m * G / cfg.material.k_wall
    starts = {"+x": (0.2, 0.5), "-x": (0.8, 0.5), "diagonal": (0.3, 0.2), "rest": (0.7, 0.8)}
    pos, vel, omega = [], [], []
    for name, (x, y) in starts.items():
        pos.append([x, y, z_rest])
        if name == "rest":
            vel.append([0.0, 0.0, 0.0])
            omega.append([0.0, 0.0, 0.0])
        else:
            v = V0 * np.array([*DIRECTIONS[name], 0.0])
            vel.append(v)
            omega.append(np.cross([0.0, 0.0, 1.0], v) / R)
    d = disks_from_arrays(np.array(pos), R, BOX, vel=np.array(vel), omega=np.array(omega))
    sim = Simulation(cfg, rt, d)
    c = 1.0 + inertia / (m * R * R)
    s_want = c * V0 * V0 / (2.0 * MU_ROLL * G)
    t_stop = V0 / (MU_ROLL * G / c)
    x0 = sim.state_view().pos.copy()
    along, speed = {k: [] for k in DIRECTIONS}, {k: [] for k in DIRECTIONS}
    while sim.time < 1.3 * t_stop:
        sim.advance(200)  # 1 ms: near the stop a sphere moves 4e-7 m in it (5e-5 of s)
        view = sim.state_view()
        for k, name in enumerate(DIRECTIONS):
            u = np.array([*DIRECTIONS[name], 0.0])
            along[name].append(float(np.dot(view.pos[k] - x0[k], u)))
            speed[name].append(float(np.dot(view.vel[k], u)))
    end = sim.state_view()
    for k, name in enumerate(DIRECTIONS):
        xs, vs = np.array(along[name]), np.array(speed[name])
        first_stop = int(np.argmax(vs <= 0.0))
        print(f"{name}: stopping distance {xs[first_stop]:.6g} m, theory {s_want:.6g} "
              f"({xs[first_stop] / s_want - 1:+.2e})")
        assert vs[first_stop] <= 0.0
        assert xs[first_stop] == pytest.approx(s_want, rel=0.01)
        assert np.ptp(xs[first_stop:]) < 1e-3 * s_want  # then it stays
        side = np.cross([*DIRECTIONS[name], 0.0], [0.0, 0.0, 1.0])
        assert abs(np.dot(end.pos[k] - x0[k], side)) < 1e-9  # and rolled straight
    assert np.abs(end.pos[3] - x0[3]).max() < 1e-9 and np.abs(end.omega[3]).max() < 1e-9


def test_a_sphere_spinning_on_the_floor_stops_twisting_when_the_model_says(rt):
    """material.twisting = "marshall": at its cap the twisting torque is 2/3 a mu_wall m g
    with the contact radius a = sqrt(R delta), delta = m g / k_wall at rest; a sphere spinning
    about z on the floor slows at that torque over I and stops at t = I w0 / (2/3 a mu m g)
    (both senses; 1 %, the spring's elastic start and the stop interpolated between samples
    200 steps apart). Rolling resistance is on (mu_roll 0.1) and must not add to it. Two more
    spheres lie at rest (the file's four)."""
    mu_wall = 0.5
    # a soft floor (k_wall 1e4 N/m): a contact radius of 0.2 mm, so the spin stops in 0.05 s
    cfg = spinning_scene(2e-6, mu_wall=mu_wall, mu=0.5, k_wall=1.0e4)
    m, inertia = (float(a[0]) for a in mass_and_inertia(np.array([R]), cfg.material))
    delta = m * G / cfg.material.k_wall
    a = math.sqrt(R * delta)
    w0 = 1.0
    t_want = inertia * w0 / (2.0 / 3.0 * a * mu_wall * m * G)
    pos = np.array([[0.3, 0.5, R - delta], [0.7, 0.5, R - delta], [0.3, 0.2, R - delta],
                    [0.7, 0.8, R - delta]])
    omega = np.array([[0.0, 0.0, w0], [0.0, 0.0, -w0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    d = disks_from_arrays(pos, R, BOX, omega=omega)
    sim = Simulation(cfg, rt, d)
    ts, ws = [], []
    while sim.time < 1.3 * t_want:
        sim.advance(200)
        ts.append(sim.time)
        ws.append(sim.state_view().omega[:, 2].copy())
    ts, ws = np.array(ts), np.array(ws)
    for k, sense in enumerate((1.0, -1.0)):
        first_stop = int(np.argmax(sense * ws[:, k] <= 0.0))
        # the stop between two samples: the spin falls linearly there (a constant torque)
        w_a, w_b = ws[first_stop - 1, k], ws[first_stop, k]
        t_got = ts[first_stop - 1] + (ts[first_stop] - ts[first_stop - 1]) * w_a / (w_a - w_b)
        print(f"spin {sense * w0:+g} rad/s: stops at {t_got:.6g} s, theory "
              f"{t_want:.6g} s ({t_got / t_want - 1:+.2e})")
        assert sense * ws[first_stop, k] <= 0.0
        assert t_got == pytest.approx(t_want, rel=0.01)
        # then the spring holds it: it unwinds from the cap torque as an oscillator, whose
        # spin can reach cap / sqrt(k_tw I) at most (k_tw = k_t a^2 / 2), and no more
        k_tw = 0.5 * cfg.material.k_t * a * a
        bound = 2.0 / 3.0 * a * mu_wall * m * G / math.sqrt(k_tw * inertia)
        assert np.max(np.abs(ws[first_stop:, k])) < 1.05 * bound
