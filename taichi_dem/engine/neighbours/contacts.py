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

from ...core.sizes import neighbour_bound, neighbour_bound_of  # noqa: F401 - re-exported
from ...core.walls import N_WALLS
from ...parts import History
from ...setup.scene import touching_pairs
from ..flags import CONTACT_SLOTS
from ..physics.geometry import periodic_separation

HALF, FULL = "half", "full"  # table kinds


def history_field(h: History, real, shape=None):
    """A field of one history value per entry: a scalar, or a vector of ``h.width``."""
    if h.width == 1:
        return ti.field(real, shape=shape)
    return ti.Vector.field(h.width, real, shape=shape)


@ti.func
def history_value(h: ti.template(), values: ti.template(), at: ti.template()):
    """The value of history ``h`` from ``values[at], values[at + 1], ...`` (a local vector of
    every history's components, side by side)."""
    if ti.static(h.width == 1):
        return values[at]
    return ti.Vector([values[at + c] for c in ti.static(range(h.width))])


def slots_needed(pos, radius, r_min: float, skin: float, overlap_ratio: float,
                 contact_slots: int) -> int:
    """Neighbour slots per disk: ``contact_slots`` (numerics.contact_slots), capped at what
    these disks can need (a smaller table is faster: it fits the cache). The cap is the
    packing bound of :func:`neighbour_bound`, a function of the radii only (so a resumed run
    gets the table shape of its checkpoint), unless the disks ``pos``, ``radius`` already break
    it (user disks that start overlapping): then the most neighbours a disk has now, plus one.
    """
    bound = neighbour_bound_of(np.shape(pos)[1], r_min, float(np.max(radius)), skin,
                               overlap_ratio)
    i, j, _ = touching_pairs(pos, radius, skin)
    now = int(np.max(np.bincount(np.concatenate([i, j]), minlength=1)))
    return min(contact_slots, bound if now <= bound else now + 1)


@ti.data_oriented
class ContactTable:
    """Neighbour slots (n, slots), one buffer rebuilt in place: ``partner``, ``xi`` (spring,
    m, a vector of ``dim`` components: 2 for disks, 3 for spheres), ``f_pair`` (force on i
    from the partner, N; zero when not touching), ``touching``
    (1 also marks a slot just built: the next force pass writes it), ``sqrt_m_eff`` (kg^0.5,
    for the dashpots); ``count`` (n). ``ref_pos`` (n): positions at the last build;
    ``n_builds``; ``need`` (0-d): a rebuild is due at the next step. Walls (n, n_walls):
    ``wall_xi``, ``wall_f``, ``wall_on``. ``max_overlap`` (n): the largest delta / R of each
    disk's wall contacts at the last step (pair overlaps are measured by the guard from
    positions, at check time only: tracking them per contact cost ~5 %). ``kind``:
    :data:`HALF` or :data:`FULL` (compiled in). ``period_x`` (compiled in): the
    width of a box periodic in x, 0 if it is not; :meth:`separation` then takes the minimum
    image, and the build wraps the grid's columns (``period_y``: the same in y, 3D only).

    ``histories``: the per-contact histories the contact parts declare
    (:class:`~taichi_dem.parts.History`), the tangential part's spring ``xi`` first (always
    there; a vector of ``dim``): each is a field ``<name>`` (n, slots) and
    ``wall_<name>`` (n, n_walls), carried at a rebuild, a change of kind and a renumbering,
    zeroed when its contact opens; the renumbering's and the checkpoint's lists come from
    :attr:`histories` too."""

    def __init__(self, n: int, slots: int, kind: str, real, pos_real, histories,
                 period_x: float = 0.0, n_walls: int = N_WALLS, dim: int = 2,
                 period_y: float = 0.0):
        if kind not in (HALF, FULL):
            raise ValueError(f"table kind {kind!r}: {HALF!r} or {FULL!r}")
        self.n = n
        self.slots = slots
        self.kind = kind
        self.dim = dim  # compiled in: 2 (disks) or 3 (spheres)
        # One array per attribute: measured faster than one record per slot at 36,000 disks
        # (streams from L3), slower at 3,600 with 16 slots; the table's size matters more.
        self.histories = tuple(histories)
        tangential = self.histories[0] if self.histories else None
        if tangential is None or tangential.name != "xi" or tangential.width != dim:
            raise ValueError(f"the first contact history is the tangential spring xi of width "
                             f"{dim}, not {tangential}")
        names = [h.name for h in self.histories]
        if len(set(names)) < len(names):
            raise ValueError(f"two contact histories of one name: {names}")
        self.partner = ti.field(ti.i32, shape=(n, slots))
        self.xi = history_field(tangential, real, (n, slots))
        self.f_pair = ti.Vector.field(dim, real, shape=(n, slots))
        self.touching = ti.field(ti.i32, shape=(n, slots))
        self.sqrt_m_eff = ti.field(real, shape=(n, slots))
        self.count = ti.field(ti.i32, shape=n)
        self.ref_pos = ti.Vector.field(dim, pos_real, shape=n)
        self.n_builds = ti.field(ti.i32, shape=())
        self.need = ti.field(ti.i32, shape=())
        self.n_walls = n_walls  # 3, or 4 with a lid
        self.wall_xi = history_field(tangential, real, (n, n_walls))
        self.wall_f = ti.Vector.field(dim, real, shape=(n, n_walls))
        self.wall_on = ti.field(ti.i32, shape=(n, n_walls))
        self.max_overlap = ti.field(real, shape=n)
        self.period_x = float(period_x)  # compiled in: 0, or the periodic box width, m
        self.period_y = float(period_y)  # compiled in: 0, or the periodic 3D box depth, m
        for h in self.histories[1:]:
            setattr(self, h.name, history_field(h, real, (n, slots)))
            setattr(self, "wall_" + h.name, history_field(h, real, (n, n_walls)))
        # Compiled in: the histories' slot and wall fields in their order, and where each
        # one's components start when all of them lie side by side (the build's registers).
        self.slot_history = [getattr(self, h.name) for h in self.histories]
        self.wall_history = [getattr(self, "wall_" + h.name) for h in self.histories]
        self.history_at = [sum(h.width for h in self.histories[:k])
                           for k in range(len(self.histories))]
        self.history_width = sum(h.width for h in self.histories)

    @property
    def signed_slots(self) -> tuple[str, ...]:
        """The slot fields whose value seen from j is minus the one seen from i."""
        return ("f_pair", *(h.name for h in self.histories if h.signed))

    @property
    def symmetric_slots(self) -> tuple[str, ...]:
        """The slot fields whose value is the same seen from either disk."""
        return ("touching", "sqrt_m_eff", *(h.name for h in self.histories if not h.signed))

    @property
    def disk_rows(self) -> tuple[str, ...]:
        """The table's fields of one row per disk (the renumbering moves their rows)."""
        return ("ref_pos", "max_overlap", "wall_f", "wall_on",
                *("wall_" + h.name for h in self.histories))

    @ti.func
    def open_wall(self, i, w):
        """Disk i's contact with wall w just opened: its history and force zeroed."""
        for h, f in ti.static(zip(self.histories, self.wall_history, strict=True)):
            f[i, w] = history_value(h, ti.Vector.zero(self.xi.dtype, h.width), 0)
        self.wall_f[i, w] = ti.Vector.zero(self.xi.dtype, self.dim)
        self.wall_on[i, w] = 0

    @ti.func
    def separation(self, x_i, x_j):
        """The vector from centre i to centre j, the minimum image in a periodic box."""
        return periodic_separation(x_i, x_j, self.period_x, self.period_y)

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
        """Slot ``slot`` of i takes pair (i, j)'s history, force and touching flag from i's
        list in ``rows`` (the table before this build), else from j's, the signed values
        negated (a half table holds the pair on one side only; converting needs both). Not
        listed: an empty slot, apart."""
        owner, k, sign = i, self._slot_of(rows, i, j), 1.0
        if k < 0:
            owner, k, sign = j, self._slot_of(rows, j, i), -1.0
        real = self.xi.dtype
        f = ti.Vector.zero(real, self.dim)
        touching = 0
        if k >= 0:
            f = sign * rows.f_pair[owner, k]
            touching = rows.touching[owner, k]
        for h, mine, before in ti.static(zip(self.histories, self.slot_history,
                                             rows.slot_history, strict=True)):
            value = history_value(h, ti.Vector.zero(real, h.width), 0)
            if k >= 0:
                value = (sign if ti.static(h.signed) else 1.0) * before[owner, k]
            mine[i, slot] = value
        self.f_pair[i, slot] = f
        self.touching[i, slot] = touching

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
        width = ti.static(self.history_width)
        fields = ti.static(self.slot_history)
        # i's old row in registers (unrolled: no dynamic index into a local matrix): every
        # history's components side by side, a column per slot
        old_count = self.count[i]
        old_partner = ti.Vector.zero(ti.i32, slots)
        old = ti.Matrix.zero(real, width, slots)
        for k in ti.static(range(slots)):  # (unused by a change of kind)
            old_partner[k] = self.partner[i, k]
            for h, f, at in ti.static(zip(self.histories, fields, self.history_at,
                                          strict=True)):
                if ti.static(h.width == 1):
                    old[at, k] = f[i, k]
                else:
                    value = f[i, k]
                    for comp in ti.static(range(h.width)):
                        old[at + comp, k] = value[comp]
        x_i = state.pos[i]
        reach = props.radius[i] + skin
        count = 0
        lo = 0  # the half table lists only j > i
        if ti.static(self.kind == HALF):
            lo = i + 1
        if ti.static(self.dim == 2):
            cx, cy = grid.cell_coords(x_i)
            # dx unrolled, dy a loop: the same cells in the same order, a third of the
            # unrolled copies of this body (most of a kernel's frontend and compile time; a
            # build is as fast)
            for dx in ti.static(range(-1, 2)):
                for dy in range(-1, 2):
                    nx, ny = cx + dx, cy + dy
                    if ti.static(self.period_x > 0.0):  # the columns wrap (at least 3)
                        nx = (nx + grid.nx) % grid.nx
                    if 0 <= nx < grid.nx and 0 <= ny < grid.ny:
                        count = self._list_cell(i, ny * grid.nx + nx, x_i, reach, lo, count,
                                                old_count, old_partner, old, state, props,
                                                grid, flags, rows)
        else:
            cx, cy, cz = grid.cell_coords_3d(x_i)
            # one copy of the cell's body, the 27 cells in loops (3D compiles are long)
            for dx in range(-1, 2):
                for dy in range(-1, 2):
                    for dz in range(-1, 2):
                        nx, ny, nz = cx + dx, cy + dy, cz + dz
                        if ti.static(self.period_x > 0.0):
                            nx = (nx + grid.nx) % grid.nx
                        if ti.static(self.period_y > 0.0):
                            ny = (ny + grid.ny) % grid.ny
                        if 0 <= nx < grid.nx and 0 <= ny < grid.ny and 0 <= nz < grid.nz:
                            c = (nz * grid.ny + ny) * grid.nx + nx
                            count = self._list_cell(i, c, x_i, reach, lo, count, old_count,
                                                    old_partner, old, state, props, grid,
                                                    flags, rows)
        self.count[i] = ti.min(count, self.slots)
        self.ref_pos[i] = x_i

    @ti.func
    def _list_cell(self, i, c, x_i, reach, lo, count, old_count, old_partner, old, state,
                   props, grid, flags, rows: ti.template()):
        """List the neighbours of i in cell c (the build's inner loop); returns the count."""
        real = self.xi.dtype
        slots = ti.static(self.slots)
        width = ti.static(self.history_width)
        fields = ti.static(self.slot_history)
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
                        carried = ti.Vector.zero(real, width)
                        for q in ti.static(range(slots)):
                            if q < old_count and old_partner[q] == j:
                                for comp in ti.static(range(width)):
                                    carried[comp] = old[comp, q]
                        for h, f, at in ti.static(zip(self.histories, fields,
                                                      self.history_at, strict=True)):
                            f[i, count] = history_value(h, carried, at)
                        # 1 = "stores due": the next force pass writes this slot
                        # (zeros, if the carried spring's pair is apart by then).
                        self.touching[i, count] = 1
                    self.sqrt_m_eff[i, count] = ti.sqrt(m_i * m_j / (m_i + m_j))
                else:
                    flags.set(CONTACT_SLOTS, i)
                count += 1
        return count

    @ti.func
    def finish_build(self):
        """Count the build just done and clear the request."""
        self.n_builds[None] = self.n_builds[None] + 1
        self.need[None] = 0


@ti.data_oriented
class RowsBefore:
    """A copy of a table's rows (``partner``, ``f_pair``, ``touching``, ``count`` and every
    history of :attr:`ContactTable.histories`) for a change of kind, whose build reads other
    disks' old rows while it rewrites the table. Its own fields, allocated only then;
    :meth:`release` frees them. Not part of the engine's fields (nor of checkpoints)."""

    def __init__(self, table: ContactTable):
        real = table.xi.dtype
        shape = (table.n, table.slots)
        fb = ti.FieldsBuilder()
        self.partner = ti.field(ti.i32)
        self.f_pair = ti.Vector.field(table.dim, real)
        self.touching = ti.field(ti.i32)
        self.slot_history = [history_field(h, real) for h in table.histories]
        fb.dense(ti.ij, shape).place(self.partner, self.f_pair, self.touching,
                                     *self.slot_history)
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
                self.f_pair[i, k] = table.f_pair[i, k]
                self.touching[i, k] = table.touching[i, k]
                for mine, theirs in ti.static(zip(self.slot_history, table.slot_history,
                                                  strict=True)):
                    mine[i, k] = theirs[i, k]

    def release(self) -> None:
        self._tree.destroy()
