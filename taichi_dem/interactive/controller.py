"""The interactive simulation with no window: run control, live friction, restitution and
gravity, the mouse spring, pouring, the orifice, colour and overlay modes, output files.

Every control of the window is a method here, so all of it runs and is tested headless; the
window (window.py) only turns events into these calls and draws :meth:`Controller.view`.
The physics is the engine's (simulation.py): this module adds no force law, only an external
force on the dragged disk (``state.ext_force``) and parking of disks that leave.
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np

from ..config import SceneConfig, gravity_vector
from ..core.errors import ConfigError, SimulationError
from ..core.sizes import draw_diameters
from ..files import io
from ..setup.scene import initial_disks
from .status import Rate, Status
from .view import COLOUR_MODES, frame_view

STEPS_PER_FRAME_MAX = 20_000
POUR_COUNT = 7  # disks per pour: a hexagon and its centre
POUR_GAP = 1.02  # poured disks start this factor of a largest diameter apart (no overlap)
DRAG_TAU_FRAMES = 4.0  # the mouse spring pulls the disk to the cursor in ~this many frames
DRAG_SPEED_MAX = 2.0  # m/s: the spring never asks for more (a thrown disk would fly out)
DRAG_FORCE_MAX_G = 100.0  # the spring force is capped at this many weights of the disk
ORIFICE_WIDTH_D = 6.0  # default orifice width in largest diameters (a silo flows above ~5 d)
DRAIN_DEPTH_R = 2.0  # a disk this many largest radii below the floor has left: parked
ESCAPE_MARGIN_R = 2.0  # a disk this many largest radii from the domain top is removed


def default_steps_per_frame(n: int) -> int:
    """About 30 ms of stepping per frame on a 2-core laptop CPU (~6e6 particle-steps/s)."""
    return int(min(1000, max(10, 200_000 // max(n, 1))))


def check_scene(cfg: SceneConfig) -> None:
    """ConfigError for a scene the window cannot show (before any kernel: the command checks
    it before ``ti.init``)."""
    if cfg.packing.dim == 3:
        raise ConfigError("packing.dim = 3: the interactive window shows 2D scenes only "
                          "for now (a 3D scene runs with taichi-dem deposit)")


class Controller:
    """One live simulation. ``Controller(cfg, rt, spare=K)``; then ``frame()`` once per drawn
    frame, and the actions below. ``sim`` is the engine's Simulation (``spare`` parked slots
    are the capacity for pouring; ``disks``: initial disks instead of the scene's; ``log``: told
    when the kernels compile, as Simulation's).
    Attributes read by the window: ``paused``, ``steps_per_frame``, ``colour_mode``,
    ``overlay``, ``friction``, ``restitution``, ``tilt`` (degrees), ``orifice`` ((x0, x1) m or
    None), ``grabbed``, ``drained``, ``message``.
    """

    def __init__(self, cfg: SceneConfig, rt, spare: int | None = None,
                 steps_per_frame: int | None = None, out_dir="out/interactive", seed: int = 0,
                 disks=None, clock=time.perf_counter, log=None):
        from ..engine.simulation import Simulation

        check_scene(cfg)
        disks = initial_disks(cfg) if disks is None else disks
        self.n_scene = disks.n
        spare = max(128, self.n_scene // 4) if spare is None else int(spare)
        if spare < 0:
            raise ConfigError(f"spare = {spare}: must be >= 0 (parked slots to pour into)")
        self.spare = spare
        # No sorting by cell under the window (its picks, pours and drains go by id, through
        # the Simulation's public methods, either way; a sort rebuilds the table mid-drag).
        cfg = cfg.replace(numerics={"sort_every": 0})
        self.cfg, self.rt = cfg, rt
        self.sim = Simulation(cfg, rt, disks, spare=spare, orifice_edges=True, log=log)
        self.box = tuple(float(b) for b in self.sim.disks.box)
        radii = self.sim.disks.radius[: self.n_scene]
        self.r_min, self.r_max = float(radii.min()), float(radii.max())
        self._initial = _checkpoint(self.sim)
        self._active = self.sim.state_view().active.copy()
        self.out_dir = Path(out_dir)
        self._rng = np.random.default_rng(seed)
        self._clock = clock
        self._fps, self._sps = Rate(clock), Rate(clock)
        self.paused = False
        self.steps_per_frame = (default_steps_per_frame(self.n_scene) if steps_per_frame is None
                                else self._check_steps(steps_per_frame))
        self.colour_mode, self.overlay = "size", False
        self.friction = cfg.material.mu
        self.restitution = cfg.material.dashpot_restitution()  # what the slider sets
        self.tilt = cfg.run.gravity_angle
        self.grabbed, self.target = None, None
        self.orifice = None
        self.drained = self.escaped = 0
        self.message, self.error = "", None
        self.kinetic_energy = self.sim.kinetic_energy()
        self._movie, self._shots, self._movies = None, 0, 0

    # -- run control --------------------------------------------------------------------

    def frame(self) -> Status:
        """One frame: ``steps_per_frame`` steps unless paused (or stopped by an error)."""
        if not self.paused and self.error is None:
            self._advance(self.steps_per_frame)
        else:
            self._sps.add(0)
        self._fps.add(1)
        return self.status()

    def toggle_pause(self) -> None:
        self.paused = not self.paused

    def single_step(self) -> None:
        """Pause, and advance one frame's worth of steps."""
        self.paused = True
        self._advance(self.steps_per_frame)

    def set_steps_per_frame(self, k: int) -> None:
        self.steps_per_frame = self._check_steps(k)

    def faster(self) -> None:
        self.set_steps_per_frame(min(STEPS_PER_FRAME_MAX, 2 * self.steps_per_frame))

    def slower(self) -> None:
        self.set_steps_per_frame(max(1, self.steps_per_frame // 2))

    @staticmethod
    def _check_steps(k) -> int:
        k = int(k)
        if not 1 <= k <= STEPS_PER_FRAME_MAX:
            raise ConfigError(f"steps per frame = {k}: must lie in [1, {STEPS_PER_FRAME_MAX}]")
        return k

    def _advance(self, steps: int) -> None:
        if self.error is not None:
            return
        sim = self.sim
        try:
            self._apply_drag(steps * self.cfg.run.dt)
            sim.advance(steps)
            self.kinetic_energy = sim.check().kinetic_energy
            self.remove_lost()
        except SimulationError as exc:
            self.error, self.paused = exc, True
            self.message = f"stopped: {exc}; press r to reset"
        self._sps.add(steps)

    def reset(self) -> None:
        """The initial disks again, without recompiling: the step-0 checkpoint restored into
        the same fields (restore_checkpoint), poured disks parked, drained ones back. The controls
        (friction, restitution, tilt, steps per frame, colours) keep their values; the
        orifice closes and the mouse lets go."""
        from ..engine.checkpoint import restore_checkpoint

        sim, ck = self.sim, self._initial
        self.release()
        if self.orifice is not None:
            self.close_orifice()
        scene = np.arange(self.n_scene)
        sim.activate(scene, ck["pos"][scene], radius=ck["radius"][scene])  # radius, mass, on
        if sim.n > self.n_scene:
            sim.park(np.arange(self.n_scene, sim.n))
        restore_checkpoint(sim, ck)  # positions, velocities, forces, history, step, time
        sim.clear_external_forces()
        sim.request_rebuild()  # the neighbour table of these disks
        self._active = sim.state_view().active.copy()
        self.error, self.drained, self.escaped = None, 0, 0
        self.set_friction(self.friction)
        self.set_restitution(self.restitution)
        self.set_tilt(self.tilt)
        self.kinetic_energy = sim.kinetic_energy()
        self.message = "reset to the initial disks"

    # -- material and gravity -------------------------------------------------------------

    def set_friction(self, mu: float) -> None:
        """Disk-disk and disk-wall friction coefficient, live (no recompile)."""
        mu = float(mu)
        self.sim.set_material(mu=mu, mu_wall=mu)
        self.friction = mu

    def set_restitution(self, e: float) -> None:
        """Normal restitution e in (0, 1]: the damping part's restitution itself, or the
        viscoelastic dashpot's zeta_n that restitutes it (``Material.dashpot_for``)."""
        self.sim.set_material(**self.sim.material.dashpot_for(float(e)))
        self.restitution = float(e)

    def set_tilt(self, degrees: float) -> None:
        """Gravity turned from -y towards +x by ``degrees`` (as tilting the box the other
        way), same magnitude as the scene's."""
        a = float(np.clip(degrees, -90.0, 90.0))
        self.sim.set_gravity(*gravity_vector(self.cfg.run.gravity, a))
        self.tilt = a

    # -- the mouse spring -----------------------------------------------------------------

    def pick(self, x: float, y: float) -> int | None:
        """The active disk under (x, y) m (within 1.5 of its radius), or None."""
        view = self.sim.state_view()
        dist = np.linalg.norm(view.pos - np.array([x, y]), axis=1) / view.radius
        dist[~self._active] = np.inf
        i = int(np.argmin(dist))
        return i if dist[i] <= 1.5 else None

    def grab(self, x: float, y: float) -> int | None:
        """Hook the disk under (x, y) to the cursor; returns its id, or None."""
        self.release()
        i = self.pick(x, y)
        if i is not None:
            self.grabbed = i
            self.drag_to(x, y)
        return i

    def drag_to(self, x: float, y: float) -> None:
        """Move the spring's end (kept inside the box)."""
        r = self.r_max
        self.target = (float(np.clip(x, r, self.box[0] - r)),
                       float(np.clip(y, r, self.box[1] - (ESCAPE_MARGIN_R + 2) * r)))

    def release(self) -> None:
        if self.grabbed is not None:
            self.sim.set_external_force(self.grabbed, (0.0, 0.0))
        self.grabbed, self.target = None, None

    def _apply_drag(self, frame_time: float) -> None:
        """The external force on the grabbed disk for the coming steps (held constant over
        them, so the response times are in frames): a velocity servo towards
        ``(target - x) / tau``, capped at DRAG_SPEED_MAX, plus the disk's weight; the force
        capped at DRAG_FORCE_MAX_G weights, so the disk pushes others but cannot smash them."""
        i = self.grabbed
        if i is None:
            return
        view = self.sim.state_view()
        x, v, m = view.pos[i].astype(float), view.vel[i].astype(float), float(view.mass[i])
        tau = DRAG_TAU_FRAMES * frame_time
        v_want = (np.asarray(self.target) - x) / tau
        speed = np.linalg.norm(v_want)
        if speed > DRAG_SPEED_MAX:
            v_want *= DRAG_SPEED_MAX / speed
        g = np.asarray(self.sim.gravity, float)
        force = m * (v_want - v) / (0.5 * tau) - m * g
        f_max = DRAG_FORCE_MAX_G * m * max(self.cfg.run.gravity, 1.0)
        norm = np.linalg.norm(force)
        if norm > f_max:
            force *= f_max / norm
        self.sim.set_external_force(i, force)

    # -- pouring, the orifice, lost disks -------------------------------------------------

    def pour(self, x: float, y: float, count: int = POUR_COUNT) -> int:
        """Up to ``count`` new disks at rest around (x, y) m, in free room only, sizes drawn
        like the scene's; returns how many. Refused (0, with a message) when every slot is in
        use: the capacity is the scene's disks plus ``spare``."""
        free = np.flatnonzero(~self._active)
        if len(free) == 0:
            self.message = (f"pour refused: all {self.sim.n} slots are in use (capacity = "
                            f"{self.n_scene} scene disks + {self.spare} spare; start with a "
                            f"larger --spare, or drain disks through the orifice)")
            return 0
        p = self.cfg.packing
        want = min(int(count), len(free))
        if p.sizes == "bidisperse":
            radius = np.where(self._rng.random(want) < p.large_fraction, p.d_large,
                              p.d_small) / 2
        else:  # within the scene's drawn radii: the contact table is sized for them
            radius = np.clip(draw_diameters(p, want, self._rng) / 2, self.r_min, self.r_max)
        spots = self._free_spots(x, y, want)
        k = len(spots)
        if k == 0:
            self.message = f"no room to pour at ({x:.3f}, {y:.3f}) m"
            return 0
        self.sim.activate(free[:k], spots, radius=radius[:k])
        self._active[free[:k]] = True
        self.message = f"poured {k} disks"
        if want < count:
            self.message += (f" of {count}: capacity reached ({self.sim.n} slots = "
                             f"{self.n_scene} scene disks + {self.spare} spare)")
        elif k < want:
            self.message += f" of {count}: no more room there"
        return k

    def _free_spots(self, x, y, count) -> np.ndarray:
        """Hexagonal lattice points nearest (x, y), inside the box, clear of active disks."""
        a = 2.0 * self.r_max * POUR_GAP
        rings = int(math.ceil(math.sqrt(count))) + 3
        i, j = np.meshgrid(np.arange(-rings, rings + 1), np.arange(-rings, rings + 1))
        pts = np.stack([x + a * (i + 0.5 * j), y + a * math.sqrt(3) / 2 * j], -1).reshape(-1, 2)
        pts = pts[np.argsort(np.linalg.norm(pts - (x, y), axis=1), kind="stable")]
        r = self.r_max
        top = self.box[1] - (ESCAPE_MARGIN_R + 2) * r
        inside = ((pts[:, 0] >= r) & (pts[:, 0] <= self.box[0] - r)
                  & (pts[:, 1] >= r) & (pts[:, 1] <= top))
        pts = pts[inside]
        pos = self.sim.state_view().pos[self._active]
        if len(pos) and len(pts):
            d = np.linalg.norm(pts[:, None, :] - pos[None, :, :], axis=2)
            pts = pts[d.min(axis=1) >= 2.0 * r * POUR_GAP]
        return pts[:count]

    def open_orifice(self, width: float | None = None, centre: float | None = None) -> None:
        """A gap in the floor: [centre - width/2, centre + width/2] m (defaults: the middle,
        ORIFICE_WIDTH_D largest diameters)."""
        width = ORIFICE_WIDTH_D * 2 * self.r_max if width is None else float(width)
        centre = 0.5 * self.box[0] if centre is None else float(centre)
        x0, x1 = max(0.0, centre - width / 2), min(self.box[0], centre + width / 2)
        if not x1 > x0:
            raise ConfigError(f"orifice [{x0:g}, {x1:g}] m is empty")
        self.sim.set_orifice(x0, x1)
        self.orifice = (x0, x1)
        self.message = f"orifice open: x in [{x0:.3f}, {x1:.3f}] m"

    def close_orifice(self) -> None:
        """Close the gap. Disks caught in it (centre over the gap, body through the floor
        line) are on their way out: they are removed, as the closing floor would otherwise
        overlap them by more than the run's guard allows."""
        if self.orifice is None:
            return
        x0, x1 = self.orifice
        view = self.sim.state_view()
        pos, radius = view.pos, view.radius
        caught = self._active & (pos[:, 0] > x0) & (pos[:, 0] < x1) & (pos[:, 1] < radius)
        if caught.any():
            self.sim.park(np.flatnonzero(caught))
            self._active &= ~caught
            self.drained += int(caught.sum())
        self.sim.set_orifice(0.0, 0.0)
        self.orifice = None
        self.message = "orifice closed"

    def toggle_orifice(self) -> None:
        self.close_orifice() if self.orifice is not None else self.open_orifice()

    def remove_lost(self) -> int:
        """Park disks that have left: below the floor by DRAIN_DEPTH_R radii (through the
        orifice; also those the engine parked itself), or near the domain top (thrown out).
        Their slots become free for pouring. Returns how many left now."""
        view = self.sim.state_view()
        active = view.active.copy()
        by_engine = self._active & ~active
        y = view.pos[:, 1]
        below = active & (y < -DRAIN_DEPTH_R * self.r_max)
        above = active & (y > self.box[1] - ESCAPE_MARGIN_R * self.r_max)
        gone = below | above
        if gone.any():
            self.sim.park(np.flatnonzero(gone))
        self._active = active & ~gone
        self.drained += int(by_engine.sum() + below.sum())
        self.escaped += int(above.sum())
        if above.any():
            self.message = f"{int(above.sum())} disk(s) flew out of the top and were removed"
        if self.grabbed is not None and not self._active[self.grabbed]:
            self.release()
        return int((by_engine | gone).sum())

    # -- what to draw ---------------------------------------------------------------------

    def cycle_colour(self) -> None:
        self.colour_mode = COLOUR_MODES[(COLOUR_MODES.index(self.colour_mode) + 1)
                                        % len(COLOUR_MODES)]

    def toggle_overlay(self) -> None:
        self.overlay = not self.overlay

    def view(self) -> dict:
        """What the window draws now (view.frame_view): the active disks, their colour
        values, the overlay's segments, the spring, the orifice, the box."""
        spring = None
        if self.grabbed is not None:
            spring = (self.sim.state_view().pos[self.grabbed].astype(float),
                      np.asarray(self.target, float))
        return frame_view(self.sim, self._active, self.colour_mode, self.overlay,
                          (self.r_min, self.r_max), spring, self.orifice, self.box)

    def status(self) -> Status:
        return Status(int(self._active.sum()), self.sim.time, self.sim.step, self._sps.rate,
                      self._fps.rate, self.kinetic_energy, self.paused, self.steps_per_frame,
                      self.drained, self.recording, self.message)

    # -- screenshots and movies (the window supplies the pixels) ---------------------------

    @property
    def recording(self) -> bool:
        return self._movie is not None

    def screenshot_path(self) -> Path:
        self._shots += 1
        self.out_dir.mkdir(parents=True, exist_ok=True)
        path = self.out_dir / f"screenshot_{self._shots:03d}.png"
        self.message = f"screenshot: {path}"
        return path

    def toggle_recording(self, fps: float = 30) -> None:
        from ..render.movie import MovieWriter

        if self._movie is not None:
            path, frames = self._movie.path, self._movie.n_frames
            self._movie.close()
            self._movie = None
            self.message = f"movie: {path} ({frames} frames)"
            return
        self._movies += 1
        self._movie = MovieWriter(self.out_dir / f"movie_{self._movies:03d}.mp4", fps=fps)
        self.message = f"recording {self._movie.path}"

    def add_movie_frame(self, image: np.ndarray) -> None:
        if self._movie is not None:
            self._movie.append(image)

    def close(self) -> None:
        if self._movie is not None:
            self.toggle_recording()


def _checkpoint(sim) -> dict:
    """The simulation's state as a checkpoint dict in memory (io's format, via a temp file)."""
    from ..engine.checkpoint import save_checkpoint

    with tempfile.TemporaryDirectory(prefix="taichi_dem_") as tmp:
        path = Path(tmp) / "initial.npz"
        save_checkpoint(path, sim)
        return io.load_checkpoint(path)
