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

Units are SI (LAMMPS ``units si``); the run is 2D: z = 0 and a thin periodic z extent of
+- the largest radius (LAMMPS requires a periodic z in 2D). Boundaries ``ff fm pp``: fixed
side walls at x = 0 and W, a fixed floor at y = 0, an open top (the box reaches the box
height or the highest disk top, whichever is higher); a periodic box (docs/MODEL.md 1.8)
writes ``pp fm pp``, periodic in x from 0 to W. Numbers are written with 17
significant digits, so float64 values read back exactly.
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
BOUNDARY = "ff fm pp"
BOUNDARY_PERIODIC = "pp fm pp"
PARTICLE_PATTERN = "dump.particles.{step:010d}.txt"
CONTACT_PATTERN = "dump.contacts.{step:010d}.txt"


def box_bounds(frame: Frame) -> np.ndarray:
    """(3, 2) lo, hi in x, y, z (docstring above)."""
    top = float(np.max(frame.pos[:, 1] + frame.radius)) if frame.n else 0.0
    rz = float(frame.radius.max()) if frame.n else 0.5 * float(frame.box[0])
    return np.array([[0.0, frame.box[0]], [0.0, max(float(frame.box[1]), top)], [-rz, rz]])


def _header(step: int, count_label: str, count: int, bounds: np.ndarray,
            periodic_x: bool = False) -> str:
    lines = ["ITEM: TIMESTEP", str(step), f"ITEM: NUMBER OF {count_label}", str(count),
             f"ITEM: BOX BOUNDS {BOUNDARY_PERIODIC if periodic_x else BOUNDARY}"]
    lines += [f"{lo:.17g} {hi:.17g}" for lo, hi in bounds]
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
    """A ``dump custom`` frame: PARTICLE_COLUMNS, one disk a line, ids from 1."""
    cols = [frame.ids, frame.types, frame.pos[:, 0], frame.pos[:, 1], np.zeros(frame.n),
            frame.radius, frame.mass, frame.vel[:, 0], frame.vel[:, 1], frame.omega,
            frame.force[:, 0], frame.force[:, 1]]
    return (_header(frame.step, "ATOMS", frame.n, box_bounds(frame), frame.periodic_x)
            + f"ITEM: ATOMS {' '.join(PARTICLE_COLUMNS)}\n" + _table(cols, 2))


def contacts_text(frame: Frame) -> str:
    """A ``dump local`` frame: CONTACT_COLUMNS, one disk-disk contact a line (wall contacts
    are not bonds between atoms: their sums are in thermo.csv)."""
    cols = [frame.ids[frame.contact_i], frame.ids[frame.contact_j], frame.fn, frame.ft,
            frame.contact_force[:, 0], frame.contact_force[:, 1], frame.branch[:, 0],
            frame.branch[:, 1]]
    return (_header(frame.step, "BONDS", len(frame.fn), box_bounds(frame), frame.periodic_x)
            + f"ITEM: BONDS {' '.join(CONTACT_COLUMNS)}\n" + _table(cols, 2))


def write_frame(folder: Path, frame: Frame) -> list[Path]:
    """Both files of one frame into ``folder``; returns their paths."""
    paths = [Path(folder) / PARTICLE_PATTERN.format(step=frame.step),
             Path(folder) / CONTACT_PATTERN.format(step=frame.step)]
    atomic_write_text(paths[0], particles_text(frame))
    atomic_write_text(paths[1], contacts_text(frame))
    return paths
