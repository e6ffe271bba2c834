"""One trajectory frame from a snapshot: the per-disk and per-contact arrays every writer
shares (NumPy only).

Sign conventions (docs/FORMATS.md): ``contact_force`` is the force on disk i from disk j;
the unit normal n points from i to j. The normal force ``fn = -F . n`` is positive in
compression (the normal force is clamped at zero by default, docs/MODEL.md 8.6, so fn >= 0
there). In 2D the tangent is t = perp(n) = (-n_y, n_x) and ``ft = F . t`` is the signed
tangential force on i (positive along t); between spheres (3D) a tangent plane has no one
direction, and ``ft = |F - (F . n) n|`` is the tangential force's magnitude. The branch
vector is x_j - x_i, the minimum image across the seam of a periodic box (docs/MODEL.md
1.8), as the engine's contact table takes it. A frame's vectors have the scene's dimension:
2 for disks, 3 for spheres (whose spins are 3-vectors too).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..analysis.periodic import is_periodic, pair_separation


@dataclass(frozen=True)
class Frame:
    step: int
    time: float  # s
    box: np.ndarray  # (d,) width and height (2D); width, depth and height (3D), m
    ids: np.ndarray  # (N,) i8, 1-based, stable over a run (the disk's slot + 1)
    types: np.ndarray  # (N,) i8, 1 = largest radius, 2 = next, ... (1 for > 8 sizes)
    pos: np.ndarray  # (N, d) m
    vel: np.ndarray  # (N, d) m/s
    omega: np.ndarray  # (N,) rad/s in 2D (about z); (N, 3) in 3D
    radius: np.ndarray  # (N,) m
    mass: np.ndarray  # (N,) kg
    force: np.ndarray  # (N, d) N: the sum of the contact forces (disks and walls) on a disk
    contact_i: np.ndarray  # (M,) dense indices into the disk arrays, i < j
    contact_j: np.ndarray
    contact_force: np.ndarray  # (M, d) N, on i from j
    fn: np.ndarray  # (M,) N, compression positive
    ft: np.ndarray  # (M,) N, signed along t = perp(n) in 2D; its magnitude in 3D
    branch: np.ndarray  # (M, d) m, x_j - x_i (the minimum image when periodic)
    periodic_x: bool = False  # the box wraps in x (no side walls)
    periodic_y: bool = False  # a 3D box wraps in y too (no front and back walls)

    @property
    def n(self) -> int:
        return len(self.radius)

    @property
    def dim(self) -> int:
        """2 (disks) or 3 (spheres)."""
        return len(self.box)


def disk_contact_force(snap: dict) -> np.ndarray:
    """(N, d) sum of the contact forces on each disk: +F on i and -F on j of every pair
    (Newton's third law), plus the wall forces. Gravity and the global damping drag are not
    included (docs/FORMATS.md)."""
    f = np.zeros_like(np.asarray(snap["pos"], dtype=np.float64))
    np.add.at(f, snap["contact_i"], snap["contact_force"])
    np.add.at(f, snap["contact_j"], -np.asarray(snap["contact_force"]))
    np.add.at(f, snap["wall_contact_i"], snap["wall_force"])
    return f


def size_types(radius: np.ndarray, max_types: int = 8) -> np.ndarray:
    """1 for the largest radius, 2 for the next, ...; all 1 when there are more than
    ``max_types`` sizes (a polydisperse particle file)."""
    sizes = np.unique(radius)[::-1]
    if len(sizes) > max_types:
        return np.ones(len(radius), dtype=np.int64)
    return (np.searchsorted(-sizes, -np.asarray(radius)) + 1).astype(np.int64)


def frame_of(snap: dict, ids: np.ndarray | None = None) -> Frame:
    """The frame of a snapshot (``Simulation.snapshot()`` or ``io.load_state``); ``ids``:
    each listed disk's 1-based id (default 1..N)."""
    pos = np.asarray(snap["pos"], dtype=np.float64)
    n = len(pos)
    ids = np.arange(1, n + 1, dtype=np.int64) if ids is None else np.asarray(ids, np.int64)
    if ids.shape != (n,):
        raise ValueError(f"ids has shape {ids.shape}, the snapshot {n} disks")
    box = np.asarray(snap["box"], dtype=np.float64).ravel()
    ci = np.asarray(snap["contact_i"], dtype=np.int64)
    cj = np.asarray(snap["contact_j"], dtype=np.int64)
    cf = np.asarray(snap["contact_force"], dtype=np.float64).reshape(-1, len(box))
    branch = pair_separation(snap, ci, cj)
    dist = np.linalg.norm(branch, axis=1)
    normal = branch / np.where(dist > 0, dist, 1.0)[:, None]
    fn = -np.sum(cf * normal, axis=1)
    if len(box) == 2:
        ft = np.sum(cf * np.stack([-normal[:, 1], normal[:, 0]], axis=1), axis=1)
    else:
        ft = np.linalg.norm(cf + fn[:, None] * normal, axis=1)
    radius = np.asarray(snap["radius"], dtype=np.float64)
    return Frame(
        step=int(snap["step"]), time=float(snap["time"]), box=box, ids=ids,
        types=size_types(radius), pos=pos, vel=np.asarray(snap["vel"], dtype=np.float64),
        omega=np.asarray(snap["omega"], dtype=np.float64), radius=radius,
        mass=np.asarray(snap["mass"], dtype=np.float64), force=disk_contact_force(snap),
        contact_i=ci, contact_j=cj, contact_force=cf, fn=fn, ft=ft, branch=branch,
        periodic_x=is_periodic(snap),
        periodic_y=len(box) == 3 and bool(np.asarray(snap.get("periodic_y", False))))
