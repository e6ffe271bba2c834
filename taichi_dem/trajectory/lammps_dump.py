"""LAMMPS text dumps: ``dump custom`` for the disks, ``dump local`` for the contacts.

The layout is LAMMPS's own (``ITEM: TIMESTEP``, ``ITEM: NUMBER OF ATOMS``, ``ITEM: BOX
BOUNDS``, ``ITEM: ATOMS <columns>``), so LAMMPS's ``read_dump`` and OVITO's LAMMPS dump
reader take the disk files as they take LAMMPS's; the contact files are what ``dump local``
writes after ``dump_modify label BONDS`` (``ITEM: NUMBER OF BONDS``, ``ITEM: BONDS
<columns>``), the label that tells OVITO's dump local reader the entries are bonds.

One file per frame, ``dump.particles.<step>.txt`` and ``dump.contacts.<step>.txt`` (step
zero-padded to 10 digits), rather than one growing multi-frame file: each frame is written
atomically (a run killed mid-write never leaves half a frame for a reader to choke on), a
resumed run drops the frames past its checkpoint by deleting files rather than truncating a
large text file, and both readers take a sequence as readily (OVITO: the wildcard
``dump.particles.*.txt``; LAMMPS's read_dump reads one step from one file anyway).

Units are SI (LAMMPS ``units si``). A 2D run has z = 0 and a thin periodic z extent of
+- the largest radius (LAMMPS requires a periodic z in 2D). Boundaries ``ff fm pp``: fixed
side walls at x = 0 and W, a fixed floor at y = 0, an open top (the box reaches the box
height or the highest disk top, whichever is higher); a periodic box (docs/MODEL.md 1.8)
writes ``pp fm pp``, periodic in x from 0 to W. A 3D run (spheres) writes x, y and z, its
velocities and spins as 3-vectors (``vz``, ``omegax omegay``) and its contacts' ``fz bz``;
its box is x in [0, W], y in [0, D] and z from the floor up, boundaries ``ff ff fm`` (side,
front and back walls, floor, open top), ``pp`` in x and in y where the box wraps. Numbers
are written with 17 significant digits, so float64 values read back exactly.
"""

from __future__ import annotations

import io as pyio
from pathlib import Path

import numpy as np

from ..files.io import atomic_write_text
from .frame import Frame

PARTICLE_COLUMNS = ("id", "type", "x", "y", "z", "radius", "mass", "vx", "vy", "omegaz",
                    "fx", "fy")
CONTACT_COLUMNS = ("batom1", "batom2", "fn", "ft", "fx", "fy", "bx", "by")
PARTICLE_COLUMNS_3D = ("id", "type", "x", "y", "z", "radius", "mass", "vx", "vy", "vz",
                       "omegax", "omegay", "omegaz", "fx", "fy", "fz")
CONTACT_COLUMNS_3D = ("batom1", "batom2", "fn", "ft", "fx", "fy", "fz", "bx", "by", "bz")
BOUNDARY = "ff fm pp"
BOUNDARY_PERIODIC = "pp fm pp"
PARTICLE_PATTERN = "dump.particles.{step:010d}.txt"
CONTACT_PATTERN = "dump.contacts.{step:010d}.txt"


def particle_columns(dim: int) -> tuple[str, ...]:
    return PARTICLE_COLUMNS if dim == 2 else PARTICLE_COLUMNS_3D


def contact_columns(dim: int) -> tuple[str, ...]:
    return CONTACT_COLUMNS if dim == 2 else CONTACT_COLUMNS_3D


def box_bounds(frame: Frame) -> np.ndarray:
    """(3, 2) lo, hi in x, y, z (docstring above)."""
    up = frame.dim - 1  # y in 2D, z in 3D
    top = float(np.max(frame.pos[:, up] + frame.radius)) if frame.n else 0.0
    height = max(float(frame.box[up]), top)
    if frame.dim == 3:
        return np.array([[0.0, frame.box[0]], [0.0, frame.box[1]], [0.0, height]])
    rz = float(frame.radius.max()) if frame.n else 0.5 * float(frame.box[0])
    return np.array([[0.0, frame.box[0]], [0.0, height], [-rz, rz]])


def boundary(frame: Frame) -> str:
    """LAMMPS's boundary letters of the frame's box (docstring above)."""
    if frame.dim == 2:
        return BOUNDARY_PERIODIC if frame.periodic_x else BOUNDARY
    return " ".join(("pp" if frame.periodic_x else "ff", "pp" if frame.periodic_y else "ff",
                     "fm"))


def _header(frame: Frame, count_label: str, count: int) -> str:
    lines = ["ITEM: TIMESTEP", str(frame.step), f"ITEM: NUMBER OF {count_label}", str(count),
             f"ITEM: BOX BOUNDS {boundary(frame)}"]
    lines += [f"{lo:.17g} {hi:.17g}" for lo, hi in box_bounds(frame)]
    return "\n".join(lines) + "\n"


def _table(columns: list[np.ndarray], integer: int) -> str:
    """Rows of the columns, the first ``integer`` of them as integers."""
    if not len(columns[0]):
        return ""
    buf = pyio.StringIO()
    fmt = " ".join(["%d"] * integer + ["%.17g"] * (len(columns) - integer))
    np.savetxt(buf, np.column_stack(columns), fmt=fmt)
    return buf.getvalue()


def particles_text(frame: Frame) -> str:
    """A ``dump custom`` frame: :func:`particle_columns`, one disk a line, ids from 1."""
    if frame.dim == 2:
        cols = [frame.ids, frame.types, frame.pos[:, 0], frame.pos[:, 1], np.zeros(frame.n),
                frame.radius, frame.mass, frame.vel[:, 0], frame.vel[:, 1], frame.omega,
                frame.force[:, 0], frame.force[:, 1]]
    else:
        cols = [frame.ids, frame.types, *frame.pos.T, frame.radius, frame.mass, *frame.vel.T,
                *frame.omega.reshape(-1, 3).T, *frame.force.T]
    return (_header(frame, "ATOMS", frame.n)
            + f"ITEM: ATOMS {' '.join(particle_columns(frame.dim))}\n" + _table(cols, 2))


def contacts_text(frame: Frame) -> str:
    """A ``dump local`` frame: :func:`contact_columns`, one disk-disk contact a line (wall
    contacts are not bonds between atoms: their sums are in thermo.csv)."""
    cols = [frame.ids[frame.contact_i], frame.ids[frame.contact_j], frame.fn, frame.ft,
            *frame.contact_force.T, *frame.branch.T]
    return (_header(frame, "BONDS", len(frame.fn))
            + f"ITEM: BONDS {' '.join(contact_columns(frame.dim))}\n" + _table(cols, 2))


def write_frame(folder: Path, frame: Frame) -> list[Path]:
    """Both files of one frame into ``folder``; returns their paths."""
    paths = [Path(folder) / PARTICLE_PATTERN.format(step=frame.step),
             Path(folder) / CONTACT_PATTERN.format(step=frame.step)]
    atomic_write_text(paths[0], particles_text(frame))
    atomic_write_text(paths[1], contacts_text(frame))
    return paths
