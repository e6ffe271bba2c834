"""A wall by its name: where it is, what force it exerts, and its motion set from a script
(``Simulation.wall(name)``; docs/API.md). The host side only: each property reads the walls'
fields or sums the contact table's wall forces (one small kernel), each control writes the
fields between kernel calls, as the servo walls of :mod:`.motion` do.

Names are those of :data:`taichi_dem.core.walls.WALL_NAMES`: ``left`` (x = 0), ``right``
(x = box width), ``bottom`` (y = 0) and ``top`` (the lid, only in a scene with a ``[[walls]]``
entry ``wall = "top"``); a periodic box has no side walls.
"""

from __future__ import annotations

import difflib

import numpy as np

from ...core.errors import ConfigError
from ...core.walls import WALL_NAMES, WALL_NAMES_3D, WALL_TOP


def present_names(walls) -> tuple[str, ...]:
    """The names of the walls a scene has, in id order (a 3D box's front and back too)."""
    return tuple(WALL_NAMES_3D[w] for w in range(walls.n) if walls.present[w])


def wall_id(walls, name) -> int:
    """The id of the wall called ``name``; ConfigError naming it and the scene's walls."""
    names = present_names(walls)
    if isinstance(name, str) and name in names:
        return next(w for w, n in WALL_NAMES_3D.items() if n == name)
    why = ""
    if name == WALL_NAMES[WALL_TOP]:
        why = ('this scene has no lid: give it a walls entry {"wall": "top", "position": '
               'HEIGHT} ([[walls]] in TOML)')
    elif name in WALL_NAMES.values():
        why = "a periodic box (packing.periodic_x) has no side walls"
    else:
        hint = difflib.get_close_matches(str(name), names, n=1)
        why = f"did you mean {hint[0]!r}?" if hint else ""
    raise ConfigError(f"wall = {name!r}: not a wall of this scene; its walls are "
                      f"{', '.join(names)}" + (f" ({why})" if why else ""))


class Wall:
    """One wall of a running :class:`~taichi_dem.engine.simulation.Simulation`, by name.

    Read: ``position`` (m: x of a side wall, y of the floor and the lid), ``origin`` (2,) m,
    ``velocity`` (2,) m/s, ``force`` (N, its normal force on the disks, > 0 pushing),
    ``force_vector`` (2,) N, ``servo_target`` (N, or None). Set (between steps, no
    recompile): :meth:`move`, :meth:`servo`, :meth:`stop`, :meth:`place`."""

    def __init__(self, sim, name: str):
        self._sim = sim
        self.name = name
        self.id = wall_id(sim.walls, name)
        self._axis = int(np.argmax(np.abs(sim.servo.normals[self.id])))  # the normal's axis

    def __repr__(self) -> str:
        return (f"Wall({self.name!r}, position={self.position:.6g} m, "
                f"force={self.force:.6g} N)")

    @property
    def origin(self) -> np.ndarray:
        """(2,) m, a point of the plane, where the next step's forces will see it (a wall
        moving at v stands v dt ahead of the last step's plane between calls)."""
        return self._sim.walls.origin[self.id].to_numpy().astype(np.float64)

    @property
    def position(self) -> float:
        """The plane's coordinate along its normal, m: x for left and right, y for bottom
        and top (as :attr:`origin`)."""
        return float(self.origin[self._axis])

    @property
    def velocity(self) -> np.ndarray:
        """(2,) m/s, the velocity the kernels move the plane at (zero for a fixed wall)."""
        if not self._sim.walls.moving:
            return np.zeros(self._sim.dim)
        return self._sim.walls.velocity[self.id].to_numpy().astype(np.float64)

    @property
    def force_vector(self) -> np.ndarray:
        """(2,) N, the sum of this wall's contact forces on the disks at the last step."""
        return self._sim.servo.force_vectors(self._sim.table)[self.id]

    @property
    def force(self) -> float:
        """N, the normal force this wall exerts on the disks at the last step (> 0: it
        pushes them; the weight a floor carries)."""
        return float(self._sim.servo.forces(self._sim.table)[self.id])

    @property
    def servo_target(self) -> float | None:
        """The target force of a servo-controlled wall, N; None for any other wall."""
        return self._sim.servo.targets.get(self.id)

    def move(self, velocity) -> None:
        """Move the plane at ``velocity`` = (vx, vy) m/s from the next step on (the normal
        component moves it, the tangential one drags its contacts, as a belt); a servo wall
        stops servoing. Needs a scene built with a moving or servo entry for some wall. 2D
        only: a 3D lid is servoed or stopped (:meth:`servo`, :meth:`stop`)."""
        if self._sim.walls.dim != 2:
            raise ConfigError(f"wall = {self.name!r}: a 3D scene's lid is servoed or stopped, "
                              "not driven at a velocity (2D only for now)")
        self._sim.servo.set_velocity(self.id, _pair("velocity", velocity))

    def stop(self) -> None:
        """Stop the wall where it is (velocity zero; a servo wall stops servoing)."""
        self._sim.servo.set_velocity(self.id, (0.0,) * self._sim.walls.dim)

    def servo(self, target_force: float, gain: float | None = None,
              max_speed: float | None = None, integral_time: float | None = None) -> None:
        """Servo the wall to push the disks with ``target_force`` N along its normal: its
        speed is ``gain`` (m/s per N) times the force error, at most ``max_speed`` (m/s),
        plus with ``integral_time`` T_i > 0 s the error's integral over T_i (docs/MODEL.md
        3.9); None keeps the wall's own (or, for a wall that was not servoed, the [[walls]]
        defaults 1e-4 m/s per N, 0.1 m/s and no integral term)."""
        self._sim.servo.servo(self.id, target_force, gain, max_speed, integral_time)

    def place(self, position: float) -> None:
        """Put the plane at ``position`` m (x of a side wall, y of the floor or lid) at
        once, for the next step (a floor lowered in small moves; a jump into the disks
        makes a force spike)."""
        o = self.origin
        o[self._axis] = _number("position", position)
        self._sim.walls.origin[self.id] = list(o)


def _number(key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
            or not np.isfinite(value):
        raise ConfigError(f"{key} = {value!r}: must be a finite number")
    return float(value)


def _pair(key: str, value) -> tuple[float, float]:
    if isinstance(value, str) or np.ndim(value) != 1 or len(value) != 2:
        raise ConfigError(f"{key} = {value!r}: must be a pair [vx, vy] of numbers, m/s")
    return _number(key, value[0]), _number(key, value[1])
