"""Initial conditions in NumPy: seeded disks (the paper's lattice and its variants), or disks
read from a file.

Nothing here touches Taichi. Positions are in metres with the floor at y = 0 and the side walls
at x = 0 and x = box width.
"""

from __future__ import annotations

import csv
import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import I32_MAX, Material, SceneConfig, lid_height
from ..core.errors import ConfigError
from ..core.placement import random_sequential
from ..core.sizes import draw_diameters

PARTICLE_COLUMNS = ("x", "y", "vx", "vy", "omega", "radius")
# Initial disks may overlap by this fraction of the smaller radius (round-off in user files).
OVERLAP_TOLERANCE = 1e-3


@dataclass(frozen=True)
class Disks:
    """Initial state of N disks: arrays of shape (N, 2) or (N,), SI units."""

    pos: np.ndarray
    vel: np.ndarray
    omega: np.ndarray
    radius: np.ndarray
    box: tuple[float, float]  # width, height of the domain

    @property
    def n(self) -> int:
        return len(self.radius)


def inertia_factor(material: Material) -> float:
    """I / (m R^2): 2/5 for a sphere, 1/2 for a disc (docs/MODEL.md, section 2.2)."""
    return 0.4 if material.mass_model == "sphere" else 0.5


def mass_and_inertia(radius: np.ndarray, material: Material) -> tuple[np.ndarray, np.ndarray]:
    """Mass and moment of inertia per disk for the chosen mass model (docs/MODEL.md, section 2)."""
    r = np.asarray(radius, dtype=np.float64)
    if material.mass_model == "sphere":
        m = 4.0 / 3.0 * math.pi * material.density * r**3
    else:
        m = math.pi * material.density * r**2 * material.thickness
    return m, inertia_factor(material) * m * r**2


def seeded(cfg: SceneConfig, progress=None) -> Disks:
    """Seeded disks: sizes drawn from ``packing.sizes``, placed on the lattice (with gaps) or
    at random, random initial velocities; one seeded generator draws them all, in this order:
    the diameters, the random positions (if any), the speeds, the directions.

    docs/MODEL.md, section 1: for the default bidisperse sizes exactly round(large_fraction *
    N) large disks, shuffled; speeds uniform in [0, max_initial_speed] in a uniformly random
    direction. The lattice's pitch is pitch_factor times the largest diameter the distribution
    can draw; random placement fills the same n_columns x n_rows pitches.
    """
    p = cfg.packing
    if p.dim == 3:
        return _seeded_spheres(cfg, progress)
    rng = np.random.default_rng(cfg.run.seed)
    n = p.n_columns * p.n_rows
    diameters = draw_diameters(p, n, rng)
    width = p.box_width or p.n_columns * p.pitch
    top = p.n_rows * p.pitch
    if p.placement == "random":
        pos = random_sequential(diameters, width, top, rng, progress=progress)
    else:
        col, row = np.meshgrid(np.arange(p.n_columns), np.arange(p.n_rows))
        pos = np.stack([(col.ravel() + 0.5) * p.pitch, (row.ravel() + 0.5) * p.pitch], axis=1)
    speed = rng.uniform(0.0, p.max_initial_speed, n)
    angle = rng.uniform(0.0, 2.0 * math.pi, n)
    vel = np.stack([speed * np.cos(angle), speed * np.sin(angle)], axis=1)
    # The top is open; the grid needs a ceiling well above any ballistic rise from the lattice.
    g = cfg.run.gravity
    rise = p.max_initial_speed / (2.0 * g) * p.max_initial_speed if g > 0 else top  # no ** overflow
    height = p.box_height or 1.5 * top + 2.0 * rise
    return Disks(pos, vel, np.zeros(n), diameters / 2.0, (float(width), float(height)))


def _seeded_spheres(cfg: SceneConfig, progress=None) -> Disks:
    """Seeded spheres on the n_columns x n_depth x n_rows lattice (z up), layer by layer from
    the floor, or placed at random in the box the lattice fills, with :func:`seeded`'s sizes
    and speeds in uniformly random directions."""
    p = cfg.packing
    rng = np.random.default_rng(cfg.run.seed)
    nx, ny, nz = p.n_columns, p.columns_y, p.n_rows
    n = p.n_seeded
    diameters = draw_diameters(p, n, rng)
    width = p.box_width or nx * p.pitch
    depth = p.box_depth or ny * p.pitch
    top = nz * p.pitch
    if p.placement == "random":
        pos = random_sequential(diameters, width, top, rng, progress=progress, depth=depth)
    else:
        iz, iy, ix = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
        pos = (np.stack([ix.ravel(), iy.ravel(), iz.ravel()], axis=1) + 0.5) * p.pitch
    speed = rng.uniform(0.0, p.max_initial_speed, n)
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    g = cfg.run.gravity
    rise = p.max_initial_speed / (2.0 * g) * p.max_initial_speed if g > 0 else top
    height = p.box_height or 1.5 * top + 2.0 * rise
    return Disks(pos, speed[:, None] * direction, np.zeros((n, 3)), diameters / 2.0,
                 (float(width), float(depth), float(height)))


_NPZ_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")  # a zip archive (npz), possibly empty


def disks_of_checkpoint(ck: dict[str, np.ndarray]) -> Disks:
    """The disks of a loaded checkpoint (``io.load_checkpoint``), in the order of their ids."""
    return Disks(ck["pos"].astype(np.float64), ck["vel"].astype(np.float64),
                 ck["omega"].astype(np.float64), ck["radius"].astype(np.float64),
                 tuple(float(b) for b in ck["box"]))


def read_particle_file(path: str | Path) -> dict[str, np.ndarray]:
    """Read x, y, vx, vy, omega, radius from CSV (header row) or npz, with no code execution.

    npz files are recognised by their zip signature (whatever the suffix) and read with
    ``allow_pickle=False``; anything else is read as UTF-8 CSV. An npz with a ``format`` key
    is a stage's output: a ``final.npz`` (``taichi_dem.state``, a taichi_dem run's or a
    LAMMPS import's) or a ``checkpoint.npz`` (``taichi_dem.checkpoint``), read through
    :mod:`taichi_dem.files.io` with its checks; its box comes back as ``box``, so the next stage
    can keep the width. Every failure raises ConfigError naming the file and, for CSV, the
    line.
    """
    path = Path(path)
    where = f"packing.particle_file = {str(path)!r}"
    try:
        with path.open("rb") as fh:
            head = fh.read(4)
    except FileNotFoundError:
        raise ConfigError(f"{where}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"{where}: is a folder, not a CSV or npz file") from None
    except OSError as exc:
        raise ConfigError(f"{where}: cannot read ({exc.strerror})") from None
    if head in _NPZ_MAGIC or path.suffix.lower() == ".npz":
        return _read_npz(path)
    return _read_csv(path)


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    name = str(path)
    try:
        data = np.load(path, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise ConfigError(f"particle file {name!r}: a single .npy array, not an npz "
                              f"archive with columns {', '.join(PARTICLE_COLUMNS)}")
        with data:
            cols = {k: np.asarray(data[k]) for k in data.files if k in PARTICLE_COLUMNS}
            present = set(data.files)
            fmt = np.asarray(data["format"]) if "format" in present else None
    except ConfigError:
        raise
    except Exception as exc:  # noqa: BLE001 - zip, zlib, header and pickle errors alike
        raise ConfigError(f"particle file {name!r}: not a readable npz archive "
                          f"({type(exc).__name__}: {exc})") from None
    if fmt is not None:
        return _read_stage(path, fmt)
    missing = [c for c in PARTICLE_COLUMNS if c not in present]
    if missing:
        raise ConfigError(f"particle file {name!r}: missing column(s) {missing}; "
                          f"needs {', '.join(PARTICLE_COLUMNS)}")
    out = {}
    for c in PARTICLE_COLUMNS:
        a = cols[c]
        if a.ndim != 1 or a.dtype.kind not in "fiu":
            raise ConfigError(f"particle file {name!r}: column {c!r} must be a 1-D "
                              f"numeric array, got shape {a.shape} dtype {a.dtype}")
        with np.errstate(over="ignore", invalid="ignore"):
            out[c] = a.astype(np.float64)
    lengths = {c: len(a) for c, a in out.items()}
    if len(set(lengths.values())) != 1:
        raise ConfigError(f"particle file {name!r}: columns differ in length ({lengths})")
    _check_values(out, name, lines=None)
    return out


def _read_stage(path: Path, fmt: np.ndarray) -> dict[str, np.ndarray]:
    """The disks of a ``final.npz`` or ``checkpoint.npz`` (docs/FORMATS.md), as columns."""
    from ..files import io

    name = str(path)
    kind = fmt.item() if fmt.ndim == 0 and fmt.dtype.kind == "U" else None
    if kind == io.STATE_FORMAT:
        arrays = io.load_state(path)
    elif kind == io.CHECKPOINT_FORMAT:
        arrays = io.load_checkpoint(path)
    else:
        raise ConfigError(f"particle file {name!r}: format {kind or fmt!r} is neither "
                          f"{io.STATE_FORMAT!r} (a final.npz) nor {io.CHECKPOINT_FORMAT!r} (a "
                          f"checkpoint.npz); a plain npz of columns "
                          f"{', '.join(PARTICLE_COLUMNS)} must have no 'format' key")
    for key, shape in (("pos", 2), ("vel", 2), ("omega", 1), ("radius", 1), ("box", 1)):
        a = arrays.get(key)
        if a is None or a.ndim != shape or a.dtype.kind not in "fiu":
            raise ConfigError(f"particle file {name!r} ({kind}): {key!r} is "
                              f"{'missing' if a is None else f'{a.dtype} {a.shape}'}; the "
                              f"file is damaged")
    pos, vel = arrays["pos"].astype(np.float64), arrays["vel"].astype(np.float64)
    out = {"x": pos[:, 0].copy(), "y": pos[:, 1].copy(), "vx": vel[:, 0].copy(),
           "vy": vel[:, 1].copy(), "omega": arrays["omega"].astype(np.float64),
           "radius": arrays["radius"].astype(np.float64)}
    lengths = {c: len(a) for c, a in out.items()}
    if len(set(lengths.values())) != 1:
        raise ConfigError(f"particle file {name!r} ({kind}): arrays differ in length "
                          f"({lengths})")
    _check_values(out, name, lines=None)
    out["box"] = arrays["box"].astype(np.float64)
    return out


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    """CSV with a header row; blank lines and lines starting with # are skipped. Line numbers
    in messages are the file's physical lines (1-based)."""
    name = str(path)
    header, values, lines = None, [], []
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            for row in reader:
                line = reader.line_num
                if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
                    continue
                if header is None:
                    header = _csv_header(row, name, line)
                    continue
                values.append(_csv_row(row, header, name, line))
                lines.append(line)
    except UnicodeDecodeError as exc:
        raise ConfigError(f"particle file {name!r}: not UTF-8 text (byte {exc.start}); a CSV "
                          f"with a header row, or an npz archive, is expected") from None
    except csv.Error as exc:
        raise ConfigError(f"particle file {name!r} line {reader.line_num}: not CSV ({exc})"
                          ) from None
    except OSError as exc:
        raise ConfigError(f"particle file {name!r}: cannot read ({exc.strerror})") from None
    if header is None:
        raise ConfigError(f"particle file {name!r}: empty (needs a header row "
                          f"{','.join(PARTICLE_COLUMNS)} and one row per disk)")
    table = np.asarray(values, dtype=np.float64).reshape(len(values), len(PARTICLE_COLUMNS))
    out = {c: table[:, k].copy() for k, c in enumerate(PARTICLE_COLUMNS)}
    _check_values(out, name, lines=lines)
    return out


def _csv_header(row: list[str], name: str, line: int) -> dict[str, int]:
    """Column name -> index of the six columns, refusing missing and repeated names."""
    header = [h.strip() for h in row]
    missing = [c for c in PARTICLE_COLUMNS if c not in header]
    if missing:
        raise ConfigError(f"particle file {name!r} line {line}: header lacks {missing}; "
                          f"needs {', '.join(PARTICLE_COLUMNS)}")
    twice = [c for c in PARTICLE_COLUMNS if header.count(c) > 1]
    if twice:
        raise ConfigError(f"particle file {name!r} line {line}: column(s) {twice} appear "
                          f"more than once in the header")
    return {"n_fields": len(header), **{c: header.index(c) for c in PARTICLE_COLUMNS}}


def _csv_row(row: list[str], header: dict[str, int], name: str, line: int) -> list[float]:
    if len(row) != header["n_fields"]:
        raise ConfigError(f"particle file {name!r} line {line}: {len(row)} fields, "
                          f"header has {header['n_fields']}")
    out = []
    for c in PARTICLE_COLUMNS:
        text = row[header[c]]
        try:
            out.append(float(text))
        except ValueError:
            raise ConfigError(f"particle file {name!r} line {line}: column {c!r} = "
                              f"{text[:40]!r} is not a number") from None
    return out


def _check_values(cols: dict[str, np.ndarray], path: str, lines: list[int] | None,
                  source: str | None = None) -> None:
    """Finite columns, positive radii, at least one disk; ``source`` names the disks in the
    messages (default: the particle file ``path``)."""
    source = source or f"particle file {path!r}"

    def where(k: int) -> str:
        return f"line {lines[k]}" if lines is not None else f"row {k}"

    if len(cols["x"]) == 0:
        raise ConfigError(f"{source}: no disks")
    for c in PARTICLE_COLUMNS:
        bad = np.flatnonzero(~np.isfinite(cols[c]))
        if bad.size:
            raise ConfigError(f"{source} {where(bad[0])}: "
                              f"{c} = {cols[c][bad[0]]} is not finite")
    bad = np.flatnonzero(cols["radius"] <= 0)
    if bad.size:
        raise ConfigError(f"{source} {where(bad[0])}: "
                          f"radius = {cols['radius'][bad[0]]} must be > 0 m")


ARRAYS_SOURCE = "disks from arrays"


def disks_from_arrays(pos, radius, box, vel=None, omega=None) -> Disks:
    """:class:`Disks` from NumPy arrays (a scene built in a script, docs/API.md): ``pos``
    (N, 2) m, ``radius`` (N,) or one number, m, ``box`` (width, height) m, ``vel`` (N, 2)
    m/s and ``omega`` (N,) rad/s (default zero). Checked as a particle file's columns are
    (finite, radii > 0), each failure a ConfigError naming the array and the row; the box
    and overlaps are checked with the scene (:func:`check_disks`)."""
    def array(key, value, shape):
        try:
            a = np.array(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise ConfigError(f"{ARRAYS_SOURCE}: {key} is not an array of numbers "
                              f"({type(value).__name__})") from None
        if shape == (n,) and a.ndim == 0:
            a = np.full(n, float(a))
        if a.shape != shape:
            raise ConfigError(f"{ARRAYS_SOURCE}: {key} has shape {a.shape}, needs {shape} "
                              f"(N = {n} disks, from pos)")
        return a

    p = np.asarray(pos, dtype=object)
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise ConfigError(f"{ARRAYS_SOURCE}: pos has shape {p.shape}, needs (N, 2) (x, y of "
                          f"each disk, m) or, for spheres, (N, 3) (x, y, z)")
    n, dim = p.shape
    spin = (n,) if dim == 2 else (n, 3)
    pos = array("pos", pos, (n, dim))
    radius = array("radius", radius, (n,))
    vel = np.zeros((n, dim)) if vel is None else array("vel", vel, (n, dim))
    omega = np.zeros(spin) if omega is None else array("omega", omega, spin)
    w = omega if dim == 2 else np.linalg.norm(omega, axis=1)
    cols = {"x": pos[:, 0], "y": pos[:, 1], "vx": vel[:, 0], "vy": vel[:, 1],
            "omega": w, "radius": radius}
    for key, a in (("pos", pos), ("vel", vel), ("omega", omega)):  # every component
        bad = np.flatnonzero(~np.isfinite(a.reshape(n, -1)).all(axis=1))
        if bad.size:
            raise ConfigError(f"{ARRAYS_SOURCE} row {bad[0]}: {key} = {a[bad[0]].tolist()} "
                              f"is not finite")
    _check_values(cols, "", None, source=ARRAYS_SOURCE)
    b = np.asarray(box, dtype=object).ravel()
    sides = "(width, height)" if dim == 2 else "(width, depth, height)"
    if len(b) != dim or not all(isinstance(v, (int, float, np.number)) and not isinstance(
            v, bool) for v in b):
        raise ConfigError(f"box = {box!r}: must be {sides} in m, as pos has shape {p.shape} "
                          f"({'disks' if dim == 2 else 'spheres'})")
    return Disks(pos, vel, omega, radius, tuple(float(v) for v in b))


def from_file(cfg: SceneConfig) -> Disks:
    """Disks from ``packing.particle_file``; the box width must be given in the scene."""
    p = cfg.packing
    cols = read_particle_file(p.particle_file)
    pos = np.stack([cols["x"], cols["y"]], axis=1)
    vel = np.stack([cols["vx"], cols["vy"]], axis=1)
    r = cols["radius"]
    # A stage's output carries its box: the next stage keeps its width unless told otherwise.
    width = p.box_width or (float(cols["box"][0]) if "box" in cols else 0.0)
    if width <= 0:
        raise ConfigError("packing.box_width = 0: a scene with a particle_file must give the "
                          "box width in metres (the walls stand at x = 0 and x = box_width); "
                          "only a final.npz or checkpoint.npz brings its own")
    height = p.box_height or (float(cols["box"][1]) if "box" in cols else
                              2.0 * float(np.max(pos[:, 1] + r)) + 4.0 * float(np.max(r)))
    return Disks(pos, vel, cols["omega"].copy(), r.copy(), (float(width), float(height)))


def initial_disks(cfg: SceneConfig, progress=None) -> Disks:
    """The scene's initial disks, checked against the box, for overlaps, for masses the
    arithmetic can hold, and for the capacities of the fields. ``progress(message)`` hears
    how far a long random placement is."""
    try:
        disks = from_file(cfg) if cfg.packing.particle_file else seeded(cfg, progress)
    except MemoryError:
        p = cfg.packing
        raise ConfigError(f"packing: the initial disks do not fit in memory (n_columns * n_rows "
                          f"= {p.n_seeded})") from None
    check_disks(disks, cfg)
    return disks


# The cell grid and the contact table are Taichi fields indexed with i32; a grid of more cells
# than this (a huge box around small disks) would also cost gigabytes for nothing.
MAX_CELLS = 100_000_000


def check_disks(d: Disks, cfg: SceneConfig | None = None) -> None:
    """Refuse disks outside the box or overlapping beyond OVERLAP_TOLERANCE (O(N) via cells);
    with ``cfg``, also masses out of floating-point range and capacities beyond the fields'."""
    if len(d.box) == 3:
        _check_spheres(d, cfg)
        return
    w, h = d.box
    if not (math.isfinite(w) and math.isfinite(h) and w > 0 and h > 0):
        raise ConfigError(f"the box is {w:.6g} x {h:.6g} m: both sides must be finite and > 0 "
                          f"(check packing.box_width, box_height, max_initial_speed, gravity)")
    if cfg is not None:
        _check_capacity(d, cfg)
        _check_mass(d, cfg.material)
    x, y, r = d.pos[:, 0], d.pos[:, 1], d.radius
    if cfg is not None and cfg.packing.periodic_x:  # no side walls: the centres in [0, W)
        side = (x < 0) | (x >= w)
    else:
        side = (x - r < -OVERLAP_TOLERANCE * r) | (x + r > w + OVERLAP_TOLERANCE * r)
    outside = np.flatnonzero(side | (y - r < -OVERLAP_TOLERANCE * r) | (y + r > h))
    if outside.size:
        i = outside[0]
        raise ConfigError(f"initial disk {i} at ({x[i]:.6g}, {y[i]:.6g}) m with radius "
                          f"{r[i]:.6g} m lies outside the box [0, {w:.6g}] x [0, {h:.6g}] m")
    lid = lid_height(cfg) if cfg is not None else None
    if lid is not None and np.any(y + r > lid + OVERLAP_TOLERANCE * r):
        i = int(np.argmax(y + r))
        raise ConfigError(f"walls: the lid (wall = \"top\", position = {lid:.6g} m) cuts the "
                          f"initial disks: disk {i} reaches {y[i] + r[i]:.6g} m; place the lid "
                          f"above {y[i] + r[i]:.6g} m, or place fewer disks below it")
    i, j, overlap = _worst_overlap(d.pos, r)
    if i >= 0 and overlap > OVERLAP_TOLERANCE * min(r[i], r[j]):
        raise ConfigError(f"initial disks {i} and {j} overlap by {overlap:.3g} m "
                          f"({overlap / min(r[i], r[j]):.2%} of the smaller radius; tolerance "
                          f"{OVERLAP_TOLERANCE:.1%}): move them apart")


def _check_spheres(d: Disks, cfg: SceneConfig | None) -> None:
    """:func:`check_disks` for spheres in a (width, depth, height) box."""
    box = np.asarray(d.box, dtype=np.float64)
    if not (np.all(np.isfinite(box)) and np.all(box > 0)):
        raise ConfigError(f"the box is {' x '.join(f'{b:.6g}' for b in box)} m: every side "
                          f"must be finite and > 0 (check packing.box_width, box_depth, "
                          f"box_height, max_initial_speed, gravity)")
    if cfg is not None:
        _check_capacity(d, cfg)
        _check_mass(d, cfg.material)
    x, r = d.pos, d.radius[:, None]
    tol = OVERLAP_TOLERANCE * r
    out = (x - r < -tol) | (x + r > box + tol)
    if cfg is not None:  # a periodic axis: the centres in [0, side)
        for axis, on in ((0, cfg.packing.periodic_x), (1, cfg.packing.periodic_y)):
            if on:
                out[:, axis] = (x[:, axis] < 0) | (x[:, axis] >= box[axis])
    outside = np.flatnonzero(out.any(axis=1))
    if outside.size:
        i = outside[0]
        raise ConfigError(f"initial sphere {i} at ({', '.join(f'{c:.6g}' for c in x[i])}) m "
                          f"with radius {d.radius[i]:.6g} m lies outside the box "
                          f"{' x '.join(f'[0, {b:.6g}]' for b in box)} m")
    lid = lid_height(cfg) if cfg is not None else None
    if lid is not None and np.any(x[:, 2] + d.radius > lid + OVERLAP_TOLERANCE * d.radius):
        i = int(np.argmax(x[:, 2] + d.radius))
        raise ConfigError(f"walls: the lid (wall = \"top\", position = {lid:.6g} m) cuts the "
                          f"initial spheres: sphere {i} reaches {x[i, 2] + d.radius[i]:.6g} m; "
                          f"place the lid above it")
    i, j, overlap = _worst_overlap(d.pos, d.radius)
    if i >= 0 and overlap > OVERLAP_TOLERANCE * min(d.radius[i], d.radius[j]):
        raise ConfigError(f"initial spheres {i} and {j} overlap by {overlap:.3g} m: move "
                          f"them apart")


def _check_capacity(d: Disks, cfg: SceneConfig) -> None:
    n, slots = d.n, cfg.numerics.contact_slots
    if 2 * n * slots > I32_MAX:
        raise ConfigError(f"{n} disks with numerics.contact_slots = {slots} need a contact table "
                          f"of 2 * n * slots = {2 * n * slots} entries, more than {I32_MAX} "
                          f"(Taichi's i32 index): use fewer disks or fewer slots")
    d_max = 2.0 * float(np.max(d.radius))
    cells = float(np.prod([side / d_max for side in d.box]))  # no OverflowError on huge boxes
    if cells > MAX_CELLS:
        raise ConfigError(f"the box {d.box[0]:.6g} x {d.box[1]:.6g} m holds {cells:.3g} cells of "
                          f"one largest diameter ({d_max:.3g} m), more than {MAX_CELLS:.0e}: "
                          f"lower packing.box_width / box_height (or max_initial_speed, which "
                          f"sets the automatic height), or raise numerics.cell_capacity_factor")


def _check_mass(d: Disks, material: Material) -> None:
    """Masses, inertias and the fastest contact frequency must be finite and non-zero in f64,
    or the critical step and the integrator divide by zero."""
    with np.errstate(all="ignore"):
        m, inertia = mass_and_inertia(d.radius, material)
        stiff = max(material.k_n, material.k_t, material.k_wall)
        w2 = 14.0 * stiff / np.min(m)  # bounds every mode of stability.critical_step
        ok = (np.all(np.isfinite(m)) and np.all(np.isfinite(inertia)) and np.min(m) > 0
              and np.min(inertia) >= np.finfo(np.float64).tiny and np.isfinite(w2)
              and np.all(np.isfinite(1.0 / inertia)))
    if not ok:
        raise ConfigError(f"material.density = {material.density!r} kg/m^3 with radii "
                          f"{float(np.min(d.radius)):.3g} to {float(np.max(d.radius)):.3g} m "
                          f"gives masses {float(np.min(m)):.3g} to {float(np.max(m)):.3g} kg "
                          f"(with stiffness {stiff:.3g} N/m): out of floating-point range; use "
                          f"SI units (kg/m^3, m, N/m)")


def touching_pairs(pos: np.ndarray, radius: np.ndarray, skin: float = 0.0):
    """All pairs i < j with |x_i - x_j| < R_i + R_j + skin, by a cell sort (O(N)). Returns
    (i, j, overlap), the overlap R_i + R_j - |x_i - x_j| (down to -skin)."""
    pos = np.asarray(pos, dtype=np.float64)
    r = np.asarray(radius, dtype=np.float64)
    n = len(r)
    cell = 2.0 * float(r.max()) + skin
    key = np.floor((pos - pos.min(axis=0)) / cell).astype(np.int64)
    # cells numbered x first, then y (and z), one empty cell around: offsets never wrap
    spans = [int(key[:, a].max()) + 3 for a in range(pos.shape[1])]
    strides = [int(np.prod(spans[a + 1:])) for a in range(pos.shape[1])]
    code = sum((key[:, a] + 1) * strides[a] for a in range(pos.shape[1]))
    order = np.argsort(code, kind="stable")
    sorted_code = code[order]
    out_i, out_j, out_o = [], [], []
    for offset in itertools.product((-1, 0, 1), repeat=pos.shape[1]):
        target = code + sum(o * st for o, st in zip(offset, strides, strict=True))
        lo = np.searchsorted(sorted_code, target, side="left")
        hi = np.searchsorted(sorted_code, target, side="right")
        counts = hi - lo
        if counts.sum() == 0:
            continue
        ii = np.repeat(np.arange(n), counts)
        first = np.repeat(lo - (np.cumsum(counts) - counts), counts)
        jj = order[first + np.arange(counts.sum())]
        keep = ii < jj
        ii, jj = ii[keep], jj[keep]
        ov = r[ii] + r[jj] - np.linalg.norm(pos[jj] - pos[ii], axis=1)
        hit = ov > -skin
        out_i.append(ii[hit])
        out_j.append(jj[hit])
        out_o.append(ov[hit])
    if not out_i:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
    return np.concatenate(out_i), np.concatenate(out_j), np.concatenate(out_o)


def _worst_overlap(pos: np.ndarray, r: np.ndarray) -> tuple[int, int, float]:
    """Largest pairwise overlap (i, j, overlap in m), or (-1, -1, 0) if nothing touches."""
    ii, jj, ov = touching_pairs(pos, r)
    if len(ov) == 0:
        return -1, -1, 0.0
    k = int(np.argmax(ov))
    return int(ii[k]), int(jj[k]), float(ov[k])
