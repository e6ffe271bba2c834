"""The driver: takes the engine's parts for a scene from :mod:`taichi_dem.engine.builder`,
loads the disks, advances, guards and takes snapshots. No file output and no plots here.

``Simulation(cfg, rt)`` then ``run(steps)`` or ``advance(n)``. The step itself is written once
in :mod:`taichi_dem.engine.phases`; :mod:`taichi_dem.engine.schedules.loops` loops over it in the
``serial``, ``team`` or ``parallel`` mode. Every Taichi field is published through
:meth:`Simulation.fields` (checkpoints and the profiler use that, never the attributes behind it).
"""

import time
from dataclasses import dataclass, fields, replace

import numpy as np

from ..config import Material, SceneConfig
from ..core.errors import ConfigError, SimulationError
from ..core.walls import WALL_BOTTOM
from ..parts import LAW_FAMILIES, MODEL_KEY, TABLE_FAMILIES
from ..setup.scene import Disks
from . import builder, guards, observables, population, reorder, state
from .backend import registry, transfer
from .backend.runtime import Runtime
from .ids import IdMap
from .physics.params import physical_params
from .progress import Progress
from .schedules import loops as schedules
from .views import StateView, view_copy
from .walls.handles import Wall, present_names


@dataclass
class RunResult:
    steps: int  # steps done by this call
    wall_time_s: float
    settled: bool
    stopped: bool  # stop_requested was honoured (e.g. SIGINT)


@dataclass
class RunState:
    """The host-side values a checkpoint holds beside the fields."""

    step: int
    time: float  # s
    gravity: tuple[float, float]  # m/s^2
    material: Material  # the live material (set_material changes it)


def upright(gravity: tuple[float, float], dim: int) -> tuple[float, ...]:
    """The scene's gravity (x, vertical) as the engine's vector: (gx, gy) in 2D, (gx, 0, gz)
    in 3D, where z is the vertical."""
    return tuple(gravity) if dim == 2 else (gravity[0], 0.0, gravity[1])


class Simulation:
    """One scene on one Taichi runtime. Parts (the builder's, :class:`~taichi_dem.engine.
    builder.Engine`, by the same names): ``state``, ``props``, ``gear``, ``table``, ``grid``,
    ``walls``, ``flags``, ``phases``, ``schedule``; ``mode`` (the schedule's name), ``team``
    (or None), ``limit`` (critical step), ``stable`` (the integrator's stability limit).
    Its own: ``id_map`` (which disk lies in which slot), ``step`` (steps done), ``time``
    (s), the live ``material`` and ``gravity``."""

    def __init__(self, cfg: SceneConfig, rt: Runtime, disks: "Disks | None" = None,
                 spare: int = 0, parked=None, orifice_edges: bool | None = None,
                 log=None):
        """``spare`` parked slots are allocated beyond the scene's disks, for :meth:`activate`
        to pour new disks into (no radius larger than the scene's largest). ``parked``: the
        indices of ``disks`` that are parked from the start (a checkpoint's disks that left
        through an orifice: below the floor, outside the grid, never binned).
        ``orifice_edges``: compile the floor gap's corners in (docs/MODEL.md 3.5), needed by
        :meth:`set_orifice`; default: whether the scene's ``[[stages]]`` open an orifice.
        ``log``: a ``log(msg)`` callable that hears when the kernels start compiling (from a
        cold kernel cache, tens of seconds of silence otherwise) and how long they took to be
        ready; None says nothing."""
        self.cfg, self.rt = cfg, rt
        engine = builder.assemble(cfg, rt, disks, spare, parked, orifice_edges, log)
        for part in fields(engine):  # the builder's parts, by their names (builder.Engine)
            setattr(self, part.name, getattr(engine, part.name))
        n, d = self.n, self.disks
        self.id_map = IdMap(n)  # every slot holds its own id (order.ids, loaded below)
        self._transfer = None  # bulk copies of fields() (transfer.Transfer), made when needed
        self._state_copy = None  # bulk copies of the fields state_view() reads
        self._snapshot_copy = None  # and of those snapshot() reads, until _transfer exists
        self.material, self.gravity = cfg.material, upright(cfg.run.gravity_vector,
                                                            self.state.dim)
        self.stop_requested = False
        self.servo.start()
        # One bulk copy loads the disks, which slots are parked (the spare ones, and
        # ``parked``), the walls' planes and the slots' ids: into their fields alone (one
        # small kernel per dtype) where they stay in their order, or, where the cells
        # reorder them (placed at random, imported), with every other field in the round
        # trip of the later sorts, snapshots and checkpoints (a kernel per dtype for all)
        active = np.ones(n, np.int32)
        active[self.n_scene:] = 0
        if parked is not None and len(parked):
            active[np.asarray(parked, dtype=np.int64)] = 0
        loaded = state.load_values(
            self.state, self.props, self.gear, d.pos, d.vel, d.omega, d.radius, self.mass,
            self.inertia, active=active, also={
                "walls.origin": (self.walls.origin, self.walls.home_origins()),
                "order.ids": (self.order.ids, np.arange(n, dtype=np.int32))})
        g = self.grid
        perm = (reorder.cell_order(loaded["pos"][1], active, g.nx, g.ny, g.cell_w, g.cell_h,
                                   g.nz, g.cell_d) if cfg.numerics.sort_every else None)
        key_of = {id(f): k for k, f in self.fields().items()}
        if perm is None or np.array_equal(perm, np.arange(n)):  # (sorted at build 0: as set)
            state.write_values(loaded)
        else:
            arrays = self.field_arrays()  # as the builder set them
            arrays.update({key_of[id(f)]: v for f, v in loaded.values()})
            self._sorted_by_cell(arrays, perm)
            self._write_all(arrays)
        self._snapshot_keys = {name: key_of[id(f)] for name, f in {
            **observables.snapshot_fields(self.state, self.props, self.table),
            "wall_origin": self.walls.origin}.items()}
        self.flags.clear()
        self.step, self.time = 0, 0.0
        self.schedule.prime(self.params(dt_history=0.0))
        if log is not None:
            log(f"kernels ready in {time.perf_counter() - self.compile_started:.1f} s")
        self.servo.lead(cfg.run.dt)
        guards.raise_flags(self)

    @property
    def dim(self) -> int:
        """2 for disks, 3 for spheres (the box's dimension, compiled in)."""
        return self.state.dim

    # -- physical values and controls ----------------------------------------------------------

    def params(self, dt_history: float | None = None):
        """The physical values every kernel receives as a struct argument (never frozen).

        ``dt_history`` overrides the spring increment dt (0 for the priming force pass)."""
        dt = self.cfg.run.dt if dt_history is None else dt_history
        return physical_params(self.Params, self.material, self.gravity, dt,
                               self.walls.any_open)

    def set_material(self, **changes) -> None:
        """Change friction, stiffness, damping... mid-run, with no recompile. Structural keys
        (mass_model, clamp_normal, the contact parts: compiled in) cannot change here; a
        part's parameters can (``zeta_n=0.1``, ``cohesion={"model": "sjkr",
        "energy_density": 2e4}``)."""
        for key in ("mass_model", "clamp_normal", "density", "thickness"):
            if key in changes and changes[key] != getattr(self.material, key):
                raise ConfigError(f"material.{key} cannot change during a run")
        material = replace(self.material, **changes)
        for family in LAW_FAMILIES:
            if material.model_of(family) != self.material.model_of(family):
                key = "law" if "law" in changes else family
                raise ConfigError(f"material.{key} cannot change during a run (the "
                                  f"{family} part {self.material.model_of(family)!r} is "
                                  "compiled in)")
        for family in TABLE_FAMILIES:  # a part's values may change, not the part: compiled in
            was, now = getattr(self.material, family), getattr(material, family)
            if now[MODEL_KEY] != was[MODEL_KEY]:
                raise ConfigError(f"material.{family}.model cannot change during a run "
                                  f"({was[MODEL_KEY]!r} is compiled in)")
        self.material = material

    def set_gravity(self, gx: float, gy: float, gz: float | None = None) -> None:
        """Gravity from now on, m/s^2: (gx, gy) in 2D, (gx, gy, gz) in 3D (z up)."""
        g = (gx, gy) if gz is None else (gx, gy, gz)
        if len(g) != self.state.dim:
            raise ValueError(f"set_gravity: a {self.state.dim}D scene takes "
                             f"{self.state.dim} components, got {len(g)}")
        self.gravity = tuple(float(c) for c in g)

    def set_orifice(self, x0: float, x1: float) -> None:
        """Open a gap [x0, x1] (m) in the floor (x1 <= x0 closes it), with no recompile. Over
        the gap the floor exerts nothing; a disk whose centre falls below y = 0 there is
        parked (it left the silo) before it can leave the grid."""
        self.walls.set_gap(WALL_BOTTOM, float(x0), float(x1))

    @property
    def orifice(self) -> tuple[float, float]:
        return self.walls.gap(WALL_BOTTOM)

    def park(self, indices) -> None:
        """Take the disks of ids ``indices`` out of play (docs/MODEL.md 1.7)."""
        population.park(self, self.slots_of(indices))

    def free_slots(self) -> np.ndarray:
        """The ids of the parked disks, ascending (slots :meth:`activate` may reuse)."""
        return np.sort(self.ids_of(population.free_slots(self)))

    def activate(self, indices, pos, vel=None, radius=None) -> None:
        population.activate(self, self.slots_of(indices), pos, vel, radius)

    def hold(self, indices) -> None:
        """Fix disks in place for the rest of the run (a rough base, an obstacle), with no
        recompile: their inverse mass and inertia become 0, so no force moves or turns them,
        and their velocities 0. They keep their mass elsewhere: a contact's dashpot with a
        held disk still sees m* = m_i m_j / (m_i + m_j) (a body of infinite mass would give
        m_j: the contact is damped by 1/sqrt(2) less for equal disks), and mass sums (kinetic
        energy: zero; the settle test's mean over disks) count them. Checkpoints keep the
        hold (they save the disks' properties). A parked and reused slot is free again."""
        population.hold(self, self.slots_of(population.checked_ids(indices, self.n, "hold")))

    def set_external_force(self, ids, force) -> None:
        """A constant external force on the disks of ids ``ids``, N: one (fx, fy) for all of
        them or an (n, 2) array, added to their force at every step until set again; (0, 0)
        removes it (F_ext in docs/MODEL.md 4). The window's mouse spring drags a disk with it."""
        ids = np.atleast_1d(np.asarray(ids, dtype=np.int64))
        if ids.size and (ids.min() < 0 or ids.max() >= self.n):
            raise ValueError(f"set_external_force: disk ids must lie in [0, {self.n}), got "
                             f"{ids.min()}..{ids.max()}")
        f = np.broadcast_to(np.asarray(force, dtype=np.float64), (len(ids), self.state.dim))
        if not np.all(np.isfinite(f)):
            raise ValueError(f"set_external_force: the force must be finite, got {f.tolist()}")
        slots = self.slots_of(ids)
        if len(slots) <= 8:  # a dragged disk, every frame: no copy of the whole field
            for slot, fi in zip(slots, f, strict=True):
                self.state.ext_force[int(slot)] = tuple(float(c) for c in fi)
        else:
            state.set_rows(self.state.ext_force, f, slots)

    def clear_external_forces(self) -> None:
        """No external force on any disk."""
        self.state.ext_force.fill(0)

    # -- walls and disks by name and id, for scripts (docs/API.md) ----------------------------

    @property
    def wall_names(self) -> tuple[str, ...]:
        """The names of this scene's walls (left, right, bottom; top with a lid)."""
        return present_names(self.walls)

    def wall(self, name: str) -> Wall:
        """The wall called ``name`` (:class:`~taichi_dem.engine.walls.handles.Wall`): its
        position and force, and its motion (move, servo, stop, place). An unknown name is a
        ConfigError naming it and this scene's walls."""
        return Wall(self, name)

    def wall_forces(self) -> dict[str, float]:
        """Each wall's normal force on the disks at the last step, N (> 0 pushing), by name
        (one reduction for all of them)."""
        f = self.servo.forces(self.table)
        return {name: float(f[Wall(self, name).id]) for name in self.wall_names}

    def state_view(self) -> StateView:
        """The disks now, every array in the order of the ids
        (:class:`~taichi_dem.engine.views.StateView`; copied on first use)."""
        return StateView(self)

    def _view_copy(self):
        if self._state_copy is None:
            self._state_copy = view_copy(self.state, self.props)
        return self._state_copy

    # -- memory order (docs/ARCHITECTURE.md, "Memory order") ---------------------------------

    def slots_of(self, ids) -> np.ndarray:
        """The slots (memory rows) of the disks of ``ids`` (:class:`~taichi_dem.engine.ids.
        IdMap`)."""
        return self.id_map.slots_of(ids)

    def ids_of(self, slots) -> np.ndarray:
        """The ids of the disks in ``slots``."""
        return self.id_map.ids_of(slots)

    def by_id(self, rows: np.ndarray) -> np.ndarray:
        """A per-slot NumPy array (a field's ``to_numpy()``) put in the order of the ids."""
        return self.id_map.by_id(rows)

    def reorder(self) -> None:
        """Renumber the slots by grid cell (:mod:`taichi_dem.engine.reorder`), every field and the
        contact history with them, and rebuild the table at the next step. The disks keep
        their ids; the physics is unchanged (the next steps differ by round-off only: another
        summation order)."""
        arrays = self.field_arrays()
        self._sorted_by_cell(arrays)
        self._write_all(arrays)

    def _sorted_by_cell(self, arrays: dict[str, np.ndarray], perm=None) -> None:
        """:meth:`reorder` done on ``arrays`` (every field's, as :meth:`field_arrays` gives
        them), for :meth:`_write_all`: the slots renumbered by ``perm`` (default: by the
        cells of their positions), the build count of this sort kept, and a rebuild asked
        for where a disk moved."""
        if perm is None:
            g = self.grid
            perm = reorder.cell_order(arrays["state.pos"], arrays["state.active"], g.nx, g.ny,
                                      g.cell_w, g.cell_h, g.nz, g.cell_d)
        sorted_at = arrays["order.sorted_at"]
        arrays["order.sorted_at"] = np.asarray(arrays["table.n_builds"]).astype(sorted_at.dtype)
        if np.array_equal(perm, np.arange(self.n)):  # in order already: nothing moves
            return
        arrays.update(reorder.permute_fields(arrays, perm, self.table))
        arrays["table.need"] = np.ones_like(arrays["table.need"])  # request_rebuild

    def _write_all(self, arrays: dict[str, np.ndarray]) -> None:
        """Overwrite every field from ``arrays`` and take the slots' ids from them."""
        self._bulk().from_numpy(arrays)
        self.id_map.refresh_from(arrays["order.ids"], arrays["order.sorted_at"])

    def _sort_due(self) -> bool:
        every = self.cfg.numerics.sort_every
        return bool(every) and self.table.n_builds[None] - self.id_map.sorted_at >= every

    @property
    def n_builds(self) -> int:
        """Neighbour-table builds so far (the benchmarks count them)."""
        return int(self.table.n_builds[None])

    def request_rebuild(self) -> None:
        """Rebuild the neighbour table at the next step (after disks were added or removed)."""
        self.table.need[None] = 1

    # -- stepping ----------------------------------------------------------------------------

    def advance(self, n_steps: int) -> None:
        """Exactly n_steps steps, in kernel calls of numerics.steps_per_call steps."""
        p = self.params()
        left = int(n_steps)
        while left > 0:
            k = min(left, self.cfg.numerics.steps_per_call, self.schedule.max_steps)
            done = self.schedule.advance(k, p)
            if self.schedule.failed():
                raise SimulationError(
                    f"step {self.step + done}: the team's threads lost each other (a barrier "
                    "waited for tens of seconds: the machine is overloaded?); the state is no "
                    "longer consistent; rerun with numerics.mode = 'serial'")
            self.step += done
            self.time += done * self.cfg.run.dt
            left -= k
            if self._sort_due():
                self.reorder()
            self.servo.update(self, done * self.cfg.run.dt)  # before the flags: a wall gone
            # astray says so first
            guards.raise_flags(self)

    @property
    def dt_ratio(self) -> float:
        return self.cfg.run.dt / self.limit.dt_crit

    def check(self) -> observables.Guard:
        """Run-time guards (one reduction): NaN state, overlaps beyond the limit."""
        g = self.guard()
        guards.check_guard(self, g)
        return g

    def run(self, steps: int | None = None, settle_ke: float | None = None,
            callback=None, callback_every: int = 0, progress: "bool | Progress" = False
            ) -> RunResult:
        """Step until ``steps`` are done, the pile has settled, or ``stop_requested``.

        Settled (the paper's energy criterion, made robust): the kinetic energy per disk of
        all but the fastest ``run.settle_trim`` fraction of disks is below ``settle_ke`` J
        (:func:`observables.trimmed_ke_per_disk`). ``callback(sim)`` is called every
        ``callback_every`` steps (and at the end)."""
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

    # -- observables, fields and checkpoints ---------------------------------------------------

    def trimmed_ke_per_disk(self) -> float:
        # through the views' bulk copy (a kernel per dtype), where five fields' own
        # to_numpy() compiled a kernel each in every run that tests for rest
        return observables.trimmed_ke_per_disk(self._view_copy().to_numpy(),
                                               self.cfg.run.settle_trim)

    def kinetic_energy(self) -> float:
        return self.guard().kinetic_energy

    def snapshot(self) -> dict[str, np.ndarray]:
        """NumPy copy of the active disks and of every contact with its force
        (docs/FORMATS.md), and ``periodic_x``: whether x wraps (the analysis then takes the
        minimum image, docs/MODEL.md 1.8)."""
        if self._transfer is not None:  # the bulk copy of every field is compiled already
            every = self.field_arrays()
            arrays = {name: every[key] for name, key in self._snapshot_keys.items()}
        else:  # a copy of the snapshot's fields only: a smaller kernel to compile
            if self._snapshot_copy is None:
                key_of = {k: name for name, k in self._snapshot_keys.items()}
                self._snapshot_copy = transfer.Transfer(
                    {key_of[k]: f for k, f in self.fields().items() if k in key_of},
                    ways="out")
            arrays = self._snapshot_copy.to_numpy()
        return observables.snapshot(self.state, self.props, self.table, {
            "box": np.asarray(self.disks.box, dtype=np.float64),
            "periodic_x": np.bool_(self.cfg.packing.periodic_x),
            **({"periodic_y": np.bool_(self.cfg.packing.periodic_y)} if self.state.dim == 3
               else {}),
            "wall_origin": arrays["wall_origin"].astype(np.float64),
            "gravity": np.asarray(self.gravity, dtype=np.float64),
            "step": np.int64(self.step), "time": np.float64(self.time)}, ids=self.id_map.ids,
            arrays=arrays)

    def fields(self) -> dict[str, object]:
        """Every Taichi field of the engine, ``{"<part>.<name>": field}``: the whole state a
        run needs to continue (the error flags are not included: OK between calls)."""
        return registry.collect(builder.parts(self))

    def field_arrays(self) -> dict[str, np.ndarray]:
        """Every field of :meth:`fields` as its ``to_numpy()`` array, copied in bulk (a few
        kernels for all of them: :mod:`taichi_dem.engine.backend.transfer`)."""
        return self._bulk().to_numpy()

    def _bulk(self) -> transfer.Transfer:
        if self._transfer is None:
            self._transfer = transfer.Transfer(self.fields())
        return self._transfer

    def _write_fields(self, arrays: dict[str, np.ndarray]) -> None:
        """Overwrite the fields named in ``arrays`` (the others keep their values)."""
        full = arrays if len(arrays) == len(self._bulk().keys) else {**self.field_arrays(),
                                                                      **arrays}
        self._bulk().from_numpy(full)

    def load_fields(self, arrays: dict[str, np.ndarray], table_kind: str) -> None:
        """Overwrite every field from ``arrays`` (as :meth:`fields` names them), written by a
        run whose contact table was of ``table_kind``. The team's fields (its work split) are
        loaded only from a run of the same team, for a bit-identical resume. A table of the
        other kind (a half table of the serial or team mode, a full one of the parallel mode)
        is converted, every spring carried over: without that, one side of every pair would
        be lost or counted twice."""
        registry.load(self.fields(), arrays, optional="team.", write=self._write_fields)
        self.id_map.refresh_from(arrays["order.ids"], arrays["order.sorted_at"])
        self.walls.refresh(arrays["walls.gap_lo"], arrays["walls.gap_hi"])
        self.flags.clear()
        if table_kind != self.table.kind:
            # The totals (force, torque) are those of the last step in either kind: only the
            # table changes. No new force pass: it would see the full-step velocities.
            schedules.convert_table(self.phases)
            guards.raise_flags(self)

    def run_state(self) -> RunState:
        return RunState(self.step, self.time, tuple(self.gravity), self.material)

    def restore_run_state(self, rs: RunState) -> None:
        self.step, self.time = int(rs.step), float(rs.time)
        self.gravity = tuple(float(g) for g in rs.gravity)
        self.material = rs.material
