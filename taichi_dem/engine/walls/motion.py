"""Moving and servo-controlled walls (``[[walls]]``; docs/MODEL.md, section 3.9), driven from
the host between kernel calls.

A wall with ``motion = "velocity"`` gets its velocity once, at the start; the kernels move
its plane by velocity * dt at the end of every step, for the next step's forces
(:meth:`fields.Walls.move`; one step's lead is given after the priming pass, so the plane is
where it belongs at every force evaluation), and its contacts see that velocity as body j's.
A ``servo`` wall is a stress controller, as in Yade's and LIGGGHTS's servo walls: after every
kernel call (at most ``numerics.steps_per_call`` steps) its normal force on the disks, F, is
summed from the contact table, and its velocity along its outward normal n is set to ``gain (F
- target_force)``, capped at ``max_speed``: it backs off when it pushes too hard and closes in
when too softly; while nothing touches it, it closes in at ``max_speed`` (the approach). With
an ``integral_time`` T_i the speed is ``gain (e + I / T_i)``, I the time integral of the error
e (a PI controller): a proportional servo behind a wall that must keep moving at v lags its
target by v / gain, the integral removes that lag. I is not integrated while the speed is at
its cap or nothing touches the wall (no wind-up), and lives in a field (checkpoints carry it). A
servo wall that leaves the box (it cannot reach its target: nothing in front of it, or a pile
that yields without end) stops the run with a :class:`~taichi_dem.core.errors.SimulationError`.
"""

from __future__ import annotations

import numpy as np

from ...config import WallSpec
from ...core.errors import ConfigError, SimulationError
from ...core.walls import WALL_NAMES, WALL_TOP


class ServoWalls:
    """The host side of the moving walls: ``specs`` (config WallSpec), ``walls`` (the
    fields), the box ((width, height), or (width, depth, height) in 3D, where only the lid
    moves). ``forces()``: each wall's normal force on the disks, N."""

    def __init__(self, specs, walls, box):
        self.specs = tuple(specs)
        self.walls = walls
        self.box = tuple(float(b) for b in box)
        self.home, self.normals = walls.home_planes()
        # The live control of each servo wall, {wall id: target force}, N: a study may retarget
        # a wall (a confining stress times the sample's changing length) or hand it over to a
        # prescribed velocity (:meth:`set_target`, :meth:`set_velocity`).
        self.targets = {s.wall_id: s.target_force for s in self.specs if s.motion == "servo"}
        self.control = {s.wall_id: s for s in self.specs if s.motion == "servo"}
        self._sum = None  # the device reduction of the walls' forces, built on first use

    def start(self) -> None:
        """The prescribed velocities (servo walls start at rest)."""
        for s in self.specs:
            if s.motion == "velocity":
                self.walls.velocity[s.wall_id] = list(s.velocity)

    def lead(self, dt: float) -> None:
        """Move the walls one step ahead after the priming force pass: the kernels move them
        at the end of each step, for the next step's forces, so that the planes are where
        they belong at every force evaluation (between calls the fields hold the planes of
        the time one step on)."""
        for s in self.specs:
            if s.motion == "velocity":
                w = s.wall_id
                o = self.walls.origin[w].to_numpy().astype(np.float64)
                self.walls.origin[w] = list(o + np.asarray(s.velocity) * dt)

    def force_vectors(self, table) -> np.ndarray:
        """(walls, 2) the sum of each wall's contact forces on the disks, N. Summed on the
        device (one small copy per call, not the whole (n, walls) table)."""
        if self._sum is None:
            self._sum = _wall_sums(table)
        return self._sum()

    def forces(self, table) -> np.ndarray:
        """(walls,) the normal force of each wall on the disks (> 0: pushing), N."""
        return -np.sum(self.force_vectors(table) * self.normals, axis=1)

    def set_target(self, wall: int, force: float) -> None:
        """The servo wall ``wall``'s new target normal force, N."""
        if wall not in self.control:
            raise ValueError(f"wall {WALL_NAMES[wall]!r} is not a servo wall")
        self.targets[wall] = float(force)

    def servo(self, wall: int, force: float, gain: float | None = None,
              max_speed: float | None = None, integral_time: float | None = None) -> None:
        """Servo ``wall`` to the normal force ``force`` (N) from now on, with ``gain`` (m/s
        per N), ``max_speed`` (m/s) and ``integral_time`` (s, 0: proportional); None keeps
        the wall's own, or WallSpec's defaults for a wall that was not servoed. Checked as a
        [[walls]] entry is (ConfigError). The integral so far is kept (a new target only)."""
        self._require_moving(WALL_NAMES[wall], "servo")
        lid = self.walls.top if wall == WALL_TOP else 0.0
        old = self.control.get(wall) or WallSpec(wall=WALL_NAMES[wall], motion="servo",
                                                  position=lid, target_force=1.0)
        spec = WallSpec(wall=old.wall, motion="servo", position=old.position,
                        target_force=force,
                        gain=old.gain if gain is None else gain,
                        max_speed=old.max_speed if max_speed is None else max_speed,
                        integral_time=(old.integral_time if integral_time is None
                                       else integral_time))
        if spec.integral_time > 0 and not self.walls.integral:
            raise ConfigError(
                f"wall = {spec.wall!r}: integral_time = {spec.integral_time:g} s needs the "
                "servo integral compiled in; build the scene with a [[walls]] entry whose "
                "integral_time > 0")
        self.control[wall] = spec
        self.targets[wall] = float(spec.target_force)

    def _require_moving(self, name: str, what: str) -> None:
        if not self.walls.moving:
            raise ConfigError(
                f"wall = {name!r}: cannot {what}, this scene compiled no moving walls (their "
                f"motion is compiled in); build it with a walls entry for the wall, "
                f'{{"wall": {name!r}, "motion": "velocity"}} ([[walls]] in TOML)')

    def set_velocity(self, wall: int, velocity) -> None:
        """Drive ``wall`` at ``velocity`` (m/s) from now on (a servo wall stops servoing).
        Only a wall the kernels move (the scene's [[walls]] has moving walls) can move."""
        self._require_moving(WALL_NAMES[wall], "move")
        self.control.pop(wall, None)
        self.targets.pop(wall, None)
        self.walls.velocity[wall] = [float(v) for v in velocity]

    def update(self, sim, elapsed: float) -> None:
        """Set each servo wall's velocity from its force error (and, with an integral term,
        its error integrated over the ``elapsed`` s since the last update); refuse a wall
        that left."""
        if not self.control:
            return
        force = self.forces(sim.table)
        for w, s in self.control.items():
            target = self.targets[w]
            error = force[w] - target
            demand = error
            if s.integral_time > 0:
                held = float(self.walls.servo_integral[w])
                grown = held + error * elapsed
                demand = error + grown / s.integral_time
                if force[w] > 0.0 and abs(s.gain * demand) < s.max_speed:  # no wind-up
                    self.walls.servo_integral[w] = grown
                else:
                    demand = error + held / s.integral_time
            speed = float(np.clip(s.gain * demand, -s.max_speed, s.max_speed))
            if force[w] <= 0.0:  # nothing touches it yet: approach at full speed
                speed = -s.max_speed
            self.walls.velocity[w] = list(speed * self.normals[w])
            self._inside(sim, s, force[w], target)

    def _inside(self, sim, spec, force: float, target: float) -> None:
        w = spec.wall_id
        o = self.walls.origin[w].to_numpy().astype(np.float64)
        n = self.normals[w]
        # the plane's offset along its outward normal from the box's own wall: > 0 outside
        if w == WALL_TOP:  # the lid: within the gridded domain, above the floor
            up = len(self.box) - 1  # y in 2D, z in 3D
            out, across = float(o[up] - self.box[up]), float(o[up]) < 0.0
        else:
            out = float(np.dot(o - self.home[w], n))
            across = -out > (self.box[0] if abs(n[0]) > 0 else self.box[1])
        if out > 0.0 or across:
            raise SimulationError(
                f"step {sim.step}: servo wall {WALL_NAMES[w]!r} cannot reach its target force "
                f"{target:g} N (it pushes {force:.4g} N): it has moved "
                f"{abs(out):.4g} m {'out of' if out > 0 else 'across'} the box; lower "
                f"target_force, give it disks to push, or lower its gain")


def _wall_sums(table):
    """A callable: the walls' forces on the disks summed over the disks, (walls, 2) N, from
    one kernel launch, in f64 and in one fixed order (a servo steered by sums in thread
    order would not rerun bit for bit)."""
    import taichi as ti

    n, n_walls, dim = table.n, table.n_walls, table.dim
    out = ti.Vector.field(dim, ti.f64, shape=n_walls)

    @ti.kernel
    def reduce():
        for w in range(n_walls):
            out[w] = ti.Vector.zero(ti.f64, dim)
        ti.loop_config(serialize=True)  # one order of the sums: a rerun steers the same
        for i in range(n):
            for w in ti.static(range(n_walls)):
                out[w] = out[w] + ti.cast(table.wall_f[i, w], ti.f64)

    def sums() -> np.ndarray:
        reduce()
        return out.to_numpy()

    return sums
