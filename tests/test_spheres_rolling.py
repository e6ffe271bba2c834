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
