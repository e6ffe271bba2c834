"""``[[walls]]``: walls that move at a prescribed velocity or are servo-controlled to a target
force, and the lid (docs/MODEL.md 3.9)."""

from __future__ import annotations

from dataclasses import dataclass

from .checks import _check_number, _choice, _fail, _positive

WALL_IDS = {"left": 0, "right": 1, "bottom": 2, "top": 3}  # taichi_dem.core.walls' ids
WALL_MOTIONS = ("fixed", "velocity", "servo")


@dataclass(frozen=True)
class WallSpec:
    """A wall that moves, or the lid (a ``[[walls]]`` entry; docs/MODEL.md, section 3.9): one
    of the box's walls, or ``top``, a lid at the height ``position`` (m), ``fixed``, at a
    prescribed ``velocity`` (m/s, both components: the normal one moves the plane, the
    tangential one drags the disks' contacts, as a belt), or servo-controlled to push the
    disks with a normal force ``target_force`` (N): its speed along its normal is ``gain``
    (m/s per N) times the force error, at most ``max_speed`` (m/s), plus, with an
    ``integral_time`` T_i > 0 (s), ``gain`` times the error's time integral over T_i (a PI
    controller: no steady lag behind a sample that keeps yielding)."""

    wall: str = "bottom"
    motion: str = "velocity"
    position: float = 0.0  # the lid's height (wall = "top" only), m
    velocity: tuple = (0.0, 0.0)  # velocity motion, m/s
    target_force: float = 0.0  # servo motion: the normal force on the disks, N
    gain: float = 1e-4  # servo motion: m/s per N of force error
    max_speed: float = 0.1  # servo motion: the speed cap, m/s
    integral_time: float = 0.0  # servo motion: the integral term's time T_i, s (0: none)

    def __post_init__(self):
        _choice("walls.wall", self.wall, tuple(WALL_IDS))
        _choice("walls.motion", self.motion, WALL_MOTIONS)
        v = self.velocity
        if isinstance(v, str) or not isinstance(v, (list, tuple)) or len(v) != 2:
            _fail("walls.velocity", v, "must be a pair [vx, vy] of numbers, m/s")
        for c in v:
            _check_number("walls.velocity", c)
        object.__setattr__(self, "velocity", tuple(float(c) for c in v))
        for key in ("target_force", "gain", "max_speed", "position", "integral_time"):
            _check_number(f"walls.{key}", getattr(self, key))
        if self.integral_time < 0:
            _fail("walls.integral_time", self.integral_time, "must be >= 0 s (0: a "
                  "proportional servo)")
        if self.integral_time > 0 and self.motion != "servo":
            _fail("walls.integral_time", self.integral_time, 'is read only with motion = '
                  '"servo"')
        if self.wall == "top":
            _positive("walls.position", self.position, "m (the lid's height)")
        elif self.position != 0.0:
            _fail("walls.position", self.position, 'is read only for wall = "top" (the '
                  "box's own walls stand at x = 0, x = box_width and y = 0)")
        if self.motion == "fixed" and self.velocity != (0.0, 0.0):
            _fail("walls.velocity", self.velocity, 'is read only with motion = "velocity"')
        if self.motion == "servo":
            _positive("walls.target_force", self.target_force, "N")
            _positive("walls.gain", self.gain, "m/s per N")
            _positive("walls.max_speed", self.max_speed, "m/s")
            if self.velocity != (0.0, 0.0):
                _fail("walls.velocity", self.velocity, "is set by the servo (motion = "
                      '"servo"); remove it, or use motion = "velocity"')
        elif self.target_force != 0.0:
            _fail("walls.target_force", self.target_force, 'is read only with motion = '
                  '"servo"')

    @property
    def wall_id(self) -> int:
        return WALL_IDS[self.wall]


def lid_height(cfg) -> float | None:
    """The lid's height (m) if the scene has one (a ``[[walls]]`` entry ``wall = "top"``)."""
    tops = [w.position for w in cfg.walls if w.wall == "top"]
    return tops[0] if tops else None
