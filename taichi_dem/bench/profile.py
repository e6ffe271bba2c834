"""Where taichi_dem's time goes: each phase of a step timed on its own, on a settled pile.

Micro-kernels call the engine's own phases (:class:`~taichi_dem.engine.phases.Phases`: ``drift``,
``rebuild_loops``, ``body_forces``, ``pair_forces``, ``all_forces``, ``kick``) in the loop
structure the engine's schedule uses for the mode:

- ``serial``: one kernel, a serialized outer loop of ``reps`` repetitions around the phase's
  loops (as the serial schedule runs K steps per launch);
- ``parallel``: one launch per repetition, each loop of the phase a parallel task (as the
  parallel schedule's step), so the task dispatch the engine pays is counted.

Phases: ``drift`` (first half kick, drift and the skin test), ``rebuild check`` (the table
rebuild's loops with rebuilding off: what every step pays), ``neighbour build`` (binning,
prefix sum, scatter and table build: what a rebuild costs), ``body+walls`` (gravity, global
damping, three walls), ``pairs`` (the half-list pair loop; in parallel mode the gather loop
minus body+walls), ``kick`` (second half kick), and the engine's real step (``sim.advance``).
What the real step costs beyond the phases is dispatch and Python overhead.

Each phase changes the state (springs grow, disks drift), so every field is restored from a
copy before the next. Times are the minimum of three timings of ``reps`` repetitions
(process CPU time and wall time both recorded): the cost of the phase, not of the load.
"""


import time

import taichi as ti

from ..engine.physics.forces import DIRECT
from ..engine.simulation import Simulation

TARGET_S = 0.4  # seconds per timing of a phase


def _kernels(sim: Simulation):
    """Micro-kernels of each phase: name -> callable(reps) running ``reps`` repetitions. The
    phases are the engine's own (:class:`~taichi_dem.engine.phases.Phases`); the rebuild is the
    binning and table build without its finish (the request stays), so it can repeat, run
    with a rebuild due (``neighbour build``) or not (``rebuild check (off)``)."""
    ph, n, P = sim.phases, sim.n, sim.Params
    idle = ti.field(ti.i32, shape=())
    direct = DIRECT

    def rebuild_run(kernel, on):
        return lambda reps: kernel(reps, on)

    if sim.mode == "serial":
        def serial(per_disk):
            """K repetitions of one loop over the disks inside one serialized kernel."""
            @ti.kernel
            def k(reps: ti.i32, p: P):
                ti.loop_config(serialize=True)
                for _ in range(reps):
                    for i in range(n):
                        per_disk(i, p)
            return lambda reps: k(reps, sim.params())

        @ti.func
        def pairs(i, p):
            ph.pair_forces(i, p, direct, 0, 0)

        @ti.kernel
        def k_rebuild(reps: ti.i32, on: ti.i32):
            ph.table.need[None] = on
            ti.loop_config(serialize=True)
            for _ in range(reps):
                ph.rebuild_loops(None)

        @ti.kernel
        def k_launch(reps: ti.i32, p: P):
            idle[None] = reps

        def launch(reps):  # one launch per repetition, as advance() pays per kernel call
            p = sim.params()
            for _ in range(reps):
                k_launch(1, p)

        return {"launch (empty kernel)": launch, "drift": serial(ph.drift),
                "rebuild check (off)": rebuild_run(k_rebuild, 0),
                "neighbour build": rebuild_run(k_rebuild, 1),
                "body+walls": serial(ph.body_forces), "pairs": serial(pairs),
                "kick": serial(ph.kick)}

    serial_rebuild = sim.rt.is_cpu  # as the engine: a CPU rebuild is one serial task

    def repeat(kernel, *args):
        def run(reps):
            values = [sim.params() if a is P else a for a in args]
            for _ in range(reps):
                kernel(*values)
            ti.sync()
        return run

    def parallel(per_disk):
        """One launch per repetition, the loop over the disks a parallel task."""
        @ti.kernel
        def k(p: P):
            for i in range(n):
                per_disk(i, p)
        return repeat(k, P)

    @ti.kernel
    def p_launch(p: P):
        idle[None] = 0

    @ti.func
    def nothing(i, p):
        if ph.state.active[i] == -1:  # never: a parallel loop that does no work
            idle[None] = 1

    @ti.kernel
    def p_rebuild(on: ti.i32):
        ph.table.need[None] = on
        if ti.static(serial_rebuild):
            ti.loop_config(serialize=True)
            for _ in range(1):
                ph.rebuild_loops(None)
        else:
            ph.rebuild_loops(None)

    return {"launch (empty kernel)": repeat(p_launch, P),
            "dispatch (empty parallel loop)": parallel(nothing),
            "drift": parallel(ph.drift), "rebuild check (off)": repeat(p_rebuild, 0),
            "neighbour build": repeat(p_rebuild, 1), "body+walls": parallel(ph.body_forces),
            "gather (body+walls+pairs)": parallel(ph.all_forces), "kick": parallel(ph.kick)}


def _time(run, reps: int) -> tuple[float, float]:
    """Best (wall, CPU) seconds per repetition of three timings of ``reps`` repetitions."""
    best_w, best_c = float("inf"), float("inf")
    for _ in range(3):
        w0, c0 = time.perf_counter(), time.process_time()
        run(reps)
        ti.sync()
        w, c = time.perf_counter() - w0, time.process_time() - c0
        best_w, best_c = min(best_w, w / reps), min(best_c, c / reps)
    return best_w, best_c


def _reps_for(run) -> int:
    w0 = time.perf_counter()
    run(5)
    ti.sync()
    per = max((time.perf_counter() - w0) / 5, 1e-7)
    return max(5, int(TARGET_S / per))


def profile_phases(cfg, rt, disks) -> dict:
    """Per-step cost of each phase (us, wall and CPU) on ``disks`` (a settled pile), in the
    mode of ``cfg.numerics.mode``, plus the real step and the builds it did.

    Team mode runs the serial mode's functions on each thread's share of the disks, so its
    phases are the serial ones (timed on one thread); :func:`profile_team` adds the team's
    real step, its barrier and its parallel efficiency."""
    if cfg.numerics.mode == "team":
        out = profile_phases(cfg.replace(numerics={"mode": "serial"}), rt, disks)
        out.update(profile_team(cfg, rt, disks, out["step_us"]))
        out["mode"] = "team"
        return out
    sim = Simulation(cfg, rt, disks)
    sim.advance(10)  # compile the real step; the forces of the state are current
    fields = sim.fields()
    saved = {k: f.to_numpy() for k, f in fields.items()}

    def restore():
        for k, f in fields.items():
            f.from_numpy(saved[k])

    kernels = _kernels(sim)
    out = {"n": sim.n, "mode": sim.mode, "precision": rt.precision, "threads": rt.threads,
           "phases_us": {}, "phases_cpu_us": {}}

    def measure(name, run):
        run(2)  # compile
        restore()
        reps = _reps_for(run)
        restore()
        w, c = _time(run, reps)
        restore()
        out["phases_us"][name] = w * 1e6
        out["phases_cpu_us"][name] = c * 1e6

    for name, run in kernels.items():
        measure(name, run)
    if "gather (body+walls+pairs)" in out["phases_us"]:
        for key in ("phases_us", "phases_cpu_us"):
            d = out[key]
            d["pairs"] = d["gather (body+walls+pairs)"] - d["body+walls"]

    # The engine's real step, and how often it rebuilt the table.
    def real(reps):
        sim.advance(reps)

    reps = _reps_for(real)
    restore()
    b0 = sim.n_builds
    w, c = _time(real, reps)
    builds = sim.n_builds - b0
    restore()
    out["step_us"], out["step_cpu_us"] = w * 1e6, c * 1e6
    out["builds_per_step"] = builds / (3 * reps)
    ph = out["phases_us"]
    amortised = out["builds_per_step"] * ph["neighbour build"]
    out["neighbour build amortised_us"] = amortised
    if sim.mode == "serial":
        # One kernel launch per numerics.steps_per_call steps; the rest is the fused loops.
        launch = ph["launch (empty kernel)"] / sim.cfg.numerics.steps_per_call
        parts = [ph["drift"], ph["rebuild check (off)"], ph["body+walls"], ph["pairs"],
                 ph["kick"]]
        out["launch per step_us"] = launch
        out["step minus phases_us"] = out["step_us"] - sum(parts) - amortised - launch
    else:
        # Each micro-kernel is one launch and one task: its net work is the phase less an
        # empty parallel loop. The real step is 3 tasks (fused kicks and drift, the serial
        # rebuild test, the gathered forces) in one launch.
        empty = ph["dispatch (empty parallel loop)"]
        net = {k: max(0.0, ph[k] - empty) for k in ("drift", "body+walls", "pairs", "kick")}
        net["rebuild check (off)"] = max(0.0, ph["rebuild check (off)"]
                                         - ph["launch (empty kernel)"])
        out["net_us"] = net
        out["step minus net work_us"] = out["step_us"] - sum(net.values()) - amortised
    return out


def profile_team(cfg, rt, disks, serial_step_us: float) -> dict:
    """The team mode's real step on ``disks``, what one barrier costs, and the parallel
    efficiency: serial step / (threads x team step)."""
    from ..engine.schedules.team import STRIDE

    sim = Simulation(cfg, rt, disks)
    if sim.mode != "team":
        return {"team": f"not run: the simulation chose {sim.mode} mode"}
    team = sim.team
    sim.advance(10)

    @ti.kernel
    def barriers(reps: ti.i32):
        for _ in range(1):
            team.reset()
        for u in range(team.threads * STRIDE):
            if u % STRIDE == 0:
                passed = 0
                for _k in range(reps):
                    passed = team.barrier(passed)

    barriers(10)
    n_bar = 100_000
    w_bar, _ = _time(barriers, n_bar)
    reps = _reps_for(sim.advance)
    w, c = _time(sim.advance, reps)
    return {"team_threads": team.threads, "team_step_us": w * 1e6, "team_step_cpu_us": c * 1e6,
            "team_barrier_us": w_bar * 1e6,
            "team_barriers_per_step_us": 3 * w_bar * 1e6,
            "team_efficiency": serial_step_us / (team.threads * w * 1e6)}
