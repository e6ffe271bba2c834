"""VTK XML PolyData (``.vtp``) frames and the ``.pvd`` collection that times them, for
ParaView (and anything built on VTK).

A small writer of our own rather than a dependency: meshio writes unstructured grids
(``.vtu``) but not PolyData with mixed vertex and line cells, and the ``vtk`` wheel (~100 MB)
is too much to ask of every install for a few hundred lines of XML. The files follow the
VTK XML format (version 1.0, little-endian, base64 ``binary`` arrays with a UInt64 byte-count
header); the tests read them back with the real ``vtk`` package (vtkXMLPolyDataReader,
vtkPVDReader).

One ``frame.<step>.vtp`` per dump holds

- the disks as points (x, y, 0), one vertex cell each, with point data ``id``, ``type``,
  ``radius`` (m), ``mass`` (kg), ``velocity`` (3, m/s), ``omega`` (rad/s, counter-clockwise),
  ``force`` (3, N: the sum of the contact forces on the disk) and ``speed`` (m/s); spheres
  (a 3D run) as points (x, y, z), with the same arrays and ``omega`` a 3-vector;
- the disk-disk contacts as 2-point line cells between the two centres (in a periodic box
  a contact across the seam is still one line between its two centres, across the box:
  the branch vector is not stored here; the LAMMPS contact dump has it, ``bx by``).

Cell data cover both kinds of cell, vertices first (VTK's order for PolyData): ``cell_kind``
(0 disk, 1 contact), ``contact_force`` (3, N, on the lower id from the higher), ``fn``
(compression positive), ``ft`` (signed) and ``f_mag`` (|F|), all 0 on the disks' cells: a
Threshold on ``cell_kind`` splits them in ParaView. Field data ``TIME`` (s), ``STEP`` and
``PERIODIC_X`` (1: the box wraps in x, docs/MODEL.md 1.8; 0: side walls), and in 3D
``PERIODIC_Y`` (the front and back).
"""

from __future__ import annotations

import base64
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..files.io import atomic_write_text
from .frame import Frame

FRAME_PATTERN = "frame.{step:010d}.vtp"
COLLECTION = "trajectory.pvd"

_TYPES = {np.dtype(np.float64): "Float64", np.dtype(np.int64): "Int64",
          np.dtype(np.int8): "Int8", np.dtype(np.uint8): "UInt8"}


def _array(name: str, values: np.ndarray, components: int = 1) -> str:
    a = np.ascontiguousarray(values)
    a = a.astype(a.dtype.newbyteorder("<"), copy=False)
    raw = a.tobytes()
    blob = base64.b64encode(np.uint64(len(raw)).tobytes() + raw).decode("ascii")
    return (f'<DataArray type="{_TYPES[a.dtype]}" Name="{name}" '
            f'NumberOfComponents="{components}" NumberOfTuples="{len(a) if a.ndim else 1}" '
            f'format="binary">{blob}</DataArray>')


def _xyz(v: np.ndarray) -> np.ndarray:
    """Vectors as VTK's 3 components: a 2D one with z = 0."""
    v = np.asarray(v, dtype=np.float64)
    return v if v.shape[1] == 3 else np.column_stack([v, np.zeros(len(v))])


def polydata_text(frame: Frame) -> str:
    """The ``.vtp`` document of one frame (module docstring)."""
    n, m = frame.n, len(frame.fn)
    point_data = [
        _array("id", frame.ids), _array("type", frame.types),
        _array("radius", frame.radius), _array("mass", frame.mass),
        _array("velocity", _xyz(frame.vel), 3),
        _array("omega", frame.omega, 1 if frame.dim == 2 else 3),
        _array("force", _xyz(frame.force), 3),
        _array("speed", np.linalg.norm(frame.vel, axis=1))]
    zeros = np.zeros(n)
    cell_data = [
        _array("cell_kind", np.concatenate([np.zeros(n, np.uint8), np.ones(m, np.uint8)])),
        _array("contact_force", np.concatenate([np.zeros((n, 3)), _xyz(frame.contact_force)]),
               3),
        _array("fn", np.concatenate([zeros, frame.fn])),
        _array("ft", np.concatenate([zeros, frame.ft])),
        _array("f_mag", np.concatenate([zeros, np.linalg.norm(frame.contact_force, axis=1)]))]
    lines = np.column_stack([frame.contact_i, frame.contact_j]).astype(np.int64).ravel()
    parts = [
        '<?xml version="1.0"?>',
        '<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" '
        'header_type="UInt64">',
        "<PolyData>",
        "<FieldData>" + _array("TIME", np.array([frame.time])) + _array(
            "STEP", np.array([frame.step], np.int64)) + _array(
            "PERIODIC_X", np.array([int(frame.periodic_x)], np.int64))
        + (_array("PERIODIC_Y", np.array([int(frame.periodic_y)], np.int64))
           if frame.dim == 3 else "") + "</FieldData>",
        f'<Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="{m}" '
        'NumberOfStrips="0" NumberOfPolys="0">',
        "<PointData>" + "".join(point_data) + "</PointData>",
        "<CellData>" + "".join(cell_data) + "</CellData>",
        "<Points>" + _array("Points", _xyz(frame.pos), 3) + "</Points>",
        "<Verts>" + _array("connectivity", np.arange(n, dtype=np.int64))
        + _array("offsets", np.arange(1, n + 1, dtype=np.int64)) + "</Verts>",
        "<Lines>" + _array("connectivity", lines)
        + _array("offsets", np.arange(2, 2 * m + 1, 2, dtype=np.int64)) + "</Lines>",
        "</Piece>", "</PolyData>", "</VTKFile>"]
    return "\n".join(parts) + "\n"


def write_frame(folder: Path, frame: Frame) -> Path:
    path = Path(folder) / FRAME_PATTERN.format(step=frame.step)
    atomic_write_text(path, polydata_text(frame))
    return path


def collection_text(entries: list[tuple[float, str]]) -> str:
    """A ``.pvd`` collection: (time in s, file name relative to the .pvd) per frame."""
    rows = [f'<DataSet timestep="{t!r}" group="" part="0" file="{name}"/>'
            for t, name in entries]
    return ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" '
            'byte_order="LittleEndian">\n<Collection>\n' + "\n".join(rows)
            + "\n</Collection>\n</VTKFile>\n")


def read_collection(path: Path) -> list[tuple[float, str]]:
    """The (time, file) entries of a ``.pvd`` this module wrote; [] if there is none or it
    cannot be parsed (a collection is rebuilt from its frames' entries at every dump)."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError):
        return []
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]


def write_collection(path: Path, entries: list[tuple[float, str]]) -> Path:
    return atomic_write_text(path, collection_text(entries))
