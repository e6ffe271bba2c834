"""The walls: planes given as data, the one place that knows where the walls are.

This package's top level is NumPy only (analysis and rendering import the ids and planes
from here without Taichi); :mod:`taichi_dem.engine.walls.fields` holds them as Taichi fields for
the kernels.

Each wall is a plane with a point ``origin`` on it and the unit ``normal`` that points out of
the box (from a disk towards the wall: the contact normal of docs/MODEL.md, section 3.5), a
velocity (zero for the box's walls; the contact law sees it as body j's velocity), and an
optional gap ``[gap_lo, gap_hi]`` in the coordinate along the wall's tangent ``perp(normal)``
where the wall is absent: the floor's orifice. A disk whose centre crosses a wall through its
gap has left the box: :meth:`fields.Walls.escaped` tells the integrator to park it.

The box is three walls: ``WALL_LEFT`` (x = 0), ``WALL_RIGHT`` (x = W) and ``WALL_BOTTOM`` (y =
0); the top is open unless a scene closes it with a lid, ``WALL_TOP`` (a ``[[walls]]`` entry:
docs/MODEL.md, 3.9), the fourth wall, compiled in only then. Analysis and rendering take the
ids and normals from here. The wall count and the normals are compiled in (the wall loop is
unrolled, and the contact arithmetic with constant normals folds exactly as written out by
hand); positions, velocities and gaps are fields, so they change during a run with no
recompile (a moving or servo wall is a change of its fields; a periodic pair of sides would
replace a pair of walls here and the pair separation in :mod:`taichi_dem.engine.physics.geometry`,
not the force loops). """


import numpy as np

WALL_LEFT, WALL_RIGHT, WALL_BOTTOM, WALL_TOP = 0, 1, 2, 3
WALL_FRONT, WALL_BACK = 4, 5  # 3D only: y = 0 and y = D
N_WALLS = 3  # the open-topped box's walls
MAX_WALLS = 4  # with a lid (a [[walls]] entry wall = "top": a piston, a lid)
N_WALLS_3D = 6  # a 3D box: the lid's row is there, present only with a lid
WALL_NAMES = {WALL_LEFT: "left", WALL_RIGHT: "right", WALL_BOTTOM: "bottom", WALL_TOP: "top"}
WALL_NAMES_3D = {**WALL_NAMES, WALL_FRONT: "front", WALL_BACK: "back"}


def box_planes(width: float, top: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(origins, outward normals), each (N_WALLS, 2), of the open-topped box of ``width`` m;
    with ``top`` (m), (MAX_WALLS, 2), the lid at y = top as well."""
    origins = [[0.0, 0.0], [width, 0.0], [0.0, 0.0]]
    normals = [[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0]]
    if top is not None:
        origins.append([0.0, float(top)])
        normals.append([0.0, 1.0])
    return np.array(origins), np.array(normals)


def box_planes_3d(width: float, depth: float, top: float | None = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(origins, outward normals), each (N_WALLS_3D, 3), of a 3D box of ``width`` (x) and
    ``depth`` (y) m, its floor at z = 0: left, right, bottom, top (the lid at z = ``top``;
    its row is there without a lid, which the engine then leaves out), front (y = 0), back
    (y = depth). The vertical is z; the ids are those of the 2D box, front and back after."""
    z_top = 0.0 if top is None else float(top)
    origins = [[0.0, 0.0, 0.0], [width, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, z_top],
               [0.0, 0.0, 0.0], [0.0, depth, 0.0]]
    normals = [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, 1.0],
               [0.0, -1.0, 0.0], [0.0, 1.0, 0.0]]
    return np.array(origins), np.array(normals)


def planes_of_box(box, top: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The planes of a box (width, height) in 2D (:func:`box_planes`) or (width, depth,
    height) in 3D (:func:`box_planes_3d`)."""
    if len(box) == 3:
        return box_planes_3d(float(box[0]), float(box[1]), top)
    return box_planes(float(box[0]), top)


def planes_of(state) -> tuple[np.ndarray, np.ndarray]:
    """The planes of a state (a snapshot, final.npz): its ``wall_origin`` (the walls where
    they were, moved or not, with a lid if it had one), else the box's."""
    box = np.asarray(state["box"], dtype=float)
    if len(box) == 3:  # spheres: the six rows of a 3D box (the lid's there with or without it)
        origins = np.asarray(state.get("wall_origin", planes_of_box(box)[0]),
                             dtype=float).reshape(-1, 3)
        return origins, planes_of_box(box, float(origins[WALL_TOP, 2]))[1]
    if "wall_origin" in state:
        origins = np.asarray(state["wall_origin"], dtype=float).reshape(-1, 2)
        top = origins[WALL_TOP, 1] if len(origins) > N_WALLS else None
        return origins, box_planes(float(box[0]), top)[1]
    return box_planes(float(box[0]))


def wall_points(wall_id: np.ndarray, disk_pos: np.ndarray, box, origins=None) -> np.ndarray:
    """The foot on its wall's plane of each wall contact's disk centre (NumPy; the contact
    point of force-chain plots): origin + ((x - origin) . t) t, t the wall's tangent.
    ``origins``: the planes' points (:func:`planes_of`), else the box's. In 3D (a box of
    three sides) the foot is x - ((x - origin) . n) n, n the plane's normal."""
    box = np.asarray(box, dtype=float)
    if len(box) == 3:
        if origins is None:
            origins = planes_of_box(box)[0]
        origins = np.asarray(origins, dtype=float).reshape(-1, 3)
        normals = planes_of_box(box, float(origins[WALL_TOP, 2]))[1]
        o, n = origins[wall_id], normals[wall_id]
        return disk_pos - np.sum((disk_pos - o) * n, axis=1)[:, None] * n
    if origins is None:
        origins, normals = box_planes(float(np.asarray(box)[0]))
    else:
        origins = np.asarray(origins, dtype=float).reshape(-1, 2)
        top = origins[WALL_TOP, 1] if len(origins) > N_WALLS else None
        normals = box_planes(float(np.asarray(box)[0]), top)[1]
    o = origins[wall_id]
    t = np.stack([-normals[wall_id, 1], normals[wall_id, 0]], axis=1)  # perp(normal)
    return o + np.sum((disk_pos - o) * t, axis=1)[:, None] * t
