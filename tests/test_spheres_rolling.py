"""Rolling resistance of spheres (material.rolling = "epsd" in 3D) against the closed form.

A sphere rolling on the floor without slip, once its rolling spring is at the cap mu_roll R f_n
(docs/MODEL.md 3.8 and 9: the spring a vector in the tangent plane, the rate the part of the
spin normal to the contact), rolls against a constant torque: with c = 1 + I / (m R^2) = 7/5,
it decelerates at mu_roll g / c and stops after s = c v0^2 / (2 mu_roll g), as a disk does
(tests/test_rolling_resistance.py). Three spheres in one box, far apart, roll along +x, -x
and the diagonal of x and y (the cap acts on the vector's length, whatever its direction);
each starts at its static overlap, spinning at w = z x v / R. 1 % on the distance, as in 2D
(the elastic spring before the cap moves a sphere by ~1e-8 m); a sphere at rest stays (the
spring holds it). Then a sphere spinning about the vertical on the floor: rolling resistance
does not resist twisting, so its spin about z is left to the friction of its contact (none
in this law: it keeps spinning, to 1e-9).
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


def test_spheres_rolling_on_the_floor_stop_where_the_torque_says(rt):
    cfg = scene(material={"rolling": "epsd", "mu_roll": MU_ROLL, "mu_wall": 0.8, "mu": 0.8},
                run={"gravity": G, "dt": 5e-6},
                packing={"dim": 3, "n_columns": 1, "n_rows": 1},
                numerics={"mode": "serial", "contact_slots": 8})
    m, inertia = (float(a[0]) for a in mass_and_inertia(np.array([R]), cfg.material))
    z_rest = R - m * G / cfg.material.k_wall
    starts = {"+x": (0.2, 0.5), "-x": (0.8, 0.5), "diagonal": (0.3, 0.2), "twist": (0.7, 0.8)}
    pos, vel, omega = [], [], []
    for name, (x, y) in starts.items():
        pos.append([x, y, z_rest])
        if name == "twist":
            vel.append([0.0, 0.0, 0.0])
            omega.append([0.0, 0.0, 20.0])
        else:
            v = V0 * np.array([*DIRECTIONS[name], 0.0])
            vel.append(v)
            omega.append(np.cross([0.0, 0.0, 1.0], v) / R)
    d = disks_from_arrays(np.array(pos), R, (1.0, 1.0, 0.1), vel=np.array(vel),
                          omega=np.array(omega))
    sim = Simulation(cfg, rt, d)
    c = 1.0 + inertia / (m * R * R)
    s_want = c * V0 * V0 / (2.0 * MU_ROLL * G)
    t_stop = V0 / (MU_ROLL * G / c)
    x0 = sim.state_view().pos.copy()
    along, speed = {k: [] for k in DIRECTIONS}, {k: [] for k in DIRECTIONS}
    while sim.time < 1.3 * t_stop:
        sim.advance(50)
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
    w = end.omega[3]
    print(f"twist: spin about z {w[2]:.9g} rad/s of 20")
    assert w[2] == pytest.approx(20.0, rel=1e-9) and abs(w[0]) + abs(w[1]) < 1e-9


def test_a_sphere_spinning_on_the_floor_stops_twisting_when_the_model_says(rt):
    """material.twisting = "marshall": at its cap the twisting torque is 2/3 a mu_wall m g
    with the contact radius a = sqrt(R delta), delta = m g / k_wall at rest; a sphere spinning
    about z on the floor slows at that torque over I and stops at t = I w0 / (2/3 a mu m g)
    (both senses; 1 %, the spring's elastic start and the stop found to 20 steps, 1e-3 of
    the time). Rolling resistance off: only twisting resists."""
    mu_wall = 0.5
    # a soft floor (k_wall 1e4 N/m): a contact radius of 0.2 mm, so the spin stops in 0.05 s
    cfg = scene(material={"twisting": "marshall", "mu_wall": mu_wall, "mu": 0.5,
                          "k_wall": 1.0e4},
                run={"gravity": G, "dt": 2e-6},
                packing={"dim": 3, "n_columns": 1, "n_rows": 1},
                numerics={"mode": "serial", "contact_slots": 8})
    m, inertia = (float(a[0]) for a in mass_and_inertia(np.array([R]), cfg.material))
    delta = m * G / cfg.material.k_wall
    a = math.sqrt(R * delta)
    w0 = 1.0
    t_want = inertia * w0 / (2.0 / 3.0 * a * mu_wall * m * G)
    pos = np.array([[0.3, 0.5, R - delta], [0.7, 0.5, R - delta]])
    omega = np.array([[0.0, 0.0, w0], [0.0, 0.0, -w0]])
    d = disks_from_arrays(pos, R, (1.0, 1.0, 0.1), omega=omega)
    sim = Simulation(cfg, rt, d)
    ts, ws = [], []
    while sim.time < 1.3 * t_want:
        sim.advance(20)
        ts.append(sim.time)
        ws.append(sim.state_view().omega[:, 2].copy())
    ws = np.array(ws)
    for k, sense in enumerate((1.0, -1.0)):
        first_stop = int(np.argmax(sense * ws[:, k] <= 0.0))
        print(f"spin {sense * w0:+g} rad/s: stops at {ts[first_stop]:.6g} s, theory "
              f"{t_want:.6g} s ({ts[first_stop] / t_want - 1:+.2e})")
        assert sense * ws[first_stop, k] <= 0.0
        assert ts[first_stop] == pytest.approx(t_want, rel=0.01)
        # then the spring holds it: it unwinds from the cap torque as an oscillator, whose
        # spin can reach cap / sqrt(k_tw I) at most (k_tw = k_t a^2 / 2), and no more
        k_tw = 0.5 * cfg.material.k_t * a * a
        bound = 2.0 / 3.0 * a * mu_wall * m * G / math.sqrt(k_tw * inertia)
        assert np.max(np.abs(ws[first_stop:, k])) < 1.05 * bound
