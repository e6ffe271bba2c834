"""Mobilising a settled column's wall friction upward, as Janssen's law assumes.

A column dropped from a lattice lands all at once; the compacted grains spring back up and
the walls' friction, set by that last motion, holds them *down* (measured on the ``column``
preset: the side walls pushed down 61 % of the weight, the floor carried 161 %). Janssen's
law assumes the opposite, friction fully mobilised upward: the grains settle relative to the
walls. Two ways to get there (docs/ANALYSIS.md, section 5):

* :func:`lower_floor`, the piston of Vanel & Clement's Janssen experiments: the floor moves
  down slowly by a small distance (a hundredth of a diameter) and the column follows it,
  sliding down the walls by far more than the tangential spring's slip length mu f_n / k_t
  (nanometres). Positions are then shifted so that the floor is at y = 0 again.
* :func:`gravity_cycle`: unload to a fraction of g and load back. Measured on the column:
  not enough (the walls still pushed down 16 % of the weight): the reload only undoes the
  unloading's elastic expansion.
"""

from __future__ import annotations


def ramp_gravity(sim, g_from: float, g_to: float, steps: int, pieces: int = 50) -> None:
    """Change |g| linearly from ``g_from`` to ``g_to`` (m/s^2, pointing -y) over ``steps``."""
    per = max(1, steps // pieces)
    for k in range(1, pieces + 1):
        sim.set_gravity(0.0, -(g_from + (g_to - g_from) * k / pieces))
        sim.advance(per)


def _settle(sim, settle_ke, max_steps, log):
    result = sim.run(max_steps, settle_ke=settle_ke)
    log(f"{'settled' if result.settled else 'NOT settled'} at step {sim.step} "
        f"(trimmed kinetic energy {sim.trimmed_ke_per_disk():.3g} J per disk)")
    return result


def gravity_cycle(sim, low: float = 0.5, ramp_steps: int = 40_000, hold_steps: int = 20_000,
                  settle_ke: float = 1e-14, max_settle_steps: int = 400_000, log=print):
    """Unload the settled ``sim`` to ``low`` times its gravity, hold, load back, and settle.

    Returns the :class:`~taichi_dem.engine.simulation.RunResult` of the last settling."""
    if not 0.0 <= low < 1.0:
        raise ValueError(f"low = {low}: the unloaded gravity must be a fraction in [0, 1) of g")
    gx, gy = sim.gravity
    if gx != 0.0 or gy >= 0.0:
        raise ValueError(f"gravity {sim.gravity}: the cycle needs gravity along -y")
    g = -gy
    log(f"gravity cycle: {g:g} -> {low * g:g} -> {g:g} m/s^2, ramps of {ramp_steps} steps")
    ramp_gravity(sim, g, low * g, ramp_steps)
    sim.advance(hold_steps)
    ramp_gravity(sim, low * g, g, ramp_steps)
    sim.set_gravity(0.0, -g)
    return _settle(sim, settle_ke, max_settle_steps, log)


def lower_floor(sim, depth: float = 1e-4, steps: int = 60_000, pieces: int = 200,
                settle_ke: float = 1e-14, max_settle_steps: int = 400_000, log=print):
    """Move the floor down by ``depth`` m in ``pieces`` even moves over ``steps``, settle.

    Returns ``(result, depth)``: the RunResult of the settling and the floor's depth, to be
    added to the snapshot's y positions (``shift_up``) so that the floor is at y = 0."""
    if not depth > 0:
        raise ValueError(f"depth = {depth} m: the floor must move down by a positive distance")
    log(f"lowering the floor by {depth:g} m over {steps} steps")
    per = max(1, steps // pieces)
    for k in range(1, pieces + 1):
        sim.wall("bottom").place(-depth * k / pieces)
        sim.advance(per)
    return _settle(sim, settle_ke, max_settle_steps, log), depth


def shift_up(snapshot: dict, dy: float) -> dict:
    """The snapshot with every disk moved up by ``dy`` m (the floor back at y = 0)."""
    out = dict(snapshot)
    pos = snapshot["pos"].copy()
    pos[:, 1] += dy
    out["pos"] = pos
    return out
