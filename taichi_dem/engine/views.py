"""What a script reads of the disks: every slot's arrays in the order of the disks' ids
(``Simulation.state_view()``; docs/API.md). The fields are in memory order (slots, which
the cell sort renumbers: docs/ARCHITECTURE.md, "Memory order"); a view never is.

A view is taken at one step and copies the fields on first use, all in one bulk copy (a
few kernels); it refuses to be read once the simulation has stepped on, so that a view kept
from a callback never hands out another step's state under its own step number.
"""

from __future__ import annotations

import numpy as np

from .backend import transfer

PER_DISK = ("pos", "vel", "omega", "radius", "mass", "active")


class StateView:
    """The disks at ``step`` (time ``time``, s), every slot in the order of the ids (parked
    disks too: ``active`` says which are in play). Arrays, each a NumPy copy: ``pos`` (N, 2)
    m, ``vel`` (N, 2) m/s, ``omega`` (N,) rad/s, ``radius`` (N,) m, ``mass`` (N,) kg,
    ``active`` (N,) bool; ``ids`` (N,) the ids 0..N-1 of the rows (the row is the id)."""

    def __init__(self, sim):
        self._sim = sim
        self.step, self.time = int(sim.step), float(sim.time)
        self._arrays: dict[str, np.ndarray] | None = None

    def _get(self, key: str) -> np.ndarray:
        if self._arrays is None:
            if self._sim.step != self.step:
                raise RuntimeError(f"a state view of step {self.step} read at step "
                                   f"{self._sim.step}: read (or copy) its arrays before "
                                   f"the simulation steps on, or take a new view")
            raw = self._sim._view_copy().to_numpy()
            self._arrays = {k: self._sim.by_id(raw[k]) for k in PER_DISK}
            self._arrays["active"] = self._arrays["active"].astype(bool)
        return self._arrays[key]

    @property
    def n(self) -> int:
        return self._sim.n

    @property
    def ids(self) -> np.ndarray:
        return np.arange(self._sim.n, dtype=np.int64)

    pos = property(lambda self: self._get("pos"))
    vel = property(lambda self: self._get("vel"))
    omega = property(lambda self: self._get("omega"))
    radius = property(lambda self: self._get("radius"))
    mass = property(lambda self: self._get("mass"))
    active = property(lambda self: self._get("active"))

    def kinetic_energy(self) -> float:
        """Translational kinetic energy of the disks in play, J (rotation not included)."""
        on = self.active
        return float(0.5 * np.sum(self.mass[on] * np.sum(self.vel[on] ** 2, axis=1)))

    def arrays(self) -> dict[str, np.ndarray]:
        """Every per-disk array, by name (a dict of the properties above)."""
        return {k: self._get(k) for k in PER_DISK}


def view_copy(state, props) -> transfer.Transfer:
    """The bulk copy a view reads, and the settle test (its ``inertia`` too): built once
    per Simulation."""
    return transfer.Transfer({"pos": state.pos, "vel": state.vel, "omega": state.omega,
                              "radius": props.radius, "mass": props.mass,
                              "inertia": props.inertia, "active": state.active}, ways="out")
