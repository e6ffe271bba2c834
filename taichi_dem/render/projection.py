"""A 3D state seen from the front, as the 2D figures draw it: the spheres' centres projected
onto the x-z plane (z up), ordered far to near, so that each sphere is drawn over those
behind it (the painter's algorithm: a picture of the pile's front face and of the spheres
seen through the gaps).

What a projection cannot show is left out: the contacts (a 3D force chain is a picture of a
slice, not of a projection) and the walls' forces. The 2D figure code then draws the pile
unchanged: the box it gets is (width, height).
"""

from __future__ import annotations

import numpy as np

PER_SPHERE = ("pos", "vel", "omega", "radius", "mass")


def is_3d(state) -> bool:
    """Whether a state (a snapshot, a final.npz) holds spheres: a 3-component box."""
    return len(np.asarray(state["box"]).ravel()) == 3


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
    order = front_order(state["pos"])
    view = {k: np.asarray(state[k])[order] for k in PER_SPHERE if k in state}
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
    for key in ("contact_i", "contact_j", "wall_contact_i", "wall_id"):
        view[key] = np.zeros(0, np.int64)
    view["contact_force"] = np.zeros((0, 2))
    view["wall_force"] = np.zeros((0, 2))
    return view
