"""Reductions over the fields (energies, overlaps, NaN count) and NumPy contact lists."""


import math
from dataclasses import dataclass

import numpy as np
import taichi as ti

from ..core.permutation import inverse
from .physics.geometry import spin_squared


@dataclass(frozen=True)
class Guard:
    kinetic_energy: float  # translational plus rotational, J
    max_overlap: float  # largest delta / R of any contact
    n_bad: int  # disks with NaN or infinite position or velocity
    max_speed: float  # m/s


def build_guard(state, props, table, wide=ti.f64):
    """A callable returning :class:`Guard` from one kernel launch and one small copy.

    ``wide``: the accumulation type: f64 where the backend has f64 atomics (CPU, CUDA), f32
    elsewhere (f64 atomics corrupted other fields on the Vulkan backend, lavapipe, here)."""
    out = ti.field(wide, shape=4)
    n = state.n

    @ti.kernel
    def reduce():
        for k in range(4):
            out[k] = 0.0
        for i in range(n):
            if not state.active[i]:
                continue
            v = ti.cast(state.vel[i], wide)
            w = ti.cast(state.omega[i], wide)
            x = ti.cast(state.pos[i], wide)
            ke = ti.cast(0.5 * props.mass[i] * v.dot(v) + 0.5 * props.inertia[i]
                         * spin_squared(w, state.dim), wide)
            finite = ke == ke and ke < 1e300 and x.dot(x) == x.dot(x) and x.dot(x) < 1e300
            if finite:
                ti.atomic_add(out[0], ke)
                ti.atomic_max(out[1], ti.cast(table.max_overlap[i], wide))
                ti.atomic_max(out[3], v.norm())
                r_i = ti.cast(props.radius[i], wide)
                for k in range(table.count[i]):
                    if table.touching[i, k]:
                        j = table.partner[i, k]
                        r_j = ti.cast(props.radius[j], wide)
                        d = table.separation(x, ti.cast(state.pos[j], wide))
                        delta = r_i + r_j - d.norm()
                        ti.atomic_max(out[1], delta / ti.min(r_i, r_j))
            else:
                ti.atomic_add(out[2], 1.0)

    def guard() -> Guard:
        reduce()
        a = out.to_numpy()
        return Guard(float(a[0]), float(a[1]), int(a[2]), float(a[3]))

    return guard


def _table_fields(table) -> dict[str, object]:
    return {"count": table.count, "partner": table.partner, "f_pair": table.f_pair,
            "touching": table.touching, "wall_on": table.wall_on, "wall_f": table.wall_f}


def snapshot_fields(state, props, table) -> dict[str, object]:
    """The fields a :func:`snapshot` reads, by the names it reads them under."""
    return {"pos": state.pos, "vel": state.vel, "omega": state.omega, "radius": props.radius,
            "mass": props.mass, "active": state.active, **_table_fields(table)}


def contact_lists(table, arrays=None) -> dict[str, np.ndarray]:
    """Disk-disk contacts once each (i < j, force on i from j) and wall contacts, from the
    contact table (``arrays``: its fields' arrays, named as :func:`snapshot_fields` names
    them; read from the table if None)."""
    a = arrays if arrays is not None else {
        k: f.to_numpy() for k, f in _table_fields(table).items()}
    count = np.minimum(a["count"], table.slots)
    partner = a["partner"]
    force = a["f_pair"].astype(np.float64)
    touching = a["touching"].astype(bool)
    slot = np.arange(table.slots)[None, :]
    i = np.broadcast_to(np.arange(table.n)[:, None], partner.shape)
    used = (slot < count[:, None]) & (i < partner) & touching
    wall_on = a["wall_on"].astype(bool)
    wall_f = a["wall_f"].astype(np.float64)
    wi, wk = np.nonzero(wall_on)
    return {
        "contact_i": i[used].astype(np.int64),
        "contact_j": partner[used].astype(np.int64),
        "contact_force": force[used],
        "wall_contact_i": wi.astype(np.int64),
        "wall_id": wk.astype(np.int64),
        "wall_force": wall_f[wi, wk],
    }


def snapshot(state, props, table, extra: dict, ids=None, arrays=None) -> dict[str, np.ndarray]:
    """NumPy copy of the active disks and of every contact with its force, plus ``extra``
    (docs/FORMATS.md), in the order of the disks' ids: ``ids[slot]`` is the id of the disk in
    each slot (None: slot = id); parked disks are left out, indices renumbered densely.
    ``arrays``: the arrays of :func:`snapshot_fields`, copied already (in bulk: a few
    kernels, where each field's ``to_numpy`` sets up one of its own); None reads them."""
    a = arrays if arrays is not None else {
        k: f.to_numpy() for k, f in snapshot_fields(state, props, table).items()}
    snap = {k: a[k].astype(np.float64) for k in ("pos", "vel", "omega", "radius", "mass")}
    snap.update(contact_lists(table, a))
    active = a["active"].astype(bool)
    if ids is not None:
        snap, active = by_id(snap, active, ids)
    if not active.all():
        snap = drop_parked(snap, active)
    snap.update(extra)
    return snap


def by_id(snap: dict[str, np.ndarray], active: np.ndarray, ids: np.ndarray):
    """(snapshot, active) of slot-ordered ones put in the order of the disks' ids: rows moved,
    contacts renamed, each pair listed as (smaller id, larger id) with the force on the first,
    in the order of (i, j)."""
    slot_of = inverse(ids)
    out = {k: (v[slot_of] if k in ("pos", "vel", "omega", "radius", "mass") else v)
           for k, v in snap.items()}
    i, j = ids[snap["contact_i"]].astype(np.int64), ids[snap["contact_j"]].astype(np.int64)
    flip = i > j
    i, j = np.where(flip, j, i), np.where(flip, i, j)
    force = np.where(flip[:, None], -snap["contact_force"], snap["contact_force"])
    first = np.lexsort((j, i))
    out.update(contact_i=i[first], contact_j=j[first], contact_force=force[first])
    wi = ids[snap["wall_contact_i"]].astype(np.int64)
    first = np.lexsort((snap["wall_id"], wi))
    out.update(wall_contact_i=wi[first], wall_id=snap["wall_id"][first],
               wall_force=snap["wall_force"][first])
    return out, active[slot_of]


def drop_parked(snap: dict[str, np.ndarray], active: np.ndarray) -> dict[str, np.ndarray]:
    """The snapshot restricted to active disks, contact indices renumbered to match."""
    new_index = np.cumsum(active) - 1
    out = {k: (v[active] if k in ("pos", "vel", "omega", "radius", "mass") else v)
           for k, v in snap.items()}
    for key in ("contact_i", "contact_j", "wall_contact_i"):
        out[key] = new_index[snap[key]]
    return out



def trimmed_ke_per_disk(arrays: dict[str, np.ndarray], trim: float) -> float:
    """Mean kinetic energy (J) of the active disks, the fastest ``trim`` fraction left out:
    the few floor disks that keep rolling (nothing in the paper's law resists rolling) and
    rattlers would otherwise hold the settle test up. ``arrays``: the fields' values, in
    memory order (``active``, ``vel``, ``omega``, ``mass``, ``inertia``: views.view_copy)."""
    on = arrays["active"].astype(bool)
    if not on.any():
        return 0.0
    vel = arrays["vel"].astype(np.float64)[on]
    w = arrays["omega"].astype(np.float64)[on]
    mass = arrays["mass"].astype(np.float64)[on]
    inertia = arrays["inertia"].astype(np.float64)[on]
    w2 = w**2 if w.ndim == 1 else np.sum(w**2, axis=1)  # a sphere's spin is a vector
    ke = 0.5 * mass * np.sum(vel**2, axis=1) + 0.5 * inertia * w2
    keep = max(1, int(math.floor(len(ke) * (1.0 - trim))))
    return float(np.mean(np.partition(ke, keep - 1)[:keep]))
