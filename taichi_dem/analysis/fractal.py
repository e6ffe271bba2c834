"""Is the strong-force network fractal? Box counting with its fit-range sensitivity, null
models on the same geometry, and a second estimator (the correlation dimension).

A slope fitted to log N(s) over 1.25 decades says little by itself: any set that fills the
plane from the grain size up, with edge effects at the large boxes, gives a straight line of
slope 1.7-1.9 (docs/MODELS.md, "Fractal dimension"). So each estimate here comes with

* the slopes over the inner and the outer half of the fit range (in log s) and the local
  slope d log N / d log(1/s) between neighbouring box sizes: a fractal has a flat local
  slope; a crossover from 1 (single segments) to 2 (filled plane) has a rising one;
* null models: the same contact network with its forces shuffled among the contacts (the
  "strong" set becomes a random subset of contacts of the same size), and random segments
  (the strong segments' count and lengths, uniform positions and angles in the network's
  bounding box); D of the real network means something only outside the nulls' spread;
* the correlation dimension (Grassberger-Procaccia, docs/MODELS.md): the fraction C(r) of
  the set's length within r of a point of the set, averaged over random points of the set
  away from the edges, so that the balls are not cut by the boundary.

NumPy in, NumPy out. Box counting itself is :func:`taichi_dem.analysis.network.
box_counting_dimension`; its helpers are reused here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from taichi_dem.analysis.network import (
    _SAMPLES_PER_MIN_BOX,
    _count_boxes,
    sample_segments,
    segment_ends,
    strong_network,
)

_CENTRES = 1000  # correlation-sum centres: C(r) to ~1 % at the smallest radius
_POINTS_PER_MIN_RADIUS = 4  # sampling of the set along its segments, per smallest radius
_MAX_POINTS = 20_000  # neighbour sample: C(r_min) still ~1 % with 1000 centres on a plane
_CHUNK = 4_000_000  # distances computed at once (memory bound, ~32 MB)


@dataclass(frozen=True)
class ScalingFit:
    """A power law fitted to a scaling curve, and how the slope varies over the range.

    dimension, r2: slope (sign set so that it is the dimension) and R^2 over all sizes in
    [fit_lo, fit_hi]; inner, outer: the slope over the lower and upper half of that range in
    log size (both halves share the middle size when their count is odd); sizes, values:
    the curve (box sides and box counts, or radii and correlation sums); local_sizes,
    local_slopes: geometric midpoints of neighbouring sizes and the slope between them.
    """

    dimension: float
    r2: float
    inner: float
    outer: float
    fit_lo: float
    fit_hi: float
    sizes: np.ndarray
    values: np.ndarray
    local_sizes: np.ndarray
    local_slopes: np.ndarray


def _scaling_fit(sizes: np.ndarray, values: np.ndarray, sign: float) -> ScalingFit:
    if np.any(values <= 0):
        raise ValueError("a scaling curve with empty entries cannot be fitted on log axes: "
                         "raise the smallest size")
    x, y = np.log(sizes), np.log(values)
    slope, intercept = np.polyfit(x, y, 1)
    ss_tot = np.sum((y - y.mean()) ** 2)
    r2 = 1.0 - np.sum((y - slope * x - intercept) ** 2) / ss_tot if ss_tot > 0 else np.nan
    half = (x.size + 1) // 2
    inner = np.polyfit(x[:half], y[:half], 1)[0]
    outer = np.polyfit(x[-half:], y[-half:], 1)[0]
    local = np.diff(y) / np.diff(x)
    return ScalingFit(
        dimension=float(sign * slope), r2=float(r2), inner=float(sign * inner),
        outer=float(sign * outer), fit_lo=float(sizes[0]), fit_hi=float(sizes[-1]),
        sizes=sizes, values=values, local_sizes=np.sqrt(sizes[1:] * sizes[:-1]),
        local_slopes=sign * local)


def window_slopes(sizes, values, width: int = 3, sign: float = 1.0):
    """Slopes of log values against log sizes fitted over ``width`` neighbouring sizes
    (a smoother local slope than between neighbours): (centre sizes, slopes)."""
    x, y = np.log(np.asarray(sizes, dtype=float)), np.log(np.asarray(values, dtype=float))
    if x.size < width or width < 2:
        raise ValueError(f"window_slopes needs >= width >= 2 sizes; got {x.size}, {width}")
    k = np.arange(x.size - width + 1)[:, None] + np.arange(width)
    xw, yw = x[k], y[k]
    xm, ym = xw.mean(axis=1, keepdims=True), yw.mean(axis=1, keepdims=True)
    slope = ((xw - xm) * (yw - ym)).sum(axis=1) / ((xw - xm) ** 2).sum(axis=1)
    return np.exp(xm[:, 0]), sign * slope


def _check_range(lo, hi, n):
    if not 0 < lo < hi:
        raise ValueError(f"the fit range needs 0 < smallest < largest size; got {lo}, {hi}")
    if n < 4:
        raise ValueError(f"n_sizes must be >= 4 (two halves of >= 2 sizes); got {n}")


def box_counting(p0, p1, min_box: float, max_box: float | None = None,
                 n_sizes: int = 12) -> ScalingFit:
    """Box-counting fit of the union of segments over [min_box, max_box], n_sizes sizes.

    The same counting as :func:`taichi_dem.analysis.network.box_counting_dimension` (grid at
    the lower-left corner of the segments' bounding box, sampling every min_box / 16);
    ``max_box`` defaults to a quarter of the larger side of that box, as there.
    """
    p0, p1 = segment_ends(p0, p1)
    both = np.concatenate([p0, p1])
    origin = both.min(axis=0)
    span = both.max(axis=0) - origin
    if max_box is None:
        max_box = 0.25 * float(span.max())
    _check_range(min_box, max_box, n_sizes)
    points = sample_segments(p0, p1, min_box / _SAMPLES_PER_MIN_BOX)
    sizes = np.geomspace(min_box, max_box, n_sizes)
    counts = np.array([_count_boxes(points, origin, span, s) for s in sizes], dtype=float)
    return _scaling_fit(sizes, counts, sign=-1.0)


def _length_sample(p0, p1, spacing):
    """Points at the centres of sub-intervals no longer than ``spacing`` along each segment,
    and the length each stands for: a uniform sample of the set's length measure."""
    length = np.linalg.norm(p1 - p0, axis=1)
    n = np.maximum(np.ceil(length / spacing).astype(np.int64), 1)
    seg = np.repeat(np.arange(len(p0)), n)
    k = np.arange(seg.size) - (np.cumsum(n) - n)[seg]
    t = (k + 0.5) / n[seg]
    return p0[seg] + t[:, None] * (p1 - p0)[seg], (length / n)[seg]


def correlation_dimension(p0, p1, r_min: float, r_max: float | None = None,
                          n_sizes: int = 12, n_centres: int = _CENTRES,
                          seed: int = 0) -> ScalingFit:
    """Correlation dimension of the union of segments: slope of log C(r) over [r_min, r_max].

    C(r) is the fraction of the set's length within distance r of a centre, averaged over
    ``n_centres`` centres drawn (seeded) from the set's points (the set is sampled every
    r_min / 4 along its length; beyond _MAX_POINTS samples, a seeded random subset of them
    is the neighbour set) that lie at least r_max inside
    its bounding box along every axis the set spans more than r_min of (a set thinner than
    that along an axis, such as a straight chain, has no edge to cut there). ``r_max``
    defaults to a quarter of the smaller such side. Raises ValueError when no point is that
    far inside.
    """
    p0, p1 = segment_ends(p0, p1)
    points, weight = _length_sample(p0, p1, r_min / _POINTS_PER_MIN_RADIUS)
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = hi - lo
    restricted = span > r_min
    if r_max is None:
        r_max = 0.25 * float(span[restricted].min()) if restricted.any() else 0.0
    _check_range(r_min, r_max, n_sizes)
    inside = np.all(~restricted | ((points - lo >= r_max) & (hi - points >= r_max)), axis=1)
    candidates = np.flatnonzero(inside)
    if candidates.size == 0:
        raise ValueError(f"no point of the set lies {r_max:.4g} inside its bounding box: "
                         "lower r_max")
    rng = np.random.default_rng(seed)
    centres = points[rng.choice(candidates, size=min(n_centres, candidates.size),
                                replace=False)]
    if len(points) > _MAX_POINTS:  # a random subset is an unbiased sample of the length
        keep = rng.choice(len(points), size=_MAX_POINTS, replace=False)
        points, weight = points[keep], weight[keep]
    radii = np.geomspace(r_min, r_max, n_sizes)
    mass = np.zeros(n_sizes + 1)
    step = max(1, _CHUNK // len(points))
    r2 = radii**2
    for start in range(0, len(centres), step):
        c = centres[start:start + step]
        d2 = (c[:, 0:1] - points[None, :, 0]) ** 2 + (c[:, 1:2] - points[None, :, 1]) ** 2
        shell = np.searchsorted(r2, d2.ravel(), side="right")  # 0: inside r_min
        mass += np.bincount(shell, weights=np.tile(weight, len(c)), minlength=n_sizes + 1)
    mass = np.cumsum(mass)[:n_sizes]
    values = mass / (len(centres) * weight.sum())
    return _scaling_fit(radii, values, sign=1.0)


def shuffled_strong_network(p0, p1, f, rng: np.random.Generator):
    """The strong network after permuting the forces among the contacts: a random subset of
    contacts, of the strong network's size, on the same geometry. Returns (p0, p1, f)."""
    f = np.asarray(f, dtype=float)
    return strong_network(p0, p1, rng.permutation(f))


def random_segments(lengths, lower, upper, rng: np.random.Generator):
    """Segments of the given lengths, uniform angles, centres uniform where the whole
    segment fits inside the box [lower, upper] (a segment longer than the box along an axis
    is centred on it). Returns (p0, p1), shape (len(lengths), 2)."""
    lengths = np.asarray(lengths, dtype=float).ravel()
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    theta = rng.uniform(0.0, np.pi, lengths.size)
    half = 0.5 * lengths[:, None] * np.column_stack([np.cos(theta), np.sin(theta)])
    reach = np.abs(half)
    lo = np.minimum(lower + reach, 0.5 * (lower + upper))
    hi = np.maximum(upper - reach, 0.5 * (lower + upper))
    centre = lo + rng.random((lengths.size, 2)) * (hi - lo)
    return centre - half, centre + half


def layered_strong_network(p0, p1, f, layer: float, rng: np.random.Generator):
    """The strong network after permuting the forces among the contacts of each depth layer
    (layers of height ``layer``, m, by the segments' mid-height, from the lowest): gravity's
    depth profile of the force is held fixed, only the arrangement within a layer is random.
    Returns (p0, p1, f)."""
    p0, p1 = segment_ends(p0, p1)
    f = np.asarray(f, dtype=float).copy()
    if not (np.isfinite(layer) and layer > 0):
        raise ValueError(f"layer height must be > 0; got {layer}")
    y = 0.5 * (p0[:, 1] + p1[:, 1])
    band = np.floor((y - y.min()) / layer).astype(np.int64) if y.size else y.astype(np.int64)
    order = np.lexsort((rng.random(f.size), band))  # random order within each band
    by_band = np.argsort(band, kind="stable")
    f[by_band] = f[order]
    return strong_network(p0, p1, f)


def null_networks(p0, p1, f, n_seeds: int = 10, seed: int = 0, layer: float | None = None):
    """The null models of a contact network (all contacts, forces f), ``n_seeds`` each.

    Yields (kind, seed, q0, q1) with kind "shuffled" (:func:`shuffled_strong_network`),
    "random" (:func:`random_segments` with the real strong segments' lengths, in the
    bounding box of the whole network) and, when ``layer`` (m) is given, "layered"
    (:func:`layered_strong_network`: forces shuffled within depth layers of that height);
    seeds seed, seed + 1, ... are reproducible.
    """
    p0, p1 = segment_ends(p0, p1)
    s0, s1, _ = strong_network(p0, p1, f)
    lengths = np.linalg.norm(s1 - s0, axis=1)
    both = np.concatenate([p0, p1])
    lower, upper = both.min(axis=0), both.max(axis=0)
    for k in range(n_seeds):
        q0, q1, _ = shuffled_strong_network(p0, p1, f, np.random.default_rng(seed + k))
        yield "shuffled", seed + k, q0, q1
    for k in range(n_seeds):
        q0, q1 = random_segments(lengths, lower, upper, np.random.default_rng(seed + k))
        yield "random", seed + k, q0, q1
    if layer is not None:
        for k in range(n_seeds):
            q0, q1, _ = layered_strong_network(p0, p1, f, layer, np.random.default_rng(seed + k))
            yield "layered", seed + k, q0, q1
