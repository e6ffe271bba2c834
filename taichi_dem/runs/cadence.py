"""When a run's callback comes: the steps between movie frames and between callbacks, so that
every frame, trajectory dump, thermo row and check lands on one (docs/FORMATS.md)."""

from __future__ import annotations

import math

from ..config import SceneConfig


def cadence(cfg: SceneConfig) -> tuple[int, int]:
    """(steps between movie frames or 0, steps between callbacks) for a run.

    The callback is where frames are drawn, trajectory frames and thermo rows recorded and
    checkpoints are due (by steps or wall time), so it must come at every one of them and at
    least every ``numerics.check_every`` steps. Frames keep their spacing
    ``run.steps // run.frames`` when its gcd with check_every is not tiny; else the spacing
    is rounded to a multiple of check_every (chunks of a few steps would cost a guard
    reduction each). ``output.dump_every`` and the thermo cadence (:func:`thermo_every`)
    are kept exactly: the callback comes at their gcd with the rest (docs/FORMATS.md says
    to pick divisors)."""
    frame_every, every = _movie_cadence(cfg)
    return frame_every, math.gcd(every, cfg.output.dump_every, thermo_every(cfg))


def thermo_every(cfg: SceneConfig) -> int:
    """Steps between thermo rows: ``output.thermo_every``, or (0) the automatic cadence,
    a multiple of the callbacks the movie and the checks need, whatever the dumps'
    (:meth:`taichi_dem.config.Output.thermo_cadence`)."""
    return cfg.output.thermo_cadence(cfg.max_steps, _movie_cadence(cfg)[1])


def _movie_cadence(cfg: SceneConfig) -> tuple[int, int]:
    check = cfg.numerics.check_every
    if not cfg.run.frames:
        return 0, check
    frame_every = max(1, cfg.max_steps // cfg.run.frames)
    if frame_every <= check:
        return frame_every, frame_every
    g = math.gcd(frame_every, check)
    if 4 * g >= check:
        return frame_every, g
    return max(1, round(frame_every / check)) * check, check
