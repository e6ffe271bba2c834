"""State snapshots (``final.npz``) and checkpoints, with their metadata (docs/FORMATS.md).

Files are written atomically (a temporary file in the same folder, flushed to disk, then
``os.replace``), so a crash mid-write never corrupts the previous file: at worst a stray
``*.tmp`` file is left beside it. Files are read with ``allow_pickle=False`` (no code runs),
and a file of another format, or of a newer format version, is refused with ConfigError.
"""

from __future__ import annotations

import errno
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from .. import __version__
from ..config import SceneConfig, loads_toml, to_toml
from ..core.errors import ConfigError
from ..core.permutation import inverse

STATE_FORMAT = "taichi_dem.state"
CHECKPOINT_FORMAT = "taichi_dem.checkpoint"
FORMAT_VERSION = 1  # of final.npz
# 5: the slots' ids (order.ids: the disks sorted by cell); 4: the contact table in one
# buffer, (n, slots); 3: fields named by Simulation.fields(), the table kind (2: by
# attribute). Older checkpoints' fields differ: refused by registry.load.
CHECKPOINT_VERSION = 5
FIELD_PREFIX = "field."  # checkpoint keys holding a field verbatim: field.<part>.<name>
TMP_SUFFIX = ".tmp"
# How an .npz (a zip archive: a file's header, or an empty archive's end) and an .npy start.
# np.load reads any other file as a pickle, and with allow_pickle=False its error is advice
# about allow_pickle: a file that starts otherwise is refused before np.load sees it.
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")
_NPY_MAGIC = b"\x93NUMPY"
_WHAT = {STATE_FORMAT: "a state file (final.npz)", CHECKPOINT_FORMAT: "a checkpoint"}


def _fsync_dir(folder: Path) -> None:
    """Make a rename durable (POSIX); a no-op where folders cannot be opened."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _atomic_write(path: str | Path, write) -> Path:
    """``write(fh)`` into a temporary file beside ``path``, fsync, then rename over it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=TMP_SUFFIX, dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; results are meant to be shared
        os.replace(tmp, path)
    except OSError as exc:  # disk full, say: name the file meant, not the temporary
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from None
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)
    return path


def atomic_savez(path: str | Path, arrays: dict[str, np.ndarray]) -> Path:
    """np.savez_compressed to a temporary file beside ``path``, then rename over it."""
    return _atomic_write(path, lambda fh: np.savez_compressed(fh, **arrays))


def atomic_savefig(fig, path: str | Path, **kwargs) -> Path:
    """A matplotlib figure saved atomically (no empty or cut-off picture on a full disk), in
    the format of ``path``'s suffix; ``kwargs`` go to ``fig.savefig``."""
    fmt = Path(path).suffix.lstrip(".") or "png"
    return _atomic_write(path, lambda fh: fig.savefig(fh, format=fmt, **kwargs))


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write UTF-8 text atomically (summary.json)."""
    return _atomic_write(path, lambda fh: fh.write(text.encode("utf-8")))


def require_input(path: str | Path, option: str, kind: str = "file", fix: str = "") -> Path:
    """``path`` as a Path when it is an existing ``kind`` ("file" or "folder"), else a
    ConfigError naming the option, the path, why and ``fix``: an input that is not there is
    bad input (exit 2) in every subcommand, never a file error of the system (4)."""
    path = Path(path)
    if not (path.is_dir() if kind == "folder" else path.is_file()):
        why = (f"a {'file' if kind == 'folder' else 'folder'}, not a {kind}"
               if path.exists() else f"no such {kind}")
        raise ConfigError(f"{option} {str(path)!r}: {why}" + (f" ({fix})" if fix else ""))
    return path


def check_creatable(folder: str | Path) -> None:
    """Raise the OSError that making ``folder`` (with its parents) would raise, without
    making anything: a run checks its output folder before Taichi starts and makes it only
    once its input is accepted, so a refused run leaves no folder (and no run.log) behind."""
    folder = Path(folder)
    nearest = folder
    while not nearest.exists() and nearest.parent != nearest:
        nearest = nearest.parent
    if not nearest.is_dir():
        raise NotADirectoryError(errno.ENOTDIR, os.strerror(errno.ENOTDIR), str(folder))
    if nearest != folder and not os.access(nearest, os.W_OK | os.X_OK):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(folder))


def stale_temporaries(folder: str | Path) -> list[Path]:
    """Temporary files an earlier process killed mid-write left in ``folder``."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    return sorted(f for f in folder.iterdir() if f.is_file() and f.name.endswith(TMP_SUFFIX)
                  and "." in f.name[: -len(TMP_SUFFIX)])


def format_meta(fmt: str, cfg: SceneConfig, version: int = FORMAT_VERSION
                ) -> dict[str, np.ndarray]:
    """The keys every file of ours carries: its format and version, ours, the scene."""
    return {"format": np.asarray(fmt), "format_version": np.int64(version),
            "taichi_dem_version": np.asarray(__version__), "config_toml": np.asarray(to_toml(cfg))}


def _periodic_flag(snapshot, cfg: SceneConfig) -> dict[str, np.ndarray]:
    """``periodic_x``: the snapshot's own flag, else the scene's (docs/MODEL.md 1.8)."""
    flag = snapshot.get("periodic_x", cfg.packing.periodic_x)
    return {"periodic_x": np.bool_(bool(np.asarray(flag).item()))}


def save_state(path: str | Path, snapshot: dict[str, np.ndarray], cfg: SceneConfig) -> Path:
    """Write a ``final.npz``-style snapshot (from ``Simulation.snapshot()``), with its
    ``periodic_x`` flag (the snapshot's, or the scene's where the snapshot has none)."""
    return atomic_savez(path, {**snapshot, **_periodic_flag(snapshot, cfg),
                               **format_meta(STATE_FORMAT, cfg)})


def _read_periodic_flag(arrays: dict[str, np.ndarray], path) -> None:
    """Set ``arrays["periodic_x"]`` to a 0-d bool. A file written before the flag existed
    takes it from its own configuration (``packing.periodic_x``), and one whose
    configuration cannot be read is taken as walled (False)."""
    flag = arrays.get("periodic_x")
    if flag is None:
        try:
            flag = loads_toml(str(arrays["config_toml"])).packing.periodic_x
        except ConfigError:
            flag = False
    elif flag.ndim != 0 or flag.dtype.kind not in "biu":
        raise ConfigError(f"{str(path)!r}: 'periodic_x' is {flag.dtype} of shape {flag.shape}, "
                          f"not a true/false scalar: the file is damaged")
    arrays["periodic_x"] = np.bool_(bool(np.asarray(flag).item()))


def _scalar(arrays, key, kind: str, path):
    """A 0-d array of ``kind`` ('U' text, 'i' integer) as a Python value, else ConfigError."""
    a = arrays.get(key)
    if a is None:
        return None
    if a.ndim != 0 or a.dtype.kind not in (("i", "u") if kind == "i" else ("U",)):
        raise ConfigError(f"{str(path)!r}: {key!r} is {a.dtype} of shape {a.shape}, not a "
                          f"{'text' if kind == 'U' else 'integer'} scalar: not a taichi_dem file")
    return a.item()


def _load(path: str | Path, fmt: str, version: int = FORMAT_VERSION) -> dict[str, np.ndarray]:
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{str(path)!r}: no such file")
    with path.open("rb") as fh:
        head = fh.read(len(_NPY_MAGIC))
    if not head.startswith(_ZIP_MAGIC + (_NPY_MAGIC,)):
        raise ConfigError(f"{str(path)!r}: not an npz file (it does not start as a zip "
                          f"archive does), so not {_WHAT.get(fmt, 'a ' + fmt + ' file')}: the "
                          f"file is damaged, or is another kind of file")
    try:
        data = np.load(path, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise ConfigError(f"{str(path)!r}: a single .npy array, not a {fmt} file")
        with data:
            arrays = {k: data[k] for k in data.files}
    except ConfigError:
        raise
    except Exception as exc:  # noqa: BLE001 - zip, zlib, header and pickle errors alike
        raise ConfigError(f"{str(path)!r}: not a readable npz file ({type(exc).__name__}: "
                          f"{exc}): the file is damaged (truncated?), or was not written by "
                          f"taichi_dem") from None
    found = _scalar(arrays, "format", "U", path)
    if found != fmt:
        raise ConfigError(f"{str(path)!r}: format {found or '(none)'!r}, expected {fmt!r}")
    found_version = _scalar(arrays, "format_version", "i", path)
    if found_version is None:
        raise ConfigError(f"{str(path)!r}: no format_version: not a taichi_dem file")
    written_by = _scalar(arrays, "taichi_dem_version", "U", path) or "an unknown version"
    if found_version > version:
        raise ConfigError(f"{str(path)!r}: format version {found_version} (taichi_dem "
                          f"{written_by}) is newer than this taichi_dem {__version__} reads "
                          f"({version}); upgrade taichi_dem")
    if found_version < version:
        raise ConfigError(f"{str(path)!r}: format version {found_version} (taichi_dem "
                          f"{written_by}) is older than this taichi_dem {__version__} reads "
                          f"({version}); rerun with the taichi_dem that wrote it")
    if _scalar(arrays, "config_toml", "U", path) is None:
        raise ConfigError(f"{str(path)!r}: no config_toml: the file is incomplete")
    arrays["config_toml"] = str(arrays["config_toml"])
    return arrays


def load_state(path: str | Path) -> dict[str, np.ndarray]:
    """Read a ``final.npz``; scalars come back as 0-d arrays, ``config_toml`` as str, and
    ``periodic_x`` always (see :func:`_read_periodic_flag` for files written without it)."""
    arrays = _load(path, STATE_FORMAT)
    _read_periodic_flag(arrays, path)
    return arrays


def config_of(arrays: dict[str, np.ndarray]) -> SceneConfig:
    return loads_toml(str(arrays["config_toml"]))


# -- checkpoints ----------------------------------------------------------------------------
#
# A checkpoint holds every Taichi field of the simulation verbatim (Simulation.fields():
# positions, velocities, spins, forces, the contact table with its tangential
# springs, the grid, the walls), so a resumed run repeats the arithmetic of the uninterrupted
# one, plus the host-side state (Simulation.run_state(): step, time, live material and
# gravity), the contact table's kind and the configuration. A field the engine adds is saved
# with no change here. Writing one from a Simulation and loading it back into one is
# taichi_dem.engine.checkpoint; this module reads and checks the file.

_CHECKPOINT_KEYS = {"pos": 2, "vel": 2, "radius": 1, "box": 1, "step": 0,
                    "time": 0, "gravity": 1, "material_toml": 0, "precision": 0, "mode": 0,
                    "table_kind": 0}


def load_checkpoint(path: str | Path) -> dict[str, np.ndarray]:
    """Read and check a checkpoint (format, version, keys, shapes, finite disks); text
    scalars (``config_toml``, ``material_toml``, ``precision``, ``mode``, ``table_kind``) come
    back as str, ``periodic_x`` as a 0-d bool (as in :func:`load_state`)."""
    arrays = _load(path, CHECKPOINT_FORMAT, CHECKPOINT_VERSION)
    name = str(path)
    for key, ndim in _CHECKPOINT_KEYS.items():
        a = arrays.get(key)
        if a is None or a.ndim != ndim:
            raise ConfigError(f"{name!r}: checkpoint lacks {key!r} or has it in the wrong shape "
                              f"({'missing' if a is None else a.shape}): the file is damaged")
    for key in ("material_toml", "precision", "mode", "table_kind"):
        arrays[key] = str(_scalar(arrays, key, "U", path))
    n = arrays["radius"].shape[0]
    dim = 3 if arrays["box"].shape == (3,) else 2  # spheres: every vector of 3
    for key, shape in (("pos", (n, dim)), ("vel", (n, dim)),
                       ("omega", (n,) if dim == 2 else (n, 3)), ("box", (dim,)),
                       ("gravity", (dim,))):
        if key not in arrays:
            raise ConfigError(f"{name!r}: checkpoint lacks {key!r}: the file is damaged")
        a = arrays[key]
        if a.shape != shape or a.dtype.kind != "f" or not np.all(np.isfinite(a)):
            raise ConfigError(f"{name!r}: checkpoint {key!r} must be finite floats of shape "
                              f"{shape}, got {a.dtype} {a.shape}: the file is damaged")
    if arrays["radius"].dtype.kind != "f" or not np.all(arrays["radius"] > 0):
        raise ConfigError(f"{name!r}: checkpoint radii must be positive floats: the file is "
                          f"damaged")
    _scalar(arrays, "step", "i", path)
    _read_periodic_flag(arrays, path)
    if not any(k.startswith(FIELD_PREFIX) for k in arrays):
        raise ConfigError(f"{name!r}: checkpoint holds no fields: the file is damaged")
    _check_run_values(arrays, name)
    _check_fields(arrays, name)
    return arrays


def _check_run_values(arrays: dict[str, np.ndarray], name: str) -> None:
    """The step and the time are where a run can be. (Whether the disks are the scene's is
    the resumed run's question: a script's Simulation takes disks the scene does not name.)"""
    step, t = int(arrays["step"]), arrays["time"]
    if step < 0:
        raise ConfigError(f"{name!r}: checkpoint step = {step}: a run's step is >= 0; the "
                          f"file is damaged")
    if t.dtype.kind != "f" or not (np.isfinite(t) and t >= 0):
        raise ConfigError(f"{name!r}: checkpoint time = {t!r}: must be a finite float >= 0 s; "
                          f"the file is damaged")


def _check_fields(arrays: dict[str, np.ndarray], name: str) -> None:
    """Every field the engine would load is finite, and every disk in play has a radius > 0:
    a NaN restored into the fields would run until a guard stopped it."""
    for key, a in arrays.items():
        if key.startswith(FIELD_PREFIX) and a.dtype.kind == "f" and not np.all(np.isfinite(a)):
            bad = int(np.count_nonzero(~np.isfinite(a)))
            raise ConfigError(f"{name!r}: checkpoint field {key[len(FIELD_PREFIX):]!r} holds "
                              f"{bad} value(s) that are NaN or infinite: the file is damaged")
    radius = arrays.get(FIELD_PREFIX + "props.radius")
    active = arrays.get(FIELD_PREFIX + "state.active")
    if radius is not None:
        in_play = radius if active is None or active.shape != radius.shape else radius[active != 0]
        if in_play.size and not np.all(in_play > 0):
            raise ConfigError(f"{name!r}: checkpoint field 'props.radius' holds a radius <= 0 "
                              f"(smallest {float(in_play.min()):.3g} m): the file is damaged")


def extra_of(ck: dict[str, np.ndarray]) -> dict[str, object]:
    """The ``extra`` values given to :func:`taichi_dem.engine.checkpoint.save_checkpoint`, as
    Python scalars where 0-d."""
    return {k[len("extra."):]: (v.item() if v.ndim == 0 else v) for k, v in ck.items()
            if k.startswith("extra.")}


def field_by_id(ck: dict[str, np.ndarray], key: str) -> np.ndarray:
    """The checkpoint's per-disk field ``key`` (``"<part>.<name>"``, e.g. ``"state.active"``)
    in the order of the disks' ids, as ``pos`` beside it (the fields are in memory order)."""
    rows = ck[FIELD_PREFIX + key]
    ids = ck.get(FIELD_PREFIX + "order.ids")
    return rows if ids is None else rows[inverse(ids)]


def parked_of_checkpoint(ck: dict[str, np.ndarray]) -> np.ndarray:
    """Ids of the checkpoint's parked disks (left through an orifice), for
    ``Simulation(..., parked=...)``: they lie outside the grid and must not be binned."""
    active = ck.get(FIELD_PREFIX + "state.active")
    if active is None:
        return np.zeros(0, np.int64)
    ids = ck.get(FIELD_PREFIX + "order.ids")  # the fields are in memory order
    return np.sort(np.flatnonzero(active == 0) if ids is None else ids[active == 0]
                   ).astype(np.int64)


def jsonable(obj):
    """obj for ``json.dumps``: NumPy scalars as Python numbers, NaN and infinities as null (JSON
    has neither), dicts, lists and tuples converted throughout."""
    if isinstance(obj, dict):
        return {k: jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj
