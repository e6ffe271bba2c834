"""Which disk lies in which slot: the host side of the disks' ids in memory order.

The engine keeps the disks in the order of their grid cells (:mod:`taichi_dem.engine.reorder`,
docs/ARCHITECTURE.md "Memory order"); every public view speaks in ids. The fields
(``state.DiskOrder``: the id of each slot and the build count of the last sort) travel in
checkpoints; :class:`IdMap` holds their host copies and translates. NumPy only.
"""

from __future__ import annotations

import numpy as np

from ..core.permutation import inverse


class IdMap:
    """``ids`` (the id of each slot, or None while every slot holds its own id: no
    translation at all), ``slot_of`` (its inverse) and ``sorted_at`` (the contact table's
    build count at the last sort)."""

    def __init__(self, n: int):
        self.n = n
        self.ids: np.ndarray | None = None
        self.slot_of: np.ndarray | None = None
        self.sorted_at = 0

    def refresh_from(self, ids: np.ndarray, sorted_at) -> None:
        """Take the host copies from the arrays just written to the order's fields (the
        slots' ids and the build count of the last sort: after a sort or a load)."""
        ids = np.array(ids)
        self.ids = None if np.array_equal(ids, np.arange(self.n)) else ids
        self.slot_of = None if self.ids is None else inverse(ids)
        self.sorted_at = int(sorted_at)

    def slots_of(self, ids) -> np.ndarray:
        """The slots (memory rows) of the disks of ``ids``."""
        ids = np.asarray(ids, dtype=np.int64)
        return ids if self.ids is None else self.slot_of[ids].astype(np.int64)

    def ids_of(self, slots) -> np.ndarray:
        """The ids of the disks in ``slots``."""
        slots = np.asarray(slots, dtype=np.int64)
        return slots if self.ids is None else self.ids[slots].astype(np.int64)

    def by_id(self, rows: np.ndarray) -> np.ndarray:
        """A per-slot array (a field's ``to_numpy()``) put in the order of the ids."""
        return rows if self.ids is None else rows[self.slot_of]
