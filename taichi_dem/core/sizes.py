"""Size distributions of the seeded disks, and the packing bound they set for the contact table.

NumPy and the standard library only (no Taichi): :mod:`taichi_dem.config` checks a scene's
bound with it before anything compiles, and :mod:`taichi_dem.engine.neighbours.contacts` sizes its
table with it. The distributions and the bound are described in docs/MODEL.md, sections 1.1 and 1.7.
"""

from __future__ import annotations

import math
from statistics import NormalDist

import numpy as np

_NORMAL = NormalDist()


def draw_diameters(packing, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` diameters (m) of ``packing.sizes`` (docs/MODEL.md, section 1.1), drawn from
    ``rng``. ``bidisperse`` and ``table`` have exact counts (a shuffled list, the numbers
    rounded by largest remainder); ``uniform`` and ``lognormal`` draw each disk independently.
    The bidisperse draws are those of the paper scene since its first version: one shuffle."""
    kind = packing.sizes
    if kind == "bidisperse":
        diameters = np.full(n, packing.d_small)
        diameters[:int(round(packing.large_fraction * n))] = packing.d_large
        rng.shuffle(diameters)
        return diameters
    if kind == "table":
        d = np.array([row[0] for row in packing.size_table])
        diameters = np.repeat(d, exact_counts([row[1] for row in packing.size_table], n))
        rng.shuffle(diameters)
        return diameters
    lo, hi = packing.diameter_range
    if kind == "uniform":
        return rng.uniform(lo, hi, n)
    if kind == "lognormal":
        return _truncated_lognormal(packing.d_median, packing.sigma_ln, lo, hi,
                                    rng.uniform(0.0, 1.0, n))
    raise ValueError(f"packing.sizes = {kind!r}: not a size distribution")


def exact_counts(fractions, n: int) -> np.ndarray:
    """Integers summing to ``n``, proportional to ``fractions``: floors, then the largest
    remainders get one more (ties to the earlier row)."""
    f = np.asarray(fractions, dtype=np.float64)
    want = f / f.sum() * n
    counts = np.floor(want).astype(np.int64)
    extra = np.argsort(-(want - counts), kind="stable")[: n - int(counts.sum())]
    counts[extra] += 1
    return counts


def _truncated_lognormal(median, sigma, lo, hi, u: np.ndarray) -> np.ndarray:
    """Inverse-CDF draws: ln d normal (ln median, sigma), restricted to [lo, hi]."""
    a, b = (_NORMAL.cdf(math.log(x / median) / sigma) for x in (lo, hi))
    p = np.clip(a + u * (b - a), 1e-300, 1.0 - 1e-16)  # inv_cdf needs 0 < p < 1
    z = np.fromiter((_NORMAL.inv_cdf(float(q)) for q in p), np.float64, len(p))
    return np.clip(median * np.exp(sigma * z), lo, hi)


def neighbour_bound(r_min: float, r_max: float, skin: float, overlap_ratio: float) -> int:
    """The most disks of radius >= r_min whose surfaces can lie within ``skin`` of a disk of
    radius r_max when no two overlap by more than ``overlap_ratio`` of the smaller radius (the
    guard's limit), docs/MODEL.md, section 1.7. Neighbours of radius r_min sit between
    a = r_max + r_min (1 - ratio) and D = r_max + r_min + skin from its centre and at least
    s = r_min (2 - ratio) from each other. Two such neighbours are at least an angle theta
    apart, theta the smaller of the ring's 2 asin(s / 2D) (both at D) and the zigzag's
    acos((a^2 + D^2 - s^2) / 2aD) (one at a, one at D): the separation is convex in the two
    distances, so the annulus' corners are the extremes. The count is at most 2 pi / theta.
    The ring term keeps the table's original, more conservative core 2 r_min (1 - ratio)
    (the paper's radii: 7); the zigzag term only binds above a size ratio of about 4.5. If
    the annulus is deeper than s (disks could stack radially, size ratios near 9) only the
    area bound is left: the annulus widened by s / 2 over the area of a core of radius s / 2
    (it is also taken where it is lower).

    Smaller neighbours are the worse case: a neighbour of radius r needs the angle
    2 asin(r (1 - ratio) / (r_max + r + skin)), which grows with r (mixtures are checked
    against it by brute force in tests/test_sizes.py). Disks that move apart only get more
    room; a blown-up pile overflows, with an error."""
    # in units of r_min (the count depends on the ratios only); absurd size ratios are cut
    # where the count already exceeds any table (it stays finite, as floats)
    q, k = min(r_max / r_min, MAX_RATIO), min(skin / r_min, MAX_RATIO)
    d = q + 1.0 + k
    ring = math.pi / math.asin(min(1.0, (1.0 - overlap_ratio) / d))
    a, s = q + 1.0 - overlap_ratio, 2.0 - overlap_ratio
    area = ((d + 0.5 * s) ** 2 - (a - 0.5 * s) ** 2) / (0.5 * s) ** 2
    zigzag = (2.0 * math.pi / math.acos((a * a + d * d - s * s) / (2.0 * a * d))
              if d - a < s else math.inf)
    return max(1, math.floor(min(max(ring, zigzag), area) + 1e-9))


MAX_RATIO = 1e12  # r_max / r_min and skin / r_min beyond this give the same (huge) bound


def neighbour_bound_3d(r_min: float, r_max: float, skin: float, overlap_ratio: float) -> int:
    """:func:`neighbour_bound` for spheres: neighbours of radius r_min between a and D from the
    centre (as there), at least s apart. Two of them on the sphere of radius D are an angle
    theta = 2 asin(s / 2D) apart (the ring term), so their caps of half-angle theta / 2 do not
    overlap: at most 4 pi / (2 pi (1 - cos(theta / 2))) of them. Also bounded by volume: the
    balls of radius s / 2 around them fill the shell widened by s / 2 at most once. The
    smaller of the two is taken; equal spheres with the default skin get 22 (at most 12
    touch)."""
    q, k = min(r_max / r_min, MAX_RATIO), min(skin / r_min, MAX_RATIO)
    d = q + 1.0 + k
    a, s = q + 1.0 - overlap_ratio, 2.0 - overlap_ratio
    half = math.asin(min(1.0, (1.0 - overlap_ratio) / d))
    caps = 2.0 / (1.0 - math.cos(half))
    volume = ((d + 0.5 * s) ** 3 - max(0.0, a - 0.5 * s) ** 3) / (0.5 * s) ** 3
    return max(1, math.floor(min(caps, volume) + 1e-9))


def neighbour_bound_of(dim: int, r_min: float, r_max: float, skin: float,
                       overlap_ratio: float) -> int:
    """:func:`neighbour_bound` (2D) or :func:`neighbour_bound_3d`."""
    bound = neighbour_bound_3d if dim == 3 else neighbour_bound
    return bound(r_min, r_max, skin, overlap_ratio)


def scene_bound(packing, numerics) -> int:
    """:func:`neighbour_bound` (or, for spheres, :func:`neighbour_bound_3d`) for a seeded
    packing's diameter range, with the scene's skin (``numerics.skin`` largest diameters) and
    ``numerics.max_overlap_ratio``."""
    d_lo, d_hi = packing.diameter_range
    return neighbour_bound_of(packing.dim, 0.5 * d_lo, 0.5 * d_hi, numerics.skin * d_hi,
                              numerics.max_overlap_ratio)
