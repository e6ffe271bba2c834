"""Stress of a state: per-disk Love-Weber stress and the coarse-grained stress field.

NumPy in, NumPy out (docs/ANALYSIS.md, sections 1-3). Conventions used throughout:

* stresses are 2D: force per length, N/m (a state has no thickness);
* **compression is positive**: sigma_ab = -(1/A) sum_c b_a f_b, with b the branch vector from
  a disk's centre to its contact point and f the contact force on that disk, so a pile
  under its weight has sigma_yy > 0 growing with depth;
* a contact's branch runs from disk i to disk j (centre to centre, l = x_j - x_i, with f the
  force on i from j; the minimum image across the seam of a periodic state,
  :mod:`taichi_dem.analysis.periodic`) or from a disk's centre to its wall contact point
  (the centre's foot on the wall plane, :func:`taichi_dem.core.walls.wall_points`; f the wall's
  force on the disk).

Coarse graining (Goldhirsch's line-integral form) smears each contact's l (x) f along its
branch with a normalised Gaussian kernel phi of width w (standard deviation):
sigma(r) = -sum_c l (x) f int_0^1 phi(r - x_i - s l) ds (+ the kinetic part). The branch
integral is done by Gauss-Legendre quadrature and the Gaussian is separable, so the field on a
grid is a matrix product. Its integral over the plane is the Love-Weber sum (every quadrature
weight sums to one), and its divergence is sum_i phi(r - x_i) (contact force on i) plus wall
terms at the walls: in the bulk of a pile at rest, div sigma = rho g (with compression
positive: d sigma_xy/dx + d sigma_yy/dy = rho g_y).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from taichi_dem.analysis.forces import state_array, wall_contact_points
from taichi_dem.analysis.periodic import minimum_image, pair_separation, period_x
from taichi_dem.analysis.structure import _area_below, packing_fraction, surface_height

AREAS = ("cell", "disk")
# Gauss-Legendre nodes per branch: at least this many, and at least 4 per kernel width.
_MIN_NODES = 8
_NODES_PER_WIDTH = 4.0
_BLOCK_NODES = 20_000  # quadrature nodes per matrix product (memory ~ nodes x grid side)


@dataclass(frozen=True)
class Branches:
    """Every contact as a branch: start (K, 2), vector l (K, 2), force f on the start's disk
    (K, 2), the start's disk (K,), and the contact point (K, 2), m and N. Disk-disk contacts
    first (contact point on the line of centres, R_i - overlap/2 from i), then wall contacts."""

    start: np.ndarray
    vector: np.ndarray
    force: np.ndarray
    disk: np.ndarray
    point: np.ndarray
    n_pairs: int


def branches(state, include_walls: bool = True) -> Branches:
    """The branches of a state's contacts (see :class:`Branches`)."""
    pos = np.asarray(state["pos"], dtype=float).reshape(-1, 2)
    radius = np.asarray(state["radius"], dtype=float)
    ci = state_array(state, "contact_i").astype(np.int64)
    cj = state_array(state, "contact_j").astype(np.int64)
    f = state_array(state, "contact_force").reshape(-1, 2).astype(float)
    l = pair_separation(state, ci, cj)
    dist = np.linalg.norm(l, axis=1)
    n = l / np.maximum(dist, 1e-300)[:, None]
    overlap = radius[ci] + radius[cj] - dist
    point = pos[ci] + (radius[ci] - 0.5 * overlap)[:, None] * n
    parts = [(pos[ci], l, f, ci, point)]
    if include_walls:
        wi = state_array(state, "wall_contact_i").astype(np.int64)
        wp = wall_contact_points(state)
        fw = state_array(state, "wall_force").reshape(-1, 2).astype(float)
        parts.append((pos[wi], wp - pos[wi], fw, wi, wp))
    start, vector, force, disk, point = (np.concatenate(a) for a in zip(*parts, strict=True))
    return Branches(start, vector, force, disk, point, int(ci.size))


def love_weber_total(state, include_walls: bool = True) -> np.ndarray:
    """-sum_c l (x) f over all contacts, (2, 2), N m: the stress integrated over the pile."""
    b = branches(state, include_walls)
    return -np.einsum("ka,kb->ab", b.vector, b.force)


def disk_areas(state, area: str = "cell", phi: float | None = None) -> np.ndarray:
    """Area each disk's stress is averaged over, (N,), m^2.

    ``"disk"``: its own pi R^2. ``"cell"`` (default): pi R^2 / phi, phi the bulk packing
    fraction (:func:`~taichi_dem.analysis.structure.packing_fraction`, or given): the disk's
    mean share of the plane, so that per-disk stresses average to the continuum stress
    (the Voronoi cell's area on average, without its fluctuations)."""
    if area not in AREAS:
        raise ValueError(f"area = {area!r}: choose one of {', '.join(AREAS)}")
    radius = np.asarray(state["radius"], dtype=float)
    a = np.pi * radius**2
    if area == "disk":
        return a
    if phi is None:
        phi = packing_fraction(state["pos"], radius, float(np.asarray(state["box"])[0]))
    if not (isinstance(phi, float) and 0.0 < phi <= 1.0):
        raise ValueError(f"packing fraction phi = {phi!r} must lie in (0, 1] (a pile too "
                         f"shallow to measure it gives NaN: pass phi, or area='disk')")
    return a / phi


def love_weber(state, area: str = "cell", phi: float | None = None,
               include_walls: bool = True) -> np.ndarray:
    """Per-disk Love-Weber stress sigma_i = -(1/A_i) sum_c b (x) f, (N, 2, 2), N/m.

    b runs from the disk's centre to each contact point (on the line of centres, or on the
    wall plane), f is the contact force on the disk; compression positive. A_i by
    :func:`disk_areas`. sum_i A_i sigma_i equals :func:`love_weber_total` to round-off."""
    pos = np.asarray(state["pos"], dtype=float).reshape(-1, 2)
    b = branches(state, include_walls)
    cj = state_array(state, "contact_j").astype(np.int64)
    m = b.n_pairs
    # Disk j of a pair sees the branch x_c - x_j (to its image beside i across a periodic
    # seam) and the force -f.
    disk = np.concatenate([b.disk, cj])
    arm = np.concatenate([b.point - pos[b.disk],
                          minimum_image(b.point[:m] - pos[cj], period_x(state))])
    force = np.concatenate([b.force, -b.force[:m]])
    moment = np.zeros((len(pos), 2, 2))
    np.add.at(moment, disk, np.einsum("ka,kb->kab", arm, force))
    return -moment / disk_areas(state, area, phi)[:, None, None]


def _nodes(b: Branches, width: float):
    """Quadrature points (Q, 2) and weights (Q,) along the branches, with their owner (Q,)."""
    longest = float(np.linalg.norm(b.vector, axis=1).max()) if len(b.vector) else 0.0
    n = max(_MIN_NODES, int(math.ceil(_NODES_PER_WIDTH * longest / width)))
    s, wq = np.polynomial.legendre.leggauss(n)
    s, wq = 0.5 * (s + 1.0), 0.5 * wq
    points = b.start[:, None, :] + s[None, :, None] * b.vector[:, None, :]
    owner = np.repeat(np.arange(len(b.vector)), n)
    return points.reshape(-1, 2), np.tile(wq, len(b.vector)), owner


def _gauss(x: np.ndarray, centres: np.ndarray, width: float, derivative: bool = False,
           period: float = 0.0):
    """(Q, len(x)) values of the 1D normal density of sd ``width`` about each centre, and
    with ``derivative`` also its derivative in x. ``period`` > 0: the kernel wraps, summed
    over the centre and its images one period either side (centres in [0, period), x within
    the box: every missed image lies a period away, far in the tail for width << period)."""
    g = np.zeros((len(centres), len(x)))
    dg = np.zeros_like(g) if derivative else None
    for shift in ((-period, 0.0, period) if period > 0 else (0.0,)):
        u = (x[None, :] - centres[:, None] - shift) / width
        gk = np.exp(-0.5 * u * u) / (math.sqrt(2.0 * math.pi) * width)
        g += gk
        if derivative:
            dg += -u / width * gk
    return (g, dg) if derivative else g


@dataclass(frozen=True)
class StressField:
    """A coarse-grained field on a grid: cell centres x (nx,), y (ny,), m; sigma (ny, nx, 2,
    2), N/m, compression positive (contact part plus ``kinetic``); kinetic (ny, nx, 2, 2);
    density rho (ny, nx), kg/m^2; div (ny, nx, 2), the divergence d_a sigma_ab of the contact
    part, N/m^2, exact for the quadrature (no finite differences); width: kernel sd, m."""

    x: np.ndarray
    y: np.ndarray
    sigma: np.ndarray
    kinetic: np.ndarray
    rho: np.ndarray
    div: np.ndarray
    width: float

    @property
    def cell_area(self) -> float:
        return float((self.x[1] - self.x[0]) * (self.y[1] - self.y[0]))


def mean_diameter(state) -> float:
    return float(2.0 * np.mean(np.asarray(state["radius"], dtype=float)))


def coarse_grained_stress(state, width: float = 1.0, spacing: float = 0.5,
                          extent: tuple[float, float, float, float] | None = None,
                          include_walls: bool = True, kinetic: bool = True) -> StressField:
    """The Gaussian-kernel coarse-grained stress on a regular grid (docs/ANALYSIS.md, 2).

    ``width`` (kernel sd) and ``spacing`` (grid step) are in mean diameters; ``extent``
    (x0, x1, y0, y1) in m defaults to the box up to the pile's highest disk top. The kernel
    is not cut at the walls: to recover the whole Love-Weber sum, integrate over a grid
    that reaches about 6 widths past the pile (``extent``). A periodic state's field wraps in
    x (branches across the seam and the kernel alike): over x in [0, W] it holds the whole
    sum in x."""
    if not (width > 0 and spacing > 0):
        raise ValueError(f"width = {width} and spacing = {spacing} (mean diameters) must be > 0")
    d = mean_diameter(state)
    w, h = width * d, spacing * d
    pos = np.asarray(state["pos"], dtype=float).reshape(-1, 2)
    radius = np.asarray(state["radius"], dtype=float)
    if extent is None:
        extent = (0.0, float(np.asarray(state["box"])[0]), 0.0, float((pos[:, 1] + radius).max()))
    x0, x1, y0, y1 = extent
    x = x0 + h * (np.arange(max(1, int(round((x1 - x0) / h)))) + 0.5)
    y = y0 + h * (np.arange(max(1, int(round((y1 - y0) / h)))) + 0.5)
    b = branches(state, include_walls)
    points, wq, owner = _nodes(b, w)
    period = period_x(state)
    if period > 0:  # nodes of a branch across the seam, back into the box
        points[:, 0] = np.mod(points[:, 0], period)
    moment = -np.einsum("ka,kb->kab", b.vector, b.force)[owner] * wq[:, None, None]
    sigma = np.zeros((len(y), len(x), 2, 2))
    div = np.zeros((len(y), len(x), 2))
    for lo in range(0, len(points), _BLOCK_NODES):
        sl = slice(lo, lo + _BLOCK_NODES)
        gx, dgx = _gauss(x, points[sl, 0], w, True, period)
        gy, dgy = _gauss(y, points[sl, 1], w, True)
        c = moment[sl]
        for a in range(2):
            for bb in range(2):
                sigma[:, :, a, bb] += gy.T @ (c[:, a, bb, None] * gx)
        for bb in range(2):
            div[:, :, bb] += gy.T @ (c[:, 0, bb, None] * dgx) + dgy.T @ (c[:, 1, bb, None] * gx)
    mass = np.asarray(state["mass"], dtype=float)
    vel = np.asarray(state["vel"], dtype=float).reshape(-1, 2)
    gx, gy = _gauss(x, pos[:, 0], w, period=period), _gauss(y, pos[:, 1], w)
    rho = gy.T @ (mass[:, None] * gx)
    kin = np.zeros_like(sigma)
    if kinetic:
        mom = np.stack([gy.T @ ((mass * vel[:, a])[:, None] * gx) for a in range(2)], -1)
        for a in range(2):
            for bb in range(2):
                kin[:, :, a, bb] = gy.T @ ((mass * vel[:, a] * vel[:, bb])[:, None] * gx)
        # Fluctuations about the local mean velocity V = p / rho: subtract rho V V.
        safe = np.where(rho > 0, rho, np.inf)
        kin -= np.einsum("yxa,yxb->yxab", mom, mom) / safe[:, :, None, None]
    return StressField(x, y, sigma + kin, kin, rho, div, w)


@dataclass(frozen=True)
class StressProfile:
    """The stress averaged over the box width, against height: y (ny,), m; sigma (ny, 2, 2),
    N/m, compression positive; rho (ny,), kg/m^2; width: kernel sd in y, m (0: sharp)."""

    y: np.ndarray
    sigma: np.ndarray
    rho: np.ndarray
    width: float

    @property
    def k_ratio(self) -> np.ndarray:
        """K(y) = sigma_xx / sigma_yy (NaN where sigma_yy <= 0)."""
        syy = self.sigma[:, 1, 1]
        return np.where(syy > 0, self.sigma[:, 0, 0] / np.where(syy > 0, syy, 1.0), np.nan)


def stress_profile(state, y: np.ndarray, width: float = 1.0,
                   include_walls: bool = True) -> StressProfile:
    """The coarse-grained stress averaged over x in [0, W] (W = box width) at heights ``y``.

    Integrating the field over all x leaves a 1D Gaussian of sd ``width`` mean diameters in
    y along each branch; the x integral is exact, walls included (no side-wall correction is
    needed), and the result is divided by W. The contact part only (a pile at rest)."""
    y = np.asarray(y, dtype=float).ravel()
    if not width > 0:
        raise ValueError(f"width = {width} mean diameters must be > 0")
    w = width * mean_diameter(state)
    box_w = float(np.asarray(state["box"])[0])
    b = branches(state, include_walls)
    points, wq, owner = _nodes(b, w)
    moment = -np.einsum("ka,kb->kab", b.vector, b.force)[owner] * wq[:, None, None]
    sigma = np.zeros((len(y), 2, 2))
    for lo in range(0, len(points), _BLOCK_NODES):
        sl = slice(lo, lo + _BLOCK_NODES)
        sigma += np.einsum("qy,qab->yab", _gauss(y, points[sl, 1], w), moment[sl])
    pos = np.asarray(state["pos"], dtype=float).reshape(-1, 2)
    rho = _gauss(y, pos[:, 1], w).T @ np.asarray(state["mass"], dtype=float)
    return StressProfile(y, sigma / box_w, rho / box_w, w)


@dataclass(frozen=True)
class Bulk:
    """The pile's bulk: packing fraction phi, mass per area rho_b (kg/m^2) below y_top (m),
    and the fill height H = total mass / (rho_b W), m: the height of a pile of uniform
    density rho_b with the same weight (the origin of depth z = H - y)."""

    phi: float
    rho_b: float
    y_top: float
    fill_height: float


def bulk(state) -> Bulk:
    """Bulk packing fraction and density, as in :func:`~taichi_dem.analysis.structure.
    packing_fraction` (region [0, W] x [0, y_top], y_top 2 mean diameters under the lowest
    column top; each disk's mass counted by its area fraction inside, exactly)."""
    pos = np.asarray(state["pos"], dtype=float).reshape(-1, 2)
    radius = np.asarray(state["radius"], dtype=float)
    mass = np.asarray(state["mass"], dtype=float)
    box_w = float(np.asarray(state["box"])[0])
    _, h = surface_height(pos, radius, box_w)
    y_top = float(h.min() - 2.0 * mean_diameter(state))
    if not y_top > 0:
        raise ValueError("the pile is too shallow (or has an empty column) to have a bulk: "
                         "its lowest column top is within 2 mean diameters of the floor")
    inside = (_area_below(pos[:, 1], radius, y_top) - _area_below(pos[:, 1], radius, 0.0))
    phi = float(inside.sum() / (box_w * y_top))
    rho_b = float((mass * inside / (np.pi * radius**2)).sum() / (box_w * y_top))
    return Bulk(phi, rho_b, y_top, float(mass.sum() / (rho_b * box_w)))
