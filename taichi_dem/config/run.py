"""``[run]``, ``[numerics]``, ``[model]`` and ``[output]``: time stepping, how the steps are
driven, which physics is compiled in, and what a deposition writes."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from .checks import I32_MAX, _check_number, _choice, _fail, _in_range, _positive

INTEGRATORS = ("verlet", "euler", "pverlet", "gear5")
PRECISIONS = ("f64", "mixed", "f32")

@dataclass(frozen=True)
class Run:
    """Time stepping and run control."""

    dt: float = 5.0e-6  # s
    steps: int = 300_000
    integrator: str = "verlet"  # "verlet" (velocity Verlet) or "euler" (symplectic Euler)
    gravity: float = 9.81  # m/s^2, pointing down (-y)
    gravity_angle: float = 0.0  # tilt of gravity from -y towards +x, degrees
    seed: int = 0
    frames: int = 60  # movie frames over the run (0: no movie)
    settle_ke: float = 0.0  # stop when the trimmed kinetic energy per disk < this, J (0: off)
    settle_trim: float = 0.01  # fraction of fastest disks left out of the settle test
    allow_unstable_dt: bool = False  # run even if dt exceeds the critical step

    def __post_init__(self):
        _positive("run.dt", self.dt, "s")
        _positive("run.steps", self.steps, integer=True)
        _choice("run.integrator", self.integrator, INTEGRATORS)
        _check_number("run.gravity", self.gravity)
        if self.gravity < 0:
            _fail("run.gravity", self.gravity, "must be >= 0 m/s^2 (use gravity_angle to tilt)")
        _in_range("run.gravity_angle", self.gravity_angle, -90.0, 90.0, unit="degrees")
        _check_number("run.seed", self.seed, integer=True)
        if self.seed < 0:
            _fail("run.seed", self.seed, "must be >= 0")
        _check_number("run.frames", self.frames, integer=True)
        if self.frames < 0:
            _fail("run.frames", self.frames, "must be >= 0")
        _check_number("run.settle_ke", self.settle_ke)
        if self.settle_ke < 0:
            _fail("run.settle_ke", self.settle_ke, "must be >= 0 J (0 turns the test off)")
        _in_range("run.settle_trim", self.settle_trim, 0.0, 0.5)
        if not isinstance(self.allow_unstable_dt, bool):
            _fail("run.allow_unstable_dt", self.allow_unstable_dt, "must be true or false")

    @property
    def gravity_vector(self) -> tuple[float, float]:
        return gravity_vector(self.gravity, self.gravity_angle)


def gravity_vector(g: float, angle_deg: float) -> tuple[float, float]:
    """Gravity of magnitude g (m/s^2) turned from -y towards +x by ``angle_deg`` degrees."""
    a = math.radians(angle_deg)
    return (g * math.sin(a), -g * math.cos(a))


# numerics.mode: auto, or the schedule to run (docs/ARCHITECTURE.md, "The step")
MODES = ("auto", "serial", "team", "parallel")


@dataclass(frozen=True)
class Numerics:
    """Capacities and driving; none of these change the physics."""

    contact_slots: int = 16  # neighbours (within the skin) one disk can list
    skin: float = 0.1  # neighbour-table skin, in largest diameters
    rebuild: str = "skin"  # "skin": rebuild once a disk moved skin/2; "every_step": always
    cell_capacity_factor: float = 1.0  # cell size = factor * largest diameter + skin
    steps_per_call: int = 250  # steps inside one kernel launch (dispatch costs ~50 us)
    # "serial" (one thread, K steps per kernel), "team" (K steps per kernel on all CPU
    # threads, met at spin barriers: for free cores), "parallel" (a launch per step), "auto"
    mode: str = "auto"
    check_every: int = 1000  # run-time guards and progress every this many steps
    max_overlap_ratio: float = 0.1  # stop if any overlap exceeds this fraction of a radius
    # renumber the disks by grid cell every this many table builds (0: never): disks that
    # flow lose their memory order, and neighbour reads then miss the caches
    sort_every: int = 100

    def __post_init__(self):
        _positive("numerics.contact_slots", self.contact_slots, integer=True, max_int=4096)
        _in_range("numerics.skin", self.skin, 0.0, 2.0, lo_open=True, unit="largest diameters")
        _choice("numerics.rebuild", self.rebuild, ("skin", "every_step"))
        _check_number("numerics.cell_capacity_factor", self.cell_capacity_factor)
        if self.cell_capacity_factor < 1.0:
            _fail("numerics.cell_capacity_factor", self.cell_capacity_factor,
                  "must be >= 1 (cells smaller than a diameter miss contacts)")
        _positive("numerics.steps_per_call", self.steps_per_call, integer=True,
                  max_int=I32_MAX)
        _choice("numerics.mode", self.mode, MODES)
        _positive("numerics.check_every", self.check_every, integer=True, max_int=I32_MAX)
        _in_range("numerics.max_overlap_ratio", self.max_overlap_ratio, 0.0, 1.0, lo_open=True)
        _check_number("numerics.sort_every", self.sort_every, integer=True)
        if not 0 <= self.sort_every <= I32_MAX:
            _fail("numerics.sort_every", self.sort_every,
                  "must be >= 0 table builds (0: never sort the disks by cell)")


@dataclass(frozen=True)
class Model:
    """Which physics is compiled into the kernels ("model no more than a scene needs").

    A switched-off feature is removed at compile time (``ti.static``), not branched around per
    contact. ``friction = false`` drops the tangential spring, its history and the torques;
    ``rotation = false`` keeps friction on translation but never spins a disk."""

    rotation: bool = True
    friction: bool = True  # tangential spring-dashpot with Coulomb limit, pairs and walls
    tangential_damping: bool = True  # the b_t v_t dashpot of the tangential spring
    global_damping: bool = True  # the drag -gamma_t m v and -gamma_r I w
    wall_friction: bool = True  # friction at the walls (needs friction)

    def __post_init__(self):
        for f in fields(self):
            if not isinstance(getattr(self, f.name), bool):
                _fail(f"model.{f.name}", getattr(self, f.name), "must be true or false")


OUTPUT_FORMATS = ("lammps", "vtk")


@dataclass(frozen=True)
class Output:
    """What a deposition writes while it runs, besides the movie (docs/FORMATS.md).

    ``dump_every`` steps between trajectory frames (0: none), each in every one of
    ``formats``; ``thermo_every`` steps between rows of thermo.csv (0: automatic, about 200
    rows a run whether dumps are on or not: see :meth:`thermo_cadence`)."""

    dump_every: int = 0
    thermo_every: int = 0
    formats: tuple[str, ...] = OUTPUT_FORMATS

    def __post_init__(self):
        for key in ("dump_every", "thermo_every"):
            _check_number(f"output.{key}", getattr(self, key), integer=True)
            if getattr(self, key) < 0:
                _fail(f"output.{key}", getattr(self, key), "must be >= 0 steps (0: "
                      + ("no dumps)" if key == "dump_every" else "automatic)"))
        if isinstance(self.formats, str) or not isinstance(self.formats, (list, tuple)):
            _fail("output.formats", self.formats, "must be a list of format names",
                  f'e.g. formats = ["{OUTPUT_FORMATS[0]}"]')
        for name in self.formats:
            _choice("output.formats", name, OUTPUT_FORMATS)
        if len(set(self.formats)) != len(self.formats):
            _fail("output.formats", self.formats, "names a format twice")
        if not self.formats and self.dump_every:
            _fail("output.formats", self.formats, "is empty while output.dump_every = "
                  f"{self.dump_every}", f"name one of {', '.join(OUTPUT_FORMATS)}, or set "
                  "dump_every = 0")
        object.__setattr__(self, "formats", tuple(self.formats))  # TOML gives a list

    def thermo_cadence(self, steps: int, callback_every: int) -> int:
        """Steps between thermo rows, the automatic choice resolved: the multiple of the
        run's callback cadence before dumps (``numerics.check_every``, or the movie's frame
        spacing where that is shorter) nearest to ``steps / 200``, so rows land on callbacks
        the run makes anyway. Dumps do not change it: a sparse trajectory once thinned the
        thermo log to its frames (121 rows of the small scene to 7)."""
        return self.thermo_every or callback_every * max(1, round(steps / (200 * callback_every)))


