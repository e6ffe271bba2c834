"""Uniform cell grid built by counting sort (count, prefix sum, scatter): O(N), every backend.

Cells are at least one largest diameter (plus the skin) wide, so every contact of a disk lies
in its own cell or one of the eight around it (a sphere's: the 26 around it); a box narrower
than that is one column of cells (a column one disk wide is a real scene). A disk outside the
gridded domain sets a flag that the driver turns into an error; the cell index is clamped only
to keep memory accesses safe.
"""

from __future__ import annotations

import math

import taichi as ti

from ..flags import OUT_OF_DOMAIN


@ti.data_oriented
class CellGrid:
    """Fields: ``cell_count``, ``cell_start`` (prefix sums, size n_cells + 1), ``cell_cursor``,
    ``sorted_ids`` (disk ids ordered by cell), ``particle_cell`` (each disk's cell)."""

    def __init__(self, n: int, box: tuple[float, ...], min_cell: float, pos_real,
                 deterministic: bool = True):
        self.dim = len(box)  # compiled in: 2 (width, height) or 3 (width, depth, height)
        # cells per axis, x first (in 3D z is the vertical, y the depth)
        counts = [max(1, math.floor(side / min_cell)) for side in box]
        sizes = [side / c for side, c in zip(box, counts, strict=True)]
        # A box narrower (or lower) than one cell has a single column (row) of cells: every
        # pair is then in the same column, so a cell narrower than min_cell misses nothing.
        if not all(c == 1 or w >= min_cell for c, w in zip(counts, sizes, strict=True)):
            raise ValueError(f"cells {sizes} m are smaller than "
                             f"{min_cell:g} m")  # cannot happen: nx = floor(width / min_cell)
        self.nx, self.ny = counts[0], counts[1]
        self.cell_w, self.cell_h = sizes[0], sizes[1]
        self.nz, self.cell_d = 1, 1.0  # 2D: one layer (in 3D ny, cell_h are the depth's)
        if self.dim == 3:
            self.nz, self.cell_d = counts[2], sizes[2]
        self.n_cells = self.nx * self.ny * self.nz
        self.box = box
        self.deterministic = deterministic
        self.pos_real = pos_real
        self.cell_count = ti.field(ti.i32, shape=self.n_cells)
        self.cell_start = ti.field(ti.i32, shape=self.n_cells + 1)
        self.cell_cursor = ti.field(ti.i32, shape=self.n_cells)
        self.sorted_ids = ti.field(ti.i32, shape=n)
        self.particle_cell = ti.field(ti.i32, shape=n)

    @ti.func
    def cell_coords(self, x):
        """Integer cell coordinates of a point (unclamped)."""
        return (ti.floor(x[0] / self.cell_w, ti.i32), ti.floor(x[1] / self.cell_h, ti.i32))

    @ti.func
    def cell_coords_3d(self, x):
        """Integer cell coordinates of a point of a 3D box (unclamped)."""
        return (ti.floor(x[0] / self.cell_w, ti.i32), ti.floor(x[1] / self.cell_h, ti.i32),
                ti.floor(x[2] / self.cell_d, ti.i32))

    @ti.func
    def count_particle(self, i, x, flags):
        if ti.static(self.dim == 2):
            cx, cy = self.cell_coords(x)
            if cx < 0 or cx >= self.nx or cy < 0 or cy >= self.ny or not (x[0] == x[0]):
                flags.set(OUT_OF_DOMAIN, i)
                cx = ti.min(ti.max(cx, 0), self.nx - 1)
                cy = ti.min(ti.max(cy, 0), self.ny - 1)
            c = cy * self.nx + cx
            self.particle_cell[i] = c
            ti.atomic_add(self.cell_count[c], 1)
        else:
            cx, cy, cz = self.cell_coords_3d(x)
            if (cx < 0 or cx >= self.nx or cy < 0 or cy >= self.ny or cz < 0
                    or cz >= self.nz or not (x[0] == x[0])):
                flags.set(OUT_OF_DOMAIN, i)
                cx = ti.min(ti.max(cx, 0), self.nx - 1)
                cy = ti.min(ti.max(cy, 0), self.ny - 1)
                cz = ti.min(ti.max(cz, 0), self.nz - 1)
            c = (cz * self.ny + cy) * self.nx + cx
            self.particle_cell[i] = c
            ti.atomic_add(self.cell_count[c], 1)

    @ti.func
    def prefix_sum(self, enabled):
        """Exclusive prefix sum of the counts where ``enabled[None]``. Serial: Taichi's
        PrefixSumExecutor refuses the CPU backend, and it runs only at table rebuilds."""
        ti.loop_config(serialize=True)
        for c in range(self.n_cells):
            if enabled[None]:
                if c == 0:
                    self.cell_start[0] = 0
                self.cell_start[c + 1] = self.cell_start[c] + self.cell_count[c]
                self.cell_cursor[c] = self.cell_start[c]

    @ti.func
    def scatter_particle(self, i):
        c = self.particle_cell[i]
        slot = ti.atomic_add(self.cell_cursor[c], 1)
        self.sorted_ids[slot] = i
