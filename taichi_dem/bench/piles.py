"""Benchmark piles: settled heaps of the paper's disks, any size, with no repetition.

The measured fact behind this module (docs/PERFORMANCE.md, "Benchmark piles"): a pile made
of tiled copies of one small pile runs about 1.5x faster than a real one, because the branch
predictor learns the repeat. So large
benchmark piles are built here by a real sequential deposition, geometric rather than
dynamic (a dynamic deposition of 1,000,000 disks would cost hours on two cores):

**drop and roll** (Visscher & Bolsterli, Nature 239, 504, 1972; Jullien & Meakin 1987):
disks of the scene's two sizes, shuffled, are dropped one at a time at a random x; each falls
straight down until it touches a disk (or the floor), then rolls down over that disk until it
touches a second support (disk, floor or wall) with its centre between the two, where it
stops. Every disk is placed by its own random draw, so no neighbourhood repeats; the result is
a disordered, mechanically stable packing with zero overlaps (packing fraction about 0.8, two
supports per disk). :func:`pile_disks` then hands it to the real model (``apps/bench.py``
relaxes it under gravity with the paper's contact law before timing: the contacts load, the
overlaps grow to their static values, a few marginal disks shift), and the timed steps run on
that relaxed state.

Pure NumPy/Python, no Taichi. About 20 us per disk here: 1,000,000 disks in well under a
minute. Results are cached by :func:`cached_pile` (``out/bench/piles``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import SceneConfig
from ..setup.scene import Disks, check_disks, touching_pairs

FLOOR = -1
WALL = -2
_EPS = 1e-12  # m: contacts this close count as touching (round-off of the geometry)
PAPER_N = 3600
PAPER_COLUMNS = 60  # the paper's box is 60 lattice pitches wide


@dataclass(frozen=True)
class PileSpec:
    """A benchmark pile: ``n`` disks of the scene's sizes in a box ``width`` m wide."""

    n: int
    width: float  # m
    seed: int = 1

    @property
    def tag(self) -> str:
        return f"n{self.n}_w{self.width:.4f}_s{self.seed}"


def pile_spec(cfg: SceneConfig, n: int, seed: int = 1) -> PileSpec:
    """The box for ``n`` disks: the paper's pile (3600 disks, 60 pitches wide, about 0.8 m
    high) made (n / 3600)^(2/3) times wider, hence about (n / 3600)^(1/3) times taller: wider
    and taller, and still shallow enough that a compression wave crosses it in a few thousand
    steps (1,000,000 disks: 50.6 m wide, 5.2 m high)."""
    pitch = cfg.packing.pitch
    width = PAPER_COLUMNS * pitch * (n / PAPER_N) ** (2.0 / 3.0)
    return PileSpec(int(n), float(width), int(seed))


def drop_and_roll(radius: np.ndarray, width: float, rng: np.random.Generator) -> np.ndarray:
    """Positions (N, 2) of disks of ``radius`` (N,) deposited one by one, in that order, in a
    box [0, width] x [0, inf) with walls at x = 0 and x = width and the floor at y = 0."""
    radius = np.asarray(radius, dtype=np.float64)
    n = len(radius)
    r_max = float(radius.max())
    cell = 2.0 * r_max
    nx = max(1, int(math.floor(width / cell)))
    cell = width / nx  # cells tile the width exactly; still >= one largest diameter
    xs: list[float] = [0.0] * n
    ys: list[float] = [0.0] * n
    rs = radius.tolist()
    cells: dict[int, list[int]] = {}
    col_top = [0.0] * nx  # highest disk top in each column of cells
    x_draw = rng.uniform(0.0, 1.0, n)
    side_draw = rng.integers(0, 2, n)
    ctx = _Context(xs, ys, rs, cells, col_top, nx, cell, width, r_max)
    for i in range(n):
        r = rs[i]
        x = r + x_draw[i] * (width - 2.0 * r)
        x, y = ctx.settle(x, r, 1 if side_draw[i] else -1)
        xs[i], ys[i] = x, y
        cx = min(nx - 1, max(0, int(x / cell)))
        cy = int(y / cell)
        cells.setdefault(cy * nx + cx, []).append(i)
        if y + r > col_top[cx]:
            col_top[cx] = y + r
    return np.stack([np.asarray(xs), np.asarray(ys)], axis=1)


class _Context:
    """The placed disks and their cell lists; :meth:`settle` finds where a new disk rests."""

    def __init__(self, xs, ys, rs, cells, col_top, nx, cell, width, r_max):
        self.xs, self.ys, self.rs = xs, ys, rs
        self.cells, self.col_top = cells, col_top
        self.nx, self.cell, self.width, self.r_max = nx, cell, width, r_max

    def _near(self, x0, x1, y0, y1):
        """Ids of placed disks whose centres may lie in [x0, x1] x [y0, y1]."""
        c, nx = self.cell, self.nx
        cx0, cx1 = max(0, int(x0 / c)), min(nx - 1, int(x1 / c))
        cy0, cy1 = max(0, int(y0 / c)), int(y1 / c)
        out = []
        cells = self.cells
        for cy in range(cy0, cy1 + 1):
            base = cy * nx
            for cx in range(cx0, cx1 + 1):
                lst = cells.get(base + cx)
                if lst:
                    out.extend(lst)
        return out

    def _fall(self, x, y_from, r, skip):
        """Drop a disk of radius r at x from height y_from: (y, support id or FLOOR).
        Cell rows are scanned from the top down, and the scan stops below the best contact."""
        reach = r + self.r_max
        best_y, best = r, FLOOR
        xs, ys, rs, cells, nx, c = self.xs, self.ys, self.rs, self.cells, self.nx, self.cell
        cx0, cx1 = max(0, int((x - reach) / c)), min(nx - 1, int((x + reach) / c))
        for cy in range(int((y_from + reach) / c), -1, -1):
            if (cy + 1) * c + reach < best_y:
                break
            base = cy * nx
            for cx in range(cx0, cx1 + 1):
                lst = cells.get(base + cx)
                if not lst:
                    continue
                for j in lst:
                    if j == skip:
                        continue
                    dx = xs[j] - x
                    s = r + rs[j]
                    if abs(dx) >= s:
                        continue
                    yc = ys[j] + math.sqrt(s * s - dx * dx)
                    if best_y < yc <= y_from + _EPS:
                        best_y, best = yc, j
        return best_y, best

    def settle(self, x, r, prefer):
        """Rest position of a disk of radius r dropped at x (``prefer``: roll direction when
        it lands dead centre on a disk)."""
        c = self.cell
        cx0 = max(0, int((x - r - self.r_max) / c))
        cx1 = min(self.nx - 1, int((x + r + self.r_max) / c))
        y_from = max(self.col_top[cx0:cx1 + 1]) + r + _EPS
        skip = -10
        for _ in range(10_000):
            y, s = self._fall(x, y_from, r, skip)
            if s == FLOOR:
                return x, y
            direction = 1 if x > self.xs[s] else -1 if x < self.xs[s] else prefer
            rested, x, y, nxt = self._roll(x, y, r, s, direction)
            if rested:
                return x, y
            if nxt is None:  # rolled off the side of s: fall again from there
                y_from, skip = y, s
                continue
            s = nxt  # unstable on two supports: keep rolling on the lower one
            while True:
                direction = 1 if x > self.xs[s] else -1
                rested, x, y, nxt2 = self._roll(x, y, r, s, direction)
                if rested:
                    return x, y
                if nxt2 is None:
                    y_from, skip = y, s
                    break
                s = nxt2
        raise RuntimeError("drop_and_roll: a disk found no rest in 10,000 moves")

    def _roll(self, x, y, r, s, direction):
        """Roll the disk (centre x, y) over support s towards ``direction`` (+1: right).

        Returns (rested, x, y, next): rested with a second support (disk with the centre
        between the supports, floor, or wall); or not rested, with ``next`` the disk it now
        rolls on (an unstable second contact), or None once it left s at s's equator."""
        xs, ys, rs = self.xs, self.ys, self.rs
        sx, sy = xs[s], ys[s]
        R = r + rs[s]
        th0 = math.atan2(y - sy, x - sx)
        # Angles run from th0 down to 0 (rolling right) or up to pi (left); u = how far along.
        th_end = 0.0 if direction > 0 else math.pi

        def progress(th):
            return (th0 - th) if direction > 0 else (th - th0)

        total = progress(th_end)
        if total <= 0.0:  # already at or below the equator of s: it leaves s here
            return False, x, y, None
        best_u, best_kind, best_id = total, None, None
        # Floor: the centre reaches y = r.
        if sy < r:
            sin_t = (r - sy) / R
            th = math.asin(min(1.0, sin_t))
            th = th if direction > 0 else math.pi - th
            u = progress(th)
            if 0.0 < u < best_u:
                best_u, best_kind = u, FLOOR
        # Wall on the side it rolls towards: the centre reaches x = r or x = width - r.
        wx = (self.width - r) if direction > 0 else r
        cos_t = (wx - sx) / R
        if -1.0 < cos_t < 1.0:
            th = math.acos(cos_t)  # in (0, pi): the upper half, where the roll runs
            u = progress(th)
            if 0.0 < u < best_u:
                best_u, best_kind = u, WALL
        # Other disks: intersections of the circle of radius R around s with the circle of
        # radius r + r_k around k.
        reach = R + r + self.r_max
        # Direction the centre moves in at th0 (clockwise when rolling right).
        tx, ty = (math.sin(th0), -math.cos(th0)) if direction > 0 else (-math.sin(th0),
                                                                        math.cos(th0))
        for k in self._near(sx - reach, sx + reach, sy - reach, sy + reach):
            if k == s:
                continue
            dx, dy = xs[k] - sx, ys[k] - sy
            d2 = dx * dx + dy * dy
            Rk = r + rs[k]
            if d2 >= (R + Rk) ** 2 or d2 <= (R - Rk) ** 2:
                continue
            # Touching k already and moving into it: blocked where it stands.
            ex, ey = x - xs[k], y - ys[k]
            if ex * ex + ey * ey <= (Rk + 1e-9) ** 2 and ex * tx + ey * ty < 0.0:
                best_u, best_kind, best_id = 0.0, "disk", k
                break
            d = math.sqrt(d2)
            a = (R * R - Rk * Rk + d2) / (2.0 * d)
            h = math.sqrt(max(0.0, R * R - a * a))
            base = math.atan2(dy, dx)
            half = math.atan2(h, a)
            for th in (base + half, base - half):
                th = math.atan2(math.sin(th), math.cos(th))
                if th < -0.5 * math.pi:  # bring angles of the left half below into (pi, 3pi/2)
                    th += 2.0 * math.pi
                u = progress(th)
                if 1e-12 < u < best_u:
                    best_u, best_kind, best_id = u, "disk", k
            if best_u == 0.0:
                break
        th = th0 - best_u if direction > 0 else th0 + best_u
        x, y = sx + R * math.cos(th), sy + R * math.sin(th)
        if best_kind is None:  # reached the equator of s with nothing in the way
            return False, x, y, None
        if best_kind in (FLOOR, WALL):
            return True, x, y, None
        k = best_id
        if (x - sx) * (x - xs[k]) <= 0.0:  # centre between the two supports: stable
            return True, x, y, None
        # Both supports on one side: it pivots on whichever is lower in its path.
        return False, x, y, k


def deposit(cfg: SceneConfig, spec: PileSpec) -> tuple[np.ndarray, np.ndarray]:
    """Positions (N, 2) and radii (N,) of the deposit, in deposition order: exactly
    round(large_fraction n) large disks, shuffled, dropped one by one (:func:`drop_and_roll`)."""
    p = cfg.packing
    rng = np.random.default_rng(spec.seed)
    n = spec.n
    n_large = int(round(p.large_fraction * n))
    diameters = np.full(n, p.d_small)
    diameters[:n_large] = p.d_large
    rng.shuffle(diameters)
    radius = diameters / 2.0
    return drop_and_roll(radius, spec.width, rng), radius


def row_order(pos: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """The permutation that numbers disks row by row (rows one largest diameter high, left to
    right in each), as the paper's lattice numbers its disks."""
    row = np.floor(pos[:, 1] / (2.0 * radius.max()))
    return np.lexsort((pos[:, 0], row))


def build_pile(cfg: SceneConfig, spec: PileSpec) -> Disks:
    """The deposited pile of ``spec`` (:func:`deposit`), at rest, numbered row by row
    (:func:`row_order`); the box height (the grid's ceiling) is 1.25 times the pile's top plus
    two diameters.

    Why row by row: deposition order is random in x, and taichi_dem keeps disks where they are
    in memory while LAMMPS sorts its atoms spatially; a pile deposited from the paper's lattice
    is still numbered roughly row by row."""
    pos, radius = deposit(cfg, spec)
    order = row_order(pos, radius)
    pos, radius = pos[order], radius[order]
    top = float(np.max(pos[:, 1] + radius))
    height = 1.25 * top + 2.0 * cfg.packing.d_large
    disks = Disks(pos, np.zeros((spec.n, 2)), np.zeros(spec.n), radius, (spec.width, height))
    check_disks(disks, cfg)
    return disks


def in_deposition_order(cfg: SceneConfig, spec: PileSpec, disks: Disks) -> Disks:
    """``disks`` (the pile of ``spec``, numbered row by row, relaxed or not) renumbered in the
    order the disks were deposited (random in x): to measure what memory order costs."""
    inverse = np.argsort(row_order(*deposit(cfg, spec)))
    return Disks(disks.pos[inverse], disks.vel[inverse], disks.omega[inverse],
                 disks.radius[inverse], disks.box)


def save_disks(path: str | Path, disks: Disks, **meta) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, pos=disks.pos, vel=disks.vel, omega=disks.omega, radius=disks.radius,
             box=np.asarray(disks.box, dtype=np.float64),
             **{k: np.asarray(v) for k, v in meta.items()})
    tmp.replace(path)
    return path


def load_disks(path: str | Path) -> tuple[Disks, dict]:
    with np.load(path, allow_pickle=False) as f:
        disks = Disks(f["pos"].copy(), f["vel"].copy(), f["omega"].copy(), f["radius"].copy(),
                      tuple(float(v) for v in f["box"]))
        meta = {k: f[k].item() if f[k].ndim == 0 else f[k] for k in f.files
                if k not in ("pos", "vel", "omega", "radius", "box")}
    return disks, meta


def cached_pile(cfg: SceneConfig, spec: PileSpec, folder: str | Path) -> tuple[Disks, Path]:
    """The deposited (unrelaxed) pile, built once and cached in ``folder``."""
    path = Path(folder) / f"deposited_{spec.tag}.npz"
    if path.exists():
        return load_disks(path)[0], path
    disks = build_pile(cfg, spec)
    save_disks(path, disks, n=spec.n, width=spec.width, seed=spec.seed)
    return disks, path


def pile_stats(pos: np.ndarray, radius: np.ndarray, box_width: float) -> dict:
    """Height, packing fraction and geometric contacts (centre distance < R_i + R_j) of a
    pile, by the same NumPy ruler for both codes."""
    from ..analysis import packing_fraction, surface_height

    _, h = surface_height(pos, radius, box_width)
    ii, jj, overlap = touching_pairs(pos, radius)
    walls = int(np.sum(pos[:, 1] < radius) + np.sum(pos[:, 0] < radius)
                + np.sum(pos[:, 0] > box_width - radius))
    return {
        "height_m": float(np.median(h)),
        "top_m": float(np.max(pos[:, 1] + radius)),
        "packing_fraction": packing_fraction(pos, radius, box_width),
        "n_contacts": int(len(ii)),
        "n_wall_contacts": walls,
        "coordination": float(2.0 * len(ii) / len(radius)),
        "max_overlap_m": float(overlap.max()) if len(overlap) else 0.0,
    }
