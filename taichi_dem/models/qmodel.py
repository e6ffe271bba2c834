"""The q-model of Coppersmith et al. (PRE 53, 4673, 1996) on a 2D brick lattice, and the lattice.

Lattice (:class:`BrickLattice`), shared with :mod:`taichi_dem.models.alpha_model`: rows
d = 0 (top) .. D-1 (bottom) of touching equal disks (diameter 1 in lattice units), row d
shifted by half a diameter when d is odd, rows sqrt(3)/2 apart (a triangular packing). Each
site (d, i) rests on N = 2 sites below it, lower-left and lower-right, along bonds at 60 degrees
from the horizontal. Below the last row lies a row of fixed *floor grains* (a rough floor).

Sides:

* ``periodic``: every row has L sites; row d wraps around (site L-1 touches site 0).
* ``walls``: even rows have L sites at x = 0 .. L-1, odd rows L-1 sites at x = 1/2 .. L-3/2,
  so the box is L diameters wide (walls at x = -1/2 and x = L-1/2) and every row touches both
  walls. The wall is rough: it carries fixed *wall grains* centred on the wall line at the odd
  rows, on which the end sites of the even rows rest. Arrays of odd rows are padded to L with
  one unused (NaN) site at the end; :attr:`BrickLattice.mask` marks the real sites.

q-model rule (Coppersmith et al. 1996): every site carries unit weight plus what it
receives, w(d+1, j) = 1 + sum over its upper neighbours i of q_ij w(d, i), and passes the
fractions q and 1 - q of its load w to its lower-left and lower-right neighbours. The q are
independent per site, drawn from the chosen distribution: ``"uniform"`` (q uniform on [0, 1]),
``"singular"`` (q = 0 or 1 with probability 1/2 each) or a callable ``q(rng, size)``. At a
wall the fraction that would go into a wall grain goes, with ``wall="smooth"`` (the default,
the walls carry no vertical load), to the one real neighbour below instead; with
``wall="rough"`` it is carried by the wall. For N = 2 and uniform q the load v = w / <w> deep
in a periodic pile tends to P(v) = 4 v exp(-2 v) (the mean-field result, which Coppersmith et
al. show to be exact for uniform q); :func:`mean_field_pdf` gives the general N.
The singular distribution gives P(w) ~ w^(-4/3) (a directed river network, Scheidegger).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from math import factorial

import numpy as np

from taichi_dem.core.errors import ConfigError

ROW_PITCH = np.sqrt(3.0) / 2.0  # vertical distance between rows, in diameters
# Support codes of a site's lower neighbours (in BrickLattice.children).
WALL_LEFT, WALL_RIGHT, FLOOR = -1, -2, -3

QDistribution = str | Callable[[np.random.Generator, int], np.ndarray]


@dataclass(frozen=True)
class BrickLattice:
    """Geometry and neighbour tables of the brick lattice (see the module docstring).

    width: L, sites in the full rows (>= 2); depth: D rows (>= 1); periodic: sides wrap.
    Site (d, i) has lattice coordinates x = i + (d % 2) / 2, y = -d * sqrt(3)/2 (diameters).
    """

    width: int
    depth: int
    periodic: bool = True

    def __post_init__(self):
        if int(self.width) < 2 or int(self.depth) < 1:
            raise ConfigError(
                f"lattice needs width >= 2 and depth >= 1; got {self.width} x {self.depth}"
            )

    def row_size(self, d: int) -> int:
        """Real sites in row d: L, or L - 1 for odd rows between walls."""
        return self.width if (self.periodic or d % 2 == 0) else self.width - 1

    @property
    def mask(self) -> np.ndarray:
        """(D, L) bool: True at real sites (odd rows between walls have one padding site)."""
        cols = np.arange(self.width)
        return np.stack([cols < self.row_size(d) for d in range(self.depth)])

    @property
    def n_sites(self) -> int:
        return int(self.mask.sum())

    def children(self, d: int) -> tuple[np.ndarray, np.ndarray]:
        """Lower-left and lower-right neighbours of the sites of row d, two (L,) int arrays.

        Entries are site indices in row d+1, or WALL_LEFT / WALL_RIGHT (a wall grain), or
        FLOOR for the last row (whose supports are floor grains); padding sites get FLOOR too
        and carry nothing.
        """
        i = np.arange(self.width)
        left = i - 1 if d % 2 == 0 else i.copy()  # x - 1/2 in the next row's numbering
        right = left + 1
        if d == self.depth - 1:
            return np.full(self.width, FLOOR), np.full(self.width, FLOOR)
        if self.periodic:
            return left % self.width, right % self.width
        n_next = self.row_size(d + 1)
        left = np.where(left < 0, WALL_LEFT, left)
        right = np.where(right >= n_next, WALL_RIGHT, right)
        pad = i >= self.row_size(d)
        return np.where(pad, FLOOR, left), np.where(pad, FLOOR, right)

    def parents(self, d: int) -> tuple[np.ndarray, np.ndarray]:
        """For the sites of row d >= 1: the upper-left parent (whose lower-right child it is)
        and the upper-right parent (whose lower-left child it is), (L,) arrays, -1 if none."""
        left_child, right_child = self.children(d - 1)
        upper_left = np.full(self.width, -1)
        upper_right = np.full(self.width, -1)
        i = np.arange(self.width)
        ok = right_child >= 0
        upper_left[right_child[ok]] = i[ok]
        ok = left_child >= 0
        upper_right[left_child[ok]] = i[ok]
        return upper_left, upper_right

    def positions(self, grain_diameter: float = 1.0) -> np.ndarray:
        """Site centres, (D, L, 2), NaN at padding sites, in DEM-like coordinates: x from the
        left wall (at 0; the box is L * grain_diameter wide), y up from the floor (at 0)."""
        d = np.arange(self.depth)[:, None]
        x = np.arange(self.width)[None, :] + 0.5 * (d % 2) + 0.5
        y = 0.5 + (self.depth - 1 - d) * ROW_PITCH + 0.0 * x
        pos = np.stack([x + 0.0 * y, y], axis=-1) * grain_diameter
        pos[~self.mask] = np.nan
        return pos

    def lower_positions(self, d: int, side: int, grain_diameter: float = 1.0) -> np.ndarray:
        """Centres (L, 2) of the lower-left (side 0) or lower-right (side 1) neighbours of the
        sites of row d, whatever they are (site, wall grain or floor grain): the lattice point
        half a diameter to that side and one row down."""
        x = np.arange(self.width) + 0.5 * (d % 2) + 0.5 + (side - 0.5)
        y = np.full(self.width, 0.5 + (self.depth - 2 - d) * ROW_PITCH)
        return np.stack([x, y], axis=-1) * grain_diameter


def mean_field_pdf(v: np.ndarray, n: int = 2) -> np.ndarray:
    """Mean-field q-model load distribution N^N / (N-1)! v^(N-1) exp(-N v) (unit mean)."""
    v = np.asarray(v, dtype=float)
    return n**n / factorial(n - 1) * v ** (n - 1) * np.exp(-n * v)


def draw_q(dist: QDistribution, rng: np.random.Generator, size: int) -> np.ndarray:
    """Draw ``size`` fractions q in [0, 1] from ``dist`` (see the module docstring)."""
    if callable(dist):
        q = np.asarray(dist(rng, size), dtype=float).reshape(-1)
        if q.shape != (size,) or not np.all((q >= 0.0) & (q <= 1.0)):
            raise ConfigError(f"a q distribution must return {size} values in [0, 1]")
        return q
    if dist == "uniform":
        return rng.random(size)
    if dist == "singular":
        return (rng.random(size) < 0.5).astype(float)
    raise ConfigError(f"q distribution {dist!r}: use 'uniform', 'singular' or a callable")


@dataclass(frozen=True)
class QModelResult:
    """Loads and bond forces of one q-model realisation (forces in units of one grain weight).

    loads: (D, L) load w of each site (its own weight included), NaN at padding sites;
    q: (D, L) fraction passed to the lower-left neighbour; to_left, to_right: (D, L) load
    passed along the lower-left and lower-right bonds (q w and (1 - q) w; the last row's go
    to floor grains, wall-ward ones to wall grains); wall_load: total carried by the walls.
    """

    lattice: BrickLattice
    loads: np.ndarray
    q: np.ndarray
    to_left: np.ndarray
    to_right: np.ndarray
    wall_load: float

    def segments(self, grain_diameter: float = 1.0, include_supports: bool = True):
        """Bonds as segments (p0, p1, f): (M, 2), (M, 2), (M,), like
        :func:`taichi_dem.analysis.contact_segments`. Site-site bonds go centre to centre;
        bonds to wall or floor grains (appended when ``include_supports``) from the centre to
        the contact point, half way to the fixed grain. Bonds that carry nothing are left out
        (an open contact)."""
        return _bond_segments(self.lattice, self.to_left, self.to_right, grain_diameter,
                              include_supports)

    def bottom_profile(self, grain_diameter: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """(x, f) of the bottom row: the load each bottom grain puts on the floor."""
        last = self.lattice.depth - 1
        n = self.lattice.row_size(last)
        x = self.lattice.positions(grain_diameter)[last, :n, 0]
        return x, self.loads[last, :n]


def _bond_segments(lattice: BrickLattice, f_left: np.ndarray, f_right: np.ndarray,
                   grain_diameter: float, include_supports: bool):
    """Segments of the lower bonds of every row with magnitudes f_left/f_right (D, L)."""
    pos = lattice.positions(grain_diameter)
    p0s, p1s, fs = [], [], []
    for d in range(lattice.depth):
        for side, (child, f) in enumerate(
            zip(lattice.children(d), (f_left[d], f_right[d]), strict=True)
        ):
            ends = lattice.lower_positions(d, side, grain_diameter)
            real = child >= 0
            if not include_supports:
                keep = real
            else:
                keep = np.arange(lattice.width) < lattice.row_size(d)
            keep = keep & (f > 0)
            start = pos[d][keep]
            end = ends[keep]
            end = np.where(real[keep][:, None], end, 0.5 * (start + end))
            p0s.append(start)
            p1s.append(end)
            fs.append(f[keep])
    return np.concatenate(p0s), np.concatenate(p1s), np.concatenate(fs)


def run_qmodel(width: int, depth: int, q: QDistribution = "uniform", sides: str = "periodic",
               wall: str = "smooth", seed: int | None = None,
               rng: np.random.Generator | None = None) -> QModelResult:
    """One realisation of the q-model on a ``width`` x ``depth`` brick lattice.

    sides: "periodic" or "walls"; wall: "smooth" or "rough" (walls only, see the module
    docstring); q: "uniform", "singular" or a callable; seed or rng: the random source.
    Vectorised over each row; L = D = 1000 takes well under a second.
    """
    if sides not in ("periodic", "walls"):
        raise ConfigError(f"sides {sides!r}: use 'periodic' or 'walls'")
    if wall not in ("smooth", "rough"):
        raise ConfigError(f"wall {wall!r}: use 'smooth' or 'rough'")
    lat = BrickLattice(int(width), int(depth), periodic=(sides == "periodic"))
    rng = rng if rng is not None else np.random.default_rng(seed)
    L, D = lat.width, lat.depth
    mask = lat.mask
    loads = np.full((D, L), np.nan)
    qs = np.full((D, L), np.nan)
    to_left = np.zeros((D, L))
    to_right = np.zeros((D, L))
    wall_load = 0.0
    incoming = np.zeros(L)
    for d in range(D):
        w = np.where(mask[d], 1.0 + incoming, 0.0)
        qd = draw_q(q, rng, L)
        left_child, right_child = lat.children(d)
        if wall == "smooth":
            qd = np.where(left_child == WALL_LEFT, 0.0, qd)  # all to the lower-right grain
            qd = np.where(right_child == WALL_RIGHT, 1.0, qd)
        qd = np.where(mask[d], qd, np.nan)
        to_left[d] = np.where(mask[d], qd * w, 0.0)
        to_right[d] = np.where(mask[d], (1.0 - qd) * w, 0.0)
        wall_load += to_left[d][left_child == WALL_LEFT].sum()
        wall_load += to_right[d][right_child == WALL_RIGHT].sum()
        loads[d] = np.where(mask[d], w, np.nan)
        qs[d] = qd
        if d + 1 < D:
            upper_left, upper_right = lat.parents(d + 1)
            incoming = (np.where(upper_left >= 0, to_right[d][upper_left], 0.0)
                        + np.where(upper_right >= 0, to_left[d][upper_right], 0.0))
    return QModelResult(lat, loads, qs, to_left, to_right, float(wall_load))
