"""The stress of a 3D pile (spheres, z up) in horizontal slabs, N/m^2, compression positive.

Each contact is a branch, as in 2D (:mod:`taichi_dem.analysis.stress`): from sphere i's centre to
sphere j's (the minimum image across a periodic side), with f the force on i from j, or from a
sphere's centre to its foot on a wall's plane, with f the wall's force on the sphere. A slab
[z0, z1] over the box's floor area A holds the part of each branch that lies inside it, so

    sigma_ab = -(1 / (A h)) sum_c w_c l_a f_b,    h = z1 - z0,

with w_c the fraction of branch c's height range inside the slab (a level branch: 1 if it lies
in the slab). This is Goldhirsch's line-integral stress with a top-hat kernel in z, averaged
over x and y; summed over slabs that span the pile it is the Love-Weber sum.

Its check is Newton's: on every plane at height z the branches that cross it carry the push of
the material below (and of the floor) on the spheres whose centres lie above, so
A sigma_zz(z) equals their weight less the side walls' vertical support of them, less their
m a_z (zero at rest). Averaged over a slab, sphere i counts with the fraction of the slab that
lies below its centre: :attr:`SlabProfile.static` is that sum, from the masses and the wall
forces alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.walls import WALL_BACK, WALL_FRONT, WALL_LEFT, WALL_RIGHT
from .forces import state_array, wall_contact_points
from .periodic import pair_separation

SIDES = (WALL_LEFT, WALL_RIGHT, WALL_FRONT, WALL_BACK)


@dataclass(frozen=True)
class SlabProfile:
    """``edges`` (S + 1,) m, the slabs' bounds in z; ``sigma`` (S, 3, 3) N/m^2, each slab's
    stress (compression positive); ``static`` (S,) N/m^2, what sigma_zz must be at rest: the
    slab-averaged weight of the spheres above, less the side walls' vertical support of
    them, over the floor area; ``area`` m^2, the floor's."""

    edges: np.ndarray
    sigma: np.ndarray
    static: np.ndarray
    area: float

    @property
    def z(self) -> np.ndarray:
        """The slabs' mid-heights, m."""
        return 0.5 * (self.edges[1:] + self.edges[:-1])


def _inside(z_start: np.ndarray, dz: np.ndarray, z0: float, z1: float) -> np.ndarray:
    """The fraction of each branch's height range [z_start, z_start + dz] inside [z0, z1)."""
    lo, hi = np.minimum(z_start, z_start + dz), np.maximum(z_start, z_start + dz)
    span = hi - lo
    covered = np.clip(np.minimum(hi, z1) - np.maximum(lo, z0), 0.0, None)
    level = (z_start >= z0) & (z_start < z1)
    return np.where(span > 0, covered / np.where(span > 0, span, 1.0), level.astype(float))


def slab_stress(state, edges) -> SlabProfile:
    """The stress in the slabs between consecutive ``edges`` (m, increasing) of a 3D state."""
    box = np.asarray(state["box"], dtype=float).ravel()
    if len(box) != 3:
        raise ValueError("slab_stress: a 3D state (spheres) is needed; a 2D one has "
                         "taichi_dem.analysis.stress")
    edges = np.asarray(edges, dtype=float)
    if edges.ndim != 1 or len(edges) < 2 or np.any(np.diff(edges) <= 0):
        raise ValueError(f"slab edges must increase, at least two of them; got {edges}")
    pos = np.asarray(state["pos"], dtype=float).reshape(-1, 3)
    ci = state_array(state, "contact_i").astype(np.int64)
    cj = state_array(state, "contact_j").astype(np.int64)
    wall_i = state_array(state, "wall_contact_i").astype(np.int64)
    wall_id = state_array(state, "wall_id").astype(np.int64)
    wall_force = state_array(state, "wall_force").reshape(-1, 3)
    start = np.concatenate([pos[ci], pos[wall_i]])
    branch = np.concatenate([pair_separation(state, ci, cj).reshape(-1, 3),
                             wall_contact_points(state) - pos[wall_i]])
    force = np.concatenate([state_array(state, "contact_force").reshape(-1, 3), wall_force])
    dyad = branch[:, :, None] * force[:, None, :]  # l (x) f of each branch
    area = float(box[0] * box[1])
    g = float(np.linalg.norm(np.asarray(state["gravity"], dtype=float)))
    # each sphere's own load on the planes below its centre: its weight less the side walls'
    # vertical push on it
    load = np.asarray(state["mass"], dtype=float) * g
    side = np.isin(wall_id, SIDES)
    np.subtract.at(load, wall_i[side], wall_force[side, 2])
    sigma = np.empty((len(edges) - 1, 3, 3))
    static = np.empty(len(edges) - 1)
    for s, (z0, z1) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
        h = z1 - z0
        w = _inside(start[:, 2], branch[:, 2], z0, z1)
        sigma[s] = -np.einsum("c,cab->ab", w, dyad) / (area * h)
        static[s] = float(np.sum(load * np.clip((pos[:, 2] - z0) / h, 0.0, 1.0))) / area
    return SlabProfile(edges, sigma, static, area)
