"""Run-time guards: the kernels' error flags and the guard reduction made readable errors.

Each message names what happened, where (step, disk) and the setting most likely to blame.
"""

from __future__ import annotations

from ..core.errors import SimulationError
from .flags import CONTACT_SLOTS, MESSAGES, OK


def raise_flags(sim) -> None:
    """SimulationError if a kernel raised a flag (an escaped disk, too few contact slots)."""
    code, who = sim.flags.read()
    if code == OK:
        return
    if 0 <= who < sim.n:  # the kernels name a slot; the message, the disk's id
        who = int(sim.ids_of([who])[0])
    what = MESSAGES[code].format(who=who)
    slots = sim.cfg.numerics.contact_slots
    if code == CONTACT_SLOTS:
        if sim.table.slots < slots:
            fix = (f"that is more than any packing of these radii allows ({sim.table.slots}"
                   f" slots, the bound): disks overlap far beyond numerics.max_overlap_ratio, "
                   f"the pile has blown up? (dt/dt_crit = {sim.dt_ratio:.2f})")
        else:
            fix = (f"raise numerics.contact_slots (now {slots}), or check for a blown-up pile "
                   f"(dt/dt_crit = {sim.dt_ratio:.2f})")
    else:
        fix = (f"a disk escaped: dt/dt_crit = {sim.dt_ratio:.2f} may be too large for the "
               f"stiffness, a wall too soft, or packing.box_height ({sim.disks.box[-1]:.3g} m) "
               f"too low")
    raise SimulationError(f"step {sim.step}: {what}; {fix}")


def check_guard(sim, g) -> None:
    """SimulationError for NaN state or an overlap beyond numerics.max_overlap_ratio."""
    if g.n_bad > 0:
        raise SimulationError(
            f"step {sim.step}: {g.n_bad} disk(s) have NaN or infinite state; likely dt too "
            f"large for the stiffness (dt/dt_crit = {sim.dt_ratio:.2f}, stiffest contact: "
            f"{sim.limit.mode})")
    if g.max_overlap > sim.hertz_unstable_ratio:
        raise SimulationError(
            f"step {sim.step}: an overlap reached {g.max_overlap:.3g} of a radius, where the "
            f"Hertz-Mindlin contact is so stiff that run.dt = {sim.cfg.run.dt:g} s exceeds the "
            f"stability limit of {sim.cfg.run.integrator} (from an overlap of "
            f"{sim.hertz_unstable_ratio:.3g} of the smallest radius on); lower run.dt, or "
            f"the impact speeds (packing.max_initial_speed, the fall height)")
    limit = sim.cfg.numerics.max_overlap_ratio
    if g.max_overlap > limit:
        raise SimulationError(
            f"step {sim.step}: an overlap reached {g.max_overlap:.3g} of a radius (limit "
            f"numerics.max_overlap_ratio = {limit}); the contacts are too soft for the load or "
            f"the impact speed, or dt is too large (dt/dt_crit = {sim.dt_ratio:.2f})")
