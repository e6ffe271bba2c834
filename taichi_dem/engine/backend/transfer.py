"""Bulk copies between many Taichi fields and NumPy: one kernel per dtype and direction.

Why: ``field.to_numpy()`` and ``from_numpy()`` instantiate one kernel per field, and each costs
about 16 ms to load from Taichi's offline cache (more to compile) the first time in a process.
A round trip of the engine's 43 fields cost 1.4 s on the paper scene (measured: 0.67 s out,
0.70 s back; 8 ms the second time), paid by the first cell sort or checkpoint of every run.
Here the fields of one dtype travel through one flat NumPy buffer, filled or emptied by one
kernel: one kernel per dtype (the engine has 2 or 3: f64, f32 in mixed precision, i32) and
direction, whatever the number of fields.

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


def _kernels(slots: list[_Slot]):
    """(pack, unpack) kernels between the fields of ``slots`` (one dtype) and a flat buffer:
    one loop per shape, over all the fields of that shape (a loop costs ~10 ms of code
    generation at its first launch in a process, cached or not)."""
    by_shape: dict[tuple[int, ...], list] = {}
    for s in slots:
        by_shape.setdefault(s.shape, []).append((s.field, s.width, s.offset))
    loops = [(shape, _strides(shape), tuple(members)) for shape, members in by_shape.items()]

    @ti.kernel
    def copy(buf: ti.types.ndarray(ndim=1), to_buffer: ti.template()):
        for q in ti.static(range(len(loops))):
            shape, strides, members = ti.static(loops[q])
            for I in ti.grouped(ti.ndrange(*shape)):
                lin = 0
                for d in ti.static(range(len(shape))):
                    lin += I[d] * strides[d]
                for f, width, offset in ti.static(members):
                    for c in ti.static(range(width)):
                        at = offset + lin * width + c
                        if ti.static(width == 1 and to_buffer):
                            buf[at] = f[I]
                        elif ti.static(width == 1):
                            f[I] = buf[at]
                        elif ti.static(to_buffer):
                            buf[at] = f[I][c]
                        else:
                            f[I][c] = buf[at]

    def pack(buf):
        copy(buf, True)

    def unpack(buf):
        copy(buf, False)

    return pack, unpack


class Transfer:
    """``to_numpy()`` / ``from_numpy(arrays)`` for a fixed ``{key: field}`` set, in bulk."""

    def __init__(self, fields: dict[str, object]):
        self.keys = tuple(fields)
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
            pack, unpack = _kernels(slots) if offset < 2**31 else (None, None)
            self._groups.append((to_numpy_type(dtype), slots, offset, pack, unpack))

    def to_numpy(self) -> dict[str, np.ndarray]:
        """Every field's values, as ``field.to_numpy()`` gives them (views of one buffer per
        dtype)."""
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
