"""A 3D state seen from the front, as the 2D figures draw it: the spheres' centres projected
onto the x-z plane (z up), ordered far to near, so that each sphere is drawn over those
behind it (the painter's algorithm: a picture of the pile's front face and of the spheres
seen through the gaps).

What a projection cannot show is left out: the contacts (a 3D force chain is a picture of a
slice, not of a projection) and the walls' forces. The 2D figure code then draws the pile
unchanged: the box it gets is (width, height). :func:`slice_view` is that slice: the spheres
whose centres lie in a slab about the mid-depth plane, with the contacts between them and
their contacts with the floor, the side walls and a lid, seen from the front.
"""

from __future__ import annotations

import numpy as np

from ..analysis.forces import dimension
from ..analysis.periodic import pair_separation
from ..core.walls import planes_of

PER_SPHERE = ("pos", "vel", "omega", "radius", "mass")


def is_3d(state) -> bool:
    """Whether a state (a snapshot, a final.npz) holds spheres: a 3-component box."""
    return dimension(state) == 3


def front_order(pos: np.ndarray) -> np.ndarray:
    """The spheres' order for drawing from the front (a viewer at y = -infinity): far (large
    y) first."""
    return np.argsort(-np.asarray(pos)[:, 1], kind="stable")


def side_view(state) -> dict:
    """The 2D state of the front view of a 3D ``state``: per sphere ``pos`` (N, 2) = (x, z),
    ``vel`` (x, z components), the others as they are, far to near; ``box`` (width,
    height); no contacts. A 2D state is returned as it is."""
    if not is_3d(state):
        return state
    view = _front(state, front_order(state["pos"]))
    for key in ("contact_i", "contact_j", "wall_contact_i", "wall_id"):
        view[key] = np.zeros(0, np.int64)
    view["contact_force"] = np.zeros((0, 2))
    view["wall_force"] = np.zeros((0, 2))
    return view


FRONT_VISIBLE_WALLS = (0, 1, 2, 3)  # left, right, bottom, top: planes seen edge-on from the front


def slab_half_width(state) -> float:
    """The default half width of :func:`slice_view`'s slab: one mean sphere diameter."""
    return 2.0 * float(np.mean(np.asarray(state["radius"], dtype=float)))


def slice_view(state, half_width: float | None = None) -> dict:
    """The 2D state of a slab of a 3D ``state``: the spheres whose centres lie within
    ``half_width`` (default :func:`slab_half_width`) of the mid-depth plane y = D / 2,
    projected onto x-z as :func:`side_view` projects them; the contacts whose two spheres
    both lie in the slab, and the slab spheres' contacts with the left, right, bottom and top
    walls. Each contact's force becomes a 2D vector of the same magnitude |F| along the
    projected branch (towards the other body if the contact pulls, F . b > 0 in 3D, away
    from it if it pushes): what the force-chain figure reads (its width and colour), whatever
    the force's angle out of the page. ``slab_half_width`` and ``slab_count`` say which slab
    it is."""
    if not is_3d(state):
        raise ValueError("slice_view takes a 3D state (a 3-component box)")
    pos = np.asarray(state["pos"], dtype=float)
    box = np.asarray(state["box"], dtype=float).ravel()
    h = slab_half_width(state) if half_width is None else float(half_width)
    keep = np.flatnonzero(np.abs(pos[:, 1] - 0.5 * box[1]) < h)
    new_index = np.full(len(pos), -1, np.int64)
    new_index[keep] = np.arange(len(keep))
    view = _front(state, keep)
    ci = np.asarray(state["contact_i"], dtype=np.int64)
    cj = np.asarray(state["contact_j"], dtype=np.int64)
    both = (new_index[ci] >= 0) & (new_index[cj] >= 0)
    branch = pair_separation(state, ci[both], cj[both])
    view["contact_i"], view["contact_j"] = new_index[ci[both]], new_index[cj[both]]
    view["contact_force"] = _along(np.asarray(state["contact_force"], float)[both], branch,
                                   branch[:, [0, 2]])
    wi = np.asarray(state["wall_contact_i"], dtype=np.int64)
    wid = np.asarray(state["wall_id"], dtype=np.int64)
    seen = (new_index[wi] >= 0) & np.isin(wid, FRONT_VISIBLE_WALLS)
    towards = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])
    d = towards[wid[seen]]  # from the sphere towards its wall
    view["wall_contact_i"], view["wall_id"] = new_index[wi[seen]], wid[seen]
    view["wall_force"] = _along(np.asarray(state["wall_force"], float)[seen], d, d[:, [0, 2]])
    # the left, right, bottom and top walls where they were, seen edge-on: (x, z) of each
    view["wall_origin"] = planes_of(state)[0][list(FRONT_VISIBLE_WALLS)][:, [0, 2]]
    view["slab_half_width"] = np.float64(h)
    view["slab_count"] = np.int64(len(keep))
    return view


def _front(state, spheres: np.ndarray) -> dict:
    """The 2D state of the listed ``spheres`` of a 3D state seen from the front: their
    per-sphere arrays in that order, positions and velocities (x, z), the box (width,
    height), gravity (x, z), no contacts yet."""
    view = {k: np.asarray(state[k])[spheres] for k in PER_SPHERE if k in state}
    view["pos"] = view["pos"][:, [0, 2]]
    if "vel" in view:
        view["vel"] = view["vel"][:, [0, 2]]
    box = np.asarray(state["box"], dtype=float).ravel()
    view["box"] = np.array([box[0], box[2]])
    view["periodic_x"] = np.bool_(bool(np.asarray(state.get("periodic_x", False))))
    view["vertical_axis"] = "z"
    if "gravity" in state:
        g = np.asarray(state["gravity"], dtype=float).ravel()
        view["gravity"] = np.array([g[0], g[-1]])
    return view


def _along(force: np.ndarray, towards: np.ndarray, towards_2d: np.ndarray) -> np.ndarray:
    """|F| along the unit 2D ``towards_2d``, signed: + where F . towards > 0 (a pull)."""
    force = force.reshape(-1, 3)
    mag = np.linalg.norm(force, axis=1)
    sign = np.where(np.einsum("ij,ij->i", force, towards) > 0.0, 1.0, -1.0)
    length = np.linalg.norm(towards_2d, axis=1)
    unit = towards_2d / np.where(length > 0, length, 1.0)[:, None]
    return (sign * mag)[:, None] * unit
