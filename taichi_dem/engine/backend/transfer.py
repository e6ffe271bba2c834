"""Bulk copies between many Taichi fields and NumPy: one kernel per dtype and direction.

Why: ``field.to_numpy()`` and ``from_numpy()`` instantiate one kernel per field, and each costs
about 16 ms to load from Taichi's offline cache (more to compile) the first time in a process.
A round trip of the engine's 43 fields cost 1.4 s on the paper scene (measured: 0.67 s out,
0.70 s back; 8 ms the second time), paid by the first cell sort or checkpoint of every run.
Here the fields of one dtype travel through one flat NumPy buffer, filled or emptied by one
kernel: one kernel per dtype (the engine has 2 or 3: f64, f32 in mixed precision, i32),
whatever the number of fields, its direction an argument. A kernel's first launch in a
process costs mostly per kernel and per loop, little per field: one kernel for both
directions compiled the small scene's 37 fields in 0.72 - 1.09 s against 1.46 s for two, and
loaded them from the kernel cache in 0.31 s against 0.66 - 0.80 s (AMD EPYC, 2026-12-24).

The arrays are those ``to_numpy()`` gives (a vector field of n components and shape S:
S + (n,)).
"""

from dataclasses import dataclass

import numpy as np
import taichi as ti
from taichi.lang.util import to_numpy_type

from .registry import array_spec


@dataclass(frozen=True)
class _Slot:
    key: str
    field: object
    shape: tuple[int, ...]  # the field's
    width: int  # components per entry (1 for a scalar field)
    offset: int  # into the dtype's buffer

    @property
    def size(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64)) * self.width

    @property
    def array_shape(self) -> tuple[int, ...]:
        return self.shape + ((self.width,) if self.width > 1 else ())


def _width(field) -> int:
    """Components per entry, from the shape to_numpy gives (registry.array_spec)."""
    entry = array_spec(field)[0][len(field.shape):]
    if len(entry) > 1:
        raise ValueError(f"bulk transfer: matrix fields {entry} are not supported")
    return int(entry[0]) if entry else 1


def _strides(shape: tuple[int, ...]) -> tuple[int, ...]:
    out, acc = [], 1
    for d in reversed(shape):
        out.append(acc)
        acc *= d
    return tuple(reversed(out))


WAYS = ("out", "in", "both")  # to NumPy only, from NumPy only, either


def _kernels(slots: list[_Slot], ways: str):
    """(pack, unpack) between the fields of ``slots`` (one dtype) and a flat buffer: one
    kernel, one loop per shape over all the fields of that shape (a loop costs ~10 ms of code
    generation at its first launch in a process, cached or not). ``ways``: the directions
    compiled in, one chosen inside the loop at run time (a branch around the loops would
    serialise them)."""
    by_shape: dict[tuple[int, ...], list] = {}
    for s in slots:
        by_shape.setdefault(s.shape, []).append((s.field, s.width, s.offset))
    loops = [(shape, _strides(shape), tuple(members)) for shape, members in by_shape.items()]

    @ti.kernel
    def copy(buf: ti.types.ndarray(ndim=1), to_buffer: ti.i32):
        for q in ti.static(range(len(loops))):
            shape, strides, members = ti.static(loops[q])
            for I in ti.grouped(ti.ndrange(*shape)):
                lin = 0
                for d in ti.static(range(len(shape))):
                    lin += I[d] * strides[d]
                for f, width, offset in ti.static(members):
                    for c in ti.static(range(width)):
                        at = offset + lin * width + c
                        if ti.static(ways != "in"):
                            if to_buffer:
                                if ti.static(width == 1):
                                    buf[at] = f[I]
                                else:
                                    buf[at] = f[I][c]
                        if ti.static(ways != "out"):
                            if not to_buffer:
                                if ti.static(width == 1):
                                    f[I] = buf[at]
                                else:
                                    f[I][c] = buf[at]

    def pack(buf):
        copy(buf, 1)

    def unpack(buf):
        copy(buf, 0)

    return (pack if ways != "in" else None), (unpack if ways != "out" else None)


class Transfer:
    """``to_numpy()`` / ``from_numpy(arrays)`` for a fixed ``{key: field}`` set, in bulk.
    ``ways``: ``"out"`` (to_numpy only), ``"in"`` (from_numpy only) or ``"both"``: each
    direction left out is a smaller kernel to compile."""

    def __init__(self, fields: dict[str, object], ways: str = "both"):
        if ways not in WAYS:
            raise ValueError(f"bulk transfer: ways={ways!r}, not one of {WAYS}")
        self.keys, self.ways = tuple(fields), ways
        self._groups = []  # (numpy dtype, slots, total size, pack, unpack)
        by_dtype: dict[object, list[tuple[str, object]]] = {}
        for key, f in fields.items():
            by_dtype.setdefault(f.dtype, []).append((key, f))
        for dtype, members in by_dtype.items():
            slots, offset = [], 0
            for key, f in members:
                slot = _Slot(key, f, tuple(int(d) for d in f.shape), _width(f), offset)
                slots.append(slot)
                offset += slot.size
            # flat buffers are indexed in i32: a group beyond it goes field by field
            big = offset >= 2**31
            self._groups.append((to_numpy_type(dtype), slots, offset,
                                 *((None, None) if big else _kernels(slots, ways))))

    def to_numpy(self) -> dict[str, np.ndarray]:
        """Every field's values, as ``field.to_numpy()`` gives them (views of one buffer per
        dtype)."""
        if self.ways == "in":
            raise ValueError("bulk transfer: built with ways='in', it cannot read the fields")
        out = {}
        for np_dtype, slots, total, pack, _unpack in self._groups:
            if pack is None:
                out.update({s.key: s.field.to_numpy() for s in slots})
                continue
            buf = np.empty(total, dtype=np_dtype)
            pack(buf)
            for s in slots:
                out[s.key] = buf[s.offset:s.offset + s.size].reshape(s.array_shape)
        return out

    def from_numpy(self, arrays: dict[str, np.ndarray]) -> None:
        """Overwrite every field from ``arrays`` (all keys, each of the field's shape; cast to
        the field's dtype as ``from_numpy`` does)."""
        if self.ways == "out":
            raise ValueError("bulk transfer: built with ways='out', it cannot write the fields")
        missing = [k for k in self.keys if k not in arrays]
        if missing:
            raise KeyError(f"bulk transfer: no array for {missing}")
        for _dtype, slots, _total, _pack, _unpack in self._groups:  # all before any write
            for s in slots:
                shape = np.shape(arrays[s.key])
                if shape != s.array_shape:
                    raise ValueError(f"bulk transfer: {s.key} is {shape}, the field "
                                     f"{s.array_shape}")
        for np_dtype, slots, total, _pack, unpack in self._groups:
            if unpack is None:
                for s in slots:
                    s.field.from_numpy(np.ascontiguousarray(arrays[s.key]))
                continue
            buf = np.empty(total, dtype=np_dtype)
            for s in slots:
                buf[s.offset:s.offset + s.size] = np.asarray(arrays[s.key]).reshape(-1)
            unpack(buf)
