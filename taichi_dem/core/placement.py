"""Random sequential placement of disks in a rectangle (docs/MODEL.md, section 1.2).

NumPy only. The disks are placed one at a time, largest first, each at the first of a few
batches of uniformly random candidate centres that overlaps no disk placed before it and no
wall; a disk that finds no room after ``MAX_TRIES`` candidates stops the placement with an
error that names the packing fraction asked for (random sequential placement of equal disks
jams near 0.547: Hinrichsen, Feder & Jossang, J. Stat. Phys. 44, 793, 1986).
"""

from __future__ import annotations

import math
import time

import numpy as np

from .errors import ConfigError

FIRST_BATCH, BATCH = 4, 64  # candidate centres tested at once: first, then each later time
MAX_TRIES = 4096  # candidates per disk before the placement gives up
PROGRESS_S = 5.0  # seconds between progress messages of a long placement
RSA_JAMMING = 0.547  # random sequential placement of equal disks jams here
HEXAGONAL = math.pi / (2.0 * math.sqrt(3.0))  # the densest packing of equal disks, 0.9069


def random_sequential(diameters: np.ndarray, width: float, height: float,
                      rng: np.random.Generator, max_tries: int = MAX_TRIES,
                      progress=None) -> np.ndarray:
    """Centres (N, 2) of non-overlapping disks of ``diameters`` (N,) in [0, width] x
    [0, height] m, touching neither each other nor the walls (contact allowed), drawn from
    ``rng``. Raises ConfigError when a disk finds no room in ``max_tries`` candidates.
    ``progress(message)``, if given, hears how far the placement is every PROGRESS_S seconds
    (a million disks take tens of seconds: disks are placed one at a time)."""
    d = np.asarray(diameters, dtype=np.float64)
    r = 0.5 * d
    n = len(d)
    fraction = float(np.sum(np.pi * r * r)) / (width * height)
    where = (f"packing.placement = 'random': {n} disks of diameters {d.min():.4g} to "
             f"{d.max():.4g} m in the {width:.4g} x {height:.4g} m region (n_columns x "
             f"n_rows pitches)")
    fix = ("raise packing.pitch_factor (or box_width), or lower n_columns * n_rows; "
           "placement = 'lattice' fits any pitch_factor >= 1")
    if d.max() > min(width, height):
        raise ConfigError(f"{where}: the largest disk does not fit the region; {fix}")
    if fraction > HEXAGONAL:
        raise ConfigError(f"{where}: the packing fraction asked for is {fraction:.3f}, more "
                          f"than any packing of disks reaches ({HEXAGONAL:.4f}); {fix}")
    grid = _CellGrid(width, height, float(d.max()), float(d.min()))
    pos = np.zeros((n, 2))
    start = last = time.monotonic()
    for placed, i in enumerate(np.argsort(-d, kind="stable")):
        if progress is not None and placed % 1024 == 0 and time.monotonic() - last > PROGRESS_S:
            last = time.monotonic()
            progress(f"placing disks at random: {placed} of {n} ({placed / n:.0%}) in "
                     f"{last - start:.0f} s")
        spot = _find_spot(r[i], r, pos, grid, width, height, rng, max_tries)
        if spot is None:
            raise ConfigError(
                f"{where}: disk {placed + 1} of {n} (diameter {d[i]:.4g} m) found no room "
                f"in {max_tries} random tries; the packing fraction asked for is "
                f"{fraction:.3f} (random sequential placement of equal disks jams near "
                f"{RSA_JAMMING}); {fix}")
        pos[i] = spot
        grid.add(i, spot)
    return pos


class _CellGrid:
    """Square cells of one largest diameter (two disks that overlap sit in neighbouring
    cells), each listing the disks whose centre it holds, in a padded (nx + 2, ny + 2, cap)
    array: -1 marks an empty place; ``cap`` is the most centres a cell can hold."""

    def __init__(self, width: float, height: float, d_max: float, d_min: float):
        self.cell = d_max
        nx, ny = (max(1, math.ceil(s / d_max)) for s in (width, height))
        # cores of diameter d_min with centres in a cell lie in a square of side cell + d_min
        cap = int((d_max / d_min + 1.0) ** 2 * 4.0 / math.pi) + 1
        self.members = np.full((nx + 2, ny + 2, cap), -1, dtype=np.int64)
        self.count = np.zeros((nx + 2, ny + 2), dtype=np.int64)

    def index(self, xy: np.ndarray) -> np.ndarray:
        return np.floor(xy / self.cell).astype(np.int64) + 1

    def add(self, i: int, xy: np.ndarray) -> None:
        cx, cy = self.index(xy)
        self.members[cx, cy, self.count[cx, cy]] = i
        self.count[cx, cy] += 1

    def near(self, xy: np.ndarray) -> np.ndarray:
        """(K, 9 cap) ids of the disks in the 3 x 3 cells around each of K points (-1: none)."""
        c = self.index(xy)
        blocks = [self.members[c[:, 0] + dx, c[:, 1] + dy] for dx in (-1, 0, 1)
                  for dy in (-1, 0, 1)]
        return np.concatenate(blocks, axis=1)


def _find_spot(r_i, r, pos, grid, width, height, rng, max_tries):
    """The first free candidate centre for a disk of radius r_i, or None. The first batch is
    small (a loose packing takes its first candidate: most of the cost is the gather)."""
    tried, batch = 0, FIRST_BATCH
    while tried < max_tries:
        k = min(batch, max_tries - tried)
        xy = np.stack([rng.uniform(r_i, width - r_i, k),
                       rng.uniform(r_i, height - r_i, k)], axis=1)
        ids = grid.near(xy)
        dx = pos[ids] - xy[:, None, :]
        reach = r[ids] + r_i
        free = np.all((ids < 0) | (dx[..., 0] ** 2 + dx[..., 1] ** 2 >= reach * reach), axis=1)
        if free.any():
            return xy[int(np.argmax(free))]
        tried, batch = tried + k, BATCH
    return None
