"""Friction under an unclamped normal force (material.clamp_normal = false).

The dashpot makes an unclamped normal force pull late in a contact (f_n = k delta - b v_n < 0
as the disks separate). The Coulomb cap is mu |f_n| (docs/MODEL.md, section 3.3, as LAMMPS's
gran/hooke/history): before this was fixed the cap was mu f_n, negative under tension, and
the rescale turned friction *against* the slip. In a glancing impact that slides throughout,
the analytic result is then exact: the tangential impulse is mu times the integral of |f_n|,
and friction never changes direction. The direction friction must have is taken from the
kinematics, not from the friction force itself: against the slip, the velocity of disk 0
relative to disk 1 at the contact point.
"""

import numpy as np
import pytest

from taichi_dem.engine.simulation import Simulation

from .helpers import disks, scene

R = 0.008  # m
MU = 0.1
V0 = 1.0  # m/s, at 45 degrees to the line of centres: slides throughout


def _perp(a):
    return np.array([-a[1], a[0]])


def _impact(rt, clamp: bool, steps: int = 200):
    """Per step while touching: (f_n, -f_t . s, |f_t|) of the force on disk 0 (n from 0 to 1,
    s the unit tangential slip of disk 0 relative to disk 1 at the contact point, from the
    velocities and spins: v_0 + w_0 R perp(n) - (v_1 - w_1 R perp(n)), docs/MODEL.md 3.1).
    -f_t . s > 0: friction opposes the slip. The velocities are the step's end ones, the
    force pass saw the half step's: the same direction while the slip is far from 0 (it
    stays above 0.3 m/s here, checked: from 0.71 m/s, it falls to 0.47)."""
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
        v, w = s["vel"], s["omega"]
        slip = v[0] + w[0] * R * _perp(n) - (v[1] - w[1] * R * _perp(n))
        slip_t = slip - slip.dot(n) * n
        assert np.linalg.norm(slip_t) > 0.3 * V0
        rows.append((f_n, -f_t.dot(slip_t) / np.linalg.norm(slip_t), np.linalg.norm(f_t)))
    assert rows and len(rows) < steps, "the contact did not open"
    f_n, f_against, f_abs = (np.array(c) for c in zip(*rows, strict=True))
    return f_n, f_against, f_abs


def test_unclamped_friction_never_turns_against_the_slip(rt):
    f_n, f_against, f_abs = _impact(rt, clamp=False)
    assert f_n.min() < -0.05 * f_n.max(), "the contact never pulled: the test is vacuous"
    # The contact slides throughout: |F_t| = mu |f_n| at every step (to round-off) ...
    assert f_abs == pytest.approx(MU * np.abs(f_n), rel=1e-9, abs=1e-12)
    # ... and friction opposes the slip at every step, the tension phase included (the bug
    # reversed it there), and collinear with it (|f_t . s| = |f_t|)
    assert np.all(f_against > 0)
    assert f_against == pytest.approx(f_abs, rel=1e-12)
    # Impulse ratio J_t / integral |f_n| = mu, to the turn of the tangent during the contact
    # (the bug gave mu (J_push - 2 J_pull) / J_|n|: 0.079 here, mu = 0.1).
    assert f_against.sum() / np.abs(f_n).sum() == pytest.approx(MU, rel=1e-5)


def test_clamped_normal_force_never_pulls(rt):
    f_n, f_against, f_abs = _impact(rt, clamp=True)
    assert f_n.min() >= 0.0
    assert np.all(f_abs <= MU * f_n * (1 + 1e-12) + 1e-15) and np.all(f_against >= 0)

