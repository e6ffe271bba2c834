"""The phases of a time step, each written once as a per-disk (or per-rebuild) ``ti.func``.

A step, in order (docs/ARCHITECTURE.md, "The step"):

1. :meth:`Phases.kick` - the integrator's second half of the previous step (``after_forces``);
2. :meth:`Phases.drift` - its first half of this step (``before_forces``), the skin test that
   asks for a rebuild, and the parking of disks that left the box through a wall's gap;
3. :meth:`Phases.rebuild` - if asked: bin the disks into the grid, rebuild the neighbour
   table in place (springs carried over);
4. :meth:`Phases.body_forces` - gravity, drag, external and wall forces, overwriting i's totals;
5. :meth:`Phases.pair_forces` (half table, j's share through an accumulator) or
   :meth:`Phases.all_forces` (full table: body, walls and pairs gathered by each disk).

How the phases are looped over (one thread for K steps, a team of threads at barriers, a
launch per step) is :mod:`taichi_dem.engine.schedules.loops`' business, and the profiler
(:mod:`taichi_dem.bench.profile`) times these same functions. A new phase or force term is
one edit here (and, for a new term, in :mod:`taichi_dem.engine.physics.forces`).
"""

import taichi as ti

from .physics.forces import gather_forces, half_body_forces, half_pair_forces
from .physics.integrate import after_forces, before_forces


@ti.data_oriented
class Phases:
    """The engine's parts and the compiled-in choices the phases close over: ``state``,
    ``props``, ``gear``, ``table``, ``grid``, ``walls``, ``flags``; ``model``
    (:class:`~taichi_dem.engine.physics.forces.ModelSwitches`), ``integrator`` (name), ``skin`` (m),
    ``every_step`` (rebuild at every step instead of by the skin test)."""

    def __init__(self, state, props, gear, table, grid, walls, flags, model, integrator: str,
                 skin: float, every_step: bool):
        self.state, self.props, self.gear = state, props, gear
        self.table, self.grid, self.walls, self.flags = table, grid, walls, flags
        self.model = model
        self.integrator = integrator
        self.skin = skin
        self.half_skin2 = (skin / 2.0) ** 2
        self.every_step = every_step
        self.n = state.n

    @ti.func
    def kick(self, i, p):
        """The integrator's step end for disk i, with the forces just evaluated."""
        if self.state.active[i]:
            after_forces(i, self.state, self.props, self.gear, p, self.integrator,
                         self.model.rotation)

    @ti.func
    def drift(self, i, p):
        """The integrator's first half for disk i; asks for a rebuild once i moved over
        skin/2 from where the table was built (or is NaN), or left the box through a gap."""
        if self.state.active[i]:
            before_forces(i, self.state, self.props, self.gear, p, self.integrator,
                          self.model.rotation)
            if ti.static(self.table.period_x > 0.0 or self.table.period_y > 0.0):
                self._wrap(i)
            d = self.table.separation(self.table.ref_pos[i], self.state.pos[i])
            if ti.static(self.every_step) or not d.dot(d) <= self.half_skin2:
                self.table.need[None] = 1
            if self.walls.escaped(self.state.pos[i], p.any_gap):
                self.state.active[i] = 0  # out of the box; the rebuild drops it
                self.table.need[None] = 1

    @ti.func
    def _wrap(self, i):
        """Bring disk i back into [0, W) across the periodic seam (a disk moves far less
        than W in a step); a sphere into [0, D) in y as well, where y is periodic."""
        x = self.state.pos[i]
        for axis, w in ti.static(((0, self.table.period_x), (1, self.table.period_y))):
            if ti.static(w > 0.0):
                if x[axis] < 0.0:
                    x[axis] += w
                if x[axis] >= w:  # also a -1e-20 that the addition rounded up to w
                    x[axis] -= w
        self.state.pos[i] = x

    @ti.func
    def move_walls(self, p):
        """The walls' step (moving walls only, compiled out otherwise): run by one thread
        after the step's forces, so the next step's contacts see the moved planes."""
        if ti.static(self.walls.moving):
            self.walls.move(p.dt)

    @ti.func
    def bin_disks(self):
        """Bin the active disks into the cell grid where a rebuild is due (the flag is read
        in every loop, so that the parallel kernel needs no host round trip)."""
        need = ti.static(self.table.need)
        for c in range(self.grid.n_cells):
            if need[None]:
                self.grid.cell_count[c] = 0
        for i in range(self.n):
            if need[None] and self.state.active[i]:
                self.grid.count_particle(i, self.state.pos[i], self.flags)
        self.grid.prefix_sum(need)
        # Serial scatter keeps the order in each cell, hence the sums, reproducible.
        ti.loop_config(serialize=self.grid.deterministic)
        for i in range(self.n):
            if need[None] and self.state.active[i]:
                self.grid.scatter_particle(i)

    @ti.func
    def build_slots(self, i, rows: ti.template()):
        """Disk i's neighbours into its row of the table (from the binned grid). ``rows``:
        None, or the table's old rows for a change of kind (ContactTable.build_disk)."""
        if self.state.active[i]:
            self.table.build_disk(i, self.state, self.props, self.grid, self.flags, self.skin,
                                  rows)
        else:
            self.table.count[i] = 0

    @ti.func
    def rebuild_loops(self, rows: ti.template()):
        """Binning and the table build where a rebuild is due, without finish_build (it can
        repeat: the profiler's)."""
        self.bin_disks()
        for i in range(self.n):
            if self.table.need[None]:
                self.build_slots(i, rows)

    @ti.func
    def rebuild(self):
        """Bin the disks and rebuild the neighbour table if a rebuild is due."""
        self.rebuild_loops(None)
        if self.table.need[None]:
            self.table.finish_build()

    @ti.func
    def body_forces(self, i, p):
        """Body and wall forces of disk i, overwriting its totals (half loop, first pass)."""
        half_body_forces(i, self.state, self.props, self.table, self.walls, p, self.model)

    @ti.func
    def pair_forces(self, i, p, acc: ti.template(), t, own_end):
        """The pairs of i's half-table slots; j's share to ``acc`` (half loop, second pass)."""
        half_pair_forces(i, self.state, self.props, self.table, p, self.model, acc, t,
                         own_end)

    @ti.func
    def all_forces(self, i, p):
        """Every force on disk i from a full table (gather: writes only i's totals)."""
        gather_forces(i, self.state, self.props, self.table, self.walls, p, self.model)
