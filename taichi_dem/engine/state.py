"""The disks' fields: time-varying state, per-disk constants, and Gear's derivatives apart.

No physics here. Each attribute is its own field (struct of arrays to the code), but where in
memory they lie is a Taichi placement choice: with ``layout="grouped"`` (default) what a
contact reads of its partner (position, velocity, spin, radius) shares one dense SNode, so it
sits in one cache line per disk, and the totals a contact adds to (force, torque) share
another. ``"soa"`` places every field on its own. Measured: docs/PERFORMANCE.md.
"""

from __future__ import annotations

import numpy as np
import taichi as ti

from .backend.registry import array_spec, taichi_fields
from .backend.runtime import Runtime
from .backend.transfer import Transfer


@ti.data_oriented
class ParticleState:
    """What changes as the disks move, all of shape (n,), for ``dim`` = 2 (disks; spheres:
    every 2 below a 3, and omega and torque 3-vectors): pos (2, pos_real) m; vel (2,
    pos_real) m/s; omega (pos_real) rad/s, counter-clockwise (what a step adds a small
    increment to, so in the wider precision: an f32 velocity rounds a steady increment the
    same way step after step, docs/RELIABILITY.md 5); force (2, real) N and torque (real) N m, the
    totals of the last force evaluation; ext_force (2, real) N, an external force on each
    disk (a mouse spring, a probe); active (i32): 0 parks a disk (not binned, not moved,
    touching nothing), so disks can be removed and poured in without reallocating."""

    def __init__(self, n: int, rt: Runtime, grouped: bool, dim: int = 2):
        self.n = n
        self.dim = dim  # compiled in: 2 (disks) or 3 (spheres)
        real, pos_real = rt.real, rt.pos_real
        shape = None if grouped else n
        self.pos = ti.Vector.field(dim, pos_real, shape=shape)
        self.vel = ti.Vector.field(dim, pos_real, shape=shape)
        self.omega = spin_field(dim, pos_real, shape)
        self.force = ti.Vector.field(dim, real, shape=shape)
        self.torque = spin_field(dim, real, shape)

    def _allocate_rest(self, rt: Runtime) -> None:
        self.ext_force = ti.Vector.field(self.dim, rt.real, shape=self.n)
        self.active = ti.field(ti.i32, shape=self.n)


@ti.data_oriented
class DiskProperties:
    """What a disk is, set at load (and when a parked slot is reused), all of shape (n,):
    radius (pos_real: overlaps R_i + R_j - r keep their digits), mass, inv_mass, sqrt_mass
    (for the wall dashpots, b = 2 zeta sqrt(k m)), inertia, inv_inertia (real)."""

    def __init__(self, n: int, rt: Runtime, grouped: bool):
        self.n = n
        self.radius = ti.field(rt.pos_real, shape=None if grouped else n)

    def _allocate_rest(self, rt: Runtime) -> None:
        n, real = self.n, rt.real
        self.mass = ti.field(real, shape=n)
        self.inv_mass = ti.field(real, shape=n)
        self.sqrt_mass = ti.field(real, shape=n)
        self.inertia = ti.field(real, shape=n)
        self.inv_inertia = ti.field(real, shape=n)

    def set(self, radius, mass, inertia, idx=None) -> None:
        """Radius, mass and inertia (NumPy) of every disk, or of the slots ``idx``; the
        inverses and sqrt(m) follow."""
        for field, v in self.values(radius, mass, inertia).values():
            set_rows(field, v, idx)

    def values(self, radius, mass, inertia) -> dict[str, tuple[object, np.ndarray]]:
        """{name: (field, its values)} for these radii, masses and inertias (NumPy), in each
        field's dtype: the inverses and sqrt(m) computed in f64, then rounded."""
        real = _np(self.mass.dtype)
        mass = np.asarray(mass, dtype=np.float64)
        inertia = np.asarray(inertia, dtype=np.float64)
        radius = np.asarray(radius, dtype=np.float64).astype(_np(self.radius.dtype))
        return {"radius": (self.radius, radius),
                "mass": (self.mass, mass.astype(real)),
                "inv_mass": (self.inv_mass, (1.0 / mass).astype(real)),
                "sqrt_mass": (self.sqrt_mass, np.sqrt(mass).astype(real)),
                "inertia": (self.inertia, inertia.astype(real)),
                "inv_inertia": (self.inv_inertia, (1.0 / inertia).astype(real))}


@ti.data_oriented
class GearState:
    """Gear predictor-corrector's unscaled derivatives (``run.integrator = "gear5"`` only: no
    other integrator allocates them): acc, jerk, snap (2, real) m/s^2, m/s^3, m/s^4; ang_acc,
    ang_jerk, ang_snap (real) rad/s^2, rad/s^3, rad/s^4; ready (i32) 0 until the first
    predictor has taken the acceleration from the primed forces."""

    def __init__(self, n: int, rt: Runtime, dim: int = 2):
        real = rt.real
        self.acc = ti.Vector.field(dim, real, shape=n)
        self.jerk = ti.Vector.field(dim, real, shape=n)
        self.snap = ti.Vector.field(dim, real, shape=n)
        self.ang_acc = spin_field(dim, real, n)
        self.ang_jerk = spin_field(dim, real, n)
        self.ang_snap = spin_field(dim, real, n)
        self.ready = ti.field(ti.i32, shape=n)


@ti.data_oriented
class DiskOrder:
    """The disks' ids in memory order (:mod:`taichi_dem.engine.reorder` renumbers the slots by
    cell): ``ids`` (n, i32), the id of the disk in each slot; ``sorted_at`` (0-d i32), the table's
    build count at the last sort (checkpoints keep both, so a resumed run sorts when the
    uninterrupted one would)."""

    def __init__(self, n: int):
        self.ids = ti.field(ti.i32, shape=n)
        self.sorted_at = ti.field(ti.i32, shape=())


@ti.data_oriented
class NoGear:
    """The integrators' ``gear`` argument when gear5 does not run (it is never read)."""


def spin_field(dim: int, real, shape):
    """A spin or torque field: a scalar per disk in 2D, a 3-vector per sphere in 3D."""
    return ti.field(real, shape=shape) if dim == 2 else ti.Vector.field(3, real, shape=shape)


def allocate(n: int, rt: Runtime, gear: bool = False, layout: str = "grouped", dim: int = 2):
    """(state, props, gear) for n disks (``dim`` 2) or spheres (3); gear is a
    :class:`GearState` or :class:`NoGear`."""
    grouped = layout == "grouped"
    state = ParticleState(n, rt, grouped, dim)
    props = DiskProperties(n, rt, grouped)
    # The hot groups first, then the rest: the engine's measured layout (its order in the
    # SNode tree changes the speed by a few per cent).
    if grouped:
        ti.root.dense(ti.i, n).place(state.pos, state.vel, state.omega, props.radius)
        ti.root.dense(ti.i, n).place(state.force, state.torque)
    props._allocate_rest(rt)
    state._allocate_rest(rt)
    return state, props, (GearState(n, rt, dim) if gear else NoGear())


def load(state, props, gear, pos, vel, omega, radius, mass, inertia,
         active: np.ndarray | None = None,
         also: dict[str, tuple[object, np.ndarray]] | None = None) -> None:
    """Copy NumPy arrays in; forces, external forces and Gear's derivatives are zeroed (the
    driver recomputes the forces; the first Gear predictor takes its acceleration from
    them); every disk active, or those where ``active`` is 1. ``also``: other fields to fill
    in the same copy, ``{name: (field, array)}`` (the walls' planes, the slots' ids). In
    bulk (:mod:`taichi_dem.engine.backend.transfer`): a kernel per dtype, where a
    ``from_numpy`` or ``fill`` per field set up a dozen."""
    write_values(load_values(state, props, gear, pos, vel, omega, radius, mass, inertia,
                             active, also))


def write_values(loaded: dict[str, tuple[object, np.ndarray]]) -> None:
    """Copy ``{name: (field, array)}`` (:func:`load_values`) in, in bulk."""
    Transfer({k: f for k, (f, _v) in loaded.items()}, ways="in").from_numpy(
        {k: v for k, (_f, v) in loaded.items()})


def load_values(state, props, gear, pos, vel, omega, radius, mass, inertia,
                active: np.ndarray | None = None,
                also: dict[str, tuple[object, np.ndarray]] | None = None
                ) -> dict[str, tuple[object, np.ndarray]]:
    """What :func:`load` copies in, ``{name: (field, array)}``, each array in its field's
    dtype and shape, for a caller that copies it together with other fields."""
    n = state.n
    fields = {"pos": state.pos, "vel": state.vel, "omega": state.omega, "force": state.force,
              "torque": state.torque, "ext_force": state.ext_force, "active": state.active}
    given = {"pos": pos, "vel": vel, "omega": omega}
    # each array in its field's own dtype (mixed: f64 motion, f32 forces); forces zeroed
    arrays = {k: np.asarray(given[k], dtype=_np(f.dtype)) if k in given
              else np.zeros(*array_spec(f)) for k, f in fields.items()}
    arrays["active"] = np.ones(n, np.int32) if active is None else np.asarray(active, np.int32)
    for name, (field, v) in props.values(radius, mass, inertia).items():
        fields["props." + name], arrays["props." + name] = field, v
    for name, field in taichi_fields(gear).items():
        fields["gear." + name] = field
        arrays["gear." + name] = np.zeros(*array_spec(field))
    for name, (field, v) in (also or {}).items():
        fields[name], arrays[name] = field, v
    return {k: (f, arrays[k]) for k, f in fields.items()}


def set_rows(field, values, idx=None) -> None:
    """field[idx] = values (all rows when idx is None), through one NumPy round trip."""
    if idx is None:
        field.from_numpy(np.ascontiguousarray(values))
        return
    a = field.to_numpy()
    a[idx] = values
    field.from_numpy(a)


def _np(dtype) -> type:
    return np.float64 if dtype == ti.f64 else np.float32
