"""Friction under an unclamped normal force (material.clamp_normal = false).

The dashpot makes an unclamped normal force pull late in a contact (f_n = k delta - b v_n < 0
as the disks separate). The Coulomb cap is mu |f_n| (docs/MODEL.md, section 3.3, as LAMMPS's
gran/hooke/history): before this was fixed the cap was mu f_n, negative under tension, and
the rescale turned friction *against* the slip. In a glancing impact that slides throughout,
the analytic result is then exact: the tangential impulse is mu times the integral of |f_n|,
and friction never changes direction.
"""

import numpy as np
import pytest

from taichi_dem.engine.simulation import Simulation

from .helpers import disks, scene

R = 0.008  # m
MU = 0.1
V0 = 1.0  # m/s, at 45 degrees to the line of centres: slides throughout


def _impact(rt, clamp: bool, steps: int = 200):
    """Per step while touching: (f_n, f_t . t, |f_t|) of the force on disk 0 (n from 0 to 1,
    t the tangent of the initial slip)."""
    cfg = scene(material={"clamp_normal": clamp, "mu": MU, "zeta_n": 0.5, "zeta_t": 0.5},
                numerics={"mode": "serial"})
    gap = 1e-5
    pos = [[0.5, 0.5], [0.5 + 2 * R + gap, 0.5]]
    vel = [[V0 / np.sqrt(2), V0 / np.sqrt(2)], [0.0, 0.0]]
    sim = Simulation(cfg, rt, disks(pos, vel, radius=R))
    rows = []
    for _ in range(steps):
        sim.advance(1)
        s = sim.snapshot()
        if len(s["contact_i"]) == 0:
            if rows:
                break
            continue
        d = s["pos"][1] - s["pos"][0]
        n = d / np.linalg.norm(d)
        f = s["contact_force"][0] * (1 if s["contact_i"][0] == 0 else -1)  # force on disk 0
        f_n = -f.dot(n)  # positive when pushing disk 0 away from disk 1
        f_t = f - f.dot(n) * n
        rows.append((f_n, f_t))
    assert rows and len(rows) < steps, "the contact did not open"
    f_n = np.array([r[0] for r in rows])
    f_t = np.array([r[1] for r in rows])
    t = f_t[0] / np.linalg.norm(f_t[0])
    return f_n, f_t @ t, np.linalg.norm(f_t, axis=1)


def test_unclamped_friction_never_turns_against_the_slip(rt):
    f_n, f_along, f_abs = _impact(rt, clamp=False)
    assert f_n.min() < -0.05 * f_n.max(), "the contact never pulled: the test is vacuous"
    # The contact slides throughout: |F_t| = mu |f_n| at every step (to round-off) ...
    assert f_abs == pytest.approx(MU * np.abs(f_n), rel=1e-9, abs=1e-12)
    # ... and friction keeps its direction, the tension phase included (the bug reversed it).
    assert np.all(f_along > 0)
    # Impulse ratio J_t / integral |f_n| = mu, to the turn of the tangent during the contact
    # (the bug gave mu (J_push - 2 J_pull) / J_|n|: 0.079 here, mu = 0.1).
    assert f_along.sum() / np.abs(f_n).sum() == pytest.approx(MU, rel=1e-5)


def test_clamped_normal_force_never_pulls(rt):
    f_n, f_along, f_abs = _impact(rt, clamp=True)
    assert f_n.min() >= 0.0
    assert np.all(f_abs <= MU * f_n * (1 + 1e-12) + 1e-15) and np.all(f_along >= 0)
