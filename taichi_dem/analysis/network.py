"""The force network as line segments, its strong part, and its box-counting dimension.

The paper (docs/MODEL.md, section 7.4) concludes that force chains are fractal without saying how it
measured it. Here the network is the union of contact segments (centre to centre for a pair,
centre to wall contact point for a wall contact), the *strong* network keeps the contacts with
|F| above the mean, and its dimension is the slope of log N(s) against log(1/s), N(s) being the
number of boxes of side s that the segments touch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from taichi_dem.analysis.forces import pair_pulls, state_array, wall_contact_points, wall_pulls
from taichi_dem.analysis.periodic import is_periodic, pair_separation

# Sampling spacing as a fraction of the smallest box: a segment that cuts a box corner along a
# chord shorter than the spacing can be missed, so the relative undercount at the smallest box
# is of order this fraction; 1/16 keeps the slope bias below ~0.01 (tested on a straight line).
_SAMPLES_PER_MIN_BOX = 16
# Above this many cells an occupancy grid is replaced by np.unique on the box keys (memory).
_MAX_GRID_CELLS = 20_000_000
# Default smallest box as a fraction of the extent (fit range: extent/256 .. extent/4).
_DEFAULT_MIN_BOX_FRACTION = 1.0 / 256.0
_MAX_BOX_FRACTION = 0.25


def contact_segments(state, include_walls: bool = True):
    """The force network as segments.

    Returns ``(p0, p1, f)``: p0, p1 shape (M, 2) in m, f shape (M,) in N (|normal +
    tangential|). Disk-disk contacts go from centre i to centre j; wall contacts (appended
    after them when ``include_walls``) from the disk centre to its contact point on the wall
    (x = 0, x = box[0] or y = 0). In a periodic state a contact across the seam goes from
    centre i to the nearest image of centre j, outside the box by less than a diameter
    (:func:`taichi_dem.analysis.periodic.split_at_seam` cuts it into two pieces inside).
    """
    pos = np.asarray(state["pos"], dtype=float)
    ci = state_array(state, "contact_i").astype(np.int64)
    cj = state_array(state, "contact_j").astype(np.int64)
    p0, p1 = pos[ci].reshape(-1, 2), pos[cj].reshape(-1, 2)
    if is_periodic(state):  # to j's nearest image (a walled state keeps x_j to the bit)
        p1 = p0 + pair_separation(state, ci, cj).reshape(-1, 2)
    f = np.linalg.norm(state_array(state, "contact_force").reshape(-1, 2), axis=1)
    if include_walls:
        wi = state_array(state, "wall_contact_i").astype(np.int64)
        fw = np.linalg.norm(state_array(state, "wall_force").reshape(-1, 2), axis=1)
        p0 = np.concatenate([p0, pos[wi].reshape(-1, 2)])
        p1 = np.concatenate([p1, wall_contact_points(state)])
        f = np.concatenate([f, fw])
    return p0, p1, f


def contact_pulls(state, include_walls: bool = True) -> np.ndarray:
    """Which contacts pull, shape (M,) bool, in :func:`contact_segments`'s order: those whose
    force on the disk at p0 points towards p1 (the other disk, or the wall), a tensile
    normal force. None in a dry pile; a cohesive contact (docs/MODEL.md 3.10) or an unclamped
    dashpot's (``material.clamp_normal = false``) may pull."""
    pulls = pair_pulls(state)
    return np.concatenate([pulls, wall_pulls(state)]) if include_walls else pulls


def strong_network(p0: np.ndarray, p1: np.ndarray, f: np.ndarray):
    """The segments with f > mean(f) (the strong network); same shapes as the input, M' rows."""
    f = np.asarray(f, dtype=float)
    if f.size == 0:
        return np.asarray(p0).reshape(-1, 2), np.asarray(p1).reshape(-1, 2), f
    keep = f > f.mean()
    return np.asarray(p0)[keep], np.asarray(p1)[keep], f[keep]


@dataclass(frozen=True)
class FractalFit:
    """Box-counting fit N(s) ~ s^-dimension.

    box_sizes: shape (n,) box sides s, m (or the input's length unit); counts: shape (n,)
    boxes touched at each size; fit_lo, fit_hi: the range of s used in the fit; r2: of the
    fit of log N against log s (how straight the line is over that range).
    """

    dimension: float
    r2: float
    box_sizes: np.ndarray
    counts: np.ndarray
    fit_lo: float
    fit_hi: float


def sample_segments(p0: np.ndarray, p1: np.ndarray, spacing: float) -> np.ndarray:
    """Points along each segment, both ends included, at most ``spacing`` apart: (P, 2)."""
    p0 = np.asarray(p0, dtype=float).reshape(-1, 2)
    p1 = np.asarray(p1, dtype=float).reshape(-1, 2)
    length = np.linalg.norm(p1 - p0, axis=1)
    n_pts = np.ceil(length / spacing).astype(np.int64) + 1  # >= 1 point, 2 for any length > 0
    seg = np.repeat(np.arange(len(p0)), n_pts)
    start = np.cumsum(n_pts) - n_pts
    k = np.arange(seg.size) - start[seg]
    t = k / np.maximum(n_pts[seg] - 1, 1)
    return p0[seg] + t[:, None] * (p1 - p0)[seg]


def _count_boxes(points: np.ndarray, origin: np.ndarray, span: np.ndarray, s: float) -> int:
    """Number of distinct boxes of side s (grid anchored at origin) holding a point.

    ``span`` (2,) is the extent of the set per axis: a point exactly on its upper edge goes
    into the last box, not a new one (else a unit segment would touch 5 boxes of side 1/4).
    """
    n_side = np.maximum(np.ceil(span / s - 1e-9), 1).astype(np.int64)
    idx = np.floor((points - origin) / s).astype(np.int64)
    idx = np.clip(idx, 0, n_side - 1)
    nx, ny = n_side
    key = idx[:, 0] * ny + idx[:, 1]
    if nx * ny <= _MAX_GRID_CELLS:
        occupied = np.zeros(nx * ny, dtype=bool)
        occupied[key] = True
        return int(occupied.sum())
    return int(np.unique(key).size)


def box_counting_dimension(
    p0: np.ndarray,
    p1: np.ndarray,
    extent: float | None = None,
    min_box: float | None = None,
    n_sizes: int = 12,
) -> FractalFit:
    """Box-counting dimension of the union of segments p0[k]-p1[k] (shapes (M, 2)).

    The grid is anchored at the lower-left corner of the segments' bounding box. ``extent``
    (default: the larger side of that box) sets the largest fitted box, extent / 4: beyond it
    only a handful of boxes remain and the count is dominated by the edges. ``min_box``
    (default extent / 256) is the smallest box; the segments are sampled every min_box / 16
    (see ``_SAMPLES_PER_MIN_BOX``), so the smallest box is 16 sampling spacings. ``n_sizes``
    sizes spaced geometrically over [min_box, extent / 4] are all counted and all fitted: the
    caller chooses the range where the set is self-similar (for a force network: from about
    one grain diameter up, since below it every segment is a plain line of dimension 1), and
    ``r2`` says how straight log N(s) is over it.
    """
    p0, p1 = segment_ends(p0, p1, "box counting")
    both = np.concatenate([p0, p1])
    origin = both.min(axis=0)
    span = both.max(axis=0) - origin
    if extent is None:
        extent = float(np.max(span))
    if not extent > 0:
        raise ValueError(f"segments span no length (extent={extent}); nothing to box-count")
    fit_hi = _MAX_BOX_FRACTION * extent
    if min_box is None:
        min_box = _DEFAULT_MIN_BOX_FRACTION * extent
    if not 0 < min_box < fit_hi:
        raise ValueError(
            f"min_box must be in (0, extent/4 = {fit_hi:.4g}); got {min_box:.4g} "
            f"(extent = {extent:.4g})"
        )
    if n_sizes < 3:
        raise ValueError(f"n_sizes must be >= 3 for a meaningful fit; got {n_sizes}")
    points = sample_segments(p0, p1, min_box / _SAMPLES_PER_MIN_BOX)
    sizes = np.geomspace(min_box, fit_hi, n_sizes)
    counts = np.array([_count_boxes(points, origin, span, s) for s in sizes])
    x, y = np.log(sizes), np.log(counts)
    slope, intercept = np.polyfit(x, y, 1)
    ss_tot = np.sum((y - y.mean()) ** 2)
    r2 = 1.0 - np.sum((y - slope * x - intercept) ** 2) / ss_tot if ss_tot > 0 else float("nan")
    return FractalFit(
        dimension=float(-slope),
        r2=float(r2),
        box_sizes=sizes,
        counts=counts,
        fit_lo=float(min_box),
        fit_hi=float(fit_hi),
    )


def segment_ends(p0, p1, what: str = "a dimension"):
    """The two (M, 2) end-point arrays of M segments, checked: the same shape, M >= 1."""
    p0 = np.asarray(p0, dtype=float).reshape(-1, 2)
    p1 = np.asarray(p1, dtype=float).reshape(-1, 2)
    if p0.shape != p1.shape:
        raise ValueError(f"p0 and p1 must have the same shape; got {p0.shape} and {p1.shape}")
    if len(p0) == 0:
        raise ValueError(f"{what} needs at least one segment; got none")
    return p0, p1
