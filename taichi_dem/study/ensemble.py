"""Many independent two-body contacts stepped at once: the engine's integrators and contact law
on the simplest systems with an exact answer, each system with its own time step.

A *system* is disk i = 2 s and body j = 2 s + 1 (a second disk, or the floor y = 0 for
``WALL``). Every step runs, per system, exactly what the engine runs per disk:
:func:`~taichi_dem.engine.physics.integrate.before_forces`, the force of the one contact from
:func:`~taichi_dem.engine.physics.contact_law.contact_force` (the same call as
``contacts.pair_force`` and the wall code, with the same spring history rules), then
:func:`~taichi_dem.engine.physics.integrate.after_forces`. A test checks that a system reproduces
the full :class:`~taichi_dem.engine.simulation.Simulation` to round-off. What this adds over the
engine is one compile for hundreds of time steps, and per-step diagnostics (energy, error against
the exact solution) that the engine has no reason to carry.

Kinds of system (every one starts at rest relative to its equilibrium but for the excitation):

- ``NORMAL``: two disks pushed together by a constant preload F (along the line of centres),
  started at overlap delta_eq + A with delta_eq = F / k_n: a harmonic (or damped) oscillator of
  w = sqrt(k_n / m_eff) that never separates while the integrator is stable;
- ``TANGENTIAL``: the same preload at equilibrium, the tangential spring stretched by A, at
  rest: the stuck spring oscillates with w_t = sqrt(k_t (1/m_i + R_i^2/I_i + 1/m_j +
  R_j^2/I_j)), the stiffest mode of the paper's contacts (``stability.critical_step``);
- ``WALL``: one disk pressed on the floor spring by a preload (gravity), started at
  delta_eq + A: w = sqrt(k_wall / m);
- ``COLLISION``: two disks approaching head-on, no preload: a binary collision (restitution).

Outputs per system (NumPy, after :meth:`Ensemble.run`): ``e0`` (initial energy above the
equilibrium, J), ``e_max_first`` / ``e_max_second`` (largest energy in the first / second half
of the steps), ``e_last``, ``e_dev`` (largest |e - e0|), ``err_max`` (largest |q - q_exact|
of the tracked coordinate, m; q = delta - delta_eq at the end of the step, or the spring
length for TANGENTIAL, at the time of the force evaluation: mid-step for ``pverlet``),
``steps_touching``, ``v_rel_n`` (final normal relative velocity, m/s, positive when
separating), ``touching`` (at the end), ``steps_done``, ``finite``; with ``record`` also ``q``
(systems, steps): the tracked coordinate at every step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import taichi as ti

from ..config import Material
from ..engine import state as disk_state
from ..engine.backend.runtime import Runtime
from ..engine.physics.contact_law import LawSwitches, contact_force
from ..engine.physics.geometry import (
    cross2,
    pair_contact,
    plane_contact,
    relative_velocity,
    separation,
)
from ..engine.physics.integrate import after_forces, before_forces
from ..setup.scene import mass_and_inertia

NORMAL, TANGENTIAL, WALL, COLLISION = 0, 1, 2, 3
KIND_NAMES = ("normal", "tangential", "wall", "collision")
CENTRE = (0.6, 0.4)  # m: where the pairs sit, mid-box of the paper scene (f32 resolution there)
RADIUS = 0.008  # m: the paper's small disks (the lightest, hence the stiffest contacts)
NO_SLIP_MU = 1.0e9  # a friction coefficient that keeps the tangential spring stuck
# delta_eq of the preloaded systems, m: the overlap of a 1 m/s impact of the paper's disks, so
# that f32 positions at the box scale (6e-8 m at 0.6 m) resolve it to ~1 %.
DELTA_EQ = 1.0e-5


@dataclass(frozen=True)
class Systems:
    """One row per system (arrays of equal length): ``kind`` (NORMAL...), ``dt`` (s),
    ``zeta`` (normal and tangential damping ratio), ``amplitude`` (m: the initial
    displacement A from equilibrium, the spring's initial length for TANGENTIAL, or the
    collision speed of each disk in m/s for COLLISION), ``steps``, ``phase``
    (COLLISION only: the first contact happens ``phase`` of a step after t = 0)."""

    kind: np.ndarray
    dt: np.ndarray
    zeta: np.ndarray
    amplitude: np.ndarray
    steps: np.ndarray
    phase: np.ndarray

    @staticmethod
    def build(kind, dt, zeta, amplitude, steps, phase=0.5) -> Systems:
        arrays = np.broadcast_arrays(np.asarray(kind, dtype=np.int32), np.asarray(dt, float),
                                     np.asarray(zeta, float), np.asarray(amplitude, float),
                                     np.asarray(steps, dtype=np.int64), np.asarray(phase, float))
        return Systems(*(np.array(a).ravel() for a in arrays))

    @property
    def n(self) -> int:
        return len(self.dt)


@dataclass(frozen=True)
class Modes:
    """Angular frequencies (rad/s) of the ensemble's contact modes for a material: ``normal``
    (disk-disk), ``tangential`` (disk-disk, stuck), ``wall`` (disk-floor normal); ``mass``,
    ``inertia`` of the disk (kg, kg m^2), ``m_eff`` of the pair (kg)."""

    normal: float
    tangential: float
    wall: float
    mass: float
    inertia: float
    m_eff: float

    def of(self, kind: int) -> float:
        return (self.normal, self.tangential, self.wall, self.normal)[kind]


def modes(material: Material) -> Modes:
    m, inertia = (float(a[0]) for a in mass_and_inertia(np.array([RADIUS]), material))
    m_eff = m / 2.0
    rolling = 2.0 * (1.0 / m + RADIUS**2 / inertia)  # both disks slide and roll
    return Modes(math.sqrt(material.k_n / m_eff), math.sqrt(material.k_t * rolling),
                 math.sqrt(material.k_wall / m), m, inertia, m_eff)


@ti.data_oriented
class Ensemble:
    """The systems of ``systems`` for one integrator on runtime ``rt`` (its precision)."""

    def __init__(self, rt: Runtime, integrator: str, systems: Systems, material: Material,
                 record: bool = False, clamp: bool | None = None, n_max: int = 0):
        """``clamp``: the normal-force clamp compiled in (default: the material's); the
        oscillators run unclamped, a linear law, so that an instability grows unbounded
        instead of bouncing. ``n_max``: the most steps a system may take (default: the
        longest of ``systems``), for :meth:`reload` with longer runs."""
        self.rt, self.integrator, self.material = rt, integrator, material
        self.modes = modes(material)
        n_sys = systems.n
        self.n_sys, self.n_max = n_sys, max(int(n_max), int(systems.steps.max()))
        real = rt.real
        self.state, self.props, self.gear = disk_state.allocate(2 * n_sys, rt,
                                                                integrator == "gear5")
        per = {name: ti.field(real, shape=n_sys) for name in (
            "dt", "k_n", "c_n", "c_t", "preload", "delta_eq", "amp", "w", "zeta", "e0",
            "e_max_first", "e_max_second", "e_last", "e_dev", "err_max", "v_rel_n")}
        self.__dict__.update(per)
        self.kind = ti.field(ti.i32, shape=n_sys)
        self.steps = ti.field(ti.i32, shape=n_sys)
        self.steps_touching = ti.field(ti.i32, shape=n_sys)
        self.touching = ti.field(ti.i32, shape=n_sys)
        self.xi = ti.Vector.field(2, real, shape=n_sys)
        self.n0 = ti.Vector.field(2, real, shape=n_sys)  # from i towards j at the start
        self.record = record
        self.q = ti.field(real, shape=(n_sys, self.n_max if record else 1))
        clamp = material.clamp_normal if clamp is None else clamp
        self.law = LawSwitches(clamp=clamp, friction=True, tangential_damping=True)
        self.P = ti.types.struct(dt=real)
        self.reload(systems)
        self._build()

    def reload(self, systems: Systems) -> None:
        """Start over with other systems of the same count (no recompile)."""
        if systems.n != self.n_sys or int(systems.steps.max()) > self.n_max:
            raise ValueError(f"reload needs {self.n_sys} systems of at most {self.n_max} "
                             f"steps, got {systems.n} of up to {int(systems.steps.max())}")
        self.systems = systems
        self._load(self.modes)

    # -- set-up (NumPy) -------------------------------------------------------------------

    def _load(self, md: Modes) -> None:
        s, mat = self.systems, self.material
        n_sys = s.n
        d_eq = DELTA_EQ
        pos = np.zeros((2 * n_sys, 2))
        vel = np.zeros((2 * n_sys, 2))
        cx, cy = CENTRE
        k_n = np.where(s.kind == WALL, mat.k_wall, mat.k_n)
        m_eff = np.where(s.kind == WALL, md.mass, md.m_eff)
        w = np.where(s.kind == WALL, md.wall,
                     np.where(s.kind == TANGENTIAL, md.tangential, md.normal))
        delta_eq = np.where(s.kind == COLLISION, 0.0, d_eq)
        start = delta_eq + np.where((s.kind == NORMAL) | (s.kind == WALL), s.amplitude, 0.0)
        # Pairs along x, centred on CENTRE; a collision starts phase * (closing speed * dt) apart.
        gap = np.where(s.kind == COLLISION, 2.0 * s.amplitude * s.dt * s.phase, -start)
        half = RADIUS + 0.5 * gap
        pos[0::2] = np.stack([cx - half, np.full(n_sys, cy)], axis=1)
        pos[1::2] = np.stack([cx + half, np.full(n_sys, cy)], axis=1)
        wall = s.kind == WALL
        pos[0::2][wall] = np.stack([np.full(wall.sum(), cx), RADIUS - start[wall]], axis=1)
        pos[1::2][wall] = [cx, cy + 0.5]  # unused placeholder for the floor
        coll, tang = s.kind == COLLISION, s.kind == TANGENTIAL
        vel[0::2, 0] = np.where(coll, s.amplitude, 0.0)
        vel[1::2, 0] = np.where(coll, -s.amplitude, 0.0)
        # TANGENTIAL: at rest with the spring stretched by A along the tangent (0, 1).
        xi0 = np.zeros((n_sys, 2))
        xi0[:, 1] = np.where(tang, s.amplitude, 0.0)
        n0 = np.where(wall[:, None], [[0.0, -1.0]], [[1.0, 0.0]])
        radius = np.full(2 * n_sys, RADIUS)
        mass = np.full(2 * n_sys, md.mass)
        inertia = np.full(2 * n_sys, md.inertia)
        disk_state.load(self.state, self.props, self.gear, pos, vel, np.zeros(2 * n_sys),
                        radius, mass, inertia)
        npr = np.float64 if self.rt.real == ti.f64 else np.float32
        # The tangential mode's own mass is k_t / w_t^2 (sliding and rolling), lighter than the
        # m_eff of the engine's dashpot b_t = 2 zeta sqrt(k_t m_eff): its damping ratio is larger.
        zeta_mode = np.where(tang, s.zeta * np.sqrt(md.m_eff * md.tangential**2 / mat.k_t),
                             s.zeta)
        values = {"dt": s.dt, "k_n": k_n, "c_n": 2.0 * s.zeta * np.sqrt(k_n * m_eff),
                  "c_t": 2.0 * s.zeta * np.sqrt(mat.k_t * m_eff), "preload": k_n * delta_eq,
                  "delta_eq": delta_eq, "amp": s.amplitude, "w": w, "zeta": zeta_mode}
        for key, value in values.items():
            getattr(self, key).from_numpy(np.asarray(value, dtype=npr))
        self.kind.from_numpy(s.kind.astype(np.int32))
        self.steps.from_numpy(s.steps.astype(np.int32))
        self.n0.from_numpy(n0.astype(npr))
        self.xi.from_numpy(xi0.astype(npr))

    # -- kernels --------------------------------------------------------------------------

    def _build(self):
        st, pr, gear = self.state, self.props, self.gear
        law, integrator = self.law, self.integrator
        mat = self.material
        k_t, mu = mat.k_t, (mat.mu if mat.mu > 0 else 0.0)
        P, n_sys, n_max, record = self.P, self.n_sys, self.n_max, self.record

        @ti.func
        def geometry(s):
            """(n, delta, v_rel) of system s in the law's precision."""
            real = st.force.dtype
            i, j = 2 * s, 2 * s + 1
            x_i = st.pos[i]
            floor_o = ti.Vector([0.0, 0.0], dt=st.pos.dtype)
            floor_n = ti.Vector([0.0, -1.0], dt=st.pos.dtype)
            n_p, delta_p = plane_contact(x_i, pr.radius[i], floor_o, floor_n)
            v_j = ti.Vector.zero(real, 2)
            w_j = ti.cast(0.0, real)
            r_j = ti.cast(0.0, real)
            if self.kind[s] != WALL:
                n_p, delta_p = pair_contact(separation(x_i, st.pos[j]),
                                            pr.radius[i] + pr.radius[j])
                v_j, w_j = ti.cast(st.vel[j], real), ti.cast(st.omega[j], real)
                r_j = ti.cast(pr.radius[j], real)
            n = ti.cast(n_p, real)
            v_i, w_i = ti.cast(st.vel[i], real), ti.cast(st.omega[i], real)
            v_rel = relative_velocity(v_i, v_j, w_i, w_j, ti.cast(pr.radius[i], real), r_j, n)
            return n, ti.cast(delta_p, real), v_rel

        @ti.func
        def forces(s, dt_spring):
            """The contact and the preload on both bodies of s (engine: pair_force and
            body_and_wall_forces); returns delta."""
            real = st.force.dtype
            i, j = 2 * s, 2 * s + 1
            n, delta, v_rel = geometry(s)
            f = ti.Vector.zero(real, 2)
            f_t = ti.Vector.zero(real, 2)
            xi = ti.Vector.zero(real, 2)
            touching = 0
            if delta > 0:
                m_mu = NO_SLIP_MU if self.kind[s] == TANGENTIAL else mu
                f, f_t, xi = contact_force(n, delta, v_rel, self.k_n[s], self.c_n[s], k_t,
                                           self.c_t[s], m_mu, self.xi[s], dt_spring, law)
                touching = 1
            self.xi[s] = xi
            self.touching[s] = touching
            pre = self.preload[s] * n  # central, as gravity is on a floor disk
            st.force[i] = f + pre
            st.torque[i] = ti.cast(pr.radius[i], real) * cross2(n, f_t)
            if self.kind[s] != WALL:
                st.force[j] = -f - pre
                st.torque[j] = ti.cast(pr.radius[j], real) * cross2(n, f_t)
            return delta

        @ti.func
        def energy(s, delta):
            """Kinetic energy plus the springs' energy above equilibrium, J."""
            i, j = 2 * s, 2 * s + 1
            e = 0.5 * pr.mass[i] * st.vel[i].dot(st.vel[i]) \
                + 0.5 * pr.inertia[i] * st.omega[i] ** 2
            if self.kind[s] != WALL:
                e += 0.5 * pr.mass[j] * st.vel[j].dot(st.vel[j]) \
                    + 0.5 * pr.inertia[j] * st.omega[j] ** 2
            k, d_eq = self.k_n[s], self.delta_eq[s]
            if delta > 0:
                e += 0.5 * k * (delta - d_eq) ** 2 + 0.5 * k_t * self.xi[s].dot(self.xi[s])
            else:  # separated: the preload's work, V = 1/2 k d_eq^2 - F delta
                e += 0.5 * k * d_eq * d_eq - self.preload[s] * delta
            return e

        @ti.func
        def tracked(s, delta):
            q = delta - self.delta_eq[s]
            if self.kind[s] == TANGENTIAL:
                n = self.n0[s]
                q = self.xi[s].dot(ti.Vector([-n[1], n[0]]))
            return q

        @ti.func
        def exact(s, t):
            """The exact tracked coordinate of an oscillator system at time t: the damped
            harmonic q(0) = A, q'(0) = 0, for a mode damping ratio below 1."""
            w, z, a = self.w[s], self.zeta[s], self.amp[s]
            wd = w * ti.sqrt(1.0 - z * z)
            return a * ti.exp(-z * w * t) * (ti.cos(wd * t) + z * w / wd * ti.sin(wd * t))

        @ti.kernel
        def prime():
            for s in range(n_sys):
                delta = forces(s, 0.0)
                self.e0[s] = energy(s, delta)

        @ti.kernel
        def run():
            for s in range(n_sys):  # parallel over systems, serial over each one's steps
                p = P(dt=self.dt[s])
                e_first, e_second, e_dev, err = 0.0, 0.0, 0.0, 0.0
                n_touch = 0
                delta = ti.cast(0.0, st.force.dtype)
                for step in range(n_max):
                    if step < self.steps[s]:
                        before_forces(2 * s, st, pr, gear, p, integrator, True)
                        if self.kind[s] != WALL:
                            before_forces(2 * s + 1, st, pr, gear, p, integrator, True)
                        forces(s, p.dt)
                        after_forces(2 * s, st, pr, gear, p, integrator, True)
                        if self.kind[s] != WALL:
                            after_forces(2 * s + 1, st, pr, gear, p, integrator, True)
                        # Diagnostics at the end of the step (pverlet and gear5 move the
                        # disks after the forces).
                        _, delta, _ = geometry(s)
                        e = energy(s, delta)
                        if 2 * step < self.steps[s]:
                            e_first = ti.max(e_first, e)
                        else:
                            e_second = ti.max(e_second, e)
                        e_dev = ti.max(e_dev, ti.abs(e - self.e0[s]))
                        if not (e == e):  # NaN: remember it and stop this system
                            e_second = e
                            self.steps[s] = step
                        if delta > 0:
                            n_touch += 1
                        q = tracked(s, delta)
                        t = (step + 1) * p.dt
                        if ti.static(integrator == "pverlet"):
                            if self.kind[s] == TANGENTIAL:
                                t -= 0.5 * p.dt  # the spring lives at the force time
                        if self.kind[s] != COLLISION:
                            err = ti.max(err, ti.abs(q - exact(s, t)))
                        if ti.static(record):
                            self.q[s, step] = q
                self.e_max_first[s] = e_first
                self.e_max_second[s] = e_second
                self.e_last[s] = energy(s, delta)
                self.e_dev[s] = e_dev
                self.err_max[s] = err
                self.steps_touching[s] = n_touch
                dv = st.vel[2 * s + 1] - st.vel[2 * s]
                if self.kind[s] == WALL:
                    dv = -st.vel[2 * s]
                self.v_rel_n[s] = dv.dot(self.n0[s])

        self._prime, self._run = prime, run

    def run(self) -> dict[str, np.ndarray]:
        """Step every system its number of steps; the outputs as float64 NumPy arrays."""
        self._prime()
        self._run()
        out = {k: getattr(self, k).to_numpy().astype(np.float64) for k in (
            "e0", "e_max_first", "e_max_second", "e_last", "e_dev", "err_max", "v_rel_n")}
        out["steps_touching"] = self.steps_touching.to_numpy().astype(np.int64)
        out["touching"] = self.touching.to_numpy().astype(bool)
        out["steps_done"] = self.steps.to_numpy().astype(np.int64)
        out["finite"] = np.isfinite(out["e_max_second"]) & np.isfinite(out["e_last"]) & (
            out["steps_done"] == self.systems.steps)
        if self.record:
            out["q"] = self.q.to_numpy().astype(np.float64)
        return out
