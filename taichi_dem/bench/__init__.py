"""Benchmark harness: taichi_dem and LAMMPS on the same scene (docs/PERFORMANCE.md).

- :mod:`.lammps`: the LAMMPS deck and data file written from a SceneConfig and Disks;
  :mod:`.lammps_run`: the runner, which parses LAMMPS's log and reads its final dump;
- :mod:`.piles`: large benchmark piles by a real (geometric) sequential deposition;
- :mod:`.profile`: where taichi_dem's time goes, phase by phase;
- here: one taichi_dem timing run in a fresh process (``ti.init`` fixes the thread count per
  process), the memory of its fields, and medians.

Importing this package does not import Taichi; the worker does, in its own process.
"""

from __future__ import annotations

import json
import math
import os
import statistics
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..engine.schedules.cpu_load import cpu_busy_seconds
from ..setup.scene import Disks

ROOT = Path(__file__).resolve().parents[2]


@dataclass
class TaichiJob:
    """One timing run: ``scene`` (a folder with ``scene.toml`` and ``disks.npz``, both written
    from the objects LAMMPS's deck is written from), ``steps`` timed after ``warmup`` steps."""

    scene: str
    steps: int
    warmup: int = 1
    precision: str = "f64"
    threads: int = 1
    mode: str = "serial"  # numerics.mode: "auto", "serial", "team" or "parallel"
    save_final: str = ""  # npz path for the final state ("" : none)
    profile: bool = False  # run taichi_dem.bench.profile on the scene instead

    def label(self) -> str:
        return f"taichi_dem {self.mode} {self.threads}t {self.precision}"


@dataclass
class TaichiRun:
    job: dict
    n: int
    wall_s: float  # the whole process: start, import, compile, run
    cpu_s: float  # CPU time of the whole process (all threads)
    loop_s: float  # wall time of the timed steps
    loop_cpu_s: float  # CPU time of the timed steps (all threads)
    setup_s: float  # Simulation() and the warm-up (compiles)
    n_builds: int  # neighbour-table rebuilds during the timed steps
    field_bytes: int  # sum of the sizes of all Taichi fields
    max_rss_bytes: int
    stats: dict = field(default_factory=dict)  # the final pile, by piles.pile_stats
    profile: dict = field(default_factory=dict)
    mode_ran: str = ""  # the schedule that ran (numerics.mode = "auto" chooses one)
    # auto's barrier probe (taichi_dem/engine/schedules/calibrate.py), if any
    mode_probe: dict | None = None


def write_scene(folder: str | Path, cfg, disks: Disks) -> Path:
    """``scene.toml`` and ``disks.npz``: what the taichi_dem worker runs (the LAMMPS deck is
    written from the same ``cfg`` and ``disks``)."""
    from ..config import to_toml

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scene.toml").write_text(to_toml(cfg))
    np.savez(folder / "disks.npz", pos=disks.pos, vel=disks.vel, omega=disks.omega,
             radius=disks.radius, box=np.asarray(disks.box, dtype=np.float64))
    return folder


def read_scene(folder: str | Path):
    from ..config import loads_toml

    folder = Path(folder)
    cfg = loads_toml((folder / "scene.toml").read_text())
    with np.load(folder / "disks.npz") as f:
        disks = Disks(f["pos"], f["vel"], f["omega"], f["radius"],
                      tuple(float(b) for b in f["box"]))
    return cfg, disks


def field_bytes(sim) -> dict[str, int]:
    """Bytes of every Taichi field of a Simulation (Simulation.fields())."""
    from taichi.lang.util import to_numpy_type

    out = {}
    for key, f in sim.fields().items():
        n = int(np.prod(f.shape)) if f.shape else 1
        n *= int(np.prod(getattr(f, "n", 1) or 1)) * int(getattr(f, "m", 1) or 1)
        out[key] = n * to_numpy_type(f.dtype)().itemsize
    return out


def run_job(job: TaichiJob) -> TaichiRun:
    """Run ``job`` in this process (it calls ``ti.init``): what the worker does."""
    import resource

    from ..engine.backend import runtime
    from ..engine.simulation import Simulation
    from .piles import pile_stats

    start_wall, start_cpu = time.perf_counter(), time.process_time()
    cfg, disks = read_scene(job.scene)
    cfg = cfg.replace(numerics={"mode": job.mode})
    rt = runtime.init("cpu", job.precision, threads=job.threads)
    if job.profile:
        from .profile import profile_phases

        prof = profile_phases(cfg, rt, disks)
        return TaichiRun(asdict(job), disks.n, time.perf_counter() - start_wall,
                         time.process_time() - start_cpu, 0.0, 0.0, 0.0, 0, 0, 0,
                         profile=prof)
    t0 = time.perf_counter()
    sim = Simulation(cfg, rt, disks)
    if job.warmup:
        sim.advance(job.warmup)  # compiles the step kernel
    setup = time.perf_counter() - t0
    builds0 = sim.n_builds
    w0, c0 = time.perf_counter(), time.process_time()
    sim.advance(job.steps)
    loop, loop_cpu = time.perf_counter() - w0, time.process_time() - c0
    builds = sim.n_builds - builds0
    snap = sim.snapshot()
    stats = pile_stats(snap["pos"], snap["radius"], disks.box[0])
    stats["kinetic_energy_J"] = sim.kinetic_energy()
    stats["engine_contacts"] = int(len(snap.get("contact_i", [])))
    if job.save_final:
        np.savez(job.save_final, pos=snap["pos"], vel=snap["vel"], omega=snap["omega"],
                 radius=snap["radius"], box=np.asarray(disks.box, dtype=np.float64))
    mem = sum(field_bytes(sim).values())
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    probe = sim.mode_probe.row() if sim.mode_probe is not None else None
    return TaichiRun(asdict(job), disks.n, time.perf_counter() - start_wall,
                     time.process_time() - start_cpu, loop, loop_cpu, setup, builds, mem, rss,
                     stats, mode_ran=sim.mode, mode_probe=probe)


def worker_main() -> None:
    """Entry point of the worker process: a TaichiJob as JSON in argv[1], a TaichiRun as JSON
    on the last line of stdout."""
    job = TaichiJob(**json.loads(sys.argv[1]))
    res = run_job(job)
    sys.stdout.flush()
    print("\nBENCH_RESULT " + json.dumps(asdict(res)))


def run_in_subprocess(job: TaichiJob, timeout: float | None = None) -> TaichiRun:
    """Run ``job`` in a fresh Python process (its own ``ti.init`` and thread count). The
    process's own wall and CPU time are measured from outside as well."""
    code = (f"import sys; sys.path.insert(0, {str(ROOT)!r}); "
            "from taichi_dem.bench import worker_main; worker_main()")
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    before = os.times()
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", code, json.dumps(asdict(job))],
                          capture_output=True, text=True, timeout=timeout, env=env)
    wall = time.perf_counter() - t0
    after = os.times()
    cpu = (after.children_user - before.children_user
           + after.children_system - before.children_system)
    lines = [ln for ln in done.stdout.splitlines() if ln.startswith("BENCH_RESULT ")]
    if done.returncode != 0 or not lines:
        tail = (done.stdout + done.stderr).strip().splitlines()[-8:]
        raise RuntimeError(f"taichi_dem worker failed (exit {done.returncode}) for "
                           f"{job.label()}: " + " | ".join(tail))
    res = TaichiRun(**json.loads(lines[-1][len("BENCH_RESULT "):]))
    res.wall_s, res.cpu_s = wall, cpu  # from outside: includes interpreter start and import
    return res


def median(values) -> float:
    values = [v for v in values if v == v]
    return float(statistics.median(values)) if values else float("nan")


def load_average() -> float:
    """One-minute load average of the machine (other processes' load shows here)."""
    try:
        return os.getloadavg()[0]
    except OSError:  # pragma: no cover - not on Linux
        return float("nan")


def engine_fingerprint() -> str:
    """A short hash of the engine's source, so every figure names the code it measured."""
    import hashlib

    h = hashlib.sha1()
    for name in ("simulation.py", "phases.py", "schedules/loops.py", "physics/forces.py",
                 "neighbours/contacts.py", "physics/geometry.py", "walls/fields.py",
                 "neighbours/grid.py", "state.py", "physics/integrate.py",
                 "physics/contact_law.py", "schedules/team.py"):
        p = ROOT / "taichi_dem" / "engine" / name
        if p.exists():
            h.update(p.read_bytes())
    return h.hexdigest()[:10]


def relax_steps(height: float, dt: float) -> int:
    """Steps for three crossings of the pile by a compression wave (about 1000 m/s in these
    disks), at least 2000: the contacts of a freshly deposited pile load from the top down."""
    wave = 1000.0  # m/s: d sqrt(k_n / m) for the paper's 16 mm disks
    steps = int(math.ceil(3.0 * height / wave / dt / 500.0)) * 500
    return max(2000, steps)


def relaxed_pile(cfg, spec, folder: str | Path, threads: int = 2, log=print):
    """The benchmark pile of ``spec``: deposited by :func:`piles.build_pile` (cached), then
    relaxed under gravity by taichi_dem with the scene's own contact law for
    :func:`relax_steps` steps (cached). Returns (Disks, info dict)."""
    from . import piles

    folder = Path(folder)
    path = folder / f"relaxed_{spec.tag}.npz"
    if path.exists():
        disks, meta = piles.load_disks(path)
        return disks, meta
    t0 = time.perf_counter()
    deposited, _ = piles.cached_pile(cfg, spec, folder)
    built = time.perf_counter() - t0
    steps = relax_steps(float(np.max(deposited.pos[:, 1])), cfg.run.dt)
    mode = "serial" if spec.n <= 20_000 else "parallel"
    log(f"  relaxing the {spec.n}-disk pile: {steps} steps of taichi_dem ({mode}, "
        f"{1 if mode == 'serial' else threads} thread(s)); deposited in {built:.1f} s")
    scene = write_scene(folder / f"relax_{spec.tag}", cfg, deposited)
    final = scene / "final.npz"
    job = TaichiJob(str(scene), steps, warmup=0, threads=1 if mode == "serial" else threads,
                    mode=mode, save_final=str(final))
    try:
        res = run_in_subprocess(job)
    except RuntimeError as exc:  # the engine may be mid-edit (it is being optimised): once more
        log(f"  relaxation failed, retrying once: {exc}")
        time.sleep(10)
        res = run_in_subprocess(job)
    with np.load(final) as f:
        disks = Disks(f["pos"].copy(), f["vel"].copy(), f["omega"].copy(), f["radius"].copy(),
                      deposited.box)
    meta = {"relax_steps": steps, "relax_wall_s": res.loop_s, "deposit_wall_s": built,
            "relax_builds": res.n_builds, **{f"relaxed_{k}": v for k, v in res.stats.items()}}
    piles.save_disks(path, disks, **meta)
    return disks, meta


def wait_for_quiet(below_cores: float, max_wait_s: float, probe_s: float = 2.0) -> float:
    """Wait until the machine's CPU use (by anything) over ``probe_s`` is below
    ``below_cores`` cores, for at most ``max_wait_s``; returns the last reading (cores)."""
    deadline = time.monotonic() + max_wait_s
    while True:
        b0, t0 = cpu_busy_seconds(), time.monotonic()
        time.sleep(probe_s)
        cores = (cpu_busy_seconds() - b0) / (time.monotonic() - t0)
        if not cores >= below_cores or time.monotonic() >= deadline:
            return cores
