"""Verlet neighbour table with contact history (pairs and walls), and its size.

The table lists, for each disk i, every disk j whose surface is within ``skin`` of i's
(slots [i, k]). It is rebuilt from the cell grid only when some disk has moved more
than skin / 2 since the last build (as LAMMPS does), so between builds no contact can be
missed. The tangential spring of pair (i, j) lives in the slot of j in i's list; a rebuild
carries it over to the new slot, and a pair that is in the list but not touching holds zero,
so a contact that opens and closes again starts afresh.

One buffer, rebuilt in place: a build writes only disk i's row i and reads only its old row
i, so each disk first copies its old row into registers (the build's lookups are unrolled
over the slots), then overwrites it. The double buffer it replaces ((2, n, slots), the
build writing the other one) cost 340 bytes a disk more in f64 at 7 slots.

Two kinds of table, for the two force loops of :mod:`taichi_dem.engine.physics.forces`:

- ``half`` (serial and team modes): i lists only j > i, each pair once, its spring as seen
  from i = min(i, j);
- ``full`` (parallel mode): i lists every neighbour, and both slots of a pair carry the
  spring, exactly opposite up to the last bit of fused multiply-adds.

:meth:`ContactTable.build_disk` given ``rows`` converts one kind into the other at a
rebuild, carrying every spring over (a checkpoint resumed in another mode). That build reads
other disks' old rows, so it reads them from a :class:`RowsBefore` copy.
"""

import numpy as np
import taichi as ti

from ...core.sizes import neighbour_bound  # noqa: F401 - the table's bound, re-exported
from ...core.walls import N_WALLS
from ...setup.scene import touching_pairs
from ..flags import CONTACT_SLOTS
from ..physics.geometry import periodic_separation

HALF, FULL = "half", "full"  # table kinds


def slots_needed(pos, radius, r_min: float, skin: float, overlap_ratio: float,
                 contact_slots: int) -> int:
    """Neighbour slots per disk: ``contact_slots`` (numerics.contact_slots), capped at what
    these disks can need (a smaller table is faster: it fits the cache). The cap is the
    packing bound of :func:`neighbour_bound`, a function of the radii only (so a resumed run
    gets the table shape of its checkpoint), unless the disks ``pos``, ``radius`` already break
    it (user disks that start overlapping): then the most neighbours a disk has now, plus one.
    """
    bound = neighbour_bound(r_min, float(np.max(radius)), skin, overlap_ratio)
    i, j, _ = touching_pairs(pos, radius, skin)
    now = int(np.max(np.bincount(np.concatenate([i, j]), minlength=1)))
    return min(contact_slots, bound if now <= bound else now + 1)


@ti.data_oriented
class ContactTable:
    """Neighbour slots (n, slots), one buffer rebuilt in place: ``partner``, ``xi`` (spring,
    m), ``f_pair`` (force on i from the partner, N; zero when not touching), ``touching``
    (1 also marks a slot just built: the next force pass writes it), ``sqrt_m_eff`` (kg^0.5,
    for the dashpots); ``count`` (n). ``ref_pos`` (n): positions at the last build;
    ``n_builds``; ``need`` (0-d): a rebuild is due at the next step. Walls (n, n_walls):
    ``wall_xi``, ``wall_f``, ``wall_on``. ``max_overlap`` (n): the largest delta / R of each
    disk's wall contacts at the last step (pair overlaps are measured by the guard from
    positions, at check time only: tracking them per contact cost ~5 %). ``kind``:
    :data:`HALF` or :data:`FULL` (compiled in). With ``rolling`` (compiled in), ``roll``
    (n, slots) and ``wall_roll`` (n, n_walls): the rolling springs' torques, N m, carried
    over like the tangential springs (allocated only then). ``period_x`` (compiled in): the
    width of a box periodic in x, 0 if it is not; :meth:`separation` then takes the minimum
    image, and the build wraps the grid's columns."""

    def __init__(self, n: int, slots: int, kind: str, real, pos_real, rolling: bool = False,
                 period_x: float = 0.0, n_walls: int = N_WALLS):
        if kind not in (HALF, FULL):
            raise ValueError(f"table kind {kind!r}: {HALF!r} or {FULL!r}")
        self.n = n
        self.slots = slots
        self.kind = kind
        # One array per attribute: measured faster than one record per slot at 36,000 disks
        # (streams from L3), slower at 3,600 with 16 slots; the table's size matters more.
        self.partner = ti.field(ti.i32, shape=(n, slots))
        self.xi = ti.Vector.field(2, real, shape=(n, slots))
        self.f_pair = ti.Vector.field(2, real, shape=(n, slots))
        self.touching = ti.field(ti.i32, shape=(n, slots))
        self.sqrt_m_eff = ti.field(real, shape=(n, slots))
        self.count = ti.field(ti.i32, shape=n)
        self.ref_pos = ti.Vector.field(2, pos_real, shape=n)
        self.n_builds = ti.field(ti.i32, shape=())
        self.need = ti.field(ti.i32, shape=())
        self.n_walls = n_walls  # 3, or 4 with a lid
        self.wall_xi = ti.Vector.field(2, real, shape=(n, n_walls))
        self.wall_f = ti.Vector.field(2, real, shape=(n, n_walls))
        self.wall_on = ti.field(ti.i32, shape=(n, n_walls))
        self.max_overlap = ti.field(real, shape=n)
        self.rolling = bool(rolling)
        self.period_x = float(period_x)  # compiled in: 0, or the periodic box width, m
        if self.rolling:
            self.roll = ti.field(real, shape=(n, slots))
            self.wall_roll = ti.field(real, shape=(n, n_walls))

    @ti.func
    def separation(self, x_i, x_j):
        """The vector from centre i to centre j, the minimum image in a periodic box."""
        return periodic_separation(x_i, x_j, self.period_x)

    @ti.func
    def touching_in_row(self, i):
        """How many of disk i's listed slots are touching (at the last force pass)."""
        touching = 0
        for k in range(self.count[i]):
            touching += self.touching[i, k]
        return touching

    @ti.func
    def _slot_of(self, rows, i, j):
        """The slot of j in i's list in ``rows`` (a :class:`RowsBefore`), or -1."""
        found = -1
        for k in range(ti.min(rows.count[i], self.slots)):
            if rows.partner[i, k] == j:
                found = k
        return found

    @ti.func
    def _carry_either(self, rows, i, slot, j):
        """Slot ``slot`` of i takes pair (i, j)'s spring, force and touching flag from i's list
        in ``rows`` (the table before this build), else from j's, negated (a half table holds
        the pair on one side only; converting needs both). Not listed: an empty slot, apart."""
        owner, k, sign = i, self._slot_of(rows, i, j), 1.0
        if k < 0:
            owner, k, sign = j, self._slot_of(rows, j, i), -1.0
        xi = ti.Vector.zero(self.xi.dtype, 2)
        f = ti.Vector.zero(self.xi.dtype, 2)
        m = ti.cast(0.0, self.xi.dtype)
        touching = 0
        if k >= 0:
            xi = sign * rows.xi[owner, k]
            f = sign * rows.f_pair[owner, k]
            touching = rows.touching[owner, k]
            if ti.static(self.rolling):
                m = sign * rows.roll[owner, k]
        self.xi[i, slot] = xi
        self.f_pair[i, slot] = f
        self.touching[i, slot] = touching
        if ti.static(self.rolling):
            self.roll[i, slot] = m

    @ti.func
    def build_disk(self, i, state, props, grid, flags, skin, rows: ti.template()):
        """List i's neighbours within ``skin`` into row i, in place, carrying the springs over;
        in a half table only those j > i (each pair once, for the half loop: no branch on the
        order in the force loop). ``rows``: None for a rebuild (the springs come from i's own
        old row, copied first into registers: this writes and reads row i only, so disks can
        be built in parallel), or a :class:`RowsBefore` copy of the table for a change of
        kind: each pair's spring, force and touching flag then come from whichever side lists
        it (the table is complete before any force pass). Needs the grid binned with cells
        >= 2 R_max + skin. Run for every disk, then :meth:`finish_build`."""
        real = self.xi.dtype
        slots = ti.static(self.slots)
        # i's old row in registers (unrolled: no dynamic index into a local vector)
        old_count = self.count[i]
        old_partner = ti.Vector.zero(ti.i32, slots)
        old_x = ti.Vector.zero(real, slots)
        old_y = ti.Vector.zero(real, slots)
        old_roll = ti.Vector.zero(real, slots)
        for k in ti.static(range(slots)):  # (unused by a change of kind)
            old_partner[k] = self.partner[i, k]
            xi_k = self.xi[i, k]
            old_x[k], old_y[k] = xi_k[0], xi_k[1]
            if ti.static(self.rolling):
                old_roll[k] = self.roll[i, k]
        x_i = state.pos[i]
        reach = props.radius[i] + skin
        count = 0
        lo = 0  # the half table lists only j > i
        if ti.static(self.kind == HALF):
            lo = i + 1
        cx, cy = grid.cell_coords(x_i)
        # dx unrolled, dy a loop: the same cells in the same order, a third of the unrolled
        # copies of this body (most of a kernel's frontend and compile time; a build is as fast)
        for dx in ti.static(range(-1, 2)):
            for dy in range(-1, 2):
                nx, ny = cx + dx, cy + dy
                if ti.static(self.period_x > 0.0):  # the columns wrap (at least 3: no repeats)
                    nx = (nx + grid.nx) % grid.nx
                if 0 <= nx < grid.nx and 0 <= ny < grid.ny:
                    c = ny * grid.nx + nx
                    for k in range(grid.cell_start[c], grid.cell_start[c + 1]):
                        j = grid.sorted_ids[k]
                        d = self.separation(x_i, state.pos[j])
                        r = reach + props.radius[j]
                        if j >= lo and j != i and d.dot(d) < r * r:
                            if count < self.slots:
                                m_i, m_j = props.mass[i], props.mass[j]
                                self.partner[i, count] = j
                                if ti.static(isinstance(rows, RowsBefore)):  # a change of kind
                                    self._carry_either(rows, i, count, j)
                                else:
                                    xi = ti.Vector.zero(real, 2)
                                    m = ti.cast(0.0, real)
                                    for q in ti.static(range(slots)):
                                        if q < old_count and old_partner[q] == j:
                                            xi = ti.Vector([old_x[q], old_y[q]])
                                            m = old_roll[q]
                                    self.xi[i, count] = xi
                                    if ti.static(self.rolling):
                                        self.roll[i, count] = m
                                    # 1 = "stores due": the next force pass writes this slot
                                    # (zeros, if the carried spring's pair is apart by then).
                                    self.touching[i, count] = 1
                                self.sqrt_m_eff[i, count] = ti.sqrt(m_i * m_j / (m_i + m_j))
                            else:
                                flags.set(CONTACT_SLOTS, i)
                            count += 1
        self.count[i] = ti.min(count, self.slots)
        self.ref_pos[i] = x_i

    @ti.func
    def finish_build(self):
        """Count the build just done and clear the request."""
        self.n_builds[None] = self.n_builds[None] + 1
        self.need[None] = 0


@ti.data_oriented
class RowsBefore:
    """A copy of a table's rows (``partner``, ``xi``, ``f_pair``, ``touching``, ``count``,
    and ``roll`` with rolling) for a change of kind, whose build reads other disks' old rows
    while it rewrites the table. Its own fields, allocated only then; :meth:`release` frees
    them. Not part of the engine's fields (nor of checkpoints)."""

    def __init__(self, table: ContactTable):
        real = table.xi.dtype
        shape = (table.n, table.slots)
        fb = ti.FieldsBuilder()
        self.partner = ti.field(ti.i32)
        self.xi = ti.Vector.field(2, real)
        self.f_pair = ti.Vector.field(2, real)
        self.touching = ti.field(ti.i32)
        fields = [self.partner, self.xi, self.f_pair, self.touching]
        if table.rolling:
            self.roll = ti.field(real)
            fields.append(self.roll)
        fb.dense(ti.ij, shape).place(*fields)
        self.count = ti.field(ti.i32)
        fb.dense(ti.i, table.n).place(self.count)
        self._tree = fb.finalize()
        self._copy(table)

    @ti.kernel
    def _copy(self, table: ti.template()):
        for i in range(table.n):
            self.count[i] = table.count[i]
            for k in range(table.slots):
                self.partner[i, k] = table.partner[i, k]
                self.xi[i, k] = table.xi[i, k]
                self.f_pair[i, k] = table.f_pair[i, k]
                self.touching[i, k] = table.touching[i, k]
                if ti.static(table.rolling):
                    self.roll[i, k] = table.roll[i, k]

    def release(self) -> None:
        self._tree.destroy()
