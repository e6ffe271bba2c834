"""The driver: builds the fields and kernels for a scene, steps them, guards the run.

No file output and no plots here. ``Simulation(cfg, rt)`` then ``run(steps)`` or ``advance(n)``.

Two ways of driving the same per-disk functions (FINDINGS.md: on a 2-core CPU each parallel
loop costs 45-85 us of dispatch, more than a few thousand disks' arithmetic):

- ``serial``: K steps inside one kernel whose outer loop is serialized: one task, one thread,
  no dispatch per step. Fastest for small scenes on the CPU.
- ``team``: K steps inside one kernel on T persistent CPU threads that meet at spin barriers
  (:mod:`taichi_dem.team`): the serial mode's half loop, split over the threads, with no
  dispatch per step. For a CPU whose cores are free (a spinning thread that shares its core
  with other work waits for the scheduler at every barrier).
- ``parallel``: one kernel launch per step, each phase a parallel loop. For large N and GPUs.
"""


import math
import time
import warnings
from dataclasses import dataclass

import numpy as np
import taichi as ti

from . import observables
from .config import SceneConfig
from .contacts import (
    ContactTable,
    NO_TEAM,
    ModelSwitches,
    gather_forces,
    half_body_forces,
    half_pair_forces,
    neighbour_bound,
)
from .errors import ConfigError, SimulationError
from .flags import MESSAGES, OK, Flags
from .grid import CellGrid
from .integrate import after_forces, before_forces
from .progress import Progress
from .runtime import Runtime
from .scene import Disks, initial_disks, mass_and_inertia, touching_pairs
from .stability import critical_step, expected_overlap, warn_precision
from .state import ParticleState
from .team import FAIL as TEAM_FAIL
from .team import STRIDE as TEAM_STRIDE
from .team import Team, handshake

# "auto" on the CPU: team mode from this many disks (on one thread it runs the serial mode),
# serial below (a team's barriers and cross-thread traffic do not pay for a few hundred).
TEAM_MIN_N = 2_000


@dataclass
class RunResult:
    steps: int  # steps done by this call
    wall_time_s: float
    settled: bool
    stopped: bool  # stop_requested was honoured (e.g. SIGINT)


class Simulation:
    """One scene on one Taichi runtime. Attributes: ``state``, ``grid``, ``table``, ``flags``,
    ``step`` (steps done), ``time`` (s), ``limit`` (critical step), ``mode``."""

    def __init__(self, cfg: SceneConfig, rt: Runtime, disks: "Disks | None" = None,
                 spare: int = 0):
        """``spare`` parked slots are allocated beyond the scene's disks, for :meth:`activate`
        to pour new disks into (no radius larger than the scene's largest)."""
        self.cfg = cfg
        self.rt = rt
        self.disks = disks if disks is not None else initial_disks(cfg)
        self.n_scene = self.disks.n
        if spare:
            self.disks = _with_spare_slots(self.disks, int(spare))
        d = self.disks
        mass, inertia = mass_and_inertia(d.radius, cfg.material)
        self.limit = critical_step(cfg.material, mass)
        ratio = cfg.run.dt / self.limit.dt_crit
        if ratio > 1.0 and not cfg.run.allow_unstable_dt:
            raise ConfigError(
                f"run.dt = {cfg.run.dt:g} s: exceeds the critical step 2/w_max = "
                f"{self.limit.dt_crit:.3g} s of the stiffest contact ({self.limit.mode}), "
                f"dt/dt_crit = {ratio:.2f}; lower dt or set run.allow_unstable_dt = true")
        self.expected_overlap = expected_overlap(cfg.material, mass, d.radius, d.box[0],
                                                 cfg.run.gravity)
        warn_precision(rt.precision, d.box, self.expected_overlap)
        n = d.n
        self.n = n
        self.state = ParticleState(n, rt)
        d_max = 2.0 * float(np.max(d.radius))
        self.skin = cfg.numerics.skin * d_max  # m
        # activate() accepts no smaller disk: the contact table is sized for these radii
        self.slot_radius_min = float(np.min(d.radius[:self.n_scene]))
        slots = self._slots_needed(cfg)
        min_cell = cfg.numerics.cell_capacity_factor * d_max + self.skin
        self.grid = CellGrid(n, d.box, min_cell, rt.pos_real, deterministic=rt.is_cpu)
        self.table = ContactTable(n, slots, rt.real, rt.pos_real)
        self.flags = Flags()
        self._need = ti.field(ti.i32, shape=())
        mode = cfg.numerics.mode
        if mode == "auto":
            mode = "parallel" if not rt.is_cpu else "team" if n >= TEAM_MIN_N else "serial"
        self.team = None
        if mode == "team":
            mode, self.team = self._make_team(n)
        self.mode = mode
        self.material = cfg.material
        self.gravity = cfg.run.gravity_vector
        self.orifice = (0.0, 0.0)  # a gap [x0, x1] in the floor, m; closed when x1 <= x0
        self.stop_requested = False
        self.model = model_switches(cfg)
        self._build_kernels()
        self.state.load(d.pos, d.vel, d.omega, d.radius, mass, inertia)
        if spare:
            active = np.ones(n, dtype=np.int32)
            active[self.n_scene:] = 0
            self.state.active.from_numpy(active)
        self.flags.clear()
        self.step = 0
        self.time = 0.0
        self._prime(self.params(dt_history=0.0))
        self._raise_flags()

    def _slots_needed(self, cfg: SceneConfig) -> int:
        """Neighbour slots per disk: numerics.contact_slots, capped at what these disks can
        need (a smaller table is faster: it fits the cache). The cap is the packing bound of
        :func:`neighbour_bound`, a function of the radii only (so a resumed run gets the table
        shape of its checkpoint), unless disks given here already break it (user disks that
        start overlapping): then the most neighbours a disk has now, plus one."""
        radius = self.disks.radius[:self.n_scene]
        bound = neighbour_bound(self.slot_radius_min, float(np.max(radius)), self.skin,
                                cfg.numerics.max_overlap_ratio)
        i, j, _ = touching_pairs(self.disks.pos[:self.n_scene], radius, self.skin)
        now = int(np.max(np.bincount(np.concatenate([i, j]), minlength=1)))
        return min(cfg.numerics.contact_slots, bound if now <= bound else now + 1)

    def _make_team(self, n: int):
        """("team", Team) if the CPU pool's threads meet, else ("serial", None) with a warning."""
        if not self.rt.is_cpu:
            raise ConfigError(f"numerics.mode = 'team' runs on the CPU only (arch "
                              f"{self.rt.arch}); use 'parallel' or 'auto'")
        threads = self.rt.threads or ti.lang.impl.current_cfg().cpu_max_num_threads
        if threads < 2:
            return "serial", None
        team = Team(threads, n, self.rt.real)
        if not handshake(team):
            warnings.warn(f"numerics.mode = 'team': the {threads} CPU threads did not meet "
                          "within a second (a loaded machine?); running the serial mode",
                          RuntimeWarning, stacklevel=3)
            return "serial", None
        return "team", team

    # -- parameters -------------------------------------------------------------------------

    def params(self, dt_history: float | None = None):
        """The physical values every kernel receives as a struct argument (never frozen).

        ``dt_history`` overrides the spring increment dt (0 for the priming force pass)."""
        m = self.material
        # Dashpots b = 2 zeta sqrt(k m_eff) = c sqrt(m_eff): the c are computed once here.
        return self.Params(
            dt=self.cfg.run.dt if dt_history is None else dt_history,
            k_n=m.k_n, k_t=m.k_t, k_wall=m.k_wall, mu=m.mu, mu_wall=m.mu_wall,
            c_n=2.0 * m.zeta_n * math.sqrt(m.k_n), c_t=2.0 * m.zeta_t * math.sqrt(m.k_t),
            c_wall=2.0 * m.zeta_n * math.sqrt(m.k_wall), gamma_t=m.gamma_t, gamma_r=m.gamma_r,
            gx=self.gravity[0], gy=self.gravity[1], width=self.disks.box[0],
            hole_x0=self.orifice[0], hole_x1=self.orifice[1])

    def set_material(self, **changes) -> None:
        """Change friction, stiffness, damping... mid-run, with no recompile. Structural keys
        (mass_model, clamp_normal) cannot change here."""
        from dataclasses import replace

        for key in ("mass_model", "clamp_normal", "density", "thickness"):
            if key in changes and changes[key] != getattr(self.material, key):
                raise ConfigError(f"material.{key} cannot change during a run")
        self.material = replace(self.material, **changes)

    def set_gravity(self, gx: float, gy: float) -> None:
        self.gravity = (float(gx), float(gy))

    def set_orifice(self, x0: float, x1: float) -> None:
        """Open a gap [x0, x1] (m) in the floor (x1 <= x0 closes it), with no recompile. Over
        the gap the floor exerts nothing; a disk whose centre falls below y = 0 there is
        parked (it left the silo) before it can leave the grid."""
        self.orifice = (float(x0), float(x1)) if x1 > x0 else (0.0, 0.0)

    # -- adding and removing disks ------------------------------------------------------------

    def park(self, indices) -> None:
        """Remove disks from the simulation (they keep their slot, touch nothing, never move).
        Their contacts disappear at the next step, as contacts that open do."""
        idx = np.atleast_1d(np.asarray(indices, dtype=np.int64))
        active = self.state.active.to_numpy()
        active[idx] = 0
        self.state.active.from_numpy(active)
        self.request_rebuild()

    def free_slots(self) -> np.ndarray:
        return np.flatnonzero(self.state.active.to_numpy() == 0)

    def activate(self, indices, pos, vel=None, radius=None) -> None:
        """Put parked slots back in play at ``pos`` (k, 2) with ``vel`` and ``radius`` (k,)
        (default: the largest radius of the scene), mass and inertia from the material."""
        idx = np.atleast_1d(np.asarray(indices, dtype=np.int64))
        k = len(idx)
        r_max = float(np.max(self.disks.radius))
        r_min = self.slot_radius_min
        radius = np.full(k, r_max) if radius is None else np.broadcast_to(radius, (k,))
        if np.any(radius > r_max * (1 + 1e-12)) or np.any(radius < r_min * (1 - 1e-12)):
            raise ConfigError(f"radius must lie in [{r_min:g}, {r_max:g}] m, the scene's radii "
                              "(the grid and the contact table are sized for them)")
        mass, inertia = mass_and_inertia(radius, self.material)
        st = self.state
        for field, values in ((st.pos, np.asarray(pos, dtype=np.float64).reshape(k, 2)),
                              (st.sqrt_mass, np.sqrt(mass)),
                              (st.vel, np.zeros((k, 2)) if vel is None
                               else np.asarray(vel, dtype=np.float64).reshape(k, 2)),
                              (st.omega, np.zeros(k)), (st.radius, radius),
                              (st.mass, mass), (st.inv_mass, 1.0 / mass),
                              (st.inertia, inertia), (st.inv_inertia, 1.0 / inertia),
                              (st.force, np.zeros((k, 2))), (st.torque, np.zeros(k)),
                              (st.active, np.ones(k, dtype=np.int32))) + (
                                  ((st.gear_ready, np.zeros(k, dtype=np.int32)),)
                                  if hasattr(st, "gear_ready") else ()):
            a = field.to_numpy()
            a[idx] = values
            field.from_numpy(a)
        self.request_rebuild()

    # -- kernels ----------------------------------------------------------------------------

    def _build_kernels(self):
        rt, state, grid, table, flags = self.rt, self.state, self.grid, self.table, self.flags
        real = rt.real
        self.Params = P = ti.types.struct(
            dt=real, k_n=real, k_t=real, k_wall=real, mu=real, mu_wall=real, c_n=real, c_t=real,
            c_wall=real, gamma_t=real, gamma_r=real, gx=real, gy=real, width=rt.pos_real,
            hole_x0=rt.pos_real, hole_x1=rt.pos_real)
        n, n_cells = self.n, grid.n_cells
        integrator = self.cfg.run.integrator
        model = self.model
        serial_scatter = grid.deterministic
        skin = self.skin
        half_skin2 = (skin / 2.0) ** 2
        every_step = getattr(self.cfg.numerics, "rebuild", "skin") == "every_step"
        need = self._need
        half = self.mode != "parallel"  # serial, team: half table and half loop; else gather

        @ti.func
        def drift_and_check(i, p):
            """Integrator's first half; flags a rebuild once i moved over skin/2 (or is NaN)."""
            rebuild = 0
            if state.active[i]:
                before_forces(i, state, p, integrator, model.rotation)
                d = state.pos[i] - table.ref_pos[i]
                if ti.static(every_step) or not d.dot(d) <= half_skin2:
                    rebuild = 1
                x = state.pos[i]
                if x[1] < 0 and p.hole_x0 < x[0] < p.hole_x1:
                    state.active[i] = 0  # out through the orifice; the rebuild drops it
                    rebuild = 1
            return rebuild

        @ti.func
        def bin_disks(enabled):
            """Bin the disks into the cell grid where ``enabled`` (a flag read in every loop,
            so that the parallel kernel needs no host round trip)."""
            for c in range(n_cells):
                if enabled[None]:
                    grid.cell_count[c] = 0
            for i in range(n):
                if enabled[None] and state.active[i]:
                    grid.count_particle(i, state.pos[i], flags)
            grid.prefix_sum(enabled)
            # Serial scatter keeps the order in each cell, hence the sums, reproducible.
            ti.loop_config(serialize=serial_scatter)
            for i in range(n):
                if enabled[None] and state.active[i]:
                    grid.scatter_particle(i)

        @ti.func
        def build_slots(i):
            """Disk i's neighbours into the table's other buffer (from the binned grid)."""
            if state.active[i]:
                table.build_disk(i, state, grid, flags, skin, half)
            else:
                table.count[1 - table.parity[None], i] = 0

        @ti.func
        def flip_table(enabled):
            table.parity[None] = 1 - table.parity[None]
            table.n_builds[None] = table.n_builds[None] + 1
            enabled[None] = 0

        @ti.func
        def rebuild_table(enabled):
            """Bin the disks and rebuild the neighbour table where ``enabled``."""
            bin_disks(enabled)
            for i in range(n):
                if enabled[None]:
                    build_slots(i)
            if enabled[None]:
                flip_table(enabled)

        @ti.kernel
        def advance_serial(n_steps: ti.i32, p: P) -> ti.i32:
            # One pass per disk does the previous step's second half-kick, this step's first
            # half and drift, the rebuild test and the body and wall forces (they need only
            # the disk itself): the same arithmetic as separate loops, one trip through memory.
            done = 0
            ti.loop_config(serialize=True)
            for s in range(n_steps):
                if flags.code[None] == OK:
                    for i in range(n):
                        if s > 0 and state.active[i]:
                            after_forces(i, state, p, integrator, model.rotation)
                        if drift_and_check(i, p):
                            need[None] = 1
                        half_body_forces(i, state, table, p, model)
                    rebuild_table(need)
                    for i in range(n):
                        half_pair_forces(i, state, table, p, model, NO_TEAM, 0, 0)
                    done += 1
            if done > 0:
                ti.loop_config(serialize=True)
                for i in range(n):
                    if state.active[i]:
                        after_forces(i, state, p, integrator, model.rotation)
            return done

        team = self.team
        n_team = team.threads if team is not None else 1

        @ti.kernel
        def advance_team(n_steps: ti.i32, p: P) -> ti.i32:
            # The serial kernel's step, split over the team's threads (team.py): phase A (kicks,
            # drift, rebuild test, body and wall forces of the thread's own disks), barrier,
            # thread 0 rebuilds if needed, barrier, phase B (pairs from the own disks' half
            # table), barrier. Only the rebuild writes flags, and every thread reads them after
            # it: all threads take the same branches, so none waits at a barrier alone.
            for _ in range(1):
                team.reset()
                team.done[None] = 0
            for u in range(n_team * TEAM_STRIDE):
                if u % TEAM_STRIDE == 0:
                    t = u // TEAM_STRIDE
                    lo, hi = team.lo[t], team.lo[t + 1]
                    passed = 0
                    s = 0
                    go = flags.code[None] == OK and team.sync[TEAM_FAIL] == 0
                    while go and s < n_steps:
                        for i in range(lo, hi):
                            if s > 0:
                                team.fold(i, state)
                                if state.active[i]:
                                    after_forces(i, state, p, integrator, model.rotation)
                            if drift_and_check(i, p):
                                need[None] = 1
                            half_body_forces(i, state, table, p, model)
                        passed = team.barrier(passed)
                        # Every thread reads the request; thread 0 clears it only two barriers
                        # later, and only phase A sets it: all take the same branch.
                        if need[None]:
                            if t == 0:
                                bin_disks(need)
                            passed = team.barrier(passed)
                            for i in range(lo, hi):
                                build_slots(i)
                            passed = team.barrier(passed)
                            if t == 0:
                                flip_table(need)
                                team.rebalance(table)
                        passed = team.barrier(passed)
                        lo, hi = team.lo[t], team.lo[t + 1]
                        go = flags.code[None] == OK and team.sync[TEAM_FAIL] == 0
                        for i in range(lo, hi):
                            half_pair_forces(i, state, table, p, model, team, t, hi)
                        passed = team.barrier(passed)
                        s += 1
                    if s > 0:
                        for i in range(lo, hi):
                            team.fold(i, state)
                            if state.active[i]:
                                after_forces(i, state, p, integrator, model.rotation)
                    if t == 0:
                        team.done[None] = s
            return team.done[None]

        serial_rebuild = rt.is_cpu  # a CPU rebuild is one task: dispatch costs ~50 us a loop

        @ti.kernel
        def step_parallel(first: ti.i32, p: P):
            # Three tasks a step: [second half-kick of the last step, first half and drift,
            # rebuild test], [rebuild, only if needed], [all forces, gathered]. The chunk's
            # last half-kick is :func:`finish_parallel`.
            for i in range(n):
                if not first and state.active[i]:
                    after_forces(i, state, p, integrator, model.rotation)
                if drift_and_check(i, p):
                    need[None] = 1
            if ti.static(serial_rebuild):
                ti.loop_config(serialize=True)
                for _ in range(1):
                    rebuild_table(need)
            else:
                rebuild_table(need)
            for i in range(n):
                gather_forces(i, state, table, p, model)

        @ti.kernel
        def finish_parallel(p: P):
            for i in range(n):
                if state.active[i]:
                    after_forces(i, state, p, integrator, model.rotation)

        @ti.kernel
        def prime_serial(p: P):
            need[None] = 1
            rebuild_table(need)
            ti.loop_config(serialize=True)
            for _ in range(1):
                for i in range(n):
                    half_body_forces(i, state, table, p, model)
                for i in range(n):
                    half_pair_forces(i, state, table, p, model, NO_TEAM, 0, 0)

        @ti.kernel
        def prime_parallel(p: P):
            need[None] = 1
            rebuild_table(need)
            for i in range(n):
                gather_forces(i, state, table, p, model)

        self._advance_serial = advance_serial
        self._bin_disks, self._build_slots = bin_disks, build_slots  # for bench/profile.py
        self._advance_team = advance_team
        self._step_parallel = step_parallel
        self._finish_parallel = finish_parallel
        self._prime = prime_parallel if self.mode == "parallel" else prime_serial
        wide = ti.f64 if rt.is_cpu or rt.arch == "cuda" else ti.f32  # f64 atomics where they exist
        self._guard = observables.build_guard(state, table, wide)

    def request_rebuild(self) -> None:
        """Rebuild the neighbour table at the next step (after disks were added or removed)."""
        self._need[None] = 1

    # -- stepping ---------------------------------------------------------------------------

    def advance(self, n_steps: int) -> None:
        """Exactly n_steps steps, in kernel calls of numerics.steps_per_call (serial mode)."""
        p = self.params()
        left = int(n_steps)
        while left > 0:
            if self.mode == "serial":
                k = min(left, self.cfg.numerics.steps_per_call)
                done = self._advance_serial(k, p)
            elif self.mode == "team":  # 3 T barrier arrivals a step count in an i32
                k = min(left, self.cfg.numerics.steps_per_call, 100_000_000)
                done = self._advance_team(k, p)
                if self.team.failed():
                    raise SimulationError(
                        f"step {self.step + done}: the team's threads lost each other (a "
                        "barrier waited for tens of seconds: the machine is overloaded?); the "
                        "state is no longer consistent; rerun with numerics.mode = 'serial'")
            else:
                k = done = min(left, self.cfg.numerics.steps_per_call)
                for s in range(k):
                    self._step_parallel(int(s == 0), p)
                self._finish_parallel(p)
            self.step += done
            self.time += done * self.cfg.run.dt
            left -= k
            self._raise_flags()

    def _raise_flags(self) -> None:
        code, who = self.flags.read()
        if code == OK:
            return
        what = MESSAGES[code].format(who=who)
        if code == 2:
            if self.table.slots < self.cfg.numerics.contact_slots:
                fix = (f"that is more than any packing of these radii allows ({self.table.slots}"
                       f" slots, the bound): disks overlap far beyond "
                       f"numerics.max_overlap_ratio, the pile has blown up? (dt/dt_crit = "
                       f"{self.dt_ratio:.2f})")
            else:
                fix = (f"raise numerics.contact_slots (now {self.cfg.numerics.contact_slots}), "
                       f"or check for a blown-up pile (dt/dt_crit = {self.dt_ratio:.2f})")
        else:
            fix = (f"a disk escaped: dt/dt_crit = {self.dt_ratio:.2f} may be too large for the "
                   f"stiffness, a wall too soft, or packing.box_height "
                   f"({self.disks.box[1]:.3g} m) too low")
        raise SimulationError(f"step {self.step}: {what}; {fix}")

    @property
    def dt_ratio(self) -> float:
        return self.cfg.run.dt / self.limit.dt_crit

    def check(self) -> observables.Guard:
        """Run-time guards (one reduction): NaN state, overlaps beyond the limit."""
        g = self._guard()
        if g.n_bad > 0:
            raise SimulationError(
                f"step {self.step}: {g.n_bad} disk(s) have NaN or infinite state; likely dt "
                f"too large for the stiffness (dt/dt_crit = {self.dt_ratio:.2f}, stiffest "
                f"contact: {self.limit.mode})")
        limit = self.cfg.numerics.max_overlap_ratio
        if g.max_overlap > limit:
            raise SimulationError(
                f"step {self.step}: an overlap reached {g.max_overlap:.3g} of a radius "
                f"(limit numerics.max_overlap_ratio = {limit}); the contacts are too soft for "
                f"the load or the impact speed, or dt is too large (dt/dt_crit = "
                f"{self.dt_ratio:.2f})")
        return g

    def run(self, steps: int | None = None, settle_ke: float | None = None,
            callback=None, callback_every: int = 0, progress: "bool | Progress" = False
            ) -> RunResult:
        """Step until ``steps`` are done, the pile has settled, or ``stop_requested``.

        Settled (the paper's energy criterion, made robust): the kinetic energy per disk of
        all but the fastest ``run.settle_trim`` fraction of disks is below ``settle_ke`` J.
        The trim leaves out the few floor disks that keep rolling (nothing in this contact
        law resists rolling) and rattlers. ``callback(sim)`` is called every
        ``callback_every`` steps (and at the end).
        """
        steps = self.cfg.run.steps if steps is None else int(steps)
        settle_ke = self.cfg.run.settle_ke if settle_ke is None else settle_ke
        chunk = self.cfg.numerics.check_every
        bar = progress if isinstance(progress, Progress) else Progress(steps, enabled=progress)
        start, done, settled = time.perf_counter(), 0, False
        # stop_requested is not cleared here: a signal that came just before this call counts.
        while done < steps and not self.stop_requested:
            k = min(chunk, steps - done)
            if callback_every:
                k = min(k, callback_every - (self.step % callback_every))
            self.advance(k)
            done += k
            guard = self.check()
            if callback_every and self.step % callback_every == 0 and callback is not None:
                callback(self)
            bar.update(done, self.time, guard.kinetic_energy)
            if settle_ke > 0 and self.trimmed_ke_per_disk() < settle_ke:
                settled = True
                break
        bar.close()
        return RunResult(done, time.perf_counter() - start, settled, self.stop_requested)

    # -- observables ------------------------------------------------------------------------

    def trimmed_ke_per_disk(self) -> float:
        st = self.state
        on = st.active.to_numpy().astype(bool)
        vel = st.vel.to_numpy().astype(np.float64)[on]
        w = st.omega.to_numpy().astype(np.float64)[on]
        mass = st.mass.to_numpy().astype(np.float64)[on]
        inertia = st.inertia.to_numpy().astype(np.float64)[on]
        if not on.any():
            return 0.0
        ke = 0.5 * mass * np.sum(vel**2, axis=1) + 0.5 * inertia * w**2
        keep = max(1, int(math.floor(len(ke) * (1.0 - self.cfg.run.settle_trim))))
        return float(np.mean(np.partition(ke, keep - 1)[:keep]))

    def kinetic_energy(self) -> float:
        return self._guard().kinetic_energy

    def snapshot(self) -> dict[str, np.ndarray]:
        """NumPy copy of the active disks and of every contact with its force
        (docs/FORMATS.md)."""
        snap = self.state.to_numpy()
        snap.update(observables.contact_lists(self.table))
        active = self.state.active.to_numpy().astype(bool)
        if not active.all():  # parked disks are left out; indices renumbered densely
            snap = observables.drop_parked(snap, active)
        snap["box"] = np.asarray(self.disks.box, dtype=np.float64)
        snap["gravity"] = np.asarray(self.gravity, dtype=np.float64)
        snap["step"] = np.int64(self.step)
        snap["time"] = np.float64(self.time)
        return snap


def model_switches(cfg: SceneConfig) -> ModelSwitches:
    """The compiled-in physics: config ``[model]`` where it exists, else everything on."""
    m = getattr(cfg, "model", None)
    on = (lambda key: getattr(m, key)) if m is not None else (lambda key: True)
    return ModelSwitches(rotation=on("rotation"), friction=on("friction"),
                         tangential_damping=on("tangential_damping"),
                         global_damping=on("global_damping"), wall_friction=on("wall_friction"),
                         clamp=cfg.material.clamp_normal)


def _with_spare_slots(d: Disks, spare: int) -> Disks:
    """The disks plus ``spare`` parked ones (placeholders: largest radius, at rest, mid-box)."""
    r = float(np.max(d.radius))
    mid = np.array([[d.box[0] / 2, d.box[1] / 2]])
    return Disks(np.vstack([d.pos, np.repeat(mid, spare, 0)]),
                 np.vstack([d.vel, np.zeros((spare, 2))]),
                 np.concatenate([d.omega, np.zeros(spare)]),
                 np.concatenate([d.radius, np.full(spare, r)]), d.box)
