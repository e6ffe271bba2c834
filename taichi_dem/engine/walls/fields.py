"""The walls as Taichi fields and ``ti.func``s for the force passes (the planes themselves:
:mod:`taichi_dem.core.walls`)."""

import numpy as np
import taichi as ti

from ...core.errors import ConfigError
from ...core.walls import (
    MAX_WALLS,
    N_WALLS,
    N_WALLS_3D,
    WALL_BACK,
    WALL_FRONT,
    WALL_LEFT,
    WALL_RIGHT,
    WALL_TOP,
    planes_of_box,
)
from ..physics.geometry import perp, plane_contact


@ti.data_oriented
class Walls:
    """The box's walls. Compiled in: ``dim`` (2, or 3: a box (width, depth, height) of six planes,
    the lid's present only with a lid, front and back after it), their count and their
    outward unit ``normals`` (a tuple; constants, so the contact arithmetic with them folds
    exactly as written out by hand), and ``moving`` (whether the walls' velocities are
    read). Fields of shape (n,): ``origin`` (dim, pos_real) m, a point of each plane;
    ``velocity`` (dim, real) m/s; ``gap_lo``, ``gap_hi`` (pos_real) m, the gap along the
    tangent (closed when gap_hi <= gap_lo; 2D only). ``present``: which walls exist
    (compiled in; a periodic scene has no side walls, and their fields are then never
    read). ``any_open``: whether any gap is open (host side; the kernels get it in their
    parameter struct, so a closed box costs one register test per disk). With ``integral``
    (a servo wall with an integral term), ``servo_integral`` (N_WALLS, f64): each servo
    wall's integrated force error, N s (a field, so that checkpoints carry it: a resumed PI
    servo goes on as it was)."""

    def __init__(self, box: tuple[float, ...], real, pos_real, moving: bool = False,
                 periodic_x: bool = False, top: float | None = None, edges: bool = False,
                 integral: bool = False, periodic_y: bool = False):
        self.dim = len(box)  # compiled in: 2, or 3 (box = width, depth, height)
        if self.dim == 3:
            self.n = N_WALLS_3D
        else:
            self.n = N_WALLS if top is None else MAX_WALLS
        self.top = top  # the lid's initial height, m (None: open-topped)
        # Compiled in: which walls exist (a periodic scene has no side walls; a 3D box has
        # the lid's row without a lid).
        gone = set()
        if periodic_x:
            gone |= {WALL_LEFT, WALL_RIGHT}
        if periodic_y:
            gone |= {WALL_FRONT, WALL_BACK}
        if self.dim == 3 and top is None:
            gone.add(WALL_TOP)
        self.present = tuple(w not in gone for w in range(self.n))
        origins, normals = planes_of_box(box, top)
        self.normals = tuple(tuple(float(c) for c in v) for v in normals)
        self.moving = bool(moving)
        # Compiled in: whether a gap's edges are corners (edge_contact). Only where a gap can
        # open: the check per wall and disk cost 9 % of the paper scene's serial step.
        self.edges = bool(edges)
        self.pos_real = pos_real
        self.origin = ti.Vector.field(self.dim, pos_real, shape=self.n)
        self.velocity = ti.Vector.field(self.dim, real, shape=self.n)
        self.gap_lo = ti.field(pos_real, shape=self.n)
        self.gap_hi = ti.field(pos_real, shape=self.n)
        self.any_open = False  # some gap is open: kernels get it as params.any_gap
        self._origins = origins
        self.integral = bool(integral)
        if self.integral:
            self.servo_integral = ti.field(ti.f64, shape=self.n)

    def home_planes(self) -> tuple[np.ndarray, np.ndarray]:
        """(origins, normals), NumPy, of the box's own planes (where the walls start)."""
        return self._origins.copy(), np.array(self.normals)

    def home_origins(self) -> np.ndarray:
        """The box's own planes' points, as the ``origin`` field holds them (its dtype)."""
        return self._origins.astype(_np(self.pos_real))

    def set_gap(self, wall: int, lo: float, hi: float) -> None:
        """Open [lo, hi] (m, along the wall's tangent) in ``wall``; hi <= lo closes it. An open
        gap needs the edges compiled in (``edges``): without them a disk leaving the gap
        sideways would meet the plane's whole overlap at once."""
        if hi > lo and self.dim == 3:
            raise ConfigError("an orifice in a 3D box: not available yet (a gap is an "
                              "interval along a 2D wall's tangent line)")
        if hi > lo and not self.edges:
            raise ConfigError("an orifice opened in walls built without orifice edges: build "
                              "the Simulation with orifice_edges=True (a scene whose [[stages]] "
                              "open an orifice gets them)")
        if hi <= lo:
            lo = hi = 0.0
        self.gap_lo[wall] = lo
        self.gap_hi[wall] = hi
        self.refresh()

    def refresh(self, gap_lo=None, gap_hi=None) -> None:
        """Recompute ``any_open`` from the gap fields, or from the arrays just loaded into
        them (no read back)."""
        lo = self.gap_lo.to_numpy() if gap_lo is None else np.asarray(gap_lo)
        hi = self.gap_hi.to_numpy() if gap_hi is None else np.asarray(gap_hi)
        self.any_open = bool(np.any(hi[:self.n] > lo[:self.n]))

    def gap(self, wall: int) -> tuple[float, float]:
        return float(self.gap_lo[wall]), float(self.gap_hi[wall])

    @ti.func
    def normal(self, w: ti.template()):
        return ti.Vector(ti.static(self.normals[w]), dt=self.pos_real)

    @ti.func
    def wall_velocity(self, w: ti.template(), real: ti.template()):
        v = ti.Vector.zero(real, self.dim)
        if ti.static(self.moving):
            v = self.velocity[w]
        return v

    @ti.func
    def move(self, dt):
        """Advance every wall by its velocity over one step (``moving`` only; one thread, at
        the end of a step, where no disk reads the walls)."""
        for w in ti.static(range(self.n)):
            if ti.static(self.present[w]):
                self.origin[w] = self.origin[w] + ti.cast(self.velocity[w] * dt, self.pos_real)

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
        if ti.static(self.dim == 2):  # 3D walls have no gaps
            if delta > 0:  # the gap is looked at only where the wall would touch
                if self._in_gap(w, x):
                    delta = -1.0
        return n, delta

    @ti.func
    def edge_contact(self, w: ti.template(), x, r):
        """(n, delta) of a disk with the nearer edge of w's gap, a corner of zero radius, if
        its centre is over the gap (where :meth:`contact` finds no wall) and within r of the
        corner: n towards the corner, delta = r - the distance to it; else delta = -1. Where
        the centre crosses the edge the corner's overlap equals the plane's, so a disk
        leaving the gap sideways meets no jump in force (without the corners it met the
        plane's whole overlap at once: a disk in the orifice below y = r, pushed out
        sideways, came out 0.32 R deep in the floor). docs/MODEL.md, 3.5. A separate call,
        not a branch of :meth:`contact`: there the normal stays a constant (it folds)."""
        n = self.normal(w)
        delta = ti.cast(-1.0, self.pos_real)
        _, h = plane_contact(x, r, self.origin[w], n)
        if h > 0 and self._in_gap(w, x):
            tangent = perp(n)
            t = (x - self.origin[w]).dot(tangent)
            edge = self.gap_lo[w]
            if self.gap_hi[w] - t < t - self.gap_lo[w]:
                edge = self.gap_hi[w]
            d = self.origin[w] + edge * tangent - x
            dist = ti.sqrt(d.dot(d))
            if 0 < dist < r:
                n = d * (1.0 / dist)
                delta = r - dist
        return n, delta

    @ti.func
    def escaped(self, x, any_open):
        """True once the centre ``x`` is past a wall through its gap (it left the box);
        ``any_open``: whether any gap is open at all (a kernel argument: measured, a 0-d field
        read here cost 3 % of the serial step)."""
        out = False
        if ti.static(self.dim == 2):  # (3D walls have no gaps)
            if any_open:
                for w in ti.static(range(self.n)):
                    if ti.static(self.present[w]):
                        if (self.origin[w] - x).dot(self.normal(w)) < 0:
                            if self._in_gap(w, x):
                                out = True
        return out


def _np(dtype):
    return np.float64 if dtype == ti.f64 else np.float32
