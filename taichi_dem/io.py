"""State snapshots (``final.npz``) and checkpoints, with their metadata (docs/FORMATS.md).

Files are written atomically (a temporary file in the same folder, flushed to disk, then
``os.replace``), so a crash mid-write never corrupts the previous file: at worst a stray
``*.tmp`` file is left beside it. Files are read with ``allow_pickle=False`` (no code runs),
and a file of another format, or of a newer format version, is refused with ConfigError.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
from pathlib import Path

import numpy as np

from . import __version__
from .config import SceneConfig, loads_toml, to_toml
from .errors import ConfigError

STATE_FORMAT = "taichi_dem.state"
CHECKPOINT_FORMAT = "taichi_dem.checkpoint"
FORMAT_VERSION = 1  # of final.npz
CHECKPOINT_VERSION = 2  # 2: every Taichi field of the simulation (1: a hand-picked subset)
FIELD_PREFIX = "field."  # checkpoint keys holding a field verbatim: field.<owner>.<name>
TMP_SUFFIX = ".tmp"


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
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)
    return path


def atomic_savez(path: str | Path, arrays: dict[str, np.ndarray]) -> Path:
    """np.savez_compressed to a temporary file beside ``path``, then rename over it."""
    return _atomic_write(path, lambda fh: np.savez_compressed(fh, **arrays))


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write UTF-8 text atomically (summary.json)."""
    return _atomic_write(path, lambda fh: fh.write(text.encode("utf-8")))


def stale_temporaries(folder: str | Path) -> list[Path]:
    """Temporary files an earlier process killed mid-write left in ``folder``."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    return sorted(f for f in folder.iterdir() if f.is_file() and f.name.endswith(TMP_SUFFIX)
                  and "." in f.name[: -len(TMP_SUFFIX)])


def _meta(fmt: str, cfg: SceneConfig, version: int = FORMAT_VERSION) -> dict[str, np.ndarray]:
    return {"format": np.asarray(fmt), "format_version": np.int64(version),
            "taichi_dem_version": np.asarray(__version__), "config_toml": np.asarray(to_toml(cfg))}


def save_state(path: str | Path, snapshot: dict[str, np.ndarray], cfg: SceneConfig) -> Path:
    """Write a ``final.npz``-style snapshot (from ``Simulation.snapshot()``)."""
    return atomic_savez(path, {**snapshot, **_meta(STATE_FORMAT, cfg)})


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
                          f"{exc}); it may be truncated or not written by taichi_dem") from None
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
    """Read a ``final.npz``; scalars come back as 0-d arrays, ``config_toml`` as str."""
    return _load(path, STATE_FORMAT)


def config_of(arrays: dict[str, np.ndarray]) -> SceneConfig:
    return loads_toml(str(arrays["config_toml"]))


# -- checkpoints ----------------------------------------------------------------------------
#
# A checkpoint holds every Taichi field of the simulation verbatim (positions, velocities,
# spins, forces, both buffers of the contact table with its tangential springs, the neighbour
# table and the grid), so a resumed run repeats the arithmetic of the uninterrupted one, plus
# the Python-side state (step, time, live material and gravity) and the configuration. Fields
# are found by introspection, so a field the engine adds is saved with no change here.

_OWNERS_SKIPPED = ("flags",)  # error flags: OK when a checkpoint is written; cleared on restore
_TEAM = "team."  # fields of the team mode's threads (see restore)


def live_fields(sim) -> dict[str, object]:
    """``{"<owner>.<name>": field}`` for every Taichi field on ``sim`` (owner ``sim``) and on its
    ``@ti.data_oriented`` parts (``state``, ``table``, ``grid``, ...)."""
    from taichi.lang.field import Field

    owners = [("sim", sim)] + [(k, v) for k, v in vars(sim).items()
                               if getattr(type(v), "_data_oriented", False)
                               and k not in _OWNERS_SKIPPED]
    out = {}
    for owner, obj in owners:
        for name, value in vars(obj).items():
            if isinstance(value, Field):
                out[f"{owner}.{name}"] = value
    return out


def save_checkpoint(path: str | Path, sim, extra: dict | None = None) -> Path:
    """Everything a run needs to continue bit-identically on the same backend and mode.

    Holds: ``pos, vel, omega, radius`` (f64 copies, for readers), ``box``, ``step``, ``time``,
    ``gravity``, ``material_toml`` (the live material: set_material changes survive),
    ``precision``, ``mode``, ``seed``, ``config_toml``, the format and version, every Taichi
    field as ``field.<owner>.<name>``, and ``extra.<key>`` for the caller's own values
    (the deposition stores its movie and settle state there).

    RNG state: the run itself draws no random numbers; the only randomness is the seeded
    initial lattice (``run.seed``, stored as ``seed``), which a resume does not rebuild. So the
    seed is the whole RNG state.
    """
    s = sim.state
    arrays = {
        "pos": s.pos.to_numpy().astype(np.float64), "vel": s.vel.to_numpy().astype(np.float64),
        "omega": s.omega.to_numpy().astype(np.float64),
        "radius": s.radius.to_numpy().astype(np.float64),
        "box": np.asarray(sim.disks.box, dtype=np.float64), "step": np.int64(sim.step),
        "time": np.float64(sim.time), "gravity": np.asarray(sim.gravity, dtype=np.float64),
        "material_toml": np.asarray(to_toml(sim.cfg.replace(
            material=dataclasses.asdict(sim.material)))),
        "precision": np.asarray(sim.rt.precision), "mode": np.asarray(sim.mode),
        "seed": np.int64(sim.cfg.run.seed),
    }
    for key, f in live_fields(sim).items():
        arrays[FIELD_PREFIX + key] = f.to_numpy()
    for key, value in (extra or {}).items():
        arrays["extra." + key] = np.asarray(value)
    return atomic_savez(path, {**arrays, **_meta(CHECKPOINT_FORMAT, sim.cfg, CHECKPOINT_VERSION)})


_CHECKPOINT_KEYS = {"pos": 2, "vel": 2, "omega": 1, "radius": 1, "box": 1, "step": 0,
                    "time": 0, "gravity": 1, "material_toml": 0, "precision": 0, "mode": 0}


def load_checkpoint(path: str | Path) -> dict[str, np.ndarray]:
    """Read and check a checkpoint (format, version, keys, shapes, finite disks); text
    scalars (``config_toml``, ``material_toml``, ``precision``, ``mode``) come back as str."""
    arrays = _load(path, CHECKPOINT_FORMAT, CHECKPOINT_VERSION)
    name = str(path)
    for key, ndim in _CHECKPOINT_KEYS.items():
        a = arrays.get(key)
        if a is None or a.ndim != ndim:
            raise ConfigError(f"{name!r}: checkpoint lacks {key!r} or has it in the wrong shape "
                              f"({'missing' if a is None else a.shape}): the file is damaged")
    for key in ("material_toml", "precision", "mode"):
        arrays[key] = str(_scalar(arrays, key, "U", path))
    n = arrays["radius"].shape[0]
    for key, shape in (("pos", (n, 2)), ("vel", (n, 2)), ("omega", (n,)), ("box", (2,)),
                       ("gravity", (2,))):
        a = arrays[key]
        if a.shape != shape or a.dtype.kind != "f" or not np.all(np.isfinite(a)):
            raise ConfigError(f"{name!r}: checkpoint {key!r} must be finite floats of shape "
                              f"{shape}, got {a.dtype} {a.shape}: the file is damaged")
    if arrays["radius"].dtype.kind != "f" or not np.all(arrays["radius"] > 0):
        raise ConfigError(f"{name!r}: checkpoint radii must be positive floats: the file is "
                          f"damaged")
    _scalar(arrays, "step", "i", path)
    if not any(k.startswith(FIELD_PREFIX) for k in arrays):
        raise ConfigError(f"{name!r}: checkpoint holds no fields: the file is damaged")
    return arrays


def restore(sim, ck: dict[str, np.ndarray]) -> None:
    """Overwrite a freshly built Simulation (same config and disks) with a checkpoint."""
    if ck["pos"].shape[0] != sim.n:
        raise ConfigError(f"checkpoint holds {ck['pos'].shape[0]} disks, the scene {sim.n}")
    if str(ck["precision"]) != sim.rt.precision:
        raise ConfigError(f"checkpoint was written in precision {str(ck['precision'])!r}; "
                          f"resume with --precision {str(ck['precision'])}")
    fields = live_fields(sim)
    saved = {k[len(FIELD_PREFIX):] for k in ck if k.startswith(FIELD_PREFIX)}
    # The team's fields (team mode only) are its work split and barrier state: restored when
    # the checkpoint ran the same team (for a bit-identical resume), skipped when it ran
    # another mode or thread count (then the sums, hence round-off, differ anyway).
    team = {k for k in fields if k.startswith(_TEAM)}
    same_team = team and all(FIELD_PREFIX + k in ck and ck[FIELD_PREFIX + k].shape
                             == fields[k].shape for k in team)
    fields = {k: f for k, f in fields.items() if same_team or k not in team}
    saved = {k for k in saved if not k.startswith(_TEAM) or (same_team and k in team)}
    if saved != set(fields):
        missing, unknown = sorted(set(fields) - saved), sorted(saved - set(fields))
        raise ConfigError(
            f"checkpoint fields differ from this engine's (missing {missing}, unknown "
            f"{unknown}): it was written by taichi_dem {str(ck.get('taichi_dem_version', '?'))}"
            f" with another layout; resume it with that version")
    for key, f in fields.items():
        a = ck[FIELD_PREFIX + key]
        want = f.to_numpy()
        if a.shape != want.shape or a.dtype != want.dtype:
            raise ConfigError(f"checkpoint field {key} is {a.dtype} {a.shape}, this scene needs "
                              f"{want.dtype} {want.shape} (another configuration or precision)")
    for key, f in fields.items():
        f.from_numpy(ck[FIELD_PREFIX + key])
    sim.step = int(ck["step"])
    sim.time = float(ck["time"])
    sim.gravity = tuple(float(g) for g in ck["gravity"])
    sim.material = loads_toml(str(ck["material_toml"])).material
    sim.flags.clear()


def extra_of(ck: dict[str, np.ndarray]) -> dict[str, object]:
    """The ``extra`` values given to :func:`save_checkpoint`, as Python scalars where 0-d."""
    return {k[len("extra."):]: (v.item() if v.ndim == 0 else v) for k, v in ck.items()
            if k.startswith("extra.")}


def disks_of_checkpoint(ck: dict[str, np.ndarray]):
    from .scene import Disks

    return Disks(ck["pos"].astype(np.float64), ck["vel"].astype(np.float64),
                 ck["omega"].astype(np.float64), ck["radius"].astype(np.float64),
                 tuple(float(b) for b in ck["box"]))
