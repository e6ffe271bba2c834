"""When a run settled, read from its thermo log, and how fast its floor disks still move.

The settle test (docs/MODEL.md, section 6) runs after every ``numerics.check_every`` steps;
with ``output.thermo_every`` equal to that cadence, thermo.csv holds every value the test
saw, so one run without a threshold answers "when would it have stopped" for any threshold
and for both the trimmed and the raw (every disk) energy. NumPy in, NumPy out.
"""

from __future__ import annotations

import numpy as np

from taichi_dem.core.walls import WALL_BOTTOM


def first_below(steps: np.ndarray, values: np.ndarray, threshold: float) -> int | None:
    """The first step whose value is below ``threshold`` (where a settle test stops), or None
    when none is; the row at step 0 is skipped (a lattice at rest is not a settled pile)."""
    steps, values = np.asarray(steps), np.asarray(values, dtype=float)
    hit = np.flatnonzero((values < threshold) & (steps > 0))
    return int(steps[hit[0]]) if hit.size else None


def raw_ke_per_disk(thermo: dict[str, np.ndarray]) -> np.ndarray:
    """Kinetic energy per disk with every disk counted (translation and spin), J: the settle
    value with ``run.settle_trim = 0``, from thermo.csv's sums."""
    return (thermo["ke_trans"] + thermo["ke_rot"]) / thermo["n_disks"]


def floor_disk_speeds(state) -> tuple[np.ndarray, np.ndarray]:
    """``(speed, rim_speed)`` of each disk touching the floor (m/s): |v| and |omega| R (equal
    for a disk rolling without slipping). ``state``: a final.npz-style dict."""
    on_floor = np.asarray(state["wall_id"]) == WALL_BOTTOM
    disks = np.unique(np.asarray(state["wall_contact_i"])[on_floor])
    speed = np.linalg.norm(np.asarray(state["vel"]).reshape(-1, 2)[disks], axis=1)
    rim = np.abs(np.asarray(state["omega"])[disks]) * np.asarray(state["radius"])[disks]
    return speed, rim
