"""Single-body motions with closed-form solutions: a disk sliding into rolling on the floor, the
global drags gamma_t and gamma_r, and a column of disks held by side-wall friction.

Every scene here sets the keys that would betray a mix-up to different values (mu != mu_wall,
k_wall != k_n, gamma_t != gamma_r), so a law that reads the wrong one fails.
"""

import math

import numpy as np
import pytest

from taichi_dem.core.walls import WALL_BOTTOM, WALL_LEFT, WALL_RIGHT
from taichi_dem.engine.simulation import Simulation
from taichi_dem.setup.scene import mass_and_inertia

from .helpers import disks, scene

G = 9.81


# -- (a) sliding into rolling on the floor -------------------------------------------------------

@pytest.mark.parametrize("mass_model", ["disc", "sphere"])
@pytest.mark.parametrize("mu_wall", [0.2, 0.5])
def test_sliding_disk_decelerates_at_mu_g_then_rolls(rt, mass_model, mu_wall):
    """A disk resting on the floor at its static overlap is launched at v0 with no spin.

    While the contact point slips, the floor's friction is the Coulomb cap mu_wall m g: the
    disk decelerates at mu_wall g and spins up at mu_wall m g R / I. With c = 1 + m R^2 / I
    (3 for a disc, 7/2 for a sphere) the slip speed v + omega R falls at c mu_wall g, reaching
    0 at t_s = v0 / (c mu_wall g); from then on the disk rolls at v0 (c - 1) / c (2 v0 / 3 for
    a disc, 5 v0 / 7 for a sphere).

    Tolerances. During the slip the force is constant (f_n = k_wall delta = m g exactly at the
    static overlap, capped friction), which velocity Verlet integrates exactly: deceleration,
    angular deceleration and the t_s of the fitted slip line are checked to 1e-9 relative
    (measured ~1e-12, round-off). The slip must end within one sample interval of t_s. Then
    the tangential spring sticks and rings with about one step's slip change c mu_wall g dt
    (1e-4 to 3e-4 v0 here), decaying in ~10 steps (zeta_t): the slip speed stays below twice that,
    and below 1e-6 v0 from 50 steps after t_s on; the final speed (at 2 t_s) is within 1e-6
    of the formula.
    """
    r, v0, g = 0.008, 0.3, G
    cfg = scene(material={"mass_model": mass_model, "mu_wall": mu_wall, "mu": 0.9},
                run={"gravity": g})
    m, inertia = (float(a[0]) for a in mass_and_inertia(np.array([r]), cfg.material))
    y_rest = r - m * g / cfg.material.k_wall
    sim = Simulation(cfg, rt, disks([[0.05, y_rest]], [[v0, 0.0]], radius=r, box=(1.0, 0.1)))
    c = 1.0 + m * r * r / inertia
    t_s = v0 / (c * mu_wall * g)
    dt = cfg.run.dt
    every = max(1, round(t_s / dt / 40))  # 40 samples over the slip
    ts, vx, om = [0.0], [v0], [0.0]
    floor_force = None
    while sim.time < 1.6 * t_s:
        sim.advance(every)
        ts.append(sim.time)
        vx.append(sim.state.vel.to_numpy()[0, 0])
        om.append(sim.state.omega.to_numpy()[0])
        if floor_force is None and sim.time > 0.5 * t_s:
            s = sim.snapshot()
            assert list(s["wall_id"]) == [WALL_BOTTOM]
            floor_force = s["wall_force"][0]
    ts, vx, om = np.array(ts), np.array(vx), np.array(om)
    slip = vx + om * r  # speed of the contact point (omega < 0: clockwise, rolling right)

    sliding = ts <= 0.95 * t_s
    decel = -np.polyfit(ts[sliding], vx[sliding], 1)[0]
    spin_up = -np.polyfit(ts[sliding], om[sliding], 1)[0]
    a_s, b_s = np.polyfit(ts[sliding], slip[sliding], 1)
    assert decel == pytest.approx(mu_wall * g, rel=1e-9)
    assert spin_up == pytest.approx(mu_wall * m * g * r / inertia, rel=1e-9)
    assert -b_s / a_s == pytest.approx(t_s, rel=1e-9)
    # The floor's force during the slip: normal m g, friction at the cap, against the motion.
    np.testing.assert_allclose(floor_force, [-mu_wall * m * g, m * g], rtol=1e-9)

    # The slip ends at the step where it would change sign; the stuck spring then rings with
    # an amplitude of about one step's slip change, c mu_wall g dt, and decays in ~10 steps.
    step_slip = c * mu_wall * g * dt
    k = int(np.argmax(slip < 2.0 * step_slip))  # the first sample that no longer slips
    assert k > 0 and np.all(slip[:k] > 0)
    assert t_s - 2.0 * dt <= ts[k] < t_s + every * dt
    assert np.all(np.abs(slip[k:]) < 2.0 * step_slip)
    rolling = ts > t_s + 50 * dt
    assert rolling.sum() > 5 and np.all(np.abs(slip[rolling]) < 1e-6 * v0)

    sim.advance(round(0.4 * t_s / dt))  # to 2 t_s: the stuck spring's ringing has decayed
    v, w = sim.state.vel.to_numpy()[0], sim.state.omega.to_numpy()[0]
    assert v[0] == pytest.approx(v0 * (c - 1.0) / c, rel=1e-6)
    assert -w * r == pytest.approx(v[0], rel=1e-6)
    assert abs(v[1]) < 1e-9 * v0  # it never left the floor


# -- (b), (c) global damping ---------------------------------------------------------------------

GAMMA_T, GAMMA_R = 200.0, 120.0  # 1/s: gamma dt = 1e-3 and 6e-4 at the default dt
DECAY_STEPS = (500, 1000, 2000, 4000)  # gamma_t t = 0.5 ... 4


def _free_decay(rt):
    """Two free disks (no gravity, no contacts): disk 0 moving, disk 1 spinning; yields
    (steps, time, snapshot) at DECAY_STEPS."""
    cfg = scene(material={"gamma_t": GAMMA_T, "gamma_r": GAMMA_R})
    v0, w0, x0 = np.array([0.3, -0.4]), 50.0, np.array([0.3, 0.5])
    sim = Simulation(cfg, rt, disks([x0, [0.7, 0.5]], [v0, [0.0, 0.0]], omega=[0.0, w0]))
    done = 0
    for n in DECAY_STEPS:
        sim.advance(n - done)
        done = n
        yield n, sim.time, sim.snapshot(), (v0, w0, x0, cfg.run.dt)


def _verlet_decay(h: float, n: int) -> float:
    """v_n / v_0 of velocity Verlet under a = -gamma v, h = gamma dt: the drag is evaluated
    with the half-step velocity, v_half(k+1) = (1 - h) v_half(k), v(k) = (1 - h/2) v_half(k),
    from the primed force -gamma v_0: v_n = v_0 (1 - h/2)^2 (1 - h)^(n-1)."""
    return (1.0 - h / 2.0) ** 2 * (1.0 - h) ** (n - 1)


def test_gamma_t_decays_velocity_exponentially(rt):
    """A free disk under the drag -gamma_t m v: v(t) = v0 exp(-gamma_t t) and
    x(t) = x0 + v0 (1 - exp(-gamma_t t)) / gamma_t, compared at gamma_t t = 0.5, 1, 2, 4.

    Tolerances. The integrator's map (:func:`_verlet_decay`) differs from the exponential by
    (gamma_t t)(gamma_t dt) / 2 relative to leading order (measured: 2.0e-3 at gamma_t t = 4,
    gamma_t dt = 1e-3): v(t)/v0 is checked to (gamma_t t)(gamma_t dt) relative, twice that,
    so a 0.1 % error in the drag rate fails; the displacement, whose error is gamma_t dt / 2
    of v0 / gamma_t, to gamma_t dt. The velocity also matches Verlet's discrete solution to
    1e-10 (round-off, measured < 1e-14). The spinning disk must not move, the moving one not
    spin: the drags are not mixed up (gamma_r = 0.6 gamma_t here)."""
    for n, t, s, (v0, _w0, x0, dt) in _free_decay(rt):
        h = GAMMA_T * dt
        ratio = s["vel"][0] / v0
        np.testing.assert_allclose(ratio, math.exp(-GAMMA_T * t), rtol=GAMMA_T * t * h)
        np.testing.assert_allclose(ratio, _verlet_decay(h, n), rtol=1e-10)
        x_exact = x0 + v0 * (1.0 - math.exp(-GAMMA_T * t)) / GAMMA_T
        np.testing.assert_allclose(s["pos"][0], x_exact, rtol=0,
                                   atol=h * np.abs(v0).max() / GAMMA_T)
        assert s["omega"][0] == 0.0 and np.all(s["vel"][1] == 0.0)


def test_gamma_r_decays_spin_exponentially(rt):
    """A free disk under the drag torque -gamma_r I omega: omega(t) = omega0 exp(-gamma_r t),
    compared at the same times (gamma_r t = 0.3 ... 2.4).

    Tolerances as for gamma_t: (gamma_r t)(gamma_r dt) relative against the exponential (twice
    the integrator's leading error, measured 7.2e-4 at gamma_r t = 2.4), 1e-10 against
    Verlet's discrete solution. A spin decaying at gamma_t's rate (0.2 % too fast per step
    here) or with I taken as m R^2 would fail."""
    for n, t, s, (_v0, w0, _x0, dt) in _free_decay(rt):
        h = GAMMA_R * dt
        ratio = s["omega"][1] / w0
        assert ratio == pytest.approx(math.exp(-GAMMA_R * t), rel=GAMMA_R * t * h)
        assert ratio == pytest.approx(_verlet_decay(h, n), rel=1e-10)


# -- (c') what a step accumulates, in each precision ----------------------------------------

FALL_STEPS = 30_000  # 0.15 s at the paper's dt: the small scene's fall to its pile


@pytest.mark.parametrize("precision", ["f64", "mixed"])
def test_free_fall_and_spin_decay_keep_their_digits(make_rt, precision):
    """Disk 0 falls freely from rest and disk 1 spins down under gamma_r (no contacts) for
    FALL_STEPS steps of 5e-6 s. Velocity Verlet integrates a constant force exactly:
    v_y(t) = -g t, and the spin follows Verlet's drag map (:func:`_verlet_decay`).

    Why in each precision: a step adds an increment that is small against the value (here
    g dt / 2 = 2.5e-5 m/s against ~1 m/s), and a value kept in f32 rounds that sum the same
    way step after step, so the error grows instead of averaging out: with f32 velocities
    and spins (mixed precision before they moved to f64) the fall was off -g t by up to
    4.7e-4 and the spin off its map by 1.1e-6 (docs/RELIABILITY.md 5, measured). Tolerances:
    f64 1e-10 relative (round-off; measured 9e-13); mixed 1e-6 relative, 30 times what
    rounding g and the drag rate to f32 gives (measured 2.5e-8 and 3.0e-8)."""
    g, dt, gamma_r, w0 = G, 5.0e-6, 20.0, 30.0
    rt = make_rt(precision)
    cfg = scene(material={"gamma_r": gamma_r}, run={"gravity": g, "dt": dt})
    # _free_decay's two disks and box (the same kernels): a 0.11 m fall from mid-height
    sim = Simulation(cfg, rt, disks([[0.3, 0.5], [0.7, 0.5]], omega=[0.0, w0]))
    rtol = 1e-10 if precision == "f64" else 1e-6
    worst_v = worst_w = 0.0
    for k in range(1, 11):
        sim.advance(FALL_STEPS // 10)
        n = k * FALL_STEPS // 10
        v = sim.state.vel.to_numpy().astype(float)
        w = sim.state.omega.to_numpy().astype(float)
        exact = -g * n * dt
        worst_v = max(worst_v, *np.abs(v[:, 1] / exact - 1.0))
        worst_w = max(worst_w, abs(w[1] / (w0 * _verlet_decay(gamma_r * dt, n)) - 1.0))
        assert v[0, 0] == 0.0 and w[0] == 0.0
    assert worst_v < rtol and worst_w < rtol, (worst_v, worst_w)


# -- (d) a column held by side-wall friction -----------------------------------------------------

def test_side_wall_friction_carries_a_column(rt):
    """Five disks of radius R stacked in a box of width 2 R - 2 delta: each overlaps both side
    walls by delta, so each side wall presses with F_n = k_wall delta and its friction holds
    at most mu_wall F_n. delta is chosen so the two walls can hold half a disk's weight.

    1. Falling (the disks start apart, 2e-5 m gaps): every side contact slides, |F_t| =
       mu_wall F_n within 1e-6 relative (measured 2e-16: the Coulomb cap), upward, with
       F_n = k_wall delta (1e-8, the round-off of delta = R - x), and each disk falls at
       g - 2 mu_wall k_wall delta / m = g / 2 (1e-8, measured 2e-11), without spinning.
    2. At rest (max |v| < 1e-9 m/s): floor force + the side walls' vertical forces = the
       weight within 1e-6 relative; the side walls carry a real share of it (more than 10 %,
       measured 35 %: zeta_n = 0.9 makes the landings nearly plastic, so no rebound locks the
       friction downwards) and no more than their capacity 2 mu_wall k_wall delta per disk
       (half the weight); no contact exceeds the Coulomb cap.
    3. mu_wall set to 0: the column drops onto the floor, which then carries the whole weight
       (1e-6 relative), and the side walls exert no vertical force at all (1e-12 of it).
    """
    R, N = 0.008, 5
    mu_w, k_w = 0.5, 1.0e6
    cfg = scene(material={"mu_wall": mu_w, "mu": 0.2, "k_wall": k_w, "zeta_n": 0.9},
                run={"gravity": G})
    m = float(mass_and_inertia(np.array([R]), cfg.material)[0][0])
    weight = N * m * G
    delta = 0.5 * m * G / (2.0 * mu_w * k_w)
    width = 2.0 * R - 2.0 * delta
    gap = 2.0e-5
    y0 = R + gap + np.arange(N) * (2.0 * R + gap)
    sim = Simulation(cfg, rt, disks(np.stack([np.full(N, width / 2), y0], axis=1), radius=R,
                                    box=(width, 0.2)))
    assert sim.grid.nx == 1  # one column of cells, narrower than a cell

    # 1. the free fall: about 570 steps to the floor
    a = G - 2.0 * mu_w * k_w * delta / m
    assert a == pytest.approx(G / 2)
    ts, vys = [], []
    for _ in range(10):
        sim.advance(50)
        s = sim.snapshot()
        assert len(s["contact_i"]) == 0
        side = s["wall_id"] != WALL_BOTTOM
        assert side.all() and len(side) == 2 * N
        assert sorted(s["wall_id"]) == [WALL_LEFT] * N + [WALL_RIGHT] * N
        f_n, f_t = np.abs(s["wall_force"][:, 0]), s["wall_force"][:, 1]
        np.testing.assert_allclose(f_t, mu_w * f_n, rtol=1e-6)  # > 0: upwards, at the cap
        np.testing.assert_allclose(f_n, k_w * delta, rtol=1e-8)
        assert np.abs(s["omega"]).max() < 1e-12
        ts.append(sim.time)
        vys.append(s["vel"][:, 1])
    vys = np.array(vys)
    for i in range(N):
        assert -np.polyfit(ts, vys[:, i], 1)[0] == pytest.approx(a, rel=1e-8)

    def settle():
        for _ in range(20):
            sim.advance(1000)
            if np.abs(sim.state.vel.to_numpy()).max() < 1e-9:
                break
        s = sim.snapshot()
        assert np.abs(s["vel"]).max() < 1e-9, "the column did not come to rest"
        assert len(s["contact_i"]) == N - 1  # a stack
        floor = s["wall_id"] == WALL_BOTTOM
        assert floor.sum() == 1
        return s, s["wall_force"][floor, 1].sum(), s["wall_force"][~floor]

    # 2. at rest: the walls hold part of the weight
    s, floor_fy, side_f = settle()
    assert floor_fy + side_f[:, 1].sum() == pytest.approx(weight, rel=1e-6)
    side_share = side_f[:, 1].sum() / weight
    assert 0.1 < side_share <= 0.5 * (1.0 + 1e-9)
    assert np.all(np.abs(side_f[:, 1]) <= mu_w * np.abs(side_f[:, 0]) * (1.0 + 1e-12))

    # 3. frictionless walls: the floor carries everything
    sim.set_material(mu_wall=0.0)
    s, floor_fy, side_f = settle()
    assert floor_fy == pytest.approx(weight, rel=1e-6)
    assert np.abs(side_f[:, 1]).max() <= 1e-12 * weight
    assert len(side_f) == 2 * N  # still pressed against both walls
