"""The engine assembled from a scene: every part a :class:`~taichi_dem.engine.simulation.
Simulation` drives, made in the order the first kernel launch needs (docs/ARCHITECTURE.md).

:func:`assemble` checks the time step and the memory, allocates the fields, the grid, the walls
and the contact table, picks the schedule (the mode probe, ``schedules.calibrate``), pads the
layout for the SPIR-V backends (``backend.layout``) and launches the first kernel. Loading the
disks, the first sort and the priming force pass are the Simulation's: it drives from there.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import taichi as ti

from ..config import SceneConfig, lid_height
from ..core.errors import ConfigError
from ..setup.memory import check_memory
from ..setup.scene import Disks, initial_disks, mass_and_inertia
from ..setup.stability import (
    StableStep,
    StepLimit,
    check_time_step,
    column_width,
    expected_overlap,
    hertz_unstable_ratio,
    warn_precision,
)
from . import observables, population, state
from .backend import layout, registry
from .backend.runtime import Runtime, build_field_tree
from .flags import Flags
from .neighbours.contacts import ContactTable, slots_needed
from .neighbours.grid import CellGrid
from .phases import Phases
from .physics.forces import ModelSwitches, model_switches
from .physics.params import params_type
from .schedules import calibrate
from .schedules import loops as schedules
from .walls.fields import Walls
from .walls.motion import ServoWalls

# The line a log hears before the first kernel launch (a cold cache compiles for tens of s).
COMPILING = "compiling kernels (first run only)..."


@dataclass
class Engine:
    """The parts of one scene's engine (the Simulation's attributes of the same names).

    ``disks``: the initial disks with the spare slots; ``n_scene``: the scene's own disks;
    ``mass``, ``inertia``: theirs (kg, kg m^2); ``limit``, ``stable``: the critical step and
    the integrator's stability limit; ``skin`` (m); ``slot_radius_min`` (m: no smaller disk
    can be poured); ``mode`` (the schedule's name), ``team`` (or None), ``mode_probe`` (auto's
    verdict, or None); ``Params``: the kernels' parameter struct type; ``compile_started``:
    when the first launch began (perf_counter, s)."""

    disks: Disks
    n_scene: int
    n: int
    mass: np.ndarray
    inertia: np.ndarray
    limit: StepLimit
    stable: StableStep
    hertz_unstable_ratio: float | None
    expected_overlap: float
    skin: float
    slot_radius_min: float
    mode: str
    team: object
    mode_probe: object
    state: object
    props: object
    gear: object
    order: state.DiskOrder
    grid: CellGrid
    model: ModelSwitches
    walls: Walls
    table: ContactTable
    servo: ServoWalls
    flags: Flags
    Params: object
    phases: Phases
    schedule: object
    guard: object
    layout_padding: object
    compile_started: float


def assemble(cfg: SceneConfig, rt: Runtime, disks: Disks | None = None, spare: int = 0,
             parked=None, orifice_edges: bool | None = None, log=None) -> Engine:
    """Every part for ``cfg`` on ``rt`` (the Simulation's arguments of the same names), the
    first kernel launched. ``log`` hears :data:`COMPILING` before it."""
    d = disks if disks is not None else initial_disks(cfg)
    n_scene = d.n
    d = population.with_spare_slots(d, int(spare)) if spare else d
    mass, inertia = mass_and_inertia(d.radius, cfg.material)
    width = column_width(d.box, d.radius)  # a 3D box: the 2D width of as many columns
    limit, stable = check_time_step(cfg, mass, d.radius, width)
    hertz_ratio = hertz_unstable_ratio(cfg, mass, d.radius, width)
    overlap = expected_overlap(cfg.material, mass, d.radius, width, cfg.run.gravity)
    warn_precision(rt.precision, d.box, overlap)
    n = d.n
    d_max = 2.0 * float(np.max(d.radius))
    skin = cfg.numerics.skin * d_max  # m
    # activate() accepts no smaller disk: the contact table is sized for these radii
    slot_radius_min = float(np.min(d.radius[:n_scene]))
    dim = len(d.box)  # 2: disks in (width, height); 3: spheres in (width, depth, height)
    if dim != cfg.packing.dim:
        raise ConfigError(f"{d.n} bodies in a {dim}D box, in a scene of packing.dim = "
                          f"{cfg.packing.dim}: give the scene packing.dim = {dim}")
    mode = schedules.choose(cfg.numerics.mode, rt, n)  # team and serial: a half table
    st, props, gear = state.allocate(n, rt, cfg.run.integrator == "gear5",
                                     layout=layout.disk_layout(rt), dim=dim)
    order = state.DiskOrder(n)
    min_cell = cfg.numerics.cell_capacity_factor * d_max + skin
    grid = CellGrid(n, d.box, min_cell, rt.pos_real, deterministic=rt.is_cpu)
    in_play = np.ones(n_scene, dtype=bool)
    if parked is not None:
        in_play[np.asarray(parked, dtype=np.int64)] = False
    slots = slots_needed(d.pos[:n_scene][in_play], d.radius[:n_scene][in_play],
                         slot_radius_min, skin, cfg.numerics.max_overlap_ratio,
                         cfg.numerics.contact_slots)
    check_memory(n, slots, rt.precision)  # before the contact table, the largest part
    model = model_switches(cfg)
    periodic, periodic_y = cfg.packing.periodic_x, cfg.packing.periodic_y
    for key, on, cells, side, what in (("periodic_x", periodic, grid.nx, d.box[0], "wide"),
                                       ("periodic_y", periodic_y, grid.ny, d.box[1], "deep")):
        if on and cells < 3:
            raise ConfigError(
                f"packing.{key}: the box is {side:.4g} m {what}, {cells} grid "
                f"cell(s) of at least {min_cell:.3g} m; a periodic box needs at least 3 (so "
                f"that a disk meets one image of each neighbour): widen it to "
                f">= {3 * min_cell:.4g} m")
    walls = Walls(d.box, rt.real, rt.pos_real, periodic_x=periodic, top=lid_height(cfg),
                  moving=any(w.motion != "fixed" for w in cfg.walls),
                  edges=cfg.opens_orifice if orifice_edges is None else orifice_edges,
                  integral=any(w.integral_time > 0 for w in cfg.walls), periodic_y=periodic_y)
    table = ContactTable(n, slots, schedules.TABLE_KIND[mode], rt.real, rt.pos_real,
                         histories=model.histories,
                         period_x=float(d.box[0]) if periodic else 0.0, n_walls=walls.n,
                         dim=dim, period_y=float(d.box[1]) if periodic_y else 0.0)
    servo = ServoWalls(cfg.walls, walls, d.box)
    flags = Flags()
    # The first kernel launch (the team's handshake, or the disks' load) to the priming
    # pass: compiles, or loads from Taichi's kernel cache, nearly every kernel of a run.
    if log is not None:
        log(COMPILING)
    compile_started = time.perf_counter()
    mode, team = schedules.team_or_serial(mode, rt, n, dim)
    mode_probe = None  # auto's verdict between team and serial, if it had to choose
    if cfg.numerics.mode == "auto" and team is not None:
        mode_probe = calibrate.probe(team)
        if mode_probe.mode == "serial":
            mode, team = "serial", None
    Params = params_type(rt.real, cfg.material, dim)
    phases = Phases(st, props, gear, table, grid, walls, flags, model, cfg.run.integrator,
                    skin, cfg.numerics.rebuild == "every_step")
    schedule = schedules.build(mode, phases, Params, team, rt)
    # f64 atomics where they exist (f64 atomics corrupted other fields on lavapipe)
    wide = ti.f64 if rt.is_cpu or rt.arch == "cuda" else ti.f32
    guard = observables.build_guard(st, props, table, wide)
    # Taichi's SPIR-V layout misplaces 8-byte fields after 4 mod 8 bytes (layout.py):
    # padded here, before the first launch builds the tree, and checked after it.
    layout_padding = layout.pad_for_spirv(rt.arch)
    build_field_tree()  # the walls' planes are loaded with the disks
    engine = Engine(d, n_scene, n, mass, inertia, limit, stable, hertz_ratio, overlap, skin,
                    slot_radius_min, mode, team, mode_probe, st, props, gear, order, grid,
                    model, walls, table, servo, flags, Params, phases, schedule, guard,
                    layout_padding, compile_started)
    layout.refuse_misaligned(rt.arch, {**registry.collect(parts(engine)),
                                       **registry.collect({"flags": flags})})
    return engine


def parts(engine) -> dict[str, object]:
    """The parts whose fields are the engine's state, by the names :meth:`Simulation.fields`
    gives them (``engine``: an :class:`Engine` or a Simulation)."""
    return {"state": engine.state, "props": engine.props, "gear": engine.gear,
            "table": engine.table, "grid": engine.grid, "walls": engine.walls,
            "team": engine.team, "order": engine.order}
