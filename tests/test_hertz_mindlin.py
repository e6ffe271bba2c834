"""Hertz-Mindlin's normal impact against Hertz theory (the Chung & Ooi, Granular Matter 2011,
test 1 and 2 type: an elastic normal impact, then the restitution at two speeds).

Hertz theory for two elastic bodies of effective mass m*, radius R* and modulus E* meeting at
speed v (Johnson, "Contact Mechanics", section 11.4): the largest overlap
delta_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5), the largest force
(4/3) E* sqrt(R*) delta_max^(3/2), and the contact duration
t_c = 2.868 (m*^2 / (R* E*^2 v))^(1/5). A disk-disk impact (m* = m/2, R* = R/2) and a
disk-floor impact (m* = m, R* = R, the wall of the disks' material) run through the engine's
two contact paths.

Tolerances: 1 % on each, as the issue asks. The run resolves t_c with STEPS_PER_CONTACT = 250
steps of velocity Verlet (second order: a discretisation error of order (pi / 250)^2 ~ 1e-4
relative), the duration is found by interpolating the overlap's zero crossings, and the
sampled peak force lies within (pi / 250)^2 / 2 of the true one. Measured errors are printed.
"""

import dataclasses
import math

import numpy as np
import pytest

from taichi_dem.core.contact_math import hertz_moduli, tsuji_factor
from taichi_dem.engine.simulation import Simulation
from taichi_dem.setup.scene import mass_and_inertia

from .helpers import disks, scene

R = 0.008
E, NU = 1.0e9, 0.3
E_STAR = hertz_moduli(E, NU)[0]
STEPS_PER_CONTACT = 250  # each step of the impact is a Python round trip: this many, no more


def hertz(m_star: float, r_star: float, v: float) -> dict:
    d_max = (15.0 * m_star * v * v / (16.0 * E_STAR * math.sqrt(r_star))) ** 0.4
    return {"delta": d_max, "force": 4.0 / 3.0 * E_STAR * math.sqrt(r_star) * d_max ** 1.5,
            "t_c": 2.868 * (m_star**2 / (r_star * E_STAR**2 * v)) ** 0.2}


def impact(rt, kind: str, v: float, restitution: float = 1.0, clamp: bool = True,
           material: dict | None = None) -> dict:
    """Run one head-on impact; returns the measured largest overlap, force, duration and
    restitution beside Hertz theory's. ``material``: keys over Hertz-Mindlin's (another
    damping part: tests/test_law_parts.py)."""
    cfg = scene(material={"law": "hertz_mindlin", "youngs_modulus": E, "poisson_ratio": NU,
                          "restitution": restitution, "mu": 0.0, "mu_wall": 0.0,
                          "clamp_normal": clamp, **(material or {})},
                packing={"max_initial_speed": v})
    m = float(mass_and_inertia(np.array([R]), cfg.material)[0][0])
    m_star, r_star = (m / 2.0, R / 2.0) if kind == "pair" else (m, R)
    theory = hertz(m_star, r_star, v)
    dt = theory["t_c"] / STEPS_PER_CONTACT
    cfg = cfg.replace(run={"dt": dt})
    gap = 2e-3 * R  # starts just apart
    if kind == "pair":
        d = disks([[0.5 - R - gap / 2, 0.5], [0.5 + R + gap / 2, 0.5]],
                  [[v / 2, 0.0], [-v / 2, 0.0]], radius=R)
    else:
        d = disks([[0.5, R + gap]], [[0.0, -v]], radius=R)
    sim = Simulation(cfg, rt, d)
    ts, overlap, force = [], [], []
    for _ in range(int(1.6 * theory["t_c"] / dt) + int(gap / v / dt) + 10):
        sim.advance(1)
        pos = sim.state.pos.to_numpy()
        if kind == "pair":
            ov = 2 * R - (pos[1, 0] - pos[0, 0])
        else:
            ov = R - pos[0, 1]
        ts.append(sim.time)
        overlap.append(ov)
        force.append(float(np.linalg.norm(sim.state.force.to_numpy()[0])))
    ts, overlap, force = np.array(ts), np.array(overlap), np.array(force)
    on = np.nonzero(overlap > 0)[0]
    a, b = on[0], on[-1]
    t_in = ts[a - 1] + (ts[a] - ts[a - 1]) * (-overlap[a - 1]) / (overlap[a] - overlap[a - 1])
    t_out = ts[b] + (ts[b + 1] - ts[b]) * overlap[b] / (overlap[b] - overlap[b + 1])
    vel = sim.state.vel.to_numpy()
    v_after = (vel[1, 0] - vel[0, 0]) if kind == "pair" else vel[0, 1]
    return {"theory": theory, "delta": overlap.max(), "force": force.max(),
            "t_c": t_out - t_in, "e": v_after / v}


@pytest.mark.parametrize("kind", ["pair", "wall"])
@pytest.mark.parametrize("v", [0.2, 2.0])
def test_elastic_impact_matches_hertz_theory(rt, kind, v):
    got = impact(rt, kind, v)
    th = got["theory"]
    errors = {k: got[k] / th[k] - 1.0 for k in ("delta", "force", "t_c")}
    print(kind, v, {k: f"{e:+.2e}" for k, e in errors.items()}, "e =", got["e"])
    for key, err in errors.items():
        assert abs(err) < 0.01, (key, err)
    assert got["e"] == pytest.approx(1.0, abs=1e-3)  # elastic: no dashpot at e = 1


def hertz_bounce(factor: float, clamp: bool = True, steps: int = 20_000) -> float:
    """Independent reference: the head-on impact of Hertz's spring with a dashpot
    b = factor sqrt(S m*), S = 1.5 sqrt(delta) (Tsuji's form), integrated by RK4 in units
    where m* = v0 = (4/3) E* sqrt(R*) = 1 (the form makes the result speed-free). With
    ``clamp`` the force is held at f_n >= 0 and the restitution is the speed when it lets go;
    without, the speed when the overlap closes. 20,000 steps per contact time: ~1e-7."""
    c = factor * math.sqrt(1.5)  # b sqrt(...) = c delta^(1/4)

    def accel(d, v):
        if d <= 0:
            return 0.0
        f = d**1.5 + c * d**0.25 * v
        return -max(f, 0.0) if clamp else -f

    dt = 2.868 * (1.0 / 0.75**2) ** 0.2 / steps
    d, v = 0.0, 1.0  # overlap and its rate
    for _ in range(20 * steps):
        k1d, k1v = v, accel(d, v)
        k2d, k2v = v + dt / 2 * k1v, accel(d + dt / 2 * k1d, v + dt / 2 * k1v)
        k3d, k3v = v + dt / 2 * k2v, accel(d + dt / 2 * k2d, v + dt / 2 * k2v)
        k4d, k4v = v + dt * k3v, accel(d + dt * k3d, v + dt * k3v)
        d += dt / 6 * (k1d + 2 * k2d + 2 * k3d + k4d)
        v += dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        if (clamp and v < 0 and accel(d, v) >= 0) or d < 0:
            return -v
    raise AssertionError("the contact never ended")


def clamped_tsuji_bounce(e: float, steps: int = 20_000) -> float:
    """:func:`hertz_bounce` with Tsuji's dashpot set for e, the force clamped."""
    return hertz_bounce(tsuji_factor(e), clamp=True, steps=steps)


def test_delivered_restitution_is_the_clamped_law_s():
    """Material.normal_restitution() is what a clamped contact delivers, not the e asked for:
    against the RK4 impact above, within 1e-6 (measured 3e-7 for e = 0.5 and 0.8, converging
    with the step), and without the clamp the e asked for."""
    for e in (0.3, 0.5, 0.8):
        mat = scene(material={"law": "hertz_mindlin", "youngs_modulus": E,
                              "poisson_ratio": NU, "restitution": e}).material
        assert mat.normal_restitution() == pytest.approx(clamped_tsuji_bounce(e), abs=1e-6)
        assert mat.normal_restitution() > e
        assert dataclasses.replace(mat, clamp_normal=False).normal_restitution() == e


@pytest.mark.parametrize("kind", ["pair", "wall"])
def test_restitution_is_independent_of_impact_speed(rt, kind):
    """Tsuji's dashpot grows as delta^(1/4), so the restitution does not depend on the speed
    (unlike a constant dashpot on a Hertz spring). Measured at 0.2 and 2 m/s: equal within 1 %
    (measured: 7e-4). The speed-free value is not the e asked for: the clamp f_n >= 0 lets go
    before the overlap closes, so e = 0.5 delivers 0.5503, what normal_restitution() says
    (docs/MODEL.md, 3.7): within 2e-3, the step's error at 250 steps a contact (measured
    5e-4)."""
    e_in = 0.5
    slow, fast = impact(rt, kind, 0.2, e_in)["e"], impact(rt, kind, 2.0, e_in)["e"]
    print(kind, "e(0.2 m/s) =", slow, "e(2 m/s) =", fast)
    assert fast == pytest.approx(slow, rel=0.01)
    delivered = scene(material={"law": "hertz_mindlin", "youngs_modulus": E,
                                "poisson_ratio": NU, "restitution": e_in}).material
    for e in (slow, fast):
        assert e == pytest.approx(delivered.normal_restitution(), abs=2e-3)


def test_tsuji_s_factor_is_exact_without_the_clamp(rt):
    """Without the clamp Tsuji's 2 sqrt(5/6) beta gives the e asked for (an RK4 impact: to
    2e-7, converging with the step): the engine's pair at 2 m/s within 2e-3, the step's error
    at 250 steps a contact (measured 0.4997)."""
    got = impact(rt, "pair", 2.0, 0.5, clamp=False)["e"]
    print("unclamped e =", got)
    assert got == pytest.approx(0.5, abs=2e-3)


def test_an_impact_too_fast_for_the_step_stops_with_the_reason(rt):
    """The step limits are taken at the largest expected overlap (here: an impact at
    packing.max_initial_speed = 0.2 m/s); a pair meeting at 20 m/s overlaps far more, where
    the stiffer contact makes run.dt unstable: the guard stops the run and says so. (The
    guard looks every numerics.check_every steps: 1 here, since this impact lasts two steps;
    at the default 1000 a collision that short would pass unseen.)"""
    from taichi_dem.core.errors import SimulationError
    from taichi_dem.setup.stability import check_time_step

    cfg = scene(material={"law": "hertz_mindlin", "youngs_modulus": E, "poisson_ratio": NU,
                          "restitution": 0.9}, packing={"max_initial_speed": 0.2})
    m = mass_and_inertia(np.array([R, R]), cfg.material)[0]
    stable = check_time_step(cfg, m, np.array([R, R]), 1.0)[1]
    cfg = cfg.replace(run={"dt": 0.9 * stable.dt}, numerics={"check_every": 1})
    d = disks([[0.5 - R - 1e-4, 0.5], [0.5 + R + 1e-4, 0.5]], [[10.0, 0.0], [-10.0, 0.0]],
              radius=R)
    sim = Simulation(cfg, rt, d)
    assert sim.hertz_unstable_ratio < cfg.numerics.max_overlap_ratio
    with pytest.raises(SimulationError, match="Hertz-Mindlin contact is so stiff"):
        sim.run(steps=20_000)
