"""The walls as Taichi fields and ``ti.func``s for the force passes (the planes themselves:
:mod:`taichi_dem.walls`)."""

import numpy as np
import taichi as ti

from ..geometry import perp, plane_contact
from . import N_WALLS, box_planes


@ti.data_oriented
class Walls:
    """The box's walls. Compiled in: their count and their outward unit ``normals`` (a
    tuple; constants, so the contact arithmetic with them folds exactly as written out by
    hand), and ``moving`` (whether the walls' velocities are read). Fields of shape
    (N_WALLS,): ``origin`` (2, pos_real) m, a point of each plane; ``velocity`` (2, real)
    m/s; ``gap_lo``, ``gap_hi`` (pos_real) m, the gap along the tangent (closed when
    gap_hi <= gap_lo); ``any_gap`` (0-d), whether any gap is open."""

    def __init__(self, box: tuple[float, float], real, pos_real, moving: bool = False):
        self.n = N_WALLS
        origins, normals = box_planes(float(box[0]))
        self.normals = tuple(tuple(float(c) for c in v) for v in normals)
        self.moving = bool(moving)
        self.pos_real = pos_real
        self.origin = ti.Vector.field(2, pos_real, shape=N_WALLS)
        self.velocity = ti.Vector.field(2, real, shape=N_WALLS)
        self.gap_lo = ti.field(pos_real, shape=N_WALLS)
        self.gap_hi = ti.field(pos_real, shape=N_WALLS)
        self.any_gap = ti.field(ti.i32, shape=())  # 1 while some wall has an open gap
        self.origin.from_numpy(origins.astype(_np(pos_real)))

    def set_gap(self, wall: int, lo: float, hi: float) -> None:
        """Open [lo, hi] (m, along the wall's tangent) in ``wall``; hi <= lo closes it."""
        if hi <= lo:
            lo = hi = 0.0
        self.gap_lo[wall] = lo
        self.gap_hi[wall] = hi
        self.any_gap[None] = int(any(self.gap_hi[w] > self.gap_lo[w] for w in range(self.n)))

    def gap(self, wall: int) -> tuple[float, float]:
        return float(self.gap_lo[wall]), float(self.gap_hi[wall])

    @ti.func
    def normal(self, w: ti.template()):
        return ti.Vector(ti.static(self.normals[w]), dt=self.pos_real)

    @ti.func
    def wall_velocity(self, w: ti.template(), real: ti.template()):
        v = ti.Vector.zero(real, 2)
        if ti.static(self.moving):
            v = self.velocity[w]
        return v

    @ti.func
    def _in_gap(self, w: ti.template(), x):
        inside = False
        if self.gap_lo[w] < self.gap_hi[w]:  # only an open gap costs the projection
            t = (x - self.origin[w]).dot(perp(self.normal(w)))
            inside = self.gap_lo[w] < t < self.gap_hi[w]
        return inside

    @ti.func
    def contact(self, w: ti.template(), x, r):
        """(n, delta) of a disk at ``x`` of radius ``r`` with wall w: the outward normal and
        the overlap r - h, h the centre's distance to the plane; delta < 0 means apart (and
        over the gap, -1: no wall there)."""
        n, delta = plane_contact(x, r, self.origin[w], self.normal(w))
        if delta > 0:  # the gap is looked at only where the wall would touch
            if self._in_gap(w, x):
                delta = -1.0
        return n, delta

    @ti.func
    def escaped(self, x):
        """True once the centre ``x`` is past a wall through its gap (it left the box)."""
        out = False
        if self.any_gap[None]:  # one load per disk while every wall is closed
            for w in ti.static(range(N_WALLS)):
                if (self.origin[w] - x).dot(self.normal(w)) < 0:
                    if self._in_gap(w, x):
                        out = True
        return out


def _np(dtype):
    return np.float64 if dtype == ti.f64 else np.float32
