"""Which slots hold disks and which of them move: parking disks, pouring disks into parked
slots, spare slots, holding disks in place.

A parked disk keeps its slot but touches nothing and never moves (``state.active`` = 0), so
disks can be removed and added during a run with no reallocation and no recompile. The grid
and the contact table are sized for the scene's radii, so a poured disk's radius must lie
between the scene's smallest and largest. A held disk stays in play but nothing moves it.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import ConfigError
from ..setup.scene import Disks, mass_and_inertia
from .state import GearState, set_rows


def with_spare_slots(d: Disks, spare: int) -> Disks:
    """The disks plus ``spare`` parked ones (placeholders: largest radius, at rest, mid-box)."""
    r = float(np.max(d.radius))
    mid = np.asarray(d.box, dtype=np.float64)[None, :] / 2
    return Disks(np.vstack([d.pos, np.repeat(mid, spare, 0)]),
                 np.vstack([d.vel, np.zeros((spare, len(d.box)))]),
                 np.concatenate([d.omega, np.zeros((spare, *d.omega.shape[1:]))]),
                 np.concatenate([d.radius, np.full(spare, r)]), d.box)


def park(sim, indices) -> None:
    """Remove disks from the simulation (they keep their slot, touch nothing, never move).
    Their contacts disappear at the next step, as contacts that open do."""
    idx = np.atleast_1d(np.asarray(indices, dtype=np.int64))
    set_rows(sim.state.active, 0, idx)
    sim.request_rebuild()


def free_slots(sim) -> np.ndarray:
    return np.flatnonzero(sim.state.active.to_numpy() == 0)


def activate(sim, indices, pos, vel=None, radius=None) -> None:
    """Put parked slots back in play at ``pos`` (k, dim) with ``vel`` and ``radius`` (k,)
    (default: the largest radius of the scene), mass and inertia from the live material."""
    idx = np.atleast_1d(np.asarray(indices, dtype=np.int64))
    k = len(idx)
    r_max = float(np.max(sim.disks.radius))
    r_min = sim.slot_radius_min
    radius = np.full(k, r_max) if radius is None else np.broadcast_to(radius, (k,))
    if np.any(radius > r_max * (1 + 1e-12)) or np.any(radius < r_min * (1 - 1e-12)):
        raise ConfigError(f"radius must lie in [{r_min:g}, {r_max:g}] m, the scene's radii "
                          "(the grid and the contact table are sized for them)")
    mass, inertia = mass_and_inertia(radius, sim.material)
    st = sim.state
    dim = st.dim
    spin = (k,) if dim == 2 else (k, 3)
    vel = (np.zeros((k, dim)) if vel is None
           else np.asarray(vel, dtype=np.float64).reshape(k, dim))
    for field, values in ((st.pos, np.asarray(pos, dtype=np.float64).reshape(k, dim)),
                          (st.vel, vel), (st.omega, np.zeros(spin)),
                          (st.force, np.zeros((k, dim))), (st.torque, np.zeros(spin)),
                          (st.active, np.ones(k, dtype=np.int32))):
        set_rows(field, values, idx)
    sim.props.set(radius, mass, inertia, idx)
    if isinstance(sim.gear, GearState):  # the first predictor restarts from the forces
        set_rows(sim.gear.ready, 0, idx)
    sim.request_rebuild()


def checked_ids(indices, n: int, what: str) -> np.ndarray:
    """``indices`` as sorted unique ids, or a ValueError naming ``what`` and the range."""
    idx = np.unique(np.asarray(indices, dtype=np.int64).ravel())
    if idx.size and (idx.min() < 0 or idx.max() >= n):
        raise ValueError(f"{what}: disk indices must lie in [0, {n}), got "
                         f"{idx.min()}..{idx.max()}")
    return idx


def hold(sim, slots) -> None:
    """Fix the disks in ``slots`` in place: inverse mass and inertia 0 (no force moves or
    turns them), velocities 0 (``Simulation.hold`` says what a held disk keeps)."""
    for field in (sim.props.inv_mass, sim.props.inv_inertia, sim.state.vel, sim.state.omega):
        set_rows(field, 0.0, slots)
