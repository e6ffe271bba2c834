"""Periodic sides in the analysis and the pictures: the minimum image (docs/MODEL.md 1.8).

A state of a scene with ``packing.periodic_x = true`` carries ``periodic_x`` (a 0-d bool,
docs/FORMATS.md); x then wraps at the box width W and the two disks of a contact across the
seam sit near x = 0 and x = W. Their separation is the minimum image, dx - W round(dx / W),
as the engine's contact table takes it (``geometry.periodic_separation``). A state without
the key (an older file, a LAMMPS import) has side walls. NumPy in, NumPy out.
"""

from __future__ import annotations

import numpy as np


def is_periodic(state) -> bool:
    """Whether the state's box wraps in x (``state["periodic_x"]``; absent: False)."""
    flag = state.get("periodic_x") if hasattr(state, "get") else None
    return bool(np.asarray(flag).item()) if flag is not None else False


def period_x(state) -> float:
    """The period in x of the state, m: the box width W when periodic, else 0 (no wrap)."""
    return float(np.asarray(state["box"])[0]) if is_periodic(state) else 0.0


def minimum_image(d, period: float) -> np.ndarray:
    """Separations ``d`` (..., 2), m, with x reduced to its minimum image over ``period``
    (|dx| <= period / 2); ``period`` 0: ``d`` unchanged (a walled box)."""
    d = np.array(d, dtype=float)
    if period > 0:
        d[..., 0] -= period * np.round(d[..., 0] / period)
    return d


def pair_separation(state, ci, cj) -> np.ndarray:
    """x_j - x_i of each pair (M, 2), m: the branch vector, the minimum image when periodic
    (a 3D state's, (M, 3), in y as well where its ``periodic_y`` says so)."""
    box = np.asarray(state["box"], dtype=float).ravel()
    pos = np.asarray(state["pos"], dtype=float).reshape(-1, len(box))
    d = minimum_image(pos[np.asarray(cj, np.int64)] - pos[np.asarray(ci, np.int64)],
                      period_x(state))
    if len(box) == 3 and bool(np.asarray(state.get("periodic_y", False))):
        d[..., 1] -= box[1] * np.round(d[..., 1] / box[1])
    return d


def split_at_seam(p0, p1, period: float):
    """Segments p0[k] -> p1[k] (M, 2) cut where they cross the seam x = 0 or x = ``period``.

    p0 must lie in [0, period] and p1 = p0 + a minimum-image separation (so |p1 - p0| in x is
    at most period / 2): a segment leaving the box ends at the box edge, and its rest is
    drawn from the opposite edge, shifted by one period, so every piece lies in
    [0, period] and the pieces' lengths add up to the segment's. ``period`` 0: no cut.
    Returns ``(q0, q1, owner)``: the pieces (M', 2) and the segment each came from (M',).
    """
    p0 = np.asarray(p0, dtype=float).reshape(-1, 2)
    p1 = np.asarray(p1, dtype=float).reshape(-1, 2)
    owner = np.arange(len(p0))
    if not period > 0:
        return p0, p1, owner
    out = np.flatnonzero((p1[:, 0] > period) | (p1[:, 0] < 0.0))
    if out.size == 0:
        return p0, p1, owner
    a, b = p0[out], p1[out]
    edge = np.where(b[:, 0] > period, period, 0.0)
    t = (edge - a[:, 0]) / (b[:, 0] - a[:, 0])  # b[:, 0] != a[:, 0]: b is outside, a inside
    cross = a + t[:, None] * (b - a)
    cross[:, 0] = edge  # exactly on the edge, whatever the round-off of t
    shift = np.where(b[:, 0] > period, -period, period)[:, None] * np.array([1.0, 0.0])
    q0, q1 = p0.copy(), p1.copy()
    q1[out] = cross
    q0 = np.concatenate([q0, cross + shift])
    q1 = np.concatenate([q1, b + shift])
    return q0, q1, np.concatenate([owner, out])


def seam_images(pos, radius, period: float) -> tuple[np.ndarray, np.ndarray]:
    """The images across the seam of the disks that straddle it: a disk reaching past x = 0
    is repeated at x + period, one reaching past x = period at x - period, so a picture
    clipped to [0, period] tiles. Returns the image indices (K,) and their centres (K, 2);
    none for ``period`` 0."""
    pos = np.asarray(pos, dtype=float).reshape(-1, 2)
    radius = np.asarray(radius, dtype=float).ravel()
    if not period > 0 or len(pos) == 0:
        return np.zeros(0, np.int64), np.zeros((0, 2))
    low = np.flatnonzero(pos[:, 0] - radius < 0.0)
    high = np.flatnonzero(pos[:, 0] + radius > period)
    which = np.concatenate([low, high])
    centres = pos[which].copy()
    centres[: len(low), 0] += period
    centres[len(low):, 0] -= period
    return which, centres
