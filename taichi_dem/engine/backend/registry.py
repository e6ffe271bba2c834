"""The field registry: every Taichi field of the engine's parts under one name, and loading
them back with the checks a checkpoint needs (checkpoints and the profiler go through this,
never through the attributes behind it)."""

from __future__ import annotations

import numpy as np

from ...core.errors import ConfigError


def taichi_fields(obj) -> dict[str, object]:
    """``{name: field}`` of the Taichi fields that are attributes of ``obj``, but for scratch
    fields (a name with a leading underscore: found again from the state at every launch,
    so neither saved nor loaded)."""
    from taichi.lang.field import Field

    return {k: v for k, v in vars(obj).items()
            if isinstance(v, Field) and not k.startswith("_")}


def collect(parts: dict[str, object]) -> dict[str, object]:
    """``{"<part>.<name>": field}`` over the parts (None parts are skipped)."""
    return {f"{part}.{name}": f for part, obj in parts.items() if obj is not None
            for name, f in taichi_fields(obj).items()}


def array_spec(field) -> tuple[tuple[int, ...], np.dtype]:
    """The shape and dtype of ``field.to_numpy()``, without the copy (or its kernel)."""
    from taichi.lang.util import to_numpy_type

    n, m = getattr(field, "n", None), getattr(field, "m", None)
    entry = () if n is None else (int(n),) if m in (None, 1) else (int(n), int(m))
    return tuple(int(d) for d in field.shape) + entry, np.dtype(to_numpy_type(field.dtype))


def load(fields: dict[str, object], arrays: dict[str, np.ndarray], optional: str,
         write=None) -> None:
    """Copy ``arrays`` into ``fields`` by name. The fields named ``optional``... (the team's
    work split) are loaded only if ``arrays`` holds all of them in the same shapes (a run of
    the same team); every other field must be there, of the same shape and dtype.
    ``write(selected)``: how the checked arrays are copied in (default: field by field)."""
    group = {k for k in fields if k.startswith(optional)}
    same = bool(group) and all(k in arrays and arrays[k].shape == array_spec(fields[k])[0]
                               for k in group)
    fields = {k: f for k, f in fields.items() if same or k not in group}
    saved = {k for k in arrays if not k.startswith(optional) or (same and k in group)}
    if saved != set(fields):
        raise ConfigError(
            f"checkpoint fields differ from this engine's (missing {sorted(set(fields) - saved)}"
            f", unknown {sorted(saved - set(fields))}): it was written by another taichi_dem "
            "or with another integrator")
    for key, f in fields.items():
        shape, dtype = array_spec(f)
        if arrays[key].shape != shape or arrays[key].dtype != dtype:
            raise ConfigError(f"checkpoint field {key} is {arrays[key].dtype} "
                              f"{arrays[key].shape}, this scene needs {dtype} {shape} "
                              "(another configuration or precision)")
    if write is not None:
        write({key: arrays[key] for key in fields})
        return
    for key, f in fields.items():
        f.from_numpy(arrays[key])
