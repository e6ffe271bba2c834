"""Scene configuration: frozen dataclasses in SI units, validated on construction.

A scene is a few groups of settings, each its own table in a TOML file:

- ``[material]``: the contact law and the disks' material (docs/MODEL.md, sections 2-4);
- ``[packing]``: the initial condition and the box (docs/MODEL.md, section 1);
- ``[run]``: time step, integrator, step count, stop criterion, seed, frames;
- ``[numerics]``: capacities and how the steps are driven (no physics);
- ``[output]``: trajectory dumps and the thermo log of a deposition (docs/FORMATS.md);
- ``[[stages]]``: optional, the run as stages in sequence (fill, then open the orifice, ...),
  each with its own step budget, settle test and orifice (:class:`Stage`; docs/FORMATS.md).

Every value is checked when the dataclass is built, before any kernel compiles, and a bad value
raises :class:`~taichi_dem.errors.ConfigError` naming the key, the value and the accepted range.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from .errors import ConfigError
from .sizes import scene_bound

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

INTEGRATORS = ("verlet", "euler", "pverlet", "gear5")
LAWS = ("linear", "hertz_mindlin")
ROLLING_MODELS = ("none", "epsd")
MASS_MODELS = ("sphere", "disc")
PRECISIONS = ("f64", "mixed", "f32")


def _show(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 4] + " ..."


def _fail(key: str, value: Any, expected: str, fix: str = "") -> None:
    msg = f"{key} = {_show(value)}: {expected}"
    if fix:
        msg += f" ({fix})"
    raise ConfigError(msg)


# Integers handed to kernels (counts, capacities, steps per launch) are Taichi i32; the others
# (steps, seed, frames) are stored as int64 in checkpoints.
I32_MAX = 2**31 - 1
I64_MAX = 2**63 - 1


def _check_number(key: str, value: Any, *, integer: bool = False, max_int: int = I64_MAX
                  ) -> None:
    kinds = (int,) if integer else (int, float)
    if isinstance(value, bool) or not isinstance(value, kinds):
        _fail(key, value, f"must be {'an integer' if integer else 'a number'}, "
                          f"not {type(value).__name__}")
    if integer and value > max_int:
        _fail(key, value, f"must be <= {max_int}")
    if integer and value < -I64_MAX:
        _fail(key, value, f"must be >= {-I64_MAX}")
    if not integer and not math.isfinite(value):
        _fail(key, value, "must be finite")


def _check_text(key: str, value: Any, what: str) -> None:
    """A string that TOML (hence checkpoints and snapshots) can hold: no lone surrogates."""
    if not isinstance(value, str):
        _fail(key, value, f"must be {what}")
    try:
        value.encode("utf-8")
    except UnicodeEncodeError:
        _fail(key, value, f"must be {what} of valid Unicode (it holds a lone surrogate)")


def _positive(key: str, value: Any, unit: str = "", integer: bool = False,
              max_int: int = I64_MAX) -> None:
    _check_number(key, value, integer=integer, max_int=max_int)
    if value <= 0:
        _fail(key, value, f"must be > 0{' ' + unit if unit else ''}")


def _in_range(key, value, lo, hi, *, lo_open=False, hi_open=False, unit=""):
    _check_number(key, value)
    too_low = value <= lo if lo_open else value < lo
    too_high = value >= hi if hi_open else value > hi
    if too_low or too_high:
        interval = f"{'(' if lo_open else '['}{lo}, {hi}{')' if hi_open else ']'}"
        _fail(key, value, f"must lie in {interval}{' ' + unit if unit else ''}")


def _choice(key: str, value: Any, choices: tuple[str, ...]) -> None:
    if not isinstance(value, str) or value not in choices:
        hint = (difflib.get_close_matches(str(value), choices, n=1)
                or [c for c in choices if str(value) and c.startswith(str(value))][:1])
        _fail(key, value, f"must be one of {', '.join(choices)}",
              f"did you mean {hint[0]!r}?" if hint else "")


def damping_ratio_from_restitution(e: float) -> float:
    """zeta = |ln e| / sqrt(pi^2 + ln^2 e) (docs/MODEL.md, 3.6; Yi, Mu & Miao 2009, eq. 6)."""
    _in_range("restitution", e, 0.0, 1.0, lo_open=True,
              unit="(1: elastic; the paper's e ~ 0.57 gives zeta = 0.176)")
    ln_e = math.log(e)
    return abs(ln_e) / math.sqrt(math.pi**2 + ln_e**2)


def restitution_from_damping_ratio(zeta: float) -> float:
    """Inverse of :func:`damping_ratio_from_restitution` (linear dashpot, no force clamp)."""
    _in_range("zeta", zeta, 0.0, 1.0, hi_open=True, unit="(a damping ratio)")
    return math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta**2))


@dataclass(frozen=True)
class Material:
    """The disks and the contact law (docs/MODEL.md, sections 2-4; Yi, Mu & Miao 2009, Table 1)."""

    density: float = 1180.0  # kg/m^3
    k_n: float = 1.0e7  # disk-disk normal stiffness, N/m
    k_t: float = 6.6e6  # tangential stiffness (disk-disk and disk-wall), N/m
    k_wall: float = 1.0e7  # disk-wall normal stiffness, N/m
    mu: float = 0.3  # disk-disk friction coefficient
    mu_wall: float = 0.3  # disk-wall friction coefficient
    zeta_n: float = 0.175  # normal damping ratio (paper's "0.15-0.2"; e ~ 0.57)
    zeta_t: float = 0.175  # tangential damping ratio
    gamma_t: float = 0.2  # translational global damping, 1/s
    gamma_r: float = 2.0e-5  # rotational global damping, 1/s
    mass_model: str = "sphere"  # "sphere": m = 4/3 pi rho R^3, I = 2/5 m R^2; "disc": rho pi R^2 h
    thickness: float = 0.016  # disc thickness h for mass_model = "disc", m
    clamp_normal: bool = True  # f_n >= 0: dry grains do not pull (docs/MODEL.md, 8.6)
    # The normal and tangential law (docs/MODEL.md, section 3.7): "linear" takes k_n, k_t,
    # k_wall, zeta_n, zeta_t; "hertz_mindlin" takes youngs_modulus, poisson_ratio and
    # restitution instead (walls of the disks' material), and ignores those five.
    law: str = "linear"
    youngs_modulus: float = 0.0  # E, Pa (hertz_mindlin only)
    poisson_ratio: float = 0.0  # nu (hertz_mindlin only), in [0, 0.5)
    restitution: float = 0.0  # normal restitution e (hertz_mindlin only), in (0, 1]
    # Rolling resistance (docs/MODEL.md, section 3.8): "epsd", an elastic-plastic spring with
    # a dashpot, torque capped at mu_roll R* f_n, pairs and walls alike.
    rolling: str = "none"
    mu_roll: float = 0.0  # rolling friction coefficient (epsd only), >= 0
    zeta_roll: float = 0.3  # damping ratio of the rolling spring (epsd only), in [0, 1)

    def __post_init__(self):
        for key in ("density", "k_n", "k_t", "k_wall", "thickness"):
            _positive(f"material.{key}", getattr(self, key))
        for key in ("mu", "mu_wall", "gamma_t", "gamma_r"):
            _check_number(f"material.{key}", getattr(self, key))
            if getattr(self, key) < 0:
                _fail(f"material.{key}", getattr(self, key), "must be >= 0")
        for key in ("zeta_n", "zeta_t"):
            _in_range(f"material.{key}", getattr(self, key), 0.0, 1.0, hi_open=True,
                      unit="(a damping ratio; restitution e gives zeta = |ln e|/sqrt(pi^2+ln^2 e))")
        _choice("material.mass_model", self.mass_model, MASS_MODELS)
        if not isinstance(self.clamp_normal, bool):
            _fail("material.clamp_normal", self.clamp_normal, "must be true or false")
        self._check_law()
        self._check_rolling()

    def _check_law(self) -> None:
        _choice("material.law", self.law, LAWS)
        hertz = ("youngs_modulus", "poisson_ratio", "restitution")
        for key in hertz:
            _check_number(f"material.{key}", getattr(self, key))
        if self.law == "linear":
            for key in hertz:
                if getattr(self, key) != 0.0:
                    _fail(f"material.{key}", getattr(self, key),
                          'is read only with material.law = "hertz_mindlin"',
                          "the linear law takes k_n, k_t, k_wall, zeta_n and zeta_t; remove "
                          f"{key} or set law = \"hertz_mindlin\"")
            return
        _positive("material.youngs_modulus", self.youngs_modulus, "Pa")
        _in_range("material.poisson_ratio", self.poisson_ratio, 0.0, 0.5, hi_open=True)
        _in_range("material.restitution", self.restitution, 0.0, 1.0, lo_open=True,
                  unit="(1: elastic)")

    def _check_rolling(self) -> None:
        _choice("material.rolling", self.rolling, ROLLING_MODELS)
        _check_number("material.mu_roll", self.mu_roll)
        if self.mu_roll < 0:
            _fail("material.mu_roll", self.mu_roll, "must be >= 0")
        _in_range("material.zeta_roll", self.zeta_roll, 0.0, 1.0, hi_open=True,
                  unit="(a damping ratio)")
        if self.rolling == "none" and self.mu_roll != 0.0:
            _fail("material.mu_roll", self.mu_roll, 'is read only with material.rolling = '
                  '"epsd"', 'set rolling = "epsd" to resist rolling, or remove mu_roll')

    @property
    def hertz(self) -> bool:
        return self.law == "hertz_mindlin"

    def normal_restitution(self) -> float:
        """The normal restitution: ``restitution`` under Hertz-Mindlin (Tsuji's damping keeps
        it independent of the impact speed), that of the unclamped linear dashpot for this
        zeta_n under the linear law."""
        if self.hertz:
            return self.restitution
        return restitution_from_damping_ratio(self.zeta_n)


SIZE_DISTRIBUTIONS = ("bidisperse", "uniform", "lognormal", "table")
PLACEMENTS = ("lattice", "random")
LOGNORMAL_CUT = 3.0  # default lognormal cut-offs: d_median * exp(-/+ 3 sigma_ln)


@dataclass(frozen=True)
class Packing:
    """Initial condition and box (docs/MODEL.md, section 1).

    Either seeded disks (sizes drawn from ``sizes``, placed on a lattice or at random) or
    disks read from ``particle_file`` (CSV or npz with columns x, y, vx, vy, omega, radius).
    Each size distribution has its own keys; a key of another distribution must keep its
    default, so that a value given for the wrong one is refused rather than ignored.
    """

    n_columns: int = 60
    n_rows: int = 60
    sizes: str = "bidisperse"  # size distribution: bidisperse, uniform, lognormal or table
    d_large: float = 0.018  # bidisperse: the large diameter, m
    d_small: float = 0.016  # bidisperse: the small diameter, m
    large_fraction: float = 0.25  # bidisperse: exactly round(fraction * N) large, shuffled
    d_min: float = 0.0  # uniform: lowest diameter; lognormal: lower cut-off (0: automatic), m
    d_max: float = 0.0  # uniform: highest diameter; lognormal: upper cut-off (0: automatic), m
    d_median: float = 0.017  # lognormal: median diameter, m
    sigma_ln: float = 0.1  # lognormal: standard deviation of ln d
    size_table: tuple = ()  # table: [[diameter m, number fraction], ...], fractions sum to 1
    placement: str = "lattice"  # "lattice", or "random" (sequential, in the lattice's area)
    pitch_factor: float = 1.1  # lattice pitch = pitch_factor * largest diameter
    max_initial_speed: float = 1.0  # speeds uniform in [0, max], random direction, m/s
    box_width: float = 0.0  # m; 0 means n_columns * pitch
    box_height: float = 0.0  # m; the domain top (open, but gridded); 0 means automatic
    particle_file: str = ""  # path to CSV/npz of initial disks; "" draws seeded disks
    # No side walls: x wraps at the box width, pairs across the seam are found and carry their
    # history (docs/MODEL.md, section 1.8). Needs a box at least three grid cells wide.
    periodic_x: bool = False

    def __post_init__(self):
        for key in ("n_columns", "n_rows"):
            _positive(f"packing.{key}", getattr(self, key), integer=True, max_int=I32_MAX)
        _choice("packing.sizes", self.sizes, SIZE_DISTRIBUTIONS)
        _choice("packing.placement", self.placement, PLACEMENTS)
        object.__setattr__(self, "size_table", _size_table(self.size_table))
        self._check_size_keys()
        _check_number("packing.pitch_factor", self.pitch_factor)
        if self.pitch_factor < 1.0:
            _fail("packing.pitch_factor", self.pitch_factor,
                  "must be >= 1 (a smaller pitch makes the lattice disks overlap)")
        _check_number("packing.max_initial_speed", self.max_initial_speed)
        if self.max_initial_speed < 0:
            _fail("packing.max_initial_speed", self.max_initial_speed, "must be >= 0 m/s")
        for key in ("box_width", "box_height"):
            _check_number(f"packing.{key}", getattr(self, key))
            if getattr(self, key) < 0:
                _fail(f"packing.{key}", getattr(self, key), "must be >= 0 m (0 = automatic)")
        _check_text("packing.particle_file", self.particle_file, "a path string")
        if not isinstance(self.periodic_x, bool):
            _fail("packing.periodic_x", self.periodic_x, "must be true or false")

    def _check_size_keys(self) -> None:
        """Each distribution's own keys, then: the other distributions' keys at defaults."""
        for key in ("d_large", "d_small", "d_min", "d_max", "d_median", "sigma_ln"):
            _check_number(f"packing.{key}", getattr(self, key))
        _in_range("packing.large_fraction", self.large_fraction, 0.0, 1.0)
        if self.sizes == "bidisperse":
            for key in ("d_large", "d_small"):
                _positive(f"packing.{key}", getattr(self, key), "m")
            if self.d_small > self.d_large:
                _fail("packing.d_small", self.d_small,
                      f"must be <= packing.d_large = {self.d_large}")
        elif self.sizes == "uniform":
            for key in ("d_min", "d_max"):
                _positive(f"packing.{key}", getattr(self, key),
                          "m (sizes = 'uniform' draws d evenly from [d_min, d_max])")
        elif self.sizes == "lognormal":
            _positive("packing.d_median", self.d_median, "m")
            _in_range("packing.sigma_ln", self.sigma_ln, 0.0, 1.0, lo_open=True,
                      unit="(the standard deviation of ln d; 0.1 spreads d by ~10 %)")
            for key in ("d_min", "d_max"):
                if getattr(self, key) < 0:
                    _fail(f"packing.{key}", getattr(self, key),
                          f"must be >= 0 m (0: d_median * exp({'-' if key == 'd_min' else ''}"
                          f"{LOGNORMAL_CUT:g} sigma_ln))")
            lo, hi = self.diameter_range
            if lo > hi:
                _fail("packing.d_min", lo, f"must be <= packing.d_max = {hi:.6g}")
            if not (lo <= self.d_median <= hi):
                _fail("packing.d_median", self.d_median,
                      f"must lie between the cut-offs d_min = {lo:.6g} and d_max = {hi:.6g} m")
        elif not self.size_table:
            _fail("packing.size_table", [], "is empty while packing.sizes = 'table'",
                  "give [[diameter, number fraction], ...], e.g. "
                  "size_table = [[0.016, 0.75], [0.018, 0.25]]")
        if self.sizes == "uniform" and self.d_min > self.d_max:
            _fail("packing.d_min", self.d_min, f"must be <= packing.d_max = {self.d_max}")
        for key, users in _SIZE_KEYS.items():
            if self.sizes not in users and getattr(self, key) != _PACKING_DEFAULTS[key]:
                _fail(f"packing.{key}", getattr(self, key),
                      f"is a key of sizes = {' or '.join(map(repr, users))}, not of "
                      f"packing.sizes = {self.sizes!r}",
                      f"set sizes = {users[0]!r}, or leave {key} out")

    @property
    def diameter_range(self) -> tuple[float, float]:
        """The smallest and largest diameter the distribution can draw, m (the cut-offs)."""
        if self.sizes == "bidisperse":
            return self.d_small, self.d_large
        if self.sizes == "table":
            ds = [d for d, _ in self.size_table]
            return min(ds), max(ds)
        if self.sizes == "uniform":
            return self.d_min, self.d_max
        spread = math.exp(LOGNORMAL_CUT * self.sigma_ln)
        return (self.d_min or self.d_median / spread), (self.d_max or self.d_median * spread)

    @property
    def pitch(self) -> float:
        return self.pitch_factor * self.diameter_range[1]


# The keys of each size distribution (docs/MODEL.md, section 1.1).
_SIZE_KEYS = {"d_large": ("bidisperse",), "d_small": ("bidisperse",),
              "large_fraction": ("bidisperse",), "d_min": ("uniform", "lognormal"),
              "d_max": ("uniform", "lognormal"), "d_median": ("lognormal",),
              "sigma_ln": ("lognormal",), "size_table": ("table",)}
_PACKING_DEFAULTS = {f.name: f.default for f in fields(Packing)}
SIZE_TABLE_ROWS = 1000  # at most this many [diameter, fraction] rows


def _size_table(rows: Any) -> tuple[tuple[float, float], ...]:
    """``packing.size_table`` as a tuple of (diameter m, number fraction) pairs (TOML gives
    lists; tuples keep the config hashable and equal after a TOML round trip)."""
    key = "packing.size_table"
    if isinstance(rows, str) or not isinstance(rows, (list, tuple)):
        _fail(key, rows, "must be a list of [diameter, number fraction] pairs",
              "e.g. size_table = [[0.016, 0.75], [0.018, 0.25]]")
    if len(rows) > SIZE_TABLE_ROWS:
        _fail(key, f"<{len(rows)} rows>", f"has more than {SIZE_TABLE_ROWS} rows")
    out = []
    for k, row in enumerate(rows):
        where = f"{key}[{k}]"
        if isinstance(row, str) or not isinstance(row, (list, tuple)) or len(row) != 2:
            _fail(where, row, "must be a pair [diameter in m, number fraction]")
        d, frac = (_as_float(where, v) for v in row)
        _positive(f"{where}[0] (diameter)", d, "m")
        _in_range(f"{where}[1] (number fraction)", frac, 0.0, 1.0, lo_open=True)
        out.append((d, frac))
    if len({d for d, _ in out}) != len(out):
        _fail(key, rows, "names a diameter twice", "merge the rows and add their fractions")
    if out and abs(sum(f for _, f in out) - 1.0) > 1e-6:
        _fail(key, rows, f"number fractions sum to {sum(f for _, f in out):.9g}, not 1")
    return tuple(out)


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
        _choice("numerics.mode", self.mode, ("auto", "serial", "team", "parallel"))
        _positive("numerics.check_every", self.check_every, integer=True, max_int=I32_MAX)
        _in_range("numerics.max_overlap_ratio", self.max_overlap_ratio, 0.0, 1.0, lo_open=True)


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
    ``formats``; ``thermo_every`` steps between rows of thermo.csv (0: automatic, at every
    dump when dumps are on, else about 200 rows a run: see :meth:`thermo_cadence`)."""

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
        """Steps between thermo rows, the automatic choice resolved: at every dump, or with
        dumps off the multiple of the run's callback cadence (``numerics.check_every``, or
        the movie's frame spacing where that is shorter) nearest to ``steps / 200``: rows
        land on callbacks the run makes anyway."""
        return (self.thermo_every or self.dump_every
                or callback_every * max(1, round(steps / (200 * callback_every))))


WALL_IDS = {"left": 0, "right": 1, "bottom": 2, "top": 3}  # taichi_dem.walls' ids
WALL_MOTIONS = ("fixed", "velocity", "servo")


@dataclass(frozen=True)
class WallSpec:
    """A wall that moves, or the lid (a ``[[walls]]`` entry; docs/MODEL.md, section 3.9): one
    of the box's walls, or ``top``, a lid at the height ``position`` (m), ``fixed``, at a
    prescribed ``velocity`` (m/s, both components: the normal one moves the plane, the
    tangential one drags the disks' contacts, as a belt), or servo-controlled to push the
    disks with a normal force ``target_force`` (N): its speed along its normal is ``gain``
    (m/s per N) times the force error, at most ``max_speed`` (m/s)."""

    wall: str = "bottom"
    motion: str = "velocity"
    position: float = 0.0  # the lid's height (wall = "top" only), m
    velocity: tuple = (0.0, 0.0)  # velocity motion, m/s
    target_force: float = 0.0  # servo motion: the normal force on the disks, N
    gain: float = 1e-4  # servo motion: m/s per N of force error
    max_speed: float = 0.1  # servo motion: the speed cap, m/s

    def __post_init__(self):
        _choice("walls.wall", self.wall, tuple(WALL_IDS))
        _choice("walls.motion", self.motion, WALL_MOTIONS)
        v = self.velocity
        if isinstance(v, str) or not isinstance(v, (list, tuple)) or len(v) != 2:
            _fail("walls.velocity", v, "must be a pair [vx, vy] of numbers, m/s")
        for c in v:
            _check_number("walls.velocity", c)
        object.__setattr__(self, "velocity", tuple(float(c) for c in v))
        for key in ("target_force", "gain", "max_speed", "position"):
            _check_number(f"walls.{key}", getattr(self, key))
        if self.wall == "top":
            _positive("walls.position", self.position, "m (the lid's height)")
        elif self.position != 0.0:
            _fail("walls.position", self.position, 'is read only for wall = "top" (the '
                  "box's own walls stand at x = 0, x = box_width and y = 0)")
        if self.motion == "fixed" and self.velocity != (0.0, 0.0):
            _fail("walls.velocity", self.velocity, 'is read only with motion = "velocity"')
        if self.motion == "servo":
            _positive("walls.target_force", self.target_force, "N")
            _positive("walls.gain", self.gain, "m/s per N")
            _positive("walls.max_speed", self.max_speed, "m/s")
            if self.velocity != (0.0, 0.0):
                _fail("walls.velocity", self.velocity, "is set by the servo (motion = "
                      '"servo"); remove it, or use motion = "velocity"')
        elif self.target_force != 0.0:
            _fail("walls.target_force", self.target_force, 'is read only with motion = '
                  '"servo"')

    @property
    def wall_id(self) -> int:
        return WALL_IDS[self.wall]


def lid_height(cfg) -> float | None:
    """The lid's height (m) if the scene has one (a ``[[walls]]`` entry ``wall = "top"``)."""
    tops = [w.position for w in cfg.walls if w.wall == "top"]
    return tops[0] if tops else None


@dataclass(frozen=True)
class Stage:
    """One stage of a run, a ``[[stages]]`` table (docs/FORMATS.md, "Stages").

    At its start the floor's orifice is opened (or closed) as asked, then it runs up to
    ``steps`` steps and ends early once settled (``settle_ke`` > 0, J, as ``run.settle_ke``)
    or once ``stop_fraction_out`` of the disks present at its start have left through the
    orifice. The orifice is given either as ``orifice = [x0, x1]`` (m along the floor;
    ``[x, x]`` closes it; ``[]`` leaves it as it is) or as ``orifice_diameters = D``: a gap
    centred on the floor, D mean disk diameters wide (the number mean of the scene's
    diameters). A stage with an open orifice records its discharge (disks and mass out over
    time)."""

    name: str
    steps: int
    settle_ke: float = 0.0  # J; 0: no settle test
    orifice: tuple[float, ...] = ()  # (x0, x1) m; (): unchanged; x0 == x1: closed
    orifice_diameters: float = 0.0  # centred gap this many mean diameters wide; 0: not used
    stop_fraction_out: float = 0.0  # end once this fraction of the disks has left; 0: off

    def __post_init__(self):
        _check_text("stages[].name", self.name, "a string")
        if not self.name.strip():
            _fail("stages[].name", self.name, "must not be empty", 'e.g. name = "fill"')
        key = f"stages[{self.name}]"
        _positive(f"{key}.steps", self.steps, integer=True)
        _check_number(f"{key}.settle_ke", self.settle_ke)
        if self.settle_ke < 0:
            _fail(f"{key}.settle_ke", self.settle_ke, "must be >= 0 J (0 turns the test off)")
        o = self.orifice
        if isinstance(o, str) or not isinstance(o, (list, tuple)) or len(o) not in (0, 2):
            _fail(f"{key}.orifice", o, "must be [x0, x1] in m, or [] to leave it unchanged")
        for x in o:
            _check_number(f"{key}.orifice", x)
        o = tuple(float(x) for x in o)
        if o and (o[0] < 0 or o[1] < o[0]):
            _fail(f"{key}.orifice", list(o), "needs 0 <= x0 <= x1 (m along the floor; "
                  "x0 == x1 closes it)")
        object.__setattr__(self, "orifice", o)  # TOML gives a list
        _check_number(f"{key}.orifice_diameters", self.orifice_diameters)
        if self.orifice_diameters < 0:
            _fail(f"{key}.orifice_diameters", self.orifice_diameters,
                  "must be >= 0 mean diameters (0: not used)")
        if o and self.orifice_diameters:
            _fail(f"{key}.orifice_diameters", self.orifice_diameters,
                  f"and orifice = {list(o)} both given", "give one of them")
        _in_range(f"{key}.stop_fraction_out", self.stop_fraction_out, 0.0, 1.0,
                  unit="(a fraction of the disks; 0: off)")

    def orifice_in_metres(self, box_width: float, d_mean: float) -> tuple[float, float] | None:
        """(x0, x1) m to open at the stage's start, or None to leave the floor as it is."""
        if self.orifice_diameters:
            half = 0.5 * self.orifice_diameters * d_mean
            return 0.5 * box_width - half, 0.5 * box_width + half
        return self.orifice or None  # type: ignore[return-value]


@dataclass(frozen=True)
class SceneConfig:
    """A whole scene. Build with a preset (:func:`preset`) or :func:`load_toml`."""

    name: str = "custom"
    material: Material = field(default_factory=Material)
    packing: Packing = field(default_factory=Packing)
    run: Run = field(default_factory=Run)
    numerics: Numerics = field(default_factory=Numerics)
    model: Model = field(default_factory=Model)
    output: Output = field(default_factory=Output)
    walls: tuple = ()  # of WallSpec: the walls that move ([[walls]] in TOML)
    stages: tuple[Stage, ...] = ()  # none: one stage of run.steps with run.settle_ke

    def __post_init__(self):
        _check_text("name", self.name, "a string")
        for key, cls in _GROUPS.items():
            if not isinstance(getattr(self, key), cls):
                _fail(key, getattr(self, key), f"must be a {cls.__name__} ([{key}] in TOML)")
        for key, cls in _ARRAYS.items():
            items = getattr(self, key)
            if not isinstance(items, tuple) or not all(isinstance(x, cls) for x in items):
                _fail(key, items, f"must be a tuple of {cls.__name__} ([[{key}]] in TOML)")
        if isinstance(self.stages, (str, dict)) or not isinstance(self.stages, (list, tuple)) \
                or not all(isinstance(s, Stage) for s in self.stages):
            _fail("stages", self.stages, "must be a list of Stage ([[stages]] tables in TOML)")
        object.__setattr__(self, "stages", tuple(self.stages))
        names = [s.name for s in self.stages]
        for n in names:
            if names.count(n) > 1:
                _fail("stages[].name", n, "names two stages", "give each stage its own name")
        _check_cross(self)

    @property
    def max_steps(self) -> int:
        """Steps of the whole run at most: the stages' budgets summed, or run.steps."""
        return sum(s.steps for s in self.stages) if self.stages else self.run.steps

    def replace(self, **groups: dict[str, Any]) -> SceneConfig:
        """A copy with some keys changed: ``cfg.replace(run={"steps": 10})``."""
        return from_dict(_merge(to_dict(self), groups), name=self.name)


_GROUPS = {"material": Material, "packing": Packing, "run": Run, "numerics": Numerics,
           "model": Model, "output": Output}
_ARRAYS = {"walls": WallSpec}  # arrays of tables ([[walls]])


def _check_cross(cfg: SceneConfig) -> None:
    """Checks that need two groups. The contact stability limit needs the disks' masses and is
    checked where they are known (``Simulation``; ``deposition.preflight``)."""
    dt = cfg.run.dt
    for key in ("gamma_t", "gamma_r"):
        rate = getattr(cfg.material, key)
        if rate * dt >= 1.0:
            _fail(f"material.{key}", rate,
                  f"{key} * run.dt = {rate * dt:.3g} must be < 1 (a global damping faster than "
                  f"one time step reverses the velocities)", f"lower {key} or run.dt")
    if cfg.material.rolling != "none" and not cfg.model.rotation:
        _fail("material.rolling", cfg.material.rolling, "needs model.rotation = true (the "
              "rolling torque acts on the spins)", 'set rolling = "none" or rotation = true')
    named = [w.wall for w in cfg.walls]
    for w in set(named):
        if named.count(w) > 1:
            _fail("walls", w, "names this wall twice (one [[walls]] entry per wall)")
    for w in cfg.walls:
        if w.motion == "fixed" and w.wall != "top":
            _fail("walls.motion", w.motion, f"wall {w.wall!r} is fixed already (only the lid, "
                  'wall = "top", needs an entry to stand still)')
        if cfg.packing.box_height and w.wall == "top" and w.position >= cfg.packing.box_height:
            _fail("walls.position", w.position, f"must be below packing.box_height = "
                  f"{cfg.packing.box_height} m (the lid stands in the gridded domain)")
        if cfg.packing.periodic_x and w.wall in ("left", "right"):
            _fail("walls.wall", w.wall, "does not exist in a periodic box (packing.periodic_x)")
    p, slots = cfg.packing, cfg.numerics.contact_slots
    if not p.particle_file:
        n = p.n_columns * p.n_rows
        # The pair table (2, n, slots) is indexed with Taichi's i32.
        if 2 * n * slots > I32_MAX:
            _fail("packing.n_columns * packing.n_rows", n,
                  f"with numerics.contact_slots = {slots} the contact table needs "
                  f"2 * n * slots = {2 * n * slots} entries, more than {I32_MAX} (Taichi's i32 "
                  f"index)", "fewer disks or fewer contact_slots")
        _check_slots(p, cfg.numerics)


def _check_slots(p: Packing, numerics: Numerics) -> None:
    """A seeded packing whose sizes allow more neighbours within the skin than the default
    contact table has slots could stop mid-run: refuse it now, naming the number
    (docs/MODEL.md 1.7). A ``contact_slots`` set below the bound on purpose (a smaller table
    is faster, and the bound is 1.2 - 2 times what dense packings reach) is the user's
    choice: the run-time guard names the setting if a disk ever overflows it."""
    bound, slots = scene_bound(p, numerics), numerics.contact_slots
    if bound > slots and slots == Numerics.contact_slots:
        lo, hi = p.diameter_range
        most = 4096  # numerics.contact_slots' upper limit
        _fail("numerics.contact_slots", slots,
              f"packing.sizes = {p.sizes!r} with diameters {lo:.4g} to {hi:.4g} m (ratio "
              f"{hi / lo:.3g}) allows up to {bound if bound <= most else f'{bound:.3g}'} "
              f"neighbours within the skin of one disk, more than the table's {slots} slots",
              f"raise numerics.contact_slots to {bound}, or narrow the distribution"
              if bound <= most else f"narrow the distribution (at most {most} slots)")


def _merge(base: dict, update: dict) -> dict:
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in base.items()}
    for k, v in update.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k].update(v)
        else:
            out[k] = v
    return out


def _unknown(key: Any, known) -> ConfigError:
    if not isinstance(key, str):
        return ConfigError(f"key {key!r}: keys must be strings; known: {', '.join(sorted(known))}")
    hint = difflib.get_close_matches(key, list(known), n=1)
    return ConfigError(f"unknown key {key!r}" + (f" (did you mean {hint[0]!r}?)" if hint else "")
                       + f"; known: {', '.join(sorted(known))}")


def from_dict(doc: dict[str, Any], name: str = "custom") -> SceneConfig:
    """Build a validated config from nested dicts (TOML tables), rejecting unknown keys.

    A ``preset`` key at top level starts from that preset and overrides what follows.
    """
    if not isinstance(doc, dict):
        raise ConfigError(f"a scene must be a table of tables, not {type(doc).__name__}")
    doc = dict(doc)
    base = SceneConfig()
    if "preset" in doc:
        base = preset(doc.pop("preset"))
    name = doc.pop("name", name if name != "custom" else base.name)
    if not isinstance(name, str):
        raise ConfigError(f"name = {name!r}: must be a string")
    stages = _stages_of(doc.pop("stages")) if "stages" in doc else base.stages
    groups, arrays = {}, {}
    for key in [k for k in doc if k in _ARRAYS]:
        arrays[key] = _array_of_tables(key, doc.pop(key))
    for key, value in doc.items():
        if key not in _GROUPS:
            raise _unknown(key, list(_GROUPS) + list(_ARRAYS) + ["name", "preset", "stages"])
        if not isinstance(value, dict):
            raise ConfigError(f"{key} = {value!r}: must be a table ([{key}] in TOML)")
        cls = _GROUPS[key]
        known = {f.name for f in fields(cls)}
        for sub in value:
            if sub not in known:
                err = _unknown(sub, known)
                raise ConfigError(f"[{key}] {err}")
        groups[key] = value
    kwargs = {}
    for key, cls in _GROUPS.items():
        values = dataclasses.asdict(getattr(base, key))
        values.update(groups.get(key, {}))
        floats = {f.name for f in fields(cls) if isinstance(f.default, float)}
        values = {k: (_as_float(f"{key}.{k}", v) if k in floats else v)
                  for k, v in values.items()}
        kwargs[key] = cls(**values)
    for key in _ARRAYS:
        kwargs[key] = arrays.get(key, getattr(base, key))
    return SceneConfig(name=name, stages=stages, **kwargs)


_STAGE_KEYS = {f.name for f in fields(Stage)}
_STAGE_FLOATS = ("settle_ke", "orifice_diameters", "stop_fraction_out")


def _stages_of(value: Any) -> tuple[Stage, ...]:
    """The ``[[stages]]`` array of tables as Stages: each table's keys known, name and steps
    given, integers for floats accepted."""
    if isinstance(value, (str, dict)) or not isinstance(value, (list, tuple)):
        raise ConfigError(f"stages = {_show(value)}: must be an array of tables "
                          "([[stages]] in TOML)")
    out = []
    for i, table in enumerate(value, start=1):
        where = f"stages[{i}]"
        if isinstance(table, Stage):  # cfg.replace(stages=[Stage(...)])
            out.append(table)
            continue
        if not isinstance(table, dict):
            raise ConfigError(f"{where} = {_show(table)}: must be a table ([[stages]] in TOML)")
        for sub in table:
            if sub not in _STAGE_KEYS:
                raise ConfigError(f"[[stages]] {i}: {_unknown(sub, _STAGE_KEYS)}")
        for required in ("name", "steps"):
            if required not in table:
                raise ConfigError(f"{where}: {required} is required (e.g. name = \"fill\", "
                                  "steps = 200000)")
        values = {k: (_as_float(f"{where}.{k}", v) if k in _STAGE_FLOATS else v)
                  for k, v in table.items()}
        if isinstance(values.get("orifice"), (list, tuple)):
            values["orifice"] = [_as_float(f"{where}.orifice", x) for x in values["orifice"]]
        out.append(Stage(**values))
    return tuple(out)


def _array_of_tables(key: str, value: Any) -> tuple:
    """The entries of ``[[key]]`` (a list of tables) as validated dataclasses."""
    cls = _ARRAYS[key]
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, dict) for v in value):
        raise ConfigError(f"{key} = {_show(value)}: must be an array of tables ([[{key}]] "
                          "in TOML, one per entry)")
    known = {f.name for f in fields(cls)}
    floats = {f.name for f in fields(cls) if isinstance(f.default, float)}
    out = []
    for k, entry in enumerate(value):
        for sub in entry:
            if sub not in known:
                raise ConfigError(f"[[{key}]] entry {k + 1}: {_unknown(sub, known)}")
        out.append(cls(**{s: (_as_float(f"{key}.{s}", v) if s in floats else v)
                          for s, v in entry.items()}))
    return tuple(out)


def _as_float(key: str, v: Any) -> Any:
    """An integer given for a float key (TOML ``k_n = 20000000``) becomes a float."""
    if isinstance(v, int) and not isinstance(v, bool):
        try:
            return float(v)
        except OverflowError:
            _fail(key, v, "must be finite (too large for a float)")
    return v


def to_dict(cfg: SceneConfig) -> dict[str, Any]:
    return {"name": cfg.name, **{k: dataclasses.asdict(getattr(cfg, k)) for k in _GROUPS},
            "stages": [dataclasses.asdict(s) for s in cfg.stages],
            **{k: [dataclasses.asdict(x) for x in getattr(cfg, k)] for k in _ARRAYS}}


def to_toml(cfg: SceneConfig) -> str:
    """TOML text that :func:`load_toml` reads back to an equal config."""
    lines = [f"name = {_toml_value(cfg.name)}"]
    for key in _GROUPS:
        lines.append(f"\n[{key}]")
        for k, v in dataclasses.asdict(getattr(cfg, key)).items():
            lines.append(f"{k} = {_toml_value(v)}")
    for stage in cfg.stages:  # none: the text is what it was before stages existed
        lines.append("\n[[stages]]")
        for k, v in dataclasses.asdict(stage).items():
            lines.append(f"{k} = {_toml_value(v)}")
    for key in _ARRAYS:
        for item in getattr(cfg, key):
            lines.append(f"\n[[{key}]]")
            for k, v in dataclasses.asdict(item).items():
                lines.append(f"{k} = {_toml_value(v)}")
    return "\n".join(lines) + "\n"


_TOML_ESCAPES = {"\\": "\\\\", '"': '\\"'}


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):  # a TOML basic string: escape \\, " and control characters
        return '"' + "".join(_TOML_ESCAPES.get(c, c) if c >= " " and c != "\x7f"
                             else f"\\u{ord(c):04x}" for c in v) + '"'
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return str(v)


def loads_toml(text: str, name: str = "custom", base_dir: Path | None = None) -> SceneConfig:
    if not isinstance(text, str):
        raise ConfigError(f"a scene must be TOML text, not {type(text).__name__}")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML: {exc}") from None
    except RecursionError:  # tomllib recurses into nested arrays and inline tables
        raise ConfigError("not valid TOML for a scene: arrays or tables nested too deeply"
                          ) from None
    cfg = from_dict(doc, name=name)
    pf = cfg.packing.particle_file
    if pf and base_dir is not None and not Path(pf).is_absolute():
        cfg = cfg.replace(packing={"particle_file": str((base_dir / pf).resolve())})
    return cfg


def load_toml(path: str | Path) -> SceneConfig:
    """Read a scene file; a relative ``particle_file`` is taken relative to the TOML file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"cannot read scene file {str(path)!r}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"scene file {str(path)!r} is not UTF-8 text") from None
    return loads_toml(text, name=path.stem, base_dir=path.parent)


def preset(name: str) -> SceneConfig:
    """``paper``: docs/MODEL.md, section 1.6. ``small``: 400 disks, same physics, a few seconds.
    ``frictionless``: the paper without friction. ``column``: a tall narrow silo (Janssen)."""
    if name == "paper":
        return SceneConfig(name="paper")
    if name == "small":
        return SceneConfig(
            name="small",
            packing=Packing(n_columns=20, n_rows=20),
            run=Run(steps=120_000, frames=40),
        )
    if name == "frictionless":
        # The paper's pile without friction: no tangential history, no spins compiled in.
        return SceneConfig(
            name="frictionless",
            material=Material(mu=0.0, mu_wall=0.0),
            model=Model(rotation=False, friction=False, tangential_damping=False,
                        wall_friction=False),
        )
    if name == "column":
        # Janssen's silo (docs/ANALYSIS.md, section 5): the paper's disks and contact law in a
        # box 18 pitches = 19.8 large diameters wide, 190 rows that settle to a pile about 150
        # mean diameters high (H / W ~ 7: the side walls carry most of the weight). It stops
        # once at rest (trimmed kinetic energy per disk below 1e-14 J) or after 1.2e6 steps.
        return SceneConfig(
            name="column",
            packing=Packing(n_columns=18, n_rows=190),
            run=Run(steps=1_200_000, frames=0, settle_ke=1e-14),
        )
    hint = difflib.get_close_matches(str(name), PRESETS, n=1)
    raise ConfigError(f"preset = {name!r}: unknown; choose {', '.join(PRESETS)}, or give a "
                      f".toml file" + (f" (did you mean {hint[0]!r}?)" if hint else ""))


PRESETS = ("paper", "small", "frictionless", "column")


def load_scene(spec: str) -> SceneConfig:
    """A preset name or a path to a TOML file."""
    if spec in PRESETS:
        return preset(spec)
    if spec.endswith(".toml") or Path(spec).exists():
        return load_toml(spec)
    hint = difflib.get_close_matches(spec, PRESETS, n=1)
    raise ConfigError(f"--scene {spec!r}: not a preset ({', '.join(PRESETS)}) nor a .toml file"
                      + (f" (did you mean {hint[0]!r}?)" if hint else ""))
