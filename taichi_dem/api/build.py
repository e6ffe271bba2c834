"""The functions behind :mod:`taichi_dem.api`: Taichi started, a scene from arrays, the
engine built for it, a run in chunks with a callback, disks poured into parked slots.

Every value goes through the checks of the TOML path (the config dataclasses, the particle
file's checks, the critical time step), so a bad one raises the same one-line ConfigError.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from ..config import SceneConfig, WallSpec, preset
from ..core.errors import ConfigError
from ..setup.scene import Disks, check_disks, disks_from_arrays

# The scene a script's values change: the small preset (the paper's law, disks, dt).
BASE = "small"


@dataclass(frozen=True)
class Scene:
    """A scene to build: ``config`` (every value but the disks) and ``disks`` (the initial
    disks, or None: the config's own seeded packing)."""

    config: SceneConfig
    disks: Disks | None = None


def init(arch: str = "cpu", precision: str = "f64", threads: int | None = None):
    """Start Taichi on ``arch`` (cpu, gpu, cuda, vulkan, ...) in ``precision`` (f64, mixed,
    f32) with at most ``threads`` CPU threads; returns the runtime :func:`simulation` takes.
    Call it once per process, before building a simulation (a GPU arch that is not there is
    a ConfigError, never a silent CPU run)."""
    from ..engine.backend.runtime import init as init_runtime

    return init_runtime(arch, precision, threads)


def scene(pos, radius, box, vel=None, omega=None, *, material: dict | None = None,
          walls=(), gravity: float | None = None, dt: float | None = None,
          numerics: dict | None = None, model: dict | None = None, name: str = "script",
          base: str | SceneConfig = BASE) -> Scene:
    """A scene of the disks given as arrays: ``pos`` (N, 2) m, ``radius`` (N,) or one
    number (m), ``box`` (width, height) m (walls at x = 0, x = width, y = 0; the height is
    the gridded domain's), ``vel`` (N, 2) m/s, ``omega`` (N,) rad/s (default 0).

    ``material``, ``numerics``, ``model``: dicts of the keys of the TOML tables
    (docs/MODEL.md; e.g. ``{"mu": 0.5}``); ``walls``: ``[[walls]]`` entries as dicts (or
    WallSpec), e.g. ``{"wall": "top", "position": 0.2, "motion": "velocity"}`` for a lid
    the script will move or servo; ``gravity`` (m/s^2, along -y) and ``dt`` (s) override
    the base scene's (``base``: a preset name or a SceneConfig; default the small preset:
    the paper's law, g = 9.81, dt = 5e-6 s). Raises ConfigError for a bad value, a disk
    outside the box or in the lid, or disks that overlap."""
    cfg = preset(base) if isinstance(base, str) else base
    if not isinstance(cfg, SceneConfig):
        raise ConfigError(f"base = {base!r}: a preset name or a SceneConfig")
    disks = disks_from_arrays(pos, radius, box, vel, omega)
    run = {k: v for k, v in (("gravity", gravity), ("dt", dt)) if v is not None}
    specs = [_wall_dict(w) for w in walls]
    cfg = cfg.replace(material=material or {}, numerics=numerics or {}, model=model or {},
                      run=run, walls=specs,
                      packing={"box_width": disks.box[0], "box_height": disks.box[1]})
    cfg = replace(cfg, name=name)  # checked as the TOML's name is (__post_init__)
    check_disks(disks, cfg)
    return Scene(cfg, disks)


def _wall_dict(w) -> dict:
    if isinstance(w, WallSpec):
        return asdict(w)
    if not isinstance(w, dict):
        raise ConfigError(f"walls entry {w!r}: must be a dict of [[walls]] keys (wall, motion, "
                          f"position, velocity, target_force, gain, max_speed) or a WallSpec")
    return dict(w)


def simulation(what: Scene | SceneConfig, rt, spare: int = 0, log=None):
    """The engine for ``what`` (a :func:`scene`, or a SceneConfig: its seeded disks) on the
    runtime ``rt`` of :func:`init`: a :class:`~taichi_dem.engine.simulation.Simulation`.
    ``spare``: parked slots beyond the scene's disks, for :func:`pour`. ``log``: a
    ``log(msg)`` callable that hears when the kernels compile (seconds from a cold cache)."""
    from ..engine.simulation import Simulation

    if isinstance(what, SceneConfig):
        what = Scene(what)
    if not isinstance(what, Scene):
        raise ConfigError(f"simulation needs a Scene (api.scene) or a SceneConfig, not "
                          f"{type(what).__name__}")
    if not (isinstance(spare, int) and not isinstance(spare, bool) and spare >= 0):
        raise ConfigError(f"spare = {spare!r}: must be an integer >= 0 (parked slots)")
    return Simulation(what.config, rt, what.disks, spare=spare, log=log)


def run(sim, steps: int, every: int = 0, callback=None, settle_ke: float = 0.0,
        progress: bool = False):
    """Run ``steps`` steps; call ``callback(step, view)`` at every step that is a multiple
    of ``every`` (counted from step 0, as the command line's outputs are) and once more at
    the end if the run ends between them (with ``every`` = 0: at the end only); ``view`` is
    the disks at that step in the order of the ids
    (:class:`~taichi_dem.engine.views.StateView`). A callback may change the simulation
    (gravity, material, walls, pour); if it returns True the run stops there. With
    ``settle_ke`` > 0 (J per disk) the run also stops once settled. Returns the RunResult
    (steps done, wall time s, settled, stopped)."""
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
        raise ConfigError(f"steps = {steps!r}: must be an integer >= 0")
    if isinstance(every, bool) or not isinstance(every, int) or every < 0:
        raise ConfigError(f"every = {every!r}: must be an integer >= 0 steps (0: no callback)")
    if callback is not None and not callable(callback):
        raise ConfigError(f"callback = {callback!r}: must be callable as callback(step, view)")
    asked = {"stop": False, "at": None}

    def on_chunk(s):
        asked["at"] = s.step
        if callback is not None and callback(s.step, s.state_view()) is True:
            asked["stop"] = s.stop_requested = True

    try:
        result = sim.run(steps, settle_ke=settle_ke, callback=on_chunk,
                         callback_every=every, progress=progress)
        if callback is not None and steps and asked["at"] != sim.step and not result.stopped:
            on_chunk(sim)  # the end, off the cadence
        return result
    finally:
        if asked["stop"]:
            sim.stop_requested = False


def pour(sim, pos, vel=None, radius=None) -> np.ndarray:
    """Put new disks in play at ``pos`` (k, 2) m with ``vel`` (k, 2) m/s and ``radius``
    (k,) or one number (m; default the scene's largest; it must lie within the scene's
    radii), in the lowest parked slots; returns their ids. ConfigError if fewer than k
    slots are parked (build the simulation with ``spare``)."""
    pos = np.asarray(pos, dtype=np.float64).reshape(-1, 2)
    free = sim.free_slots()
    if len(pos) > len(free):
        need = sim.n - sim.n_scene + len(pos) - len(free)
        raise ConfigError(f"pour: {len(pos)} disks asked, {len(free)} parked slots free; "
                          f"build the simulation with spare >= {need}")
    ids = free[:len(pos)]
    sim.activate(ids, pos, vel, radius)
    return ids
