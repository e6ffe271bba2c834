"""Fabric of a packing: the contact-normal tensor F = <n (x) n> and its anisotropy.

NumPy in, NumPy out (docs/ANALYSIS.md, section 4). n is the unit normal from disk i to disk j
of each disk-disk contact (to j's nearest image across the seam of a periodic state; the
sign is moot: n (x) n is even); wall contacts are left out by default (their normals are
fixed by the walls, not by the packing). F is symmetric with trace
1; its eigenvalues F1 >= F2 give the anisotropy a = 2 (F1 - F2) / (F1 + F2) (0: isotropic,
2: all normals parallel) and the major eigenvector the principal direction, an angle from
the +x axis in [0, 180) degrees (90: contacts mostly vertical).

The noise floor. With F = I/2 + (1/2) [[C, S], [S, -C]], C and S the means of cos 2 theta
and sin 2 theta over the normals, a = 2 sqrt(C^2 + S^2): even isotropic normals give a > 0.
For M independent isotropic normals 2 M (C^2 + S^2) is chi^2 with two degrees of freedom
(Rayleigh's test for axial data), so P(a > t) = exp(-M t^2 / 4) and the q-quantile of the
isotropic a is sqrt(-4 ln(1 - q) / M): 0.131 at q = 0.95 for M = 700. An anisotropy below
:func:`isotropic_quantile` of its own contact count cannot be told from isotropy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from taichi_dem.analysis.forces import state_array, wall_contact_points
from taichi_dem.analysis.periodic import pair_separation


@dataclass(frozen=True)
class Fabric:
    """tensor (2, 2); anisotropy a; direction_deg of the major axis; n_contacts counted."""

    tensor: np.ndarray
    anisotropy: float
    direction_deg: float
    n_contacts: int


def contact_normals(state, include_walls: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Unit contact normals (M, 2) and the heights of their contact points (M,), m."""
    pos = np.asarray(state["pos"], dtype=float).reshape(-1, 2)
    ci = state_array(state, "contact_i").astype(np.int64)
    cj = state_array(state, "contact_j").astype(np.int64)
    d = pair_separation(state, ci, cj)
    y = 0.5 * (pos[ci, 1] + pos[cj, 1])
    if include_walls:
        wi = state_array(state, "wall_contact_i").astype(np.int64)
        wp = wall_contact_points(state)
        d = np.concatenate([d, wp - pos[wi]])
        y = np.concatenate([y, wp[:, 1]])
    norm = np.linalg.norm(d, axis=1)
    if np.any(norm <= 0):
        raise ValueError("a contact joins two coincident centres: its normal is undefined")
    return d / norm[:, None], y


def fabric_of_normals(n: np.ndarray) -> Fabric:
    """The fabric of unit normals ``n`` (M, 2); NaN for M = 0."""
    n = np.asarray(n, dtype=float).reshape(-1, 2)
    if len(n) == 0:
        nan = float("nan")
        return Fabric(np.full((2, 2), nan), nan, nan, 0)
    f = np.einsum("ka,kb->ab", n, n) / len(n)
    vals, vecs = np.linalg.eigh(f)  # ascending
    f1, f2 = vals[1], vals[0]
    major = vecs[:, 1]
    angle = float(np.degrees(np.arctan2(major[1], major[0])) % 180.0)
    return Fabric(f, float(2.0 * (f1 - f2) / (f1 + f2)), angle, len(n))


def fabric(state, include_walls: bool = False) -> Fabric:
    """The fabric of all contacts of a state (see the module docstring)."""
    return fabric_of_normals(contact_normals(state, include_walls)[0])


def fabric_by_depth(state, edges: np.ndarray, include_walls: bool = False) -> list[Fabric]:
    """The fabric in height bins [edges[k], edges[k+1]) of the contact points (m)."""
    n, y = contact_normals(state, include_walls)
    edges = np.asarray(edges, dtype=float)
    if edges.ndim != 1 or len(edges) < 2 or np.any(np.diff(edges) <= 0):
        raise ValueError("edges must be an increasing 1D array of at least two heights (m)")
    k = np.digitize(y, edges) - 1
    return [fabric_of_normals(n[k == b]) for b in range(len(edges) - 1)]


def isotropic_quantile(n_contacts: int, q: float = 0.95) -> float:
    """The q-quantile of the anisotropy of ``n_contacts`` independent isotropic normals:
    sqrt(-4 ln(1 - q) / M) (the module docstring; the chi^2_2 limit, within 2 % of a
    simulation from M = 50, tests/test_analysis_referee.py). NaN for M = 0."""
    if not 0.0 < q < 1.0:
        raise ValueError(f"quantile must be in (0, 1); got {q}")
    if n_contacts <= 0:
        return float("nan")
    return math.sqrt(-4.0 * math.log1p(-q) / n_contacts)
