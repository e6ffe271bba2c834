"""Rotational dynamics: rolling on the floor, torque signs, Newton's third law."""

import numpy as np
import pytest

from taichi_dem.core.walls import box_planes
from taichi_dem.engine.simulation import Simulation
from taichi_dem.setup.scene import mass_and_inertia

from .helpers import disks, scene


@pytest.mark.parametrize("mass_model, ratio", [("sphere", 5.0 / 7.0), ("disc", 2.0 / 3.0)])
def test_sliding_disk_ends_rolling_at_analytic_speed(rt, mass_model, ratio):
    """A disk launched sliding with no spin: friction brakes the slip until v = R w. Angular
    momentum about the contact point is conserved: v_final = v0 / (1 + I / (m R^2))."""
    r, v0, g = 0.008, 1.0, 9.81
    cfg = scene(material={"mass_model": mass_model}, run={"gravity": g})
    m, _ = mass_and_inertia(np.array([r]), cfg.material)
    y_rest = r - m[0] * g / cfg.material.k_wall
    sim = Simulation(cfg, rt, disks([[0.05, y_rest]], [[v0, 0.0]], box=(2.0, 0.1)))
    # Slip ends after 2 v0 / (7 mu g) (sphere) ~ 0.1 s; run 0.2 s.
    sim.run(int(0.2 / cfg.run.dt))
    v = sim.state.vel.to_numpy()[0]
    w = sim.state.omega.to_numpy()[0]
    assert v[0] == pytest.approx(ratio * v0, rel=5e-3)
    assert -w * r == pytest.approx(v[0], rel=5e-3)  # rolling right means clockwise spin


def test_torque_signs_follow_model(rt):
    """j on i's right moving up: friction drags i up and turns both disks counter-clockwise
    (docs/MODEL.md, section 3.4: torque on i is R_i (n x F_t), on j R_j (n x F_t))."""
    r = 0.008
    cfg = scene(material={"mu": 0.5})
    d = disks([[0.5, 0.5], [0.5 + 2 * r - 1e-5, 0.5]], [[0, 0], [0, 0.1]])
    sim = Simulation(cfg, rt, d)
    sim.advance(2)
    f, t = sim.state.force.to_numpy(), sim.state.torque.to_numpy()
    assert f[0, 1] > 0 and f[1, 1] < 0
    assert t[0] > 0 and t[1] > 0
    assert t[0] == pytest.approx(t[1], rel=1e-12)  # equal radii: equal torques


def test_spin_is_braked_by_friction(rt):
    """A counter-clockwise spinning disk pressed against a still one is slowed, not sped up."""
    r = 0.008
    cfg = scene(material={"mu": 0.5})
    d = disks([[0.5, 0.5], [0.5 + 2 * r - 1e-5, 0.5]], omega=[50.0, 0.0])
    sim = Simulation(cfg, rt, d)
    sim.advance(2)
    t = sim.state.torque.to_numpy()
    assert t[0] < 0  # opposes the spin
    assert t[1] < 0  # and turns the partner the other way, like meshing gears


@pytest.mark.parametrize("mode", ["serial", "team", "parallel"])
def test_newtons_third_law(rt, mode):
    """Serial and team modes evaluate each pair once and apply +f and -f (team: -f through
    the other thread's cross buffer when j is not its own). Parallel mode gathers:
    both slots of a pair hold opposite forces, to round-off (the compiler's fused
    multiply-adds round the two sides differently in the last bit). Either way the disk
    forces sum to gravity plus the wall forces.

    Torques too (docs/MODEL.md 3.4): every disk's torque is the sum over its contacts of
    R cross2(n, F_t), n from it towards the other body and F_t the tangential force on it;
    for a pair (i, j) both disks get R cross2(n_ij, F_t) with their own R (j's share, in
    serial and team modes, reaches it by reaction or through a cross buffer). Rebuilt here
    in NumPy from the contact list, to 1e-12 of the sum of |R F_t| (round-off). And the
    angular-momentum balance about the origin: sum over disks of x x F + tau is the moment of
    gravity and of the wall forces at their contact points, plus, per pair, the lever-arm
    mismatch delta cross2(n, F_t) (friction acts at x_i + R_i n on i and at x_j - R_j n on j,
    delta apart), to 1e-12 of the sum of |x| |F| + |R F_t|.

    The run must really use the mode asked for (no silent fallback to serial), and it is long
    enough to rebuild the table: the overlaps of the start push the disks out past skin/2
    within a few steps. In team mode every rebuild also rebalances the threads' index ranges
    by cost (:meth:`taichi_dem.engine.schedules.team.Team.rebalance`); the ranges after the run must
    be the ones recomputed here from the last build's table and the rows it overwrote, not the even
    split the team starts with."""
    rng = np.random.default_rng(3)
    g = 0.01 + 0.0168 * np.arange(20)  # pitch just under two radii: a net of small overlaps
    pos = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2) + rng.normal(0, 2e-4, (400, 2))
    n = len(pos)
    vel = rng.normal(0, 0.5, (n, 2))
    cfg = scene(material={"mu": 0.3}, run={"gravity": 9.81}, numerics={"mode": mode})
    sim = Simulation(cfg, rt, disks(pos, vel, radius=rng.uniform(0.008, 0.009, n),
                                    omega=rng.normal(0, 10, n), box=(0.5, 0.5)))
    assert sim.mode == mode
    builds = int(sim.table.n_builds[None])
    if mode == "team":
        even = [t * n // sim.team.threads for t in range(sim.team.threads + 1)]
        assert sim.team.threads == 2 and list(sim.team.lo.to_numpy()) == even
        before = None  # step by step, to keep the table's rows before the last build
        for _ in range(50):
            rows = sim.table.count.to_numpy(), sim.table.touching.to_numpy()
            last = int(sim.table.n_builds[None])
            sim.advance(1)
            if sim.table.n_builds[None] > last:
                before = rows
    else:
        sim.advance(50)
    assert sim.table.n_builds[None] > builds
    if mode == "team":
        lo = list(sim.team.lo.to_numpy())
        assert lo == team_split(sim.table.count.to_numpy(), *before, sim.team.threads)
        assert lo != even
    s = sim.snapshot()
    assert len(s["contact_i"]) > 150
    weight = s["mass"].sum() * np.array([0.0, -9.81])
    total = sim.state.force.to_numpy().sum(axis=0)
    scale = np.abs(s["contact_force"]).sum()
    np.testing.assert_allclose(total, weight + s["wall_force"].sum(axis=0), rtol=0,
                               atol=1e-12 * scale)
    _check_torques(sim, s)
    if mode == "parallel":
        t = sim.table
        count, partner = t.count.to_numpy(), t.partner.to_numpy()
        f, on = t.f_pair.to_numpy(), t.touching.to_numpy()
        pairs = {(i, int(partner[i, k])): f[i, k] for i in range(n) for k in range(count[i])
                 if on[i, k]}
        for (i, j), fij in pairs.items():
            np.testing.assert_allclose(fij, -pairs[(j, i)], rtol=0, atol=1e-14 * scale)


def _cross2(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _check_torques(sim, s):
    """The torque checks of test_newtons_third_law (its docstring), on snapshot ``s``."""
    pos, rad = s["pos"], s["radius"]
    torque = sim.by_id(sim.state.torque.to_numpy())
    force = sim.by_id(sim.state.force.to_numpy())
    i, j, f = s["contact_i"], s["contact_j"], s["contact_force"]
    d = pos[j] - pos[i]
    r = np.linalg.norm(d, axis=1)
    n = d / r[:, None]
    f_t = f - np.sum(f * n, axis=1)[:, None] * n
    arm = _cross2(n, f_t)
    wi, fw = s["wall_contact_i"], s["wall_force"]
    nw = box_planes(float(s["box"][0]))[1][s["wall_id"]]
    want = np.zeros(len(pos))
    np.add.at(want, i, rad[i] * arm)
    np.add.at(want, j, rad[j] * arm)
    np.add.at(want, wi, rad[wi] * _cross2(nw, fw))
    t_scale = np.sum((rad[i] + rad[j]) * np.abs(arm)) + np.sum(rad[wi] * np.abs(fw).sum(axis=1))
    assert np.abs(arm).max() > 1e-3 * np.abs(f).max()  # friction is at work: not vacuous
    np.testing.assert_allclose(torque, want, rtol=0, atol=1e-12 * t_scale)
    # the angular-momentum balance about the origin
    got = np.sum(_cross2(pos, force) + torque)
    gravity = np.array([0.0, -9.81]) * s["mass"][:, None]
    moments = (np.sum(_cross2(pos, gravity)) + np.sum(_cross2(pos[wi] + rad[wi, None] * nw, fw))
               + np.sum((rad[i] + rad[j] - r) * arm))
    l_scale = np.sum(np.linalg.norm(pos, axis=1) * np.linalg.norm(force, axis=1)) + t_scale
    print(f"torques: largest error {np.abs(torque - want).max() / t_scale:.1e} of the scale, "
          f"balance {abs(got - moments) / l_scale:.1e}")
    assert abs(got - moments) < 1e-12 * l_scale


def team_split(count, old_count, old_touching, threads):
    """The team's rebalance redone in NumPy: disk i costs its slots in the table just built
    (``count``) + 2 per pair touching in its row before that build (``old_count``,
    ``old_touching``: the table is rebuilt in place) + 2; thread t starts at the first disk
    whose preceding cost reaches t / T of the total."""
    old = old_touching * (np.arange(old_touching.shape[1]) < old_count[:, None])
    cost = count + 2 * old.sum(axis=1) + 2
    before = np.concatenate([[0], np.cumsum(cost)[:-1]])
    total = cost.sum()
    lo = [0]
    for t in range(1, threads):
        lo.append(int(np.argmax(before * threads >= t * total)))
    return lo + [len(cost)]
