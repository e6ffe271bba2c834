"""Binary collisions against the analytic linear spring-dashpot (docs/MODEL.md, 3.2, 3.6).

Reference: a linear spring-dashpot contact is a damped oscillator in the overlap, w0 =
sqrt(k/m_eff), w_d = w0 sqrt(1 - zeta^2). Without the force clamp it lasts pi/w_d =
sqrt(pi^2 + ln^2 e)/w0 and restores e = exp(-pi zeta / sqrt(1 - zeta^2)). With the clamp
(f_n >= 0) the force ends earlier, when k delta + b delta' = 0, i.e. at tan(w_d t) =
-2 zeta sqrt(1-zeta^2) / (1 - 2 zeta^2), and e = -delta'(t_end)/v0 from the same solution;
the disks then drift apart force-free, so the overlap lasts delta(t_end)/|delta'(t_end)| more.

m_eff is the pair's m_i m_j / (m_i + m_j) (docs/MODEL.md 2.3): w0 and the dashpot
b = 2 zeta sqrt(k m_eff) both use it, so the damping ratio is zeta for every pair. The
equal-disk collisions cannot tell m_eff from m_i / 2; the unequal pair (radius ratio 2, mass
ratio 8) can: a dashpot sized with m_i / 2 (either disk's) gives it another zeta.
"""

import math

import numpy as np
import pytest

from taichi_dem.config import restitution_from_damping_ratio
from taichi_dem.engine.simulation import Simulation
from taichi_dem.setup.scene import mass_and_inertia

from .helpers import disks, in_contact_pair, scene

STEPS_PER_CONTACT = 100  # the issue asks for at least 30; 100 resolves duration to 1 %


def clamped_reference(zeta):
    """(overlap duration * w0, restitution) of the clamped contact, for v0 = w0 = 1."""
    wd = math.sqrt(1.0 - zeta**2)
    t = (math.pi - math.atan2(2.0 * zeta * wd, 1.0 - 2.0 * zeta**2)) / wd
    delta = math.exp(-zeta * t) * math.sin(wd * t) / wd
    ddot = math.exp(-zeta * t) * (wd * math.cos(wd * t) - zeta * math.sin(wd * t)) / wd
    return t + delta / -ddot, -ddot


def unclamped_reference(zeta):
    return math.pi / math.sqrt(1.0 - zeta**2), restitution_from_damping_ratio(zeta)


def collide(rt, zeta, clamp, wall, integrator="verlet"):
    """Run one normal impact; return (measured duration * w0, restitution)."""
    r, v0 = 0.008, 0.5
    mat = {"zeta_n": zeta, "zeta_t": 0.0, "mu": 0.0, "mu_wall": 0.0, "clamp_normal": clamp}
    cfg0 = scene(material=mat)
    m, _ = mass_and_inertia(np.array([r]), cfg0.material)
    m_eff = m[0] if wall else m[0] / 2.0
    w0 = math.sqrt(cfg0.material.k_n / m_eff)
    dt = math.pi / w0 / STEPS_PER_CONTACT
    cfg = cfg0.replace(run={"dt": dt, "integrator": integrator})
    if wall:
        d = disks([[0.5, r + 2 * v0 * dt]], [[0.0, -v0]])
    else:
        d = disks([[0.5 - r - v0 * dt, 0.5], [0.5 + r + v0 * dt, 0.5]], [[v0, 0], [-v0, 0]])
    sim = Simulation(cfg, rt, d)
    touching = (lambda: sim.state.pos[0][1] < r) if wall else (lambda: in_contact_pair(sim))
    steps = 0
    for _ in range(10 * STEPS_PER_CONTACT):
        sim.advance(1)
        if touching():
            steps += 1
        elif steps:
            break
    v = sim.state.vel.to_numpy()
    v_out = v[0, 1] if wall else (v[1, 0] - v[0, 0]) / 2.0
    return steps * dt * w0, abs(v_out) / v0


@pytest.mark.parametrize("wall", [False, True], ids=["disk-disk", "disk-wall"])
@pytest.mark.parametrize("clamp", [False, True], ids=["unclamped", "clamped"])
def test_restitution_and_duration(rt, wall, clamp):
    zeta = 0.175
    t_ref, e_ref = (clamped_reference if clamp else unclamped_reference)(zeta)
    t, e = collide(rt, zeta, clamp, wall)
    # Duration is counted in whole steps (1 % of a contact); restitution is O(dt^2).
    assert t == pytest.approx(t_ref, rel=0.02)
    assert e == pytest.approx(e_ref, rel=0.01)


def test_elastic_collision_restores_speed(rt):
    t, e = collide(rt, 0.0, True, wall=False)
    assert e == pytest.approx(1.0, abs=1e-3)
    assert t == pytest.approx(math.pi, rel=0.02)


def test_euler_integrator_also_matches(rt):
    t_ref, e_ref = clamped_reference(0.175)
    t, e = collide(rt, 0.175, True, wall=False, integrator="euler")
    assert t == pytest.approx(t_ref, rel=0.02)
    assert e == pytest.approx(e_ref, rel=0.03)  # first order: larger error at the same dt


def collide_unequal(rt, zeta, clamp, radii, mode):
    """A head-on impact of two disks of ``radii`` (disk 0 first) at a relative speed of
    0.5 m/s, in their centre-of-mass frame; returns (overlap duration * w0, restitution of
    the relative velocity, total momentum after / (m_0 |v_0|)), w0 = sqrt(k_n / m_eff)."""
    v_rel = 0.5
    mat = {"zeta_n": zeta, "zeta_t": 0.0, "mu": 0.0, "mu_wall": 0.0, "clamp_normal": clamp}
    cfg0 = scene(material=mat, numerics={"mode": mode})
    r = np.asarray(radii, dtype=float)
    m, _ = mass_and_inertia(r, cfg0.material)
    m_eff = m[0] * m[1] / (m[0] + m[1])
    w0 = math.sqrt(cfg0.material.k_n / m_eff)
    dt = math.pi / w0 / STEPS_PER_CONTACT
    cfg = cfg0.replace(run={"dt": dt})
    v = np.array([v_rel * m[1], -v_rel * m[0]]) / (m[0] + m[1])  # zero total momentum
    gap = 2.0 * v_rel * dt  # touching from the second step
    d = disks([[0.5 - r[0] - gap / 2, 0.5], [0.5 + r[1] + gap / 2, 0.5]],
              [[v[0], 0.0], [v[1], 0.0]], radius=r)
    sim = Simulation(cfg, rt, d)
    assert sim.mode == mode
    steps = 0
    for _ in range(10 * STEPS_PER_CONTACT):
        sim.advance(1)
        if in_contact_pair(sim):
            steps += 1
        elif steps:
            break
    u = sim.state.vel.to_numpy()[:, 0]
    momentum = (m[0] * u[0] + m[1] * u[1]) / (m[0] * abs(v[0]))
    return steps * dt * w0, (u[1] - u[0]) / v_rel, momentum


@pytest.mark.parametrize("mode, clamp, radii", [
    ("serial", True, (0.008, 0.016)),
    ("serial", False, (0.016, 0.008)),
    ("parallel", True, (0.008, 0.016)),
], ids=["serial-clamped-small-first", "serial-unclamped-large-first",
        "parallel-clamped-small-first"])
def test_unequal_disks_collide_with_the_pair_effective_mass(rt, mode, clamp, radii):
    """Radius ratio 2 (sphere masses: ratio 8), m_eff = 8/9 of the small disk's mass.
    Tolerances as for equal disks: the duration counts whole steps (1 % of a contact: 2 %),
    the restitution 1 % (measured 0.2 to 0.45 %). Both disks' dashpots sized with the small
    disk's m_i / 2 give zeta = 0.75 x 0.175, with the large one's 2.1 x 0.175 (e 10 % and 40 %
    off); the serial mode evaluates the pair in disk 0's row, so the radii come in both
    orders. The parallel mode evaluates it in both rows: momentum is conserved only if they
    agree (1e-9 of m_0 v_0: round-off of the two rows' sums)."""
    zeta = 0.175
    t_ref, e_ref = (clamped_reference if clamp else unclamped_reference)(zeta)
    t, e, momentum = collide_unequal(rt, zeta, clamp, radii, mode)
    print(f"{mode} clamp={clamp} radii={radii}: e = {e:.4f} against {e_ref:.4f}, "
          f"t_c w0 = {t:.4f} against {t_ref:.4f}, momentum {momentum:.1e}")
    assert t == pytest.approx(t_ref, rel=0.02)
    assert e == pytest.approx(e_ref, rel=0.01)
    assert abs(momentum) < 1e-9
