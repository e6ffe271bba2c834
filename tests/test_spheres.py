"""3D spheres against theory: the Chung & Ooi (Granular Matter 13:643, 2011) benchmark impacts,
in the Hertz-Mindlin and the linear law.

Each law runs one *impact board*: independent impacts side by side in one box with no gravity,
far enough apart (a metre of floor for a centimetre sphere) that nothing but the planned
pairs and the floor ever meet, so one compile serves every case and every number below comes
from one run of the engine's own kernels. The material is Chung & Ooi's glass of their test 1
(E = 48 GPa, nu = 0.20, rho = 2800 kg/m^3, R = 10 mm), with their test 4's friction mu =
0.092 (aluminium oxide) for the oblique impacts; the floor is of the spheres' material
(docs/MODEL.md, 3.7: E* = E / (2 (1 - nu^2)) for a wall as for a pair).

- Normal impacts (tests 1 and 2 type): two spheres meeting head on at 2 x 10 m/s, and a
  sphere on the floor at 0.2, 1 and 10 m/s. The largest overlap, the largest force and the
  duration against Hertz theory (Johnson, "Contact Mechanics", 11.4): delta_max =
  (15 m* v^2 / (16 E* sqrt(R*)))^(2/5), F_max = (4/3) E* sqrt(R*) delta_max^(3/2),
  t_c = (4/5) B(2/5, 1/2) delta_max / v; for the linear law, delta_max = v sqrt(m*/k),
  F_max = k delta_max, t_c = pi sqrt(m*/k). 1 %.
- Restitution against the impact speed (test 3 type): a damped floor impact at 0.2, 1 and
  10 m/s. The linear law's viscoelastic zeta gives one restitution at every speed (its
  equation is linear: exp(-pi zeta / sqrt(1 - zeta^2)) exactly for an unclamped force),
  Tsuji's Hertz dashpot one as well (its b grows as delta^(1/4): Tsuji, Tanaka & Ishida 1992).
  Spread over the speeds below 0.2 % (the equations are exactly speed-independent; what
  varies is velocity Verlet's first-order error in a dashpot: the damped board runs at 200
  or more steps per contact).
- Oblique impacts on the floor at 3.9 m/s (test 4), the incidence from 5 to 85 degrees:
  every impact obeys Coulomb, |J_t| <= mu J_n, and the spin follows the tangential impulse,
  R dw = 5/2 dv_t for a solid sphere (I = 2/5 m R^2: momentum and angular momentum about the
  contact point); above tan(theta) = 7/2 mu (1 + e) the contact slides throughout and
  J_t / J_n = mu (rigid-body theory, Maw, Barber & Fawcett 1976), 1 %.
- Oblique impacts of two spheres (test 7 type), the impulses taken along the contact's
  normal as it turns: J_t / J_n = mu in gross sliding, and each sphere's spin follows its
  torque, I dw = R n x J_t.
- Two spheres with spins (test 8 type), meeting head on: opposite spins about one axis move
  the two surfaces the same way at the contact, so nothing slides and the spins and the
  tangential velocities stay as they were; equal spins slide, J_t / J_n = mu.

Tolerances: the run resolves the fastest contact with STEPS_PER_CONTACT = 100 steps of
velocity Verlet (a discretisation error of order (pi / 100)^2 ~ 1e-3), the duration is found
by interpolating the overlap's zero crossings, the peak force lies within (pi / 100)^2 / 2 of
the sampled one.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import taichi as ti

from taichi_dem.core.contact_math import hertz_moduli
from taichi_dem.engine.simulation import Simulation
from taichi_dem.setup.scene import disks_from_arrays, mass_and_inertia

from .helpers import scene

R = 0.010
GLASS = {"youngs_modulus": 4.8e10, "poisson_ratio": 0.20, "density": 2800.0}
MU = 0.092
E_STAR = hertz_moduli(GLASS["youngs_modulus"], GLASS["poisson_ratio"])[0]
K_LINEAR = 2.0e6  # N/m, the linear law's k_n and k_wall (a contact time of ~ 0.2 ms)
STEPS_PER_CONTACT = 100
FLOOR_SPEEDS = (0.2, 1.0, 10.0)
PAIR_SPEED = 10.0  # each sphere, towards the other (test 1)
OBLIQUE_SPEED = 3.9  # test 4
ANGLES = (5.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 85.0)  # from the normal, degrees
PAIR_ANGLES = (50.0, 70.0)  # two spheres, relative velocity from the line of centres
SPIN = 300.0  # rad/s, test 8 type
PITCH = 0.1  # m between impacts on the board
BOX = (1.2, 1.2, 0.3)
Z0 = 0.1  # the height of the pairs' centres, m


def sphere_scene(law: str, damped: bool):
    """The board's scene: 3D, no gravity, the law with or without damping (e = 0.5)."""
    if law == "hertz":
        material = {"law": "hertz_mindlin", **GLASS, "restitution": 0.5 if damped else 1.0}
    else:
        material = {"density": GLASS["density"], "k_n": K_LINEAR, "k_wall": K_LINEAR,
                    "k_t": 2.0 / 3.0 * K_LINEAR, "zeta_n": 0.2 if damped else 0.0,
                    "zeta_t": 0.2 if damped else 0.0}
    return scene(material={**material, "mu": MU, "mu_wall": MU, "clamp_normal": False},
                 packing={"dim": 3, "n_columns": 1, "n_rows": 1},
                 numerics={"contact_slots": 8, "steps_per_call": 1})


def hertz(m_star: float, r_star: float, v: float) -> dict:
    d_max = (15.0 * m_star * v * v / (16.0 * E_STAR * math.sqrt(r_star))) ** 0.4
    beta = math.gamma(0.4) * math.gamma(0.5) / math.gamma(0.9)  # B(2/5, 1/2)
    return {"delta": d_max, "force": 4.0 / 3.0 * E_STAR * math.sqrt(r_star) * d_max ** 1.5,
            "t_c": 0.8 * beta * d_max / v}


def linear(m_star: float, k: float, v: float) -> dict:
    w = math.sqrt(k / m_star)
    return {"delta": v / w, "force": k * v / w, "t_c": math.pi / w}


class Board:
    """The impacts' bodies, laid out on the board: ``probes`` (name -> (kind, body ids, the
    parameter)), positions, velocities and spins."""

    def __init__(self, gap: float):
        self.pos, self.vel, self.omega, self.probes = [], [], [], {}
        self.gap = gap  # m apart at the start, per m/s of approach
        self.slot = 0

    def _place(self, bodies):
        x0 = PITCH * (1 + self.slot % 10)
        y0 = PITCH * (1 + self.slot // 10)
        self.slot += 1
        ids = []
        for offset, vel, omega in bodies:
            ids.append(len(self.pos))
            self.pos.append([x0 + offset[0], y0 + offset[1], offset[2]])
            self.vel.append(vel)
            self.omega.append(omega)
        return ids

    def floor(self, name, v_n, v_t=0.0, spin=(0.0, 0.0, 0.0)):
        gap = self.gap * v_n
        self.probes[name] = ("floor", self._place([((0, 0, R + gap), (v_t, 0, -v_n), spin)]))

    def pair(self, name, v_rel, angle=0.0, spins=((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))):
        """Two spheres on a line along x, their relative velocity ``v_rel`` at ``angle``
        degrees from it (in x-z), each moving half of it."""
        a = math.radians(angle)
        half = np.array([math.cos(a), 0.0, math.sin(a)]) * v_rel / 2.0
        gap = self.gap * v_rel * math.cos(a)
        c = R + gap / 2.0
        self.probes[name] = ("pair", self._place([((-c, 0, Z0), tuple(half), spins[0]),
                                                  ((c, 0, Z0), tuple(-half), spins[1])]))

    def disks(self):
        return disks_from_arrays(np.array(self.pos), R, BOX, vel=np.array(self.vel),
                                 omega=np.array(self.omega))


def board_layout(gap_time: float) -> Board:
    b = Board(gap_time)
    b.pair("head_on", 2.0 * PAIR_SPEED)
    for v in FLOOR_SPEEDS:
        b.floor(f"floor_{v:g}", v)
    for deg in ANGLES:
        a = math.radians(deg)
        b.floor(f"oblique_{deg:g}", OBLIQUE_SPEED * math.cos(a), OBLIQUE_SPEED * math.sin(a))
    for deg in PAIR_ANGLES:
        b.pair(f"pair_oblique_{deg:g}", OBLIQUE_SPEED, deg)
    b.pair("spins_opposite", 2.0, spins=((0, SPIN, 0), (0, -SPIN, 0)))
    b.pair("spins_equal", 2.0, spins=((0, SPIN, 0), (0, SPIN, 0)))
    return b


def run_board(law: str, damped: bool) -> dict:
    """Run one board to the end of its slowest impact; per probe: the overlap and the normal
    and tangential forces at every step, the velocities and spins before and after, and the
    impulses along the turning normal."""
    from taichi_dem.engine.backend import runtime

    cfg = sphere_scene(law, damped)
    m = float(mass_and_inertia(np.array([R]), cfg.material)[0][0])
    fastest = (hertz(m / 2, R / 2, 2 * PAIR_SPEED)["t_c"] if law == "hertz"
               else linear(m / 2, K_LINEAR, 1.0)["t_c"])
    slowest = (hertz(m, R, min(FLOOR_SPEEDS))["t_c"] if law == "hertz"
               else linear(m, K_LINEAR, 1.0)["t_c"])
    # a damped board's restitution carries the dashpot's first-order error: twice the steps
    dt = fastest / (2 * STEPS_PER_CONTACT if damped else STEPS_PER_CONTACT)
    # 20.5 steps of free flight before each contact: every one begins mid-step, so that no
    # speed meets the floor at another phase of the step (a damped contact's discrete
    # restitution depends on it at first order in dt)
    board = board_layout(20.5 * dt)
    rt = runtime.init("cpu", "f64", threads=2)
    try:
        sim = Simulation(cfg.replace(run={"dt": dt}), rt, board.disks())
        start = sim.state_view()
        v0, w0 = start.vel.copy(), start.omega.copy()
        rows = {k: [] for k in ("pos", "force", "torque")}
        for _ in range(int(1.3 * slowest / dt) + 40):
            sim.advance(1)
            for k in rows:  # in slot order: the board is never renumbered (no sort_every)
                rows[k].append(sim.by_id(getattr(sim.state, k).to_numpy()))
        end = sim.state_view()
        out = {"dt": dt, "m": m, "inertia": 0.4 * m * R * R, "v0": v0, "w0": w0,
               "v1": end.vel.copy(), "w1": end.omega.copy(),
               **{k: np.array(v) for k, v in rows.items()}}
    finally:
        ti.reset()
    out["probes"] = {name: measure(kind, ids, out) for name, (kind, ids) in board.probes.items()}
    return out


def measure(kind: str, ids, run: dict) -> dict:
    """Overlap, normal force and impulses of one probe from the board's history."""
    pos, force, dt = run["pos"], run["force"], run["dt"]
    a = ids[0]
    if kind == "floor":
        n = np.broadcast_to([0.0, 0.0, -1.0], (len(pos), 3))
        overlap = R - pos[:, a, 2]
    else:
        d = pos[:, ids[1]] - pos[:, a]
        dist = np.linalg.norm(d, axis=1)
        n = d / dist[:, None]
        overlap = 2 * R - dist
    f = force[:, a]  # the contact force on sphere a (no gravity, nothing else touches it)
    f_n = -np.sum(f * n, axis=1)  # > 0 pushing a away
    f_t = f + f_n[:, None] * n
    on = np.flatnonzero(overlap > 0)
    i, j = on[0], on[-1]
    t_in = (i - 1) + (-overlap[i - 1]) / (overlap[i] - overlap[i - 1])
    t_out = j + overlap[j] / (overlap[j] - overlap[j + 1])
    return {"ids": ids, "overlap": overlap.max(), "force": f_n.max(),
            "t_c": (t_out - t_in) * dt, "j_n": f_n.sum() * dt,
            "j_t": np.linalg.norm(f_t.sum(axis=0)) * dt,
            "j_t_path": np.linalg.norm(f_t, axis=1).sum() * dt,
            "torque_impulse": run["torque"][:, a].sum(axis=0) * dt,
            "closed": bool(overlap[-1] < 0)}


@pytest.fixture(scope="module", params=["hertz", "linear"])
def elastic(request):
    return request.param, run_board(request.param, damped=False)


@pytest.fixture(scope="module", params=["hertz", "linear"])
def damped(request):
    return request.param, run_board(request.param, damped=True)


def theory_of(law: str, run: dict, kind: str, v: float) -> dict:
    m = run["m"]
    m_star, r_star = (m / 2, R / 2) if kind == "pair" else (m, R)
    return hertz(m_star, r_star, v) if law == "hertz" else linear(m_star, K_LINEAR, v)


def test_normal_impacts_against_theory(elastic):
    law, run = elastic
    cases = [("head_on", "pair", 2 * PAIR_SPEED)] + [
        (f"floor_{v:g}", "floor", v) for v in FLOOR_SPEEDS]
    for name, kind, v in cases:
        got, want = run["probes"][name], theory_of(law, run, kind, v)
        assert got["closed"], f"{law} {name}: still touching at the end of the run"
        for key in ("overlap", "force", "t_c"):
            ref = want["delta" if key == "overlap" else key]
            err = got[key] / ref - 1.0
            print(f"{law} {name}: {key} {got[key]:.6g} against {ref:.6g} ({err:+.2e})")
            assert abs(err) < 0.01, f"{law} {name}: {key} {got[key]:.6g}, theory {ref:.6g}"
        # elastic: the speed comes back whole
        a = got["ids"][0]
        axis = 0 if kind == "pair" else 2
        e = -run["v1"][a, axis] / run["v0"][a, axis]
        assert abs(e - 1.0) < 2e-3, f"{law} {name}: elastic restitution {e:.5f}"


def test_restitution_does_not_depend_on_the_speed(damped):
    law, run = damped
    e = []
    for v in FLOOR_SPEEDS:
        a = run["probes"][f"floor_{v:g}"]["ids"][0]
        e.append(run["v1"][a, 2] / v)
    spread = (max(e) - min(e)) / np.mean(e)
    print(f"{law}: restitution at {FLOOR_SPEEDS} m/s: {[f'{x:.5f}' for x in e]}, "
          f"spread {spread:.2e}")
    assert spread < 2e-3
    if law == "linear":  # an unclamped linear spring-dashpot: exactly exp(-pi zeta / ...)
        zeta = 0.2
        want = math.exp(-math.pi * zeta / math.sqrt(1 - zeta * zeta))
        assert abs(np.mean(e) / want - 1.0) < 0.01


def test_oblique_impacts_on_the_floor(elastic):
    law, run = elastic
    sliding_from = math.degrees(math.atan(3.5 * MU * 2.0))  # 7/2 mu (1 + e), e = 1
    slid = 0
    for deg in ANGLES:
        p = run["probes"][f"oblique_{deg:g}"]
        a = p["ids"][0]
        dv = run["v1"][a] - run["v0"][a]
        dw = run["w1"][a] - run["w0"][a]
        ratio = p["j_t"] / p["j_n"]
        print(f"{law} {deg:g} deg: J_t/J_n {ratio:.5f} (mu {MU}), R dw_y / dv_x "
              f"{R * dw[1] / dv[0]:.6f}, rebound tangential ratio "
              f"{run['v1'][a, 0] / run['v0'][a, 0]:.4f}")
        assert ratio <= MU * (1 + 1e-9), f"{law} {deg} deg: Coulomb broken, {ratio:.6f}"
        # a solid sphere: R dw = 5/2 dv_t (the friction impulse's torque about the centre)
        assert R * dw[1] == pytest.approx(-2.5 * dv[0], rel=1e-6)
        assert abs(dw[0]) + abs(dw[2]) < 1e-9 * abs(dw[1]) + 1e-12
        if deg > sliding_from + 5.0:  # well into gross sliding
            slid += 1
            assert ratio == pytest.approx(MU, rel=0.01)
    assert slid >= 3


def test_oblique_impacts_of_two_spheres(elastic):
    law, run = elastic
    for deg in PAIR_ANGLES:
        p = run["probes"][f"pair_oblique_{deg:g}"]
        a = p["ids"][0]
        # each step's tangential force is along that step's tangent: its path integral is
        # J_t when the slip keeps its direction (gross sliding, checked by the sum's norm)
        ratio = p["j_t_path"] / p["j_n"]
        print(f"{law} pair {deg:g} deg: J_t/J_n {ratio:.5f}, |sum F_t| / path "
              f"{p['j_t'] / p['j_t_path']:.6f}")
        assert ratio == pytest.approx(MU, rel=0.01)
        # the spin follows the torque impulse: I dw = int tau dt
        dw = run["w1"][a] - run["w0"][a]
        assert run["inertia"] * dw == pytest.approx(p["torque_impulse"], rel=1e-9, abs=1e-15)


def test_spinning_spheres(elastic):
    law, run = elastic
    same = run["probes"]["spins_opposite"]  # surfaces moving the same way: no slip
    for a in same["ids"]:
        assert np.allclose(run["w1"][a], run["w0"][a], rtol=0, atol=1e-9 * SPIN)
        assert abs(run["v1"][a, 2]) < 1e-9
    assert same["j_t"] < 1e-9 * same["j_n"]
    slide = run["probes"]["spins_equal"]
    print(f"{law} equal spins: J_t/J_n {slide['j_t'] / slide['j_n']:.5f}")
    assert slide["j_t"] / slide["j_n"] == pytest.approx(MU, rel=0.01)
    a, b = slide["ids"]
    # the pair's momentum along z is conserved, and their spins slow alike
    assert run["v1"][a, 2] + run["v1"][b, 2] == pytest.approx(0.0, abs=1e-12)
    assert run["w1"][a, 1] == pytest.approx(run["w1"][b, 1], rel=1e-9)
    assert run["w1"][a, 1] < SPIN
