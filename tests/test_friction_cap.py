"""Friction under an unclamped normal force (material.clamp_normal = false).

The dashpot makes an unclamped normal force pull late in a contact (f_n = k delta - b v_n < 0
as the disks separate). The Coulomb cap is mu |f_n| (docs/MODEL.md, section 3.3, as LAMMPS's
gran/hooke/history): before this was fixed the cap was mu f_n, negative under tension, and
the rescale turned friction *against* the slip. In a glancing impact that slides throughout,
the analytic result is then exact: the tangential impulse is mu times the integral of |f_n|,
and friction never changes direction. The direction friction must have is taken from the
kinematics, not from the friction force itself: against the slip, the velocity of disk 0
relative to disk 1 at the contact point.

The last test checks the spring reset of a sliding contact, dashpot included: the contact
slides when |k_t xi + b_t v_t| > mu |f_n|, and the spring is then reset to
xi = (F_t - b_t v_t) / k_t (the limited force less its dashpot part), so a contact that
stops sliding keeps only the spring's share of its last force.
"""

import numpy as np
import pytest

from taichi_dem.core.walls import WALL_BOTTOM
from taichi_dem.engine.simulation import Simulation
from taichi_dem.setup.scene import mass_and_inertia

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


def test_a_slide_stopped_dead_keeps_the_spring_not_the_dashpot(rt):
    """A disk on the floor at its static overlap, launched at v0 with no spin, slides: the
    priming force pass (its spring increment is 0) sees the trial force b_t v_t, which
    b_t v0 = 1.5 mu_w m g puts over the cap (zeta_t = 0.175 > 0). The force is then
    F_0 = mu_w m g against the motion, and the spring is reset to
    k_t xi = F_0 - b_t v_t0 = +0.5 mu_w m g: the dashpot's part of the force is taken out.

    The disk is then stopped dead (v = w = 0 between two kernel calls). The next force pass
    sees the slip v_t1 of the half-step velocity v = F_0/m dt/2, w = tau_0/I dt/2 (velocity
    Verlet's first half kick with the primed force and torque) and gives, stuck (below the
    cap), F_1 = k_t xi + (k_t dt + b_t) v_t1: the spring alone, +0.77 mu_w m g, pushing the
    disk on (the force is continuous in the spring, not in the dashpot). Exact to round-off:
    1e-9 relative. A reset that keeps the dashpot's part (xi = F_t / k_t) gives the old
    force, -0.73 mu_w m g."""
    g, mu_w = 9.81, 0.3
    cfg = scene(material={"mu_wall": mu_w, "mu": 0.9, "zeta_t": 0.175}, run={"gravity": g},
                numerics={"mode": "serial"})
    mat, dt = cfg.material, cfg.run.dt
    m, inertia = (float(a[0]) for a in mass_and_inertia(np.array([R]), mat))
    b_t = 2.0 * mat.zeta_t * np.sqrt(mat.k_t * m)  # a wall: m_eff = m
    cap = mu_w * m * g
    v0 = 1.5 * cap / b_t
    y_rest = R - m * g / mat.k_wall
    sim = Simulation(cfg, rt, disks([[0.5, y_rest]], [[v0, 0.0]], radius=R, box=(1.0, 0.1)))
    s = sim.snapshot()
    assert list(s["wall_id"]) == [WALL_BOTTOM]
    f0 = s["wall_force"][0]
    assert f0[0] == pytest.approx(-mu_w * f0[1], rel=1e-12)  # sliding: at the cap, backwards
    # the floor's velocity relative to the disk at the contact point: -(v_x + w R)
    v_t0 = -(v0 + 0.0 * R)
    spring = f0[0] - b_t * v_t0
    sim.state.vel.from_numpy(np.zeros((1, 2)))
    sim.state.omega.from_numpy(np.zeros(1))
    force, torque = sim.state.force.to_numpy()[0], float(sim.state.torque.to_numpy()[0])
    v_t1 = -(force[0] / m + torque / inertia * R) * dt / 2.0
    want = spring + (mat.k_t * dt + b_t) * v_t1
    sim.advance(1)
    f1 = sim.snapshot()["wall_force"][0]
    print(f"after the stop: F_t = {f1[0] / cap:+.4f} mu_w m g, the spring's "
          f"{want / cap:+.4f} (the slide's force {f0[0] / cap:+.4f})")
    assert abs(want) < mu_w * f1[1]  # stuck: the formula applies uncapped
    assert f1[0] == pytest.approx(want, rel=1e-9)
