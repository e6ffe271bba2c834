"""``[packing]``: the initial condition and the box (docs/MODEL.md, section 1), with the
size distributions."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from .checks import (
    I32_MAX,
    _as_float,
    _check_number,
    _check_text,
    _choice,
    _fail,
    _in_range,
    _positive,
)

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
    # 3D: spheres on an n_columns (x) x n_depth (y) x n_rows (z) lattice, z up, the box
    # width x depth, side walls at y = 0 and y = box_depth too (docs/MODEL.md, section 9).
    dim: int = 2  # 2: disks in the x-y plane; 3: spheres
    n_depth: int = 0  # 3D: lattice columns along y (0: n_columns)
    box_depth: float = 0.0  # 3D: m; 0 means n_depth * pitch
    periodic_y: bool = False  # 3D: y wraps at the box depth (no front and back walls)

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
        for key in ("periodic_x", "periodic_y"):
            if not isinstance(getattr(self, key), bool):
                _fail(f"packing.{key}", getattr(self, key), "must be true or false")
        self._check_dimension()

    def _check_dimension(self) -> None:
        """``dim`` and the 3D keys: each 3D key at its default in 2D."""
        if isinstance(self.dim, bool) or self.dim not in (2, 3):
            _fail("packing.dim", self.dim, "must be 2 (disks) or 3 (spheres)")
        _check_number("packing.n_depth", self.n_depth, integer=True)
        _check_number("packing.box_depth", self.box_depth)
        if self.dim == 2:
            for key in ("n_depth", "box_depth", "periodic_y"):
                if getattr(self, key) != _PACKING_DEFAULTS[key]:
                    _fail(f"packing.{key}", getattr(self, key),
                          "is a key of 3D scenes (packing.dim = 3)",
                          f"set packing.dim = 3, or leave {key} out")
            return
        if self.n_depth < 0 or self.n_depth > I32_MAX:
            _fail("packing.n_depth", self.n_depth, "must be >= 0 (0: n_columns)")
        if self.box_depth < 0:
            _fail("packing.box_depth", self.box_depth, "must be >= 0 m (0 = automatic)")
        if self.particle_file:
            _fail("packing.particle_file", self.particle_file, "3D scenes are seeded only "
                  "(particle files hold disks for now)", "leave particle_file out")

    @property
    def columns_y(self) -> int:
        """Lattice columns along y of a 3D scene (1 in 2D)."""
        return (self.n_depth or self.n_columns) if self.dim == 3 else 1

    @property
    def n_seeded(self) -> int:
        """How many disks (spheres) the lattice seeds."""
        return self.n_columns * self.columns_y * self.n_rows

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


