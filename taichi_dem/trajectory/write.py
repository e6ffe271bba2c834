"""A trajectory frame of a running simulation written with one call: the LAMMPS dumps or
the VTK frame of the step it stands at (docs/API.md; the files: docs/FORMATS.md). The
deposition's :class:`~.recorder.Recorder` writes its frames through these same calls.

``sim`` is any object with the Simulation's public face: ``snapshot()`` and
``state_view()`` (both in the order of the disks' ids); nothing here touches Taichi.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import lammps_dump, vtk_xml
from .frame import Frame, frame_of


def current_frame(sim, snap: dict | None = None) -> Frame:
    """The frame of ``sim``'s step: the disks in play with their 1-based ids (id + 1);
    ``snap``: ``sim.snapshot()`` if taken already at this step."""
    ids = np.flatnonzero(sim.state_view().active).astype(np.int64) + 1
    return frame_of(sim.snapshot() if snap is None else snap, ids)


def dump_frame(folder: str | Path, frame: Frame) -> list[Path]:
    """``frame`` as LAMMPS text dumps in ``folder`` (made if missing)."""
    Path(folder).mkdir(parents=True, exist_ok=True)
    return lammps_dump.write_frame(Path(folder), frame)


def vtk_frame(folder: str | Path, frame: Frame) -> Path:
    """``frame`` as a VTK PolyData file in ``folder`` (made if missing), listed with its
    time in the folder's ``trajectory.pvd`` (a frame of the same step replaced)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = vtk_xml.write_frame(folder, frame)
    pvd = folder / vtk_xml.COLLECTION
    entries = [e for e in vtk_xml.read_collection(pvd) if e[1] != path.name]
    vtk_xml.write_collection(pvd, entries + [(frame.time, path.name)])
    return path


def write_dump(sim, folder: str | Path) -> list[Path]:
    """Write ``sim``'s state now as LAMMPS dumps into ``folder``:
    ``dump.particles.<step>.txt`` (``dump custom``) and ``dump.contacts.<step>.txt``
    (``dump local``); returns both paths. OVITO reads them as LAMMPS's own."""
    return dump_frame(folder, current_frame(sim))


def write_vtk(sim, folder: str | Path) -> Path:
    """Write ``sim``'s state now as ``frame.<step>.vtp`` into ``folder`` and list it in
    ``trajectory.pvd`` (ParaView opens the collection); returns the .vtp path."""
    return vtk_frame(folder, current_frame(sim))
