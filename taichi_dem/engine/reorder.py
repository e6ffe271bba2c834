"""Cell-ordered memory: the disks renumbered by grid cell, their contact history with them.

A disk's neighbours are read from the 3 x 3 cells around it. When the disks lie in memory in
the order of their cells, those reads fall on a few nearby stretches of memory (cache lines on
a CPU, coalesced reads on a GPU); in a random order every read is a miss. Disks that flow
(a silo, a heap, random placement) lose their order, so the engine sorts them again every
``numerics.sort_every`` table builds (docs/ARCHITECTURE.md, "Memory order").

Each disk keeps its id: ``order.ids[slot]`` is the id of the disk in that slot, and every
public view (snapshots, dumps, the checkpoint's readable arrays, ``park``/``activate``/
``hold``) speaks in ids. Pure NumPy: a sort costs a round trip of the fields, run between
kernel calls.
"""

from __future__ import annotations

import numpy as np

from ..core.permutation import inverse


def cell_order(pos: np.ndarray, active: np.ndarray, nx: int, ny: int, cell_w: float,
               cell_h: float, nz: int = 1, cell_d: float = 1.0) -> np.ndarray:
    """The new order of the slots, ``perm`` (new slot -> old slot): by cell (row by row of
    cells, the grid's own numbering; in 3D, layer by layer in z, ``nz`` cells ``cell_d`` m
    high), disks of one cell in their present order, parked disks last."""
    cx = np.clip(np.floor(pos[:, 0] / cell_w), 0, nx - 1).astype(np.int64)
    cy = np.clip(np.floor(pos[:, 1] / cell_h), 0, ny - 1).astype(np.int64)
    cell = cy * nx + cx
    if pos.shape[1] == 3:
        cz = np.clip(np.floor(pos[:, 2] / cell_d), 0, nz - 1).astype(np.int64)
        cell = cz * nx * ny + cell
    key = np.where(np.asarray(active) != 0, cell, nx * ny * nz)
    return np.argsort(key, kind="stable")


def permute_table(arrays: dict[str, np.ndarray], perm: np.ndarray, half: bool,
                  signed: tuple[str, ...], symmetric: tuple[str, ...]
                  ) -> dict[str, np.ndarray]:
    """The contact table's rows (``partner``, ``count`` and the slot arrays (n, slots[, w])
    named in ``signed`` and ``symmetric`` present in ``arrays``) for the disks renumbered by
    ``perm``: partners renamed, and in a ``half`` table a pair whose new first disk is the
    larger moved to the other's row, its ``signed`` values (for pair (i, j) seen from j,
    minus the value seen from i: ``ContactTable.signed_slots``) negated. Rows are refilled
    from slot 0; the next build puts them in its own order."""
    n, slots = arrays["partner"].shape
    inv = inverse(perm)
    count = arrays["count"][perm]
    listed = np.arange(slots)[None, :] < count[:, None]
    owner = np.broadcast_to(np.arange(n)[:, None], (n, slots))[listed]
    other = inv[arrays["partner"][perm][listed]]
    values = {k: arrays[k][perm][listed] for k in (*signed, *symmetric) if k in arrays}
    if half:
        flip = other < owner
        owner, other = np.where(flip, other, owner), np.where(flip, owner, other)
        for k in signed:
            if k in values:
                v = values[k]
                values[k] = np.where(flip.reshape((-1,) + (1,) * (v.ndim - 1)), -v, v)
    by_row = np.argsort(owner, kind="stable")
    owner, other = owner[by_row], other[by_row]
    new_count = np.bincount(owner, minlength=n)
    if new_count.max(initial=0) > slots:  # cannot happen: a half row is part of a full one
        raise RuntimeError(f"reordered table row of {new_count.max()} pairs, {slots} slots")
    start = np.concatenate([[0], np.cumsum(new_count)[:-1]])
    slot = np.arange(len(owner)) - start[owner]
    out = {"count": new_count.astype(arrays["count"].dtype)}
    partner = np.zeros_like(arrays["partner"])
    partner[owner, slot] = other
    out["partner"] = partner
    for k, v in values.items():
        a = np.zeros_like(arrays[k])
        a[owner, slot] = v[by_row]
        out[k] = a
    return out


# The parts whose every field has one row per disk; the grid's and the team's per-disk fields
# are named (their other fields are per cell, per thread or 0-d), the table's come with it.
DISK_PARTS = ("state", "props", "gear", "order")
DISK_ROWS = {"grid.particle_cell", "team.touching_before"}


def permute_fields(arrays: dict[str, np.ndarray], perm: np.ndarray, table) -> dict[str, np.ndarray]:
    """The per-disk fields of ``arrays`` (``{"<part>.<name>": array}``, as
    ``Simulation.fields()`` names them) with the slots renumbered by ``perm``: the rows of
    :data:`DISK_PARTS`, :data:`DISK_ROWS` and the table's ``table.disk_rows``, the team's
    cross buffers (threads, N) along their second axis, the contact table's slots by
    :func:`permute_table` (``table``: the contact table, whose ``kind``, ``signed_slots`` and
    ``symmetric_slots`` say how, from its declared histories), and the grid's list of disk ids
    renamed. Other fields (walls, cells, counters) are left out of the result. A field of a
    per-disk part with no axis of N rows is refused (a new field must say how it is
    renumbered)."""
    n = len(perm)
    inv = inverse(perm)
    signed, symmetric = tuple(table.signed_slots), tuple(table.symmetric_slots)
    rows = DISK_ROWS | {"table." + k for k in table.disk_rows}
    slots = {k[len("table."):]: v for k, v in arrays.items() if k.startswith("table.")}
    slot_keys = {"partner", "count"} | {k for k in (*signed, *symmetric) if k in slots}
    out = {"table." + k: v for k, v in
           permute_table({k: slots[k] for k in slot_keys}, perm, table.kind == "half",
                         signed, symmetric).items()}
    for key, a in arrays.items():
        part = key.split(".", 1)[0]
        if key == "grid.sorted_ids":
            out[key] = inv[a].astype(a.dtype)  # ids of disks in cell order, renamed
        elif key.startswith("team.cross_"):
            out[key] = a[:, perm]
        elif (part in DISK_PARTS and a.ndim) or key in rows:  # (0-d: counters)
            if a.shape[0] != n:
                raise ValueError(f"field {key} {a.shape}: not one row per disk ({n})")
            out[key] = a[perm]
    return out
