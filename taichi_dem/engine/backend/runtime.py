"""The one wrapper around ``ti.init``: arch and precision are chosen here and nowhere else.

Precision modes (pure f32 cannot resolve the paper scene's overlaps at 1 m: docs/MODEL.md,
section 5.4; measured in docs/PERFORMANCE.md, paper scene):

- ``f64``: everything in double precision (default);
- ``mixed``: positions, velocities, spins and contact geometry in f64 (what a step adds a
  small increment to), forces, torques, contact history and the contact law in f32;
- ``f32``: everything in single precision.
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
from dataclasses import dataclass

import taichi as ti

from ...config import PRECISIONS
from ...core.errors import ConfigError
from ...core.quiet import taichi_silenced
from . import frontend_cache

ARCHS = {
    "cpu": "cpu",
    "x64": "x64",
    "arm64": "arm64",
    "gpu": "gpu",
    "cuda": "cuda",
    "vulkan": "vulkan",
    "metal": "metal",
    "opengl": "opengl",
    "amdgpu": "amdgpu",
}
_CPU_ARCHS = ("x64", "arm64")
# Taichi's kernel cache holds 100 MB by default and, once over it, drops the least recently
# used quarter of its files as a program ends. A scene's kernels are a few MB, the test suite's
# 170 MB, so after the suite (or a study of many variants) each run dropped kernels that the
# next one compiled again (measured: the paper scene's engine ready in 28.5 s instead of
# 3.3 s). 1 GiB, unless TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES says otherwise.
KERNEL_CACHE_BYTES = 1 << 30


@dataclass(frozen=True)
class Runtime:
    """What ``init`` chose: the arch Taichi runs on and the field types of each precision."""

    arch: str  # the arch Taichi actually runs on (e.g. "x64", "cuda")
    requested_arch: str
    precision: str
    real: object  # dtype of forces, torques, contact history and the contact law
    pos_real: object  # dtype of positions, velocities, spins and contact geometry
    threads: int | None

    @property
    def is_cpu(self) -> bool:
        return self.arch in _CPU_ARCHS


def precision_types(precision: str):
    if precision not in PRECISIONS:
        raise ConfigError(f"--precision {precision!r}: must be one of {', '.join(PRECISIONS)}")
    return {"f64": (ti.f64, ti.f64), "mixed": (ti.f32, ti.f64), "f32": (ti.f32, ti.f32)}[precision]


def init(arch: str = "cpu", precision: str = "f64", threads: int | None = None,
         debug: bool = False, quiet: bool = True) -> Runtime:
    """Initialise Taichi. A GPU arch that is not available raises ConfigError (no silent
    fallback to the CPU), naming the archs that do work here."""
    if not isinstance(arch, str) or arch not in ARCHS:
        raise ConfigError(f"--arch {arch!r}: unknown; choose one of {', '.join(ARCHS)}")
    real, pos_real = precision_types(precision)
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int)
                                or threads < 1):
        raise ConfigError(f"threads = {threads!r}: must be a positive integer")
    level = ti.WARN if quiet else ti.INFO
    # A GPU arch starts at ERROR: where it is missing, Taichi warns ("libcuda.so lib not
    # found", "falling back to CPU") before the one-line refusal below says it all.
    gpu = arch not in ("cpu", *_CPU_ARCHS)
    kwargs = dict(arch=getattr(ti, ARCHS[arch]), default_fp=real, debug=debug,
                  log_level=ti.ERROR if gpu else level)
    # Each f64 op counts on the CPU; 64-bit indices are not needed below 2^31 particles.
    if threads is not None:
        kwargs["cpu_max_num_threads"] = threads
    if "TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES" not in os.environ:
        kwargs["offline_cache_max_size_of_files"] = KERNEL_CACHE_BYTES
    _init_taichi(kwargs)
    frontend_cache.install()  # the kernels' source excerpts formatted once, not per kernel
    actual = str(ti.lang.impl.current_cfg().arch).split(".")[-1]
    if gpu:
        ti.set_logging_level(level)
    if gpu and actual in _CPU_ARCHS:
        ti.reset()
        raise ConfigError(f"--arch {arch!r} is not available on this machine (Taichi fell back to "
                          f"the CPU); available here: {', '.join(available_archs())}")
    return Runtime(arch=actual, requested_arch=arch, precision=precision, real=real,
                   pos_real=pos_real, threads=threads)


def _init_taichi(kwargs: dict) -> None:
    """``ti.init``, without its "[Taichi] Starting on arch=..." line when Taichi's banner is
    switched off (``taichi-dem -q``: taichi_dem.core.quiet); anything else it prints stays."""
    if not taichi_silenced():
        ti.init(**kwargs)
        return
    said = io.StringIO()
    try:
        with contextlib.redirect_stdout(said):
            ti.init(**kwargs)
    finally:
        sys.stdout.write("".join(line for line in said.getvalue().splitlines(keepends=True)
                                 if not line.startswith("[Taichi] Starting on arch")))


def available_archs() -> list[str]:
    """Archs that initialise here without falling back to the CPU (CPU always).

    Each backend is probed in a fresh interpreter: probing inside this one would replace the
    current Taichi runtime, and some probes crash a process with no device."""
    import subprocess
    import sys

    found = ["cpu"]
    # ti._lib.core.with_opengl() itself segfaults in Taichi 1.7.4 here: probe them all outside.
    for name in ("cuda", "vulkan", "opengl", "amdgpu") + (("metal",) if sys.platform == "darwin"
                                                          else ()):
        code = (f"import taichi as ti; ti.init(arch=ti.{name}, log_level=ti.ERROR); "
                "print(str(ti.lang.impl.current_cfg().arch).split('.')[-1])")
        try:
            done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                  timeout=60)
        except subprocess.TimeoutExpired:
            continue
        if done.returncode == 0 and done.stdout.strip().endswith(name):
            found.append(name)
    return found


def build_field_tree() -> None:
    """Lay out every field declared so far in memory, as the first kernel launch would: the
    engine's layout is checked before anything is loaded, and the load is then one bulk copy
    (a kernel launched for this alone costs 0.1 s to compile, 0.03 s to load from the cache)."""
    ti.lang.impl.get_runtime().materialize()
