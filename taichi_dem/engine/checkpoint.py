"""Checkpoints of a Simulation: written from its fields, loaded back into a fresh one.

The file itself (its format, its checks on reading, the disks' ids) is
:mod:`taichi_dem.files.io`; this module is the engine's side of it (docs/FORMATS.md).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ..config import loads_toml, to_toml
from ..core.errors import ConfigError, SimulationError
from ..files import io
from .simulation import RunState


def save_checkpoint(path: str | Path, sim, extra: dict | None = None) -> Path:
    """Everything a run needs to continue bit-identically on the same backend and mode.

    Holds: ``pos, vel, omega, radius`` (f64 copies for readers, in the order of the disks'
    ids; the fields are in memory order, ``field.order.ids`` naming each slot's disk),
    ``box``, ``step``, ``time``, ``gravity``, ``material_toml`` (the live material:
    set_material changes survive), ``precision``, ``mode``, ``table_kind`` (``half`` or
    ``full``), ``seed``, ``periodic_x`` (the box wraps in x), ``config_toml``, the format and
    version, every Taichi field as ``field.<owner>.<name>``, and ``extra.<key>`` for the
    caller's own values (the deposition stores its movie and settle state there).

    RNG state: the run itself draws no random numbers; the only randomness is the seeded
    initial lattice (``run.seed``, stored as ``seed``), which a resume does not rebuild. So the
    seed is the whole RNG state.
    """
    rs = sim.run_state()
    fields = sim.field_arrays()
    for key, a in fields.items():  # a damaged state is never written over a good checkpoint
        if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
            raise SimulationError(f"the state at step {rs.step} holds NaN or infinite values "
                                  f"in {key}: not written to {path}")
    by_id = sim.by_id
    arrays = {
        "pos": by_id(fields["state.pos"].astype(np.float64)),
        "vel": by_id(fields["state.vel"].astype(np.float64)),
        "omega": by_id(fields["state.omega"].astype(np.float64)),
        "radius": by_id(fields["props.radius"].astype(np.float64)),
        "box": np.asarray(sim.disks.box, dtype=np.float64), "step": np.int64(rs.step),
        "time": np.float64(rs.time), "gravity": np.asarray(rs.gravity, dtype=np.float64),
        "material_toml": np.asarray(to_toml(sim.cfg.replace(
            material=dataclasses.asdict(rs.material)))),
        "precision": np.asarray(sim.rt.precision), "mode": np.asarray(sim.mode),
        "table_kind": np.asarray(sim.table.kind), "seed": np.int64(sim.cfg.run.seed),
        "periodic_x": np.bool_(sim.cfg.packing.periodic_x),
    }
    for key, a in fields.items():
        arrays[io.FIELD_PREFIX + key] = a
    for key, value in (extra or {}).items():
        arrays["extra." + key] = np.asarray(value)
    meta = io.format_meta(io.CHECKPOINT_FORMAT, sim.cfg, io.CHECKPOINT_VERSION)
    return io.atomic_savez(path, {**arrays, **meta})


def restore_checkpoint(sim, ck: dict[str, np.ndarray]) -> None:
    """Overwrite a freshly built Simulation (same config and disks) with a checkpoint. A
    checkpoint of another mode (its table of the other kind) is converted: the continuation
    then differs from an uninterrupted run by round-off (another summation order), not in
    the physics."""
    if ck["pos"].shape[0] != sim.n:
        raise ConfigError(f"checkpoint holds {ck['pos'].shape[0]} disks, the scene {sim.n}")
    if str(ck["precision"]) != sim.rt.precision:
        raise ConfigError(f"checkpoint was written in precision {str(ck['precision'])!r}; "
                          f"resume with --precision {str(ck['precision'])}")
    fields = {k[len(io.FIELD_PREFIX):]: v for k, v in ck.items() if k.startswith(io.FIELD_PREFIX)}
    sim.load_fields(fields, str(ck["table_kind"]))
    sim.restore_run_state(RunState(int(ck["step"]), float(ck["time"]),
                                   tuple(float(g) for g in ck["gravity"]),
                                   loads_toml(str(ck["material_toml"])).material))
