"""A Taichi 1.7 bug on its SPIR-V backends (Vulkan, Metal, OpenGL), and what we do about it.

Taichi's SPIR-V struct compiler (``taichi/codegen/spirv/snode_struct_compiler.cpp``) packs the
fields of an SNode tree sorted by byte size, smallest first, with no alignment. An 8-byte field
(f64, i64) that lands at an offset of 4 mod 8 is then read and written 4 bytes lower than it
was placed (the generated code indexes a 64-bit view of the buffer by offset / 8), so its
first element overlaps the last 4 bytes of the field before it. Reproduced here on lavapipe:
a 0-d i32 field next to a 4-element f64 field loses its value when the f64 field is written,
and writing the i32 field changes the f64 field's first element (docs/RELIABILITY.md, section
5). This was the Vulkan f64 run that "settled wrongly" (the engine of commit 8c98f1a, a
100-disk pile): the run-time guard's f64 accumulator overlapped the rebuild-request flag, and
the disks' masses and inertias lost their low 32 bits on load.

Whether a tree is hit depends on the sizes of all its fields (an odd disk count makes every
(n,) i32 and f32 field 4 mod 8 bytes long), so :func:`pad_for_spirv` adds, before the tree is
built, a twin 4-byte field for every field whose size is 4 mod 8: the twins sort next to
their originals and every 8-byte field starts at a multiple of 8. :func:`misaligned` checks
the built tree, and the engine refuses to run if any 8-byte field is still misplaced.

The CPU and CUDA backends (LLVM) align every field: nothing here applies to them.
"""

from __future__ import annotations

import math

import taichi as ti

SPIRV_ARCHS = ("vulkan", "metal", "opengl", "gles", "dx11")


def is_spirv(arch: str) -> bool:
    return arch in SPIRV_ARCHS


def _children(node):
    return [node.get_ch(i) for i in range(node.get_num_ch())]


def _size(node) -> int:
    """Bytes of one container of ``node`` as the SPIR-V struct compiler lays it out: a place
    is its type's size; any other node is its cells times the sum of its children."""
    if node.is_place():
        return ti._lib.core.data_type_size(node.data_type())
    cells = _cells(node)
    return cells * sum(_size(ch) for ch in _children(node))


def _cells(node) -> int:
    """Cells per container of ``node`` (its shape divided by its parent's)."""
    parent = node.parent
    if parent is None or node.type == ti._lib.core.SNodeType.root:
        return 1
    mine = math.prod(node.get_shape_along_axis(i) for i in range(node.num_active_indices()))
    if parent.type == ti._lib.core.SNodeType.root:
        return max(1, mine)
    theirs = math.prod(parent.get_shape_along_axis(i)
                       for i in range(parent.num_active_indices()))
    return max(1, mine // max(1, theirs))


def disk_layout(rt) -> str:
    """The disks' placement (state.allocate): ``grouped`` (the measured fastest) except in
    mixed precision on a SPIR-V arch, where a group's cell mixes 4- and 8-byte members and
    the struct compiler would misplace the 8-byte ones inside every cell (no padding outside
    the cell can cure that): ``soa`` there, every field on its own."""
    return "soa" if is_spirv(rt.arch) and rt.real != rt.pos_real else "grouped"


def pad_for_spirv(arch: str) -> list:
    """Before the first kernel launch (while the tree is still open): for every field of the
    open tree whose container is 4 mod 8 bytes long, a 4-byte field of the same size, so that
    the struct compiler's size-sorted packing keeps every 8-byte field at a multiple of 8.
    Returns the padding fields (keep them alive with the tree); none off the SPIR-V archs."""
    if not is_spirv(arch):
        return []
    fb = ti.lang.impl._root_fb  # the open (not yet built) default tree
    if fb.finalized:
        return []
    root = fb.root.ptr
    odd = [_size(ch) for ch in _children(root)]
    odd = [s for s in odd if s % 8 == 4]
    return [ti.field(ti.i32, shape=() if s == 4 else (s // 4,)) for s in odd]


def misaligned(fields: dict) -> list[str]:
    """Names (keys of ``fields``) of the 8-byte fields the SPIR-V layout placed at an offset
    that is not a multiple of 8, after the tree was built (empty when all is well)."""
    bad = []
    for name, f in fields.items():
        node = f.snode.ptr
        if not node.is_place() or ti._lib.core.data_type_size(node.data_type()) != 8:
            continue
        offset, ok = 0, True
        while node is not None and node.type != ti._lib.core.SNodeType.root:
            offset += node.offset_bytes_in_parent_cell
            if not node.is_place() and _cells(node) > 1 and node.cell_size_bytes % 8:
                ok = False
            node = node.parent
        if offset % 8 or not ok:
            bad.append(name)
    return bad


def field_offsets(fields: dict) -> dict[str, int]:
    """Byte offset of each field's first element in its tree (after the tree was built)."""
    out = {}
    for name, f in fields.items():
        node, offset = f.snode.ptr, 0
        while node is not None and node.type != ti._lib.core.SNodeType.root:
            offset += node.offset_bytes_in_parent_cell
            node = node.parent
        out[name] = offset
    return out


def refuse_misaligned(arch: str, fields: dict) -> None:
    """Raise ConfigError if the built tree still has a misplaced 8-byte field on a SPIR-V
    arch (the run would corrupt the fields next to it)."""
    if not is_spirv(arch):
        return
    bad = misaligned(fields)
    if bad:
        from ...core.errors import ConfigError

        raise ConfigError(
            f"--arch {arch}: Taichi's SPIR-V layout placed the 8-byte field(s) {', '.join(bad)} "
            "at an offset that is not a multiple of 8, so they would overwrite the field before "
            "them (a Taichi 1.7 bug, taichi_dem/engine/backend/layout.py; padding did not cure "
            "it for this scene). Run with --precision f32, or on --arch cpu or cuda")
