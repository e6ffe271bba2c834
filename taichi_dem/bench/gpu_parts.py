"""The parts of the GPU check (:mod:`taichi_dem.bench.gpu_check`), each run in its own worker
process (its own ``ti.init``, killed when its time box runs out).

A part prints ``GPU_CHECK_PROGRESS {json}`` lines as it goes (what a killed part leaves behind)
and one ``GPU_CHECK_RESULT {json}`` line at the end. Every run goes through
:func:`taichi_dem.engine.backend.runtime.init`, which refuses a GPU arch that falls back to the CPU.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np

from . import crosscheck

PREFIX_PROGRESS = "GPU_CHECK_PROGRESS "
PREFIX_RESULT = "GPU_CHECK_RESULT "


def emit(prefix: str, payload: dict) -> None:
    print(prefix + json.dumps(payload), flush=True)


def _start(arch: str, precision: str):
    from ..engine.backend import runtime

    rt = runtime.init(arch, precision, threads=None)
    return rt


def _mode(arch: str, reference: bool) -> str:
    """The CPU reference runs the serial mode; the checked run the GPU's (parallel) mode, on
    every arch, the CPU included."""
    return "serial" if reference else "parallel"


def _advance_timed(sim, steps: int, chunk: int, label: str) -> tuple[float, int]:
    """Advance in chunks (a progress line each), return (loop seconds, steps done). Each
    advance ends by reading the error flags back, so the chunk has run on the device."""
    t0, done = time.perf_counter(), 0
    while done < steps:
        k = min(chunk, steps - done)
        sim.advance(k)
        done += k
        emit(PREFIX_PROGRESS, {"part": label, "steps_done": done,
                               "loop_s": time.perf_counter() - t0})
    return time.perf_counter() - t0, done


def probe(arch: str) -> dict:
    """Start Taichi on ``arch`` and nothing else (runtime.init raises ConfigError, naming the
    archs that work here, if it would fall back to the CPU)."""
    rt = _start(arch, "f64")
    return {"arch": rt.arch}


def golden(arch: str, precision: str, mode: str = "parallel", save: str = "") -> dict:
    """The golden start (tests/golden.py's scene) for its first GPU_GOLDEN_STEPS steps: the
    largest differences of pos, vel, omega from the stored CPU serial state (``save``: write
    this run's state there instead, for --write-reference)."""
    from ..engine.simulation import Simulation

    rt = _start(arch, precision)
    t0 = time.perf_counter()
    steps = crosscheck.GPU_GOLDEN_STEPS
    sim = Simulation(crosscheck.golden_config(steps).replace(numerics={"mode": mode}), rt)
    sim.advance(steps)
    snap = sim.snapshot()
    out = {"arch": rt.arch, "precision": precision, "mode": sim.mode, "steps": steps,
           "wall_s": time.perf_counter() - t0}
    if save:
        np.savez(save, **{k: snap[k].astype(np.float64) for k in ("pos", "vel", "omega")})
    else:
        out["differences"] = crosscheck.golden_differences(snap, precision)
    return out


def scene_stats(arch: str, precision: str, scene: str, steps: int, reference: bool,
                chunk: int, settle_ke: float = 0.0, max_steps: int = 0) -> dict:
    """``scene`` ("small" or "paper") for ``steps``: setup (compile) and loop times, and the
    statistics of the end state (crosscheck.pile_statistics). ``settle_ke`` > 0: if the
    trimmed kinetic energy per disk (J) is still above it, go on in chunks, up to
    ``max_steps`` in all, so that settled piles are compared (a late rearrangement, seen once
    on Vulkan at 120,000 steps, leaves a pile moving that the CPU's has long left at rest)."""
    from .. import config
    from ..engine.simulation import Simulation

    rt = _start(arch, precision)
    cfg = config.preset(scene).replace(numerics={"mode": _mode(arch, reference)})
    t0 = time.perf_counter()
    sim = Simulation(cfg, rt)
    sim.advance(1)  # compiles the step
    setup = time.perf_counter() - t0
    emit(PREFIX_PROGRESS, {"part": scene, "setup_s": setup})
    loop, done = _advance_timed(sim, steps - 1, chunk, scene)
    ke_at_steps = sim.trimmed_ke_per_disk()
    extra_s, extra = 0.0, 0
    while settle_ke > 0 and sim.trimmed_ke_per_disk() > settle_ke and \
            done + 1 + extra < max_steps:
        more = min(chunk, max_steps - done - 1 - extra)
        t1 = time.perf_counter()
        sim.advance(more)
        extra_s += time.perf_counter() - t1
        extra += more
        emit(PREFIX_PROGRESS, {"part": scene, "settling_steps": extra})
    stats = crosscheck.pile_statistics(sim.snapshot())
    return {"arch": rt.arch, "precision": precision, "mode": sim.mode, "scene": scene,
            "n": sim.n, "steps": done + 1, "setup_s": setup, "loop_s": loop,
            "steps_per_s": done / loop if loop > 0 else float("nan"), "stats": stats,
            "trimmed_ke_per_disk_J": sim.trimmed_ke_per_disk(),
            "trimmed_ke_at_steps_J": ke_at_steps, "settling_steps": extra,
            "settling_s": extra_s, "settle_ke_J": settle_ke}


def pile(arch: str, precision: str, n: int, steps: int, warmup: int, cache: str,
         chunk: int) -> dict:
    """A benchmark pile of ``n`` disks (bench/piles.py: drop and roll, cached in ``cache``),
    ``warmup`` steps, then ``steps`` timed: particle-steps per second and memory."""
    from .. import config
    from ..engine.simulation import Simulation
    from . import field_bytes, piles

    cfg = config.preset("paper").replace(numerics={"mode": "parallel"})
    t0 = time.perf_counter()
    disks, _ = piles.cached_pile(cfg, piles.pile_spec(cfg, n), cache)
    built = time.perf_counter() - t0
    emit(PREFIX_PROGRESS, {"part": "pile", "built_s": built})
    rt = _start(arch, precision)
    t1 = time.perf_counter()
    sim = Simulation(cfg, rt, disks)
    sim.advance(max(1, warmup))
    setup = time.perf_counter() - t1
    emit(PREFIX_PROGRESS, {"part": "pile", "setup_s": setup})
    loop, done = _advance_timed(sim, steps, chunk, "pile")
    fields = field_bytes(sim)
    return {"arch": rt.arch, "precision": precision, "mode": sim.mode, "n": sim.n,
            "steps": done, "warmup": warmup, "build_s": built, "setup_s": setup,
            "loop_s": loop, "particle_steps_per_s": sim.n * done / loop if loop else 0.0,
            "field_bytes": int(sum(fields.values())),
            "bytes_per_disk": float(sum(fields.values())) / sim.n,
            "device_memory_used_MiB": device_memory_mib(os.getpid()),
            "contacts": int(len(sim.snapshot()["contact_i"]))}


def device_memory_mib(pid: int) -> float | None:
    """Memory this process holds on an NVIDIA GPU (nvidia-smi), None elsewhere."""
    try:
        out = subprocess.run(["nvidia-smi", "--query-compute-apps=pid,used_memory",
                              "--format=csv,noheader,nounits"], capture_output=True,
                             text=True, timeout=20).stdout
    except (OSError, subprocess.TimeoutExpired):
        return None
    for line in out.splitlines():
        parts = [p.strip() for p in line.split(",")]
        if len(parts) == 2 and parts[0] == str(pid):
            return float(parts[1])
    return None


def worker_main(argv: list[str]) -> int:
    """``--worker PART JSON``: run one part with the JSON keyword arguments."""
    part, kwargs = argv[0], json.loads(argv[1])
    fn = {"probe": probe, "golden": golden, "scene": scene_stats, "pile": pile}[part]
    res = fn(**kwargs)
    emit(PREFIX_RESULT, _plain(res))
    return 0


def _plain(obj):
    """JSON-safe: NumPy scalars to Python, NaN kept as None."""
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and obj != obj:
        return None
    return obj


if __name__ == "__main__":  # pragma: no cover - the driver starts it with -m
    sys.exit(worker_main(sys.argv[1:]))
