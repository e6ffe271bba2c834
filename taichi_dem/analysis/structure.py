"""Structure of a packing: coordination number, rattlers, packing fraction, floor profile."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from taichi_dem.analysis.forces import state_array
from taichi_dem.core.walls import WALL_BOTTOM, WALL_TOP, planes_of

# A disk with fewer contacts than this cannot be held in place by its contacts (2D, friction).
_MIN_CONTACTS = 2
# Columns of the surface estimate are this many mean diameters wide ...
_COLUMN_DIAMETERS = 2.0
# ... and the measuring region stops this many mean diameters below the lowest column top,
# which keeps the loose, partly filled top layer out of the packing fraction.
_SURFACE_MARGIN_DIAMETERS = 2.0


@dataclass(frozen=True)
class Coordination:
    """Coordination numbers of a packing (contacts per disk).

    mean: 2 M / N over the M disk-disk contacts and all N disks (walls not counted);
    mean_no_rattlers: 2 M' / N' with rattlers and their contacts removed (NaN if none is
    left); n_rattlers: disks removed; mean_with_walls: (2 M + K) / N, each of the K wall
    contacts counted once, for its disk.
    """

    mean: float
    mean_no_rattlers: float
    n_rattlers: int
    mean_with_walls: float


def coordination(
    n: int,
    contact_i: np.ndarray,
    contact_j: np.ndarray,
    wall_contact_i: np.ndarray | None = None,
    min_contacts: int = _MIN_CONTACTS,
) -> Coordination:
    """Coordination numbers of n disks with disk-disk contacts (contact_i[k], contact_j[k]).

    Rattlers are found iteratively: a disk with fewer than ``min_contacts`` (2) contacts is
    a rattler; its contacts are removed, which can leave a neighbour with fewer, a rattler
    too, until no disk changes. When ``wall_contact_i`` (shape (K,)) is given, wall contacts
    count toward a disk's contacts in this test (a floor contact supports a disk) and in
    ``mean_with_walls``; ``mean`` and ``mean_no_rattlers`` count disk-disk contacts only.
    """
    ci = np.asarray(contact_i, dtype=np.int64).ravel()
    cj = np.asarray(contact_j, dtype=np.int64).ravel()
    if ci.shape != cj.shape:
        raise ValueError(f"contact_i and contact_j differ in length: {ci.size} vs {cj.size}")
    wi = np.zeros(0, np.int64) if wall_contact_i is None else np.asarray(wall_contact_i)
    wi = wi.astype(np.int64).ravel()
    if n <= 0:
        nan = float("nan")
        return Coordination(nan, nan, 0, nan)
    for name, arr in (("contact_i", ci), ("contact_j", cj), ("wall_contact_i", wi)):
        if arr.size and (arr.min() < 0 or arr.max() >= n):
            raise ValueError(f"{name} has indices outside [0, {n}): {arr.min()}..{arr.max()}")
    alive, live_contact = backbone(n, ci, cj, wi, min_contacts)
    n_alive = int(alive.sum())
    mean_nr = 2.0 * live_contact.sum() / n_alive if n_alive else float("nan")
    return Coordination(
        mean=2.0 * ci.size / n,
        mean_no_rattlers=float(mean_nr),
        n_rattlers=int(n - n_alive),
        mean_with_walls=(2.0 * ci.size + wi.size) / n,
    )


def backbone(n: int, contact_i: np.ndarray, contact_j: np.ndarray,
             wall_contact_i: np.ndarray, min_contacts: int) -> tuple[np.ndarray, np.ndarray]:
    """(alive (n,), live_contact (M,)) bool masks of the bodies and contacts left once the
    rattlers are removed, iteratively (:func:`coordination`): a body with fewer than
    ``min_contacts`` contacts, walls' included (``wall_contact_i``: the body of each wall
    contact), goes, and its contacts with it. Indices checked by the caller."""
    wall_degree = np.bincount(wall_contact_i, minlength=n)
    alive = np.ones(n, dtype=bool)
    live_contact = np.ones(contact_i.size, dtype=bool)
    # One pass per removal generation (a handful), vectorised over disks and contacts.
    while True:
        degree = wall_degree + np.bincount(contact_i[live_contact], minlength=n)
        degree += np.bincount(contact_j[live_contact], minlength=n)
        new = alive & (degree < min_contacts)
        if not new.any():
            break
        alive &= ~new
        live_contact &= alive[contact_i] & alive[contact_j]
    return alive, live_contact


def _area_below(y: np.ndarray, r: np.ndarray, c: float) -> np.ndarray:
    """Area of each disk (centre height y, radius r) below the line y = c, exact.

    With t = (c - y) / r clipped to [-1, 1], the cap above the line has area
    r^2 (acos t - t sqrt(1 - t^2)), so the part below is r^2 (pi - acos t + t sqrt(1 - t^2)).
    """
    t = np.clip((c - y) / r, -1.0, 1.0)
    return r**2 * (np.pi - np.arccos(t) + t * np.sqrt(1.0 - t**2))


def surface_height(
    pos: np.ndarray, radius: np.ndarray, box_width: float, surface_bins: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Pile surface h(x): the highest disk top (y + r) in each column, m.

    Returns ``(x_edges (B+1,), h (B,))``. Columns are ``surface_bins`` equal strips of
    [0, box_width] (default: about 2 mean diameters wide); a disk belongs to the column of its
    centre. An empty column has h = 0 (a hole down to the floor).
    """
    pos = np.asarray(pos, dtype=float).reshape(-1, 2)
    radius = np.asarray(radius, dtype=float).ravel()
    if surface_bins is None:
        d_mean = 2.0 * radius.mean() if radius.size else box_width
        surface_bins = max(1, int(round(box_width / (_COLUMN_DIAMETERS * d_mean))))
    edges = np.linspace(0.0, box_width, surface_bins + 1)
    col = np.clip((pos[:, 0] / box_width * surface_bins).astype(np.int64), 0, surface_bins - 1)
    h = np.zeros(surface_bins)
    np.maximum.at(h, col, pos[:, 1] + radius)
    return edges, h


def packing_fraction(
    pos: np.ndarray, radius: np.ndarray, box_width: float, surface_bins: int | None = None
) -> float:
    """Area fraction of disks in the pile's bulk, below its loose top layer.

    The region is [0, box_width] x [0, y_top] with y_top = min over columns of h(x) (see
    :func:`surface_height`) minus 2 mean diameters: the lowest point of the surface, less a
    margin that excludes the partly filled top layer. Each disk contributes its exact area
    between y = 0 and y = y_top (circle-segment formula, :func:`_area_below`), so cutting
    the region through a row of disks costs no error. Not clipped: overlaps with the side
    walls (about 1e-7 m in a settled pile, a relative error ~1e-5). The layers touching the
    floor and walls are included, as they are in the pile. Returns NaN when y_top <= 0 (too
    few layers, or a column empty down to the floor) or there are no disks.
    Shapes: pos (N, 2) m, radius (N,) m; box_width in m.
    """
    pos = np.asarray(pos, dtype=float).reshape(-1, 2)
    radius = np.asarray(radius, dtype=float).ravel()
    if radius.size == 0 or not box_width > 0:
        return float("nan")
    _, h = surface_height(pos, radius, box_width, surface_bins)
    y_top = h.min() - _SURFACE_MARGIN_DIAMETERS * 2.0 * radius.mean()
    if not y_top > 0:
        return float("nan")
    y = pos[:, 1]
    area = _area_below(y, radius, y_top) - _area_below(y, radius, 0.0)
    return float(area.sum() / (box_width * y_top))


def volume_fraction(pos: np.ndarray, radius: np.ndarray, box) -> float:
    """Volume fraction of spheres in a 3D pile's bulk, below its loose top layer (the 3D
    :func:`packing_fraction`): the region is the box's floor area times z_top, the lowest
    column top (columns about 2 mean diameters square in x and y) less 2 mean diameters;
    each sphere contributes its exact volume between z = 0 and z_top (the cap formula).
    NaN when z_top <= 0 or there are no spheres. pos (N, 3) m, radius (N,) m, box (width,
    depth, height) m."""
    pos = np.asarray(pos, dtype=float).reshape(-1, 3)
    r = np.asarray(radius, dtype=float).ravel()
    width, depth = float(box[0]), float(box[1])
    if r.size == 0:
        return float("nan")
    d_mean = 2.0 * r.mean()
    bins = [max(1, int(round(side / (_COLUMN_DIAMETERS * d_mean)))) for side in (width, depth)]
    cx = np.clip((pos[:, 0] / width * bins[0]).astype(np.int64), 0, bins[0] - 1)
    cy = np.clip((pos[:, 1] / depth * bins[1]).astype(np.int64), 0, bins[1] - 1)
    h = np.zeros(bins[0] * bins[1])
    np.maximum.at(h, cy * bins[0] + cx, pos[:, 2] + r)
    z_top = h.min() - _SURFACE_MARGIN_DIAMETERS * d_mean
    if not z_top > 0:
        return float("nan")
    volume = _volume_below(pos[:, 2], r, z_top) - _volume_below(pos[:, 2], r, 0.0)
    return float(volume.sum() / (width * depth * z_top))


def _volume_below(z: np.ndarray, r: np.ndarray, level: float) -> np.ndarray:
    """The volume of each sphere (centre height z, radius r) below z = level: a cap of
    height h = clip(level - z + r, 0, 2r), pi h^2 (3 r - h) / 3."""
    h = np.clip(level - z + r, 0.0, 2.0 * r)
    return np.pi * h * h * (3.0 * r - h) / 3.0


def floor_map(state) -> tuple[np.ndarray, np.ndarray]:
    """The floor's contacts in a 3D state (spheres, z up), for a map of the floor.

    Returns ``(xy, fz)``, shapes (K, 2) and (K,): xy in m is the contact point on the floor
    (the sphere centre's x and y), fz in N the vertical force of the floor on the sphere
    (positive: pushing up). Their sum is summary.json's ``bottom_wall_force_z``.
    """
    wall_id = state_array(state, "wall_id")
    on_floor = wall_id == WALL_BOTTOM
    sphere = state_array(state, "wall_contact_i").astype(np.int64)[on_floor]
    xy = np.asarray(state["pos"], dtype=float).reshape(-1, 3)[sphere, :2]
    fz = state_array(state, "wall_force").reshape(-1, 3)[on_floor, 2]
    return xy, fz


def bottom_profile(state) -> tuple[np.ndarray, np.ndarray]:
    """Bottom-wall forces along the floor, sorted by x.

    Returns ``(x, fy)``, both shape (K,): x in m is the contact point (the disk centre's x),
    fy in N the vertical force of the floor on the disk (positive: pushing up).
    """
    wall_id = state_array(state, "wall_id")
    on_floor = wall_id == WALL_BOTTOM
    disk = state_array(state, "wall_contact_i").astype(np.int64)[on_floor]
    x = np.asarray(state["pos"], dtype=float)[disk].reshape(-1, 2)[:, 0]
    fy = state_array(state, "wall_force").reshape(-1, 2)[on_floor, 1]
    order = np.argsort(x, kind="stable")
    return x[order], fy[order]


@dataclass(frozen=True)
class Core:
    """The packing away from every wall of a 3D box (:func:`bulk_core`): ``fraction``, the
    volume fraction of the spheres in the core (each sphere's volume inside it: exact for a
    sphere cut by one face, the cap formula; the product of the faces' shares for the few
    cut by an edge or a corner); ``contacts``, the mean number of sphere-sphere
    contacts of the core's non-rattlers (partners anywhere), the rattlers removed as in
    :func:`coordination` with ``min_contacts``; ``rattlers``: the share of the core's
    spheres that are rattlers; ``n``: spheres in the core; ``bounds``: ((x0, y0, z0), (x1,
    y1, z1)) m; ``histogram``: how many core non-rattlers have k contacts, k = 0, 1, ..."""

    fraction: float
    contacts: float
    rattlers: float
    n: int
    bounds: tuple
    histogram: tuple


def bulk_core(state, margin: float, min_contacts: int) -> Core:
    """:class:`Core` of a 3D state (a snapshot, final.npz) with its lid: the box [0, W] x
    [0, D] x [0, lid] shrunk by ``margin`` (m) at every wall (a periodic axis is not
    shrunk), so that the layering a flat wall imposes on its first few layers stays out."""
    pos = np.asarray(state["pos"], dtype=float).reshape(-1, 3)
    r = np.asarray(state["radius"], dtype=float).ravel()
    box = np.asarray(state["box"], dtype=float)
    origins, _ = planes_of(state)
    top = float(origins[WALL_TOP, 2])
    if not top > 0:
        raise ValueError("bulk_core: the state has no lid (wall_origin's top row at z = 0)")
    periodic = (bool(state.get("periodic_x", False)), bool(state.get("periodic_y", False)),
                False)
    hi_edge = (box[0], box[1], top)
    lo = np.array([0.0 if periodic[a] else margin for a in range(3)])
    hi = np.array([hi_edge[a] - (0.0 if periodic[a] else margin) for a in range(3)])
    if np.any(hi <= lo):
        raise ValueError(f"bulk_core: a margin of {margin:g} m leaves no core in the "
                         f"{box[0]:g} x {box[1]:g} x {top:g} m box")
    inside = np.all((pos >= lo) & (pos < hi), axis=1)
    n = len(r)
    ci = state_array(state, "contact_i").astype(np.int64).ravel()
    cj = state_array(state, "contact_j").astype(np.int64).ravel()
    wi = state_array(state, "wall_contact_i").astype(np.int64).ravel()
    alive, live = backbone(n, ci, cj, wi, min_contacts)
    degree = np.bincount(ci[live], minlength=n) + np.bincount(cj[live], minlength=n)
    kept = inside & alive
    share = np.ones(n)
    for a in range(3):  # the share of each sphere between the core's faces along axis a
        below = _volume_below(pos[:, a], r, hi[a]) - _volume_below(pos[:, a], r, lo[a])
        share *= below / (4.0 / 3.0 * np.pi * r ** 3)
    volume = float(np.sum(share * 4.0 / 3.0 * np.pi * r ** 3))
    count = int(inside.sum())
    return Core(
        fraction=volume / float(np.prod(hi - lo)),
        contacts=float(degree[kept].mean()) if kept.any() else float("nan"),
        rattlers=float((inside & ~alive).sum() / count) if count else float("nan"),
        n=count,
        bounds=(tuple(lo.tolist()), tuple(hi.tolist())),
        histogram=tuple(int(c) for c in np.bincount(degree[kept])),
    )
