"""The walls: planes given as data, the one place that knows where the walls are.

This package's top level is NumPy only (analysis and rendering import the ids and planes
from here without Taichi); :mod:`taichi_dem.walls.fields` holds them as Taichi fields for
the kernels.

Each wall is a plane with a point ``origin`` on it and the unit ``normal`` that points out of
the box (from a disk towards the wall: the contact normal of docs/MODEL.md, section 3.5), a
velocity (zero for the box's walls; the contact law sees it as body j's velocity), and an
optional gap ``[gap_lo, gap_hi]`` in the coordinate along the wall's tangent ``perp(normal)``
where the wall is absent: the floor's orifice. A disk whose centre crosses a wall through its
gap has left the box: :meth:`fields.Walls.escaped` tells the integrator to park it.

The box of every scene so far is three walls: ``WALL_LEFT`` (x = 0), ``WALL_RIGHT`` (x = W) and
``WALL_BOTTOM`` (y = 0); the top is open. Analysis and rendering take the ids and normals from
here. The wall count and the normals are compiled in (the wall loop is unrolled, and the
contact arithmetic with constant normals folds exactly as written out by hand); positions,
velocities and gaps are fields, so they change during a run with no recompile (a moving or
servo wall is a change of its fields; a periodic pair of sides would replace a pair of walls
here and the pair separation in :mod:`taichi_dem.geometry`, not the force loops).
"""


import numpy as np

WALL_LEFT, WALL_RIGHT, WALL_BOTTOM = 0, 1, 2
N_WALLS = 3
WALL_NAMES = {WALL_LEFT: "left", WALL_RIGHT: "right", WALL_BOTTOM: "bottom"}


def box_planes(width: float) -> tuple[np.ndarray, np.ndarray]:
    """(origins, outward normals), each (N_WALLS, 2), of the open-topped box of ``width`` m."""
    origins = np.array([[0.0, 0.0], [width, 0.0], [0.0, 0.0]])
    normals = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0]])
    return origins, normals


def wall_points(wall_id: np.ndarray, disk_pos: np.ndarray, box) -> np.ndarray:
    """The foot on its wall's plane of each wall contact's disk centre (NumPy; the contact
    point of force-chain plots): origin + ((x - origin) . t) t, t the wall's tangent."""
    origins, normals = box_planes(float(np.asarray(box)[0]))
    o = origins[wall_id]
    t = np.stack([-normals[wall_id, 1], normals[wall_id, 0]], axis=1)  # perp(normal)
    return o + np.sum((disk_pos - o) * t, axis=1)[:, None] * t
