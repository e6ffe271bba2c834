"""Random sequential placement of disks in a rectangle, or of spheres in a box (docs/MODEL.md,
sections 1.2 and 9).

NumPy only. The disks are placed one at a time, largest first, each at the first of a few
batches of uniformly random candidate centres that overlaps no disk placed before it and no
wall; a disk that finds no room after ``MAX_TRIES`` candidates stops the placement with an
error that names the packing fraction asked for (random sequential placement of equal disks
jams near 0.547: Hinrichsen, Feder & Jossang, J. Stat. Phys. 44, 793, 1986; of equal spheres
near 0.384: Talbot, Schaaf & Tarjus, Mol. Phys. 72, 1397, 1991).
"""

from __future__ import annotations

import itertools
import math
import time

import numpy as np

from .errors import ConfigError

FIRST_BATCH, BATCH = 4, 64  # candidate centres tested at once: first, then each later time
MAX_TRIES = 4096  # candidates per disk before the placement gives up
PROGRESS_S = 5.0  # seconds between progress messages of a long placement
RSA_JAMMING = 0.547  # random sequential placement of equal disks jams here
RSA_JAMMING_3D = 0.384  # ... and of equal spheres
HEXAGONAL = math.pi / (2.0 * math.sqrt(3.0))  # the densest packing of equal disks, 0.9069
FCC = math.pi / (3.0 * math.sqrt(2.0))  # the densest packing of equal spheres, 0.7405


def random_sequential(diameters: np.ndarray, width: float, height: float,
                      rng: np.random.Generator, max_tries: int = MAX_TRIES,
                      progress=None, depth: float | None = None) -> np.ndarray:
    """Centres (N, 2) of non-overlapping disks of ``diameters`` (N,) in [0, width] x
    [0, height] m, touching neither each other nor the walls (contact allowed), drawn from
    ``rng``; with ``depth`` (m), centres (N, 3) of spheres in [0, width] x [0, depth] x [0,
    height] (z up). Raises ConfigError when a disk finds no room in ``max_tries`` candidates.
    ``progress(message)``, if given, hears how far the placement is every PROGRESS_S seconds
    (a million disks take tens of seconds: disks are placed one at a time)."""
    d = np.asarray(diameters, dtype=np.float64)
    r = 0.5 * d
    n = len(d)
    sides = (width, height) if depth is None else (width, depth, height)
    spheres = depth is not None
    room = float(np.prod(sides))
    filled = float(np.sum(4.0 / 3.0 * np.pi * r**3) if spheres else np.sum(np.pi * r * r))
    fraction = filled / room
    what, densest, jams = (("spheres", FCC, RSA_JAMMING_3D) if spheres else
                           ("disks", HEXAGONAL, RSA_JAMMING))
    where = (f"packing.placement = 'random': {n} {what} of diameters {d.min():.4g} to "
             f"{d.max():.4g} m in the {' x '.join(f'{s:.4g}' for s in sides)} m region "
             f"(the lattice's pitches)")
    fix = (f"raise packing.pitch_factor (or box_width), or lower the number of {what}; "
           "placement = 'lattice' fits any pitch_factor >= 1")
    if d.max() > min(sides):
        raise ConfigError(f"{where}: the largest {what[:-1]} does not fit the region; {fix}")
    if fraction > densest:
        raise ConfigError(f"{where}: the packing fraction asked for is {fraction:.3f}, more "
                          f"than any packing of {what} reaches ({densest:.4f}); {fix}")
    grid = _CellGrid(sides, float(d.max()), float(d.min()))
    pos = np.zeros((n, len(sides)))
    start = last = time.monotonic()
    for placed, i in enumerate(np.argsort(-d, kind="stable")):
        if progress is not None and placed % 1024 == 0 and time.monotonic() - last > PROGRESS_S:
            last = time.monotonic()
            progress(f"placing {what} at random: {placed} of {n} ({placed / n:.0%}) in "
                     f"{last - start:.0f} s")
        spot = _find_spot(r[i], r, pos, grid, sides, rng, max_tries)
        if spot is None:
            raise ConfigError(
                f"{where}: {what[:-1]} {placed + 1} of {n} (diameter {d[i]:.4g} m) found no "
                f"room in {max_tries} random tries; the packing fraction asked for is "
                f"{fraction:.3f} (random sequential placement of equal {what} jams near "
                f"{jams}); {fix}")
        pos[i] = spot
        grid.add(i, spot)
    return pos


class _CellGrid:
    """Square (cubic) cells of one largest diameter (two disks that overlap sit in
    neighbouring cells), each listing the disks whose centre it holds, in a padded (nx + 2,
    ny + 2[, nz + 2], cap) array: -1 marks an empty place; ``cap`` is the most centres a cell
    can hold."""

    def __init__(self, sides: tuple[float, ...], d_max: float, d_min: float):
        self.cell = d_max
        dim = len(sides)
        counts = tuple(max(1, math.ceil(s / d_max)) + 2 for s in sides)
        # cores of diameter d_min with centres in a cell lie in a cube of side cell + d_min
        ball = math.pi / 4.0 if dim == 2 else math.pi / 6.0  # a disk's (sphere's) share
        cap = int((d_max / d_min + 1.0) ** dim / ball) + 1
        self.members = np.full(counts + (cap,), -1, dtype=np.int64)
        self.count = np.zeros(counts, dtype=np.int64)
        self.offsets = list(itertools.product((-1, 0, 1), repeat=dim))

    def index(self, xy: np.ndarray) -> np.ndarray:
        return np.floor(xy / self.cell).astype(np.int64) + 1

    def add(self, i: int, xy: np.ndarray) -> None:
        c = tuple(self.index(xy))
        self.members[c + (self.count[c],)] = i
        self.count[c] += 1

    def near(self, xy: np.ndarray) -> np.ndarray:
        """(K, 3^dim cap) ids of the disks in the cells around each of K points (-1: none)."""
        c = self.index(xy)
        blocks = [self.members[tuple(c[:, a] + o[a] for a in range(len(o)))]
                  for o in self.offsets]
        return np.concatenate(blocks, axis=1)


def _find_spot(r_i, r, pos, grid, sides, rng, max_tries):
    """The first free candidate centre for a disk of radius r_i, or None. The first batch is
    small (a loose packing takes its first candidate: most of the cost is the gather)."""
    tried, batch = 0, FIRST_BATCH
    while tried < max_tries:
        k = min(batch, max_tries - tried)
        xy = np.stack([rng.uniform(r_i, s - r_i, k) for s in sides], axis=1)
        ids = grid.near(xy)
        dx = pos[ids] - xy[:, None, :]
        reach = r[ids] + r_i
        free = np.all((ids < 0) | (np.sum(dx * dx, axis=-1) >= reach * reach), axis=1)
        if free.any():
            return xy[int(np.argmax(free))]
        tried, batch = tried + k, BATCH
    return None
