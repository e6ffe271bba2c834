#!/usr/bin/env python3
"""taichi_dem side by side with LAMMPS on the same scenes, on this machine's CPU.

    taichi-dem bench --quick             # paper scene 30,000 steps; piles up to 36,000
    taichi-dem bench --full              # paper scene 300,000 steps; piles to 1,000,000
    taichi-dem bench --n 3600,36000 --pile-steps 5000 --threads 1,2 --precision f64
    taichi-dem bench --profile-only      # where taichi_dem's time goes

For each scene the LAMMPS deck and data file are written from the very SceneConfig and Disks
that taichi_dem runs (taichi_dem/interop/lammps_deck.py). taichi_dem and LAMMPS runs alternate, each
configuration ``--repeats`` times, and medians of the wall and CPU times are reported with the
LAMMPS / taichi_dem ratio. taichi_dem runs in a fresh process per run (the thread count is fixed
at ti.init): 1 thread means the serial mode (K steps per kernel), more the team mode (K steps
per kernel on all threads; ``--modes both`` adds the parallel mode, a launch per step).

Writes into --out (default out/bench): results.csv (one row per run), summary.json (medians,
ratios, profiles), scaling.png (particle-steps per second against N, both codes), report.md
(the tables of docs/PERFORMANCE.md), run.log, and the decks and logs under runs/. LAMMPS is
skipped, with a message, when ``lmp`` is not installed.

Exit status: 0 every run done; 3 one run or more FAILED (each is named as it fails and again
at the end; the tables hold the runs that did not); 2 bad input; 4 a file error.
"""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

from .. import config
from ..bench import (
    TaichiJob,
    engine_fingerprint,
    load_average,
    median,
    piles,
    relaxed_pile,
    run_in_subprocess,
    wait_for_quiet,
    write_scene,
)
from ..engine.schedules.cpu_load import cpu_busy_seconds
from ..interop import lammps_deck as lammps
from ..interop import lammps_run
from ..setup.scene import initial_disks
from . import EXIT_OK, EXIT_RUN, runlog
from .bench_report import plot, report

HELP = "taichi_dem against LAMMPS on the same scenes: timings, scaling, profiles"

QUICK_PILE_STEPS = {3600: 20_000, 36_000: 3_000}
FULL_PILE_STEPS = {3600: 20_000, 36_000: 10_000, 360_000: 1_000, 1_000_000: 300}


def configure(p) -> None:
    """bench's options: its --threads and --precision are lists to time, not cli.main's."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true",
                   help="paper scene at 30,000 steps, piles of 3,600 and 36,000 (default)")
    g.add_argument("--full", action="store_true",
                   help="paper scene at 300,000 steps, piles of 3,600 to 1,000,000")
    p.add_argument("--steps", type=int, help="steps of the paper scene")
    p.add_argument("--n", help="pile sizes, comma-separated (e.g. 3600,36000)")
    p.add_argument("--pile-steps", type=int, help="timed steps on every pile (default by N)")
    p.add_argument("--threads", default="1,2",
                   help="taichi_dem threads, comma-separated; 1 runs the serial mode")
    p.add_argument("--paper-threads", default=None,
                   help="taichi_dem threads for the paper scene (default: --threads)")
    p.add_argument("--modes", default="auto", choices=("auto", "both"),
                   help="auto: serial for 1 thread, team for more; both: also the parallel "
                        "mode at every thread count")
    p.add_argument("--precision", default="f64,mixed", help="f64, mixed, f32 (comma-separated)")
    p.add_argument("--ranks", default="1,2", help="LAMMPS MPI ranks, comma-separated")
    p.add_argument("--repeats", type=int, default=3, help="repeats of every configuration")
    p.add_argument("--big-repeats", type=int, default=1,
                   help="repeats for piles of 360,000 disks and more (default 1)")
    p.add_argument("--skip-paper", action="store_true", help="no paper-scene comparison")
    p.add_argument("--skip-piles", action="store_true", help="no pile scaling runs")
    p.add_argument("--no-lammps", action="store_true", help="taichi_dem only")
    p.add_argument("--no-profile", action="store_true", help="no phase profile")
    p.add_argument("--profile-only", action="store_true", help="only the phase profile")
    p.add_argument("--quiet-below", type=float, default=0.3,
                   help="before each run, wait until other processes use less than this many "
                        "cores (default 0.3) ...")
    p.add_argument("--max-wait", type=float, default=90.0,
                   help="... for at most this many seconds (default 90), then run anyway")
    p.add_argument("--wall-style", default="granular", choices=lammps.WALL_STYLES,
                   help="LAMMPS wall law (granular: clamped as taichi_dem; see lammps.py)")
    p.add_argument("--order-check", type=int, metavar="N",
                   help="also time the N-disk pile numbered in deposition order (random in x) "
                        "against the same pile numbered row by row")
    p.add_argument("--report-from", metavar="DIRS",
                   help="run nothing: summarise the results.csv (and profiles) of these "
                        "comma-separated output folders together into --out")
    p.add_argument("--out", default="out/bench", help="output folder")


class Bench:
    """Runs, records and summarises. Every run appends one row to results.csv at once."""

    def __init__(self, args):
        self.args = args
        self.out = Path(args.out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.rows: list[dict] = []
        self.csv_path = self.out / "results.csv"
        self.lammps_skip = "--no-lammps given" if args.no_lammps else lammps.skip_reason()
        self.engine = engine_fingerprint()
        self.profiles: list[dict] = []
        self.scenes: dict[str, dict] = {}
        self.failures: list[str] = []  # one line per FAILED run: the exit code is 3 if any
        self.log = runlog.log_function()

    def failed(self, what: str, exc: Exception) -> None:
        self.failures.append(f"{what}: {exc}")
        runlog.logger().error(f"FAILED {what}: {exc}")

    # -- configurations ---------------------------------------------------------------------

    def taichi_configs(self, scene: str = "") -> list[tuple[str, int, str]]:
        spec = self.args.threads
        if scene == "paper" and self.args.paper_threads:
            spec = self.args.paper_threads
        threads = [int(t) for t in spec.split(",") if t]
        out = []
        for prec in [s for s in self.args.precision.split(",") if s]:
            for t in threads:
                out.append(("serial" if t == 1 else "team", t, prec))
                if self.args.modes == "both":
                    out.append(("parallel", t, prec))
        return out

    def lammps_ranks(self) -> list[int]:
        if self.lammps_skip:
            return []
        return [int(r) for r in self.args.ranks.split(",") if r]

    # -- one scene ----------------------------------------------------------------------------

    def compare(self, name: str, cfg, disks, steps: int, warmup: int, repeats: int,
                extra: dict | None = None) -> None:
        """Alternate taichi_dem and LAMMPS runs of ``steps`` steps on (cfg, disks)."""
        folder = self.out / "runs" / name
        scene = write_scene(folder / "taichi", cfg, disks)
        decks = {}
        for ranks in self.lammps_ranks():
            decks[ranks], _ = lammps.write_inputs(cfg, disks, steps, folder / f"lammps_{ranks}",
                                                  wall_style=self.args.wall_style)
        self.scenes[name] = {"n": disks.n, "steps": steps, "box": list(disks.box),
                             **(extra or {})}
        jobs = [("taichi", c) for c in self.taichi_configs(name)]
        runs = [("lammps", r) for r in decks]
        order = []
        while jobs or runs:  # T, L, T, L, ...
            if jobs:
                order.append(jobs.pop(0))
            if runs:
                order.append(runs.pop(0))
        for rep in range(repeats):
            for code, conf in (order if rep % 2 == 0 else order[::-1]):
                self.quiet = wait_for_quiet(self.args.quiet_below, self.args.max_wait)
                load = load_average()
                self.busy0, self.t0 = cpu_busy_seconds(), time.perf_counter()
                if code == "taichi":
                    mode, threads, prec = conf
                    # The paper scene counts its warm-up step in its steps (LAMMPS runs all).
                    timed = steps - warmup if name == "paper" else steps
                    job = TaichiJob(str(scene), timed, warmup=warmup, precision=prec,
                                    threads=threads, mode=mode)
                    try:
                        res = run_in_subprocess(job)
                    except RuntimeError as exc:
                        self.failed(f"{name} {job.label()} repeat {rep}", exc)
                        continue
                    self.record_taichi(name, rep, res, load, steps, timed)
                else:
                    try:
                        res = lammps_run.run(decks[conf], conf)
                    except RuntimeError as exc:
                        self.failed(f"{name} LAMMPS {conf} ranks repeat {rep}", exc)
                        continue
                    self.record_lammps(name, rep, res, load)

    def record_taichi(self, name, rep, res, load, steps, timed) -> None:
        j = res.job
        # The timed steps' rate, scaled to the scene's full step count for the paper scene.
        loop = res.loop_s * steps / timed
        row = {
            "scene": name, "n": res.n, "code": "taichi_dem", "mode": j["mode"],
            "workers": j["threads"], "precision": j["precision"], "steps": steps,
            "repeat": rep, "loop_wall_s": loop, "loop_cpu_s": res.loop_cpu_s * steps / timed,
            "process_wall_s": res.wall_s, "process_cpu_s": res.cpu_s,
            "setup_s": res.setup_s, "particle_steps_per_s": res.n * steps / loop,
            "bytes_per_particle": res.field_bytes / res.n,
            "max_rss_mb": res.max_rss_bytes / 2**20, "neighbour_builds": res.n_builds,
            "load_before": load, "load_after": load_average(),
            **{f"final_{k}": v for k, v in res.stats.items()},
        }
        self.add(row)

    def record_lammps(self, name, rep, res, load) -> None:
        from taichi_dem.bench.piles import pile_stats

        dump = res.folder / "final.dump"
        stats = {}
        if dump.exists():
            d = lammps_run.read_dump(dump)
            box_w = float(self.scenes[name]["box"][0])
            stats = pile_stats(d["pos"], d["radius"], box_w)
            stats["kinetic_energy_J"] = res.thermo[-1][2] if res.thermo else float("nan")
            stats["engine_contacts"] = res.thermo[-1][3] / 2 if res.thermo else float("nan")
        row = {
            "scene": name, "n": res.atoms, "code": "lammps", "mode": "mpi",
            "workers": res.ranks, "precision": "f64", "steps": res.steps, "repeat": rep,
            "loop_wall_s": res.loop_s,
            "loop_cpu_s": res.loop_s * res.ranks * res.cpu_use_percent / 100.0,
            "process_wall_s": res.wall_s, "process_cpu_s": res.cpu_s,
            "setup_s": res.wall_s - res.loop_s,
            "particle_steps_per_s": res.atoms * res.steps / res.loop_s,
            "bytes_per_particle": res.memory_mb_per_rank * res.ranks * 2**20 / res.atoms,
            "max_rss_mb": float("nan"), "neighbour_builds": res.neighbor_builds,
            "load_before": load, "load_after": load_average(),
            **{f"lammps_{k.lower()}_s": v for k, v in res.timing.items()},
            **{f"final_{k}": v for k, v in stats.items()},
        }
        self.add(row)

    def add(self, row: dict) -> None:
        # Other processes' CPU use during the run: the machine's busy CPU seconds less ours.
        span = time.perf_counter() - self.t0
        others = (cpu_busy_seconds() - self.busy0 - row["process_cpu_s"]) / span
        row = {"time": time.strftime("%Y-%m-%d %H:%M:%S"), "engine": self.engine, **row,
               "others_cores_before": self.quiet, "others_cores_during": max(0.0, others)}
        self.rows.append(row)
        self.write_csv()
        who = (f"{row['code']} {row['mode']} {row['workers']}"
               f"{'t' if row['code'] == 'taichi_dem' else ' ranks'} {row['precision']}")
        self.log(f"  {row['scene']:>12} N={row['n']:<8} {who:<30} loop {row['loop_wall_s']:8.2f} s"
                 f" (cpu {row['loop_cpu_s']:8.2f} s)  {row['particle_steps_per_s'] / 1e6:6.2f} "
                 f"M particle-steps/s  builds {row['neighbour_builds']}  others "
                 f"{row['others_cores_during']:.2f} cores"
                 f"  h {row.get('final_height_m', float('nan')):.3f} m  contacts "
                 f"{row.get('final_n_contacts', '-')}")

    def write_csv(self) -> None:
        keys = []
        for r in self.rows:
            keys += [k for k in r if k not in keys]
        with self.csv_path.open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=keys)
            w.writeheader()
            w.writerows(self.rows)

    # -- the profile --------------------------------------------------------------------------

    def profile(self, name: str, cfg, disks, mode: str, threads: int, precision: str) -> None:
        scene = write_scene(self.out / "runs" / f"profile_{name}", cfg, disks)
        job = TaichiJob(str(scene), 0, precision=precision, threads=threads, mode=mode,
                        profile=True)
        quiet = wait_for_quiet(self.args.quiet_below, self.args.max_wait)
        load = load_average()
        busy0, t0 = cpu_busy_seconds(), time.perf_counter()
        try:
            res = run_in_subprocess(job)
        except RuntimeError as exc:
            self.failed(f"profile {name} ({mode}, {threads}t, {precision})", exc)
            return
        others = (cpu_busy_seconds() - busy0 - res.cpu_s) / (time.perf_counter() - t0)
        prof = {"scene": name, "load_before": load, "others_cores_before": quiet,
                "others_cores_during": max(0.0, others), **res.profile}
        self.profiles.append(prof)
        ph = prof["phases_us"]
        self.log(f"  profile {name} ({mode}, {threads}t, {precision}): step "
                 f"{prof['step_us']:.1f} us; " + ", ".join(f"{k} {v:.1f}" for k, v in ph.items())
                 + (f"; team step {prof['team_step_us']:.1f} us on {prof['team_threads']} "
                    f"threads, barrier {prof['team_barrier_us']:.2f} us, efficiency "
                    f"{prof['team_efficiency']:.2f}" if "team_step_us" in prof else ""))

    # -- summary ------------------------------------------------------------------------------

    def summary(self) -> dict:
        groups: dict[tuple, list[dict]] = {}
        for r in self.rows:
            key = (r["scene"], r["n"], r["code"], r["mode"], r["workers"], r["precision"],
                   r["steps"])
            groups.setdefault(key, []).append(r)
        table = []
        for key, rs in groups.items():
            med = {k: median([r[k] for r in rs]) for k in
                   ("loop_wall_s", "loop_cpu_s", "process_wall_s", "process_cpu_s",
                    "particle_steps_per_s", "bytes_per_particle", "load_before",
                    "neighbour_builds", "others_cores_during")}
            med["best_loop_wall_s"] = min(r["loop_wall_s"] for r in rs)
            table.append({"scene": key[0], "n": key[1], "code": key[2], "mode": key[3],
                          "workers": key[4], "precision": key[5], "repeats": len(rs),
                          "steps": rs[0]["steps"], **med,
                          "final_height_m": median([r.get("final_height_m", float("nan"))
                                                    for r in rs]),
                          "final_n_contacts": median([r.get("final_n_contacts", float("nan"))
                                                      for r in rs])})
        ratios = {}
        for scene, steps in {(t["scene"], t["steps"]) for t in table}:
            rows = [t for t in table if t["scene"] == scene and t["steps"] == steps]
            tai = [t for t in rows if t["code"] == "taichi_dem"]
            lam = {t["workers"]: t for t in rows if t["code"] == "lammps"}
            if not tai:
                continue
            best = min(tai, key=lambda t: t["loop_wall_s"])
            label = f"{best['mode']} {best['workers']}t {best['precision']}"
            ratios[f"{scene} ({steps} steps)"] = {"best_taichi": label,
                             "best_taichi_loop_s": best["loop_wall_s"],
                             **{f"lammps_{w}_ranks_over_best_taichi":
                                lam[w]["loop_wall_s"] / best["loop_wall_s"] for w in lam}}
        return {"engine": self.engine, "lammps": self.lammps_skip or lammps.lmp_path(),
                "scenes": self.scenes, "medians": table, "ratios": ratios,
                "profiles": self.profiles}

    def finish(self) -> None:
        s = self.summary()
        (self.out / "summary.json").write_text(json.dumps(s, indent=1, default=str))
        (self.out / "report.md").write_text(report(s))
        if any(t["scene"].startswith("pile") for t in s["medians"]):
            plot(s, self.out / "scaling.png")
        self.log(f"\nwrote {self.csv_path}, {self.out / 'summary.json'}, "
                 f"{self.out / 'report.md'}" + (f", {self.out / 'scaling.png'}"
                                                if (self.out / "scaling.png").exists() else ""))
        self.log(report(s))


def _number(v: str):
    try:
        f = float(v)
    except ValueError:
        return v
    return int(f) if f.is_integer() and "." not in v and "e" not in v.lower() else f


def merge(bench: Bench, folders: list[str]) -> None:
    """Load the rows and profiles of earlier runs (their results.csv and summary.json)."""
    for folder in folders:
        folder = Path(folder)
        if (folder / "results.csv").exists():
            with (folder / "results.csv").open() as fh:
                for row in csv.DictReader(fh):
                    bench.rows.append({k: _number(v) for k, v in row.items() if v != ""})
        summary = folder / "summary.json"
        if summary.exists():
            s = json.loads(summary.read_text())
            bench.profiles += s.get("profiles", [])
            bench.scenes.update(s.get("scenes", {}))
    bench.write_csv()


def exit_code(failures: list[str]) -> int:
    """0 when every run was done, 3 (EXIT_RUN) when any FAILED."""
    return EXIT_RUN if failures else EXIT_OK


def main(args) -> int:
    """Errors raise (ConfigError, OSError): cli.main maps them to codes. A run that fails
    is logged and the others go on; the exit code says whether any failed."""
    bench = Bench(args)
    try:
        _bench(bench, args)
    finally:
        if bench.failures:
            runlog.logger().error(f"{len(bench.failures)} run(s) FAILED; the results hold "
                                  f"only the others:\n  " + "\n  ".join(bench.failures))
    return exit_code(bench.failures)


def _bench(bench: Bench, args) -> None:
    full = args.full
    if args.report_from:
        merge(bench, [f for f in args.report_from.split(",") if f])
        bench.finish()
        return
    if bench.lammps_skip:
        bench.log(f"LAMMPS skipped: {bench.lammps_skip}")
    paper_steps = args.steps or (300_000 if full else 30_000)
    sizes = ([int(v) for v in args.n.split(",")] if args.n
             else sorted(FULL_PILE_STEPS if full else QUICK_PILE_STEPS))
    cfg = config.preset("paper")
    piles_dir = bench.out / "piles"
    if not args.profile_only and not args.skip_paper:
        bench.log(f"paper scene: {paper_steps} steps from the lattice, {args.repeats} repeats")
        pcfg = cfg.replace(run={"steps": paper_steps})
        bench.compare("paper", pcfg, initial_disks(pcfg), paper_steps, warmup=1,
                      repeats=args.repeats)
    pile_cache = {}
    if not args.profile_only and not args.skip_piles:
        for n in sizes:
            spec = piles.pile_spec(cfg, n)
            disks, meta = relaxed_pile(cfg, spec, piles_dir, log=bench.log)
            pile_cache[n] = disks
            steps = args.pile_steps or FULL_PILE_STEPS.get(n, QUICK_PILE_STEPS.get(n, 1000))
            reps = args.repeats if n < 360_000 else min(args.repeats, args.big_repeats)
            bench.log(f"pile N={n}: {steps} steps, {reps} repeats (box {spec.width:.3f} m wide)")
            bench.compare(f"pile_{n}", cfg, disks, steps, warmup=10, repeats=reps,
                          extra={k: v for k, v in meta.items() if not hasattr(v, "shape")})
    if args.order_check:
        n = args.order_check
        spec = piles.pile_spec(cfg, n)
        disks, _ = relaxed_pile(cfg, spec, piles_dir, log=bench.log)
        steps = args.pile_steps or 3000
        bench.log(f"memory order, N={n}: row by row, then deposition order; {steps} steps")
        bench.compare(f"rows_{n}", cfg, disks, steps, warmup=10, repeats=args.repeats)
        bench.compare(f"deposition_order_{n}", cfg, piles.in_deposition_order(cfg, spec, disks),
                      steps, warmup=10, repeats=args.repeats)
    if not args.no_profile:
        paper_final = Path("out/paper/final.npz")
        prec = [s for s in args.precision.split(",") if s][0]
        if paper_final.exists():
            d, _ = piles.load_disks(paper_final)
            bench.profile("paper_settled", cfg, d, "team", 2, prec)
        else:
            d = pile_cache.get(3600) or relaxed_pile(cfg, piles.pile_spec(cfg, 3600),
                                                     piles_dir, log=bench.log)[0]
            bench.profile("pile_3600", cfg, d, "team", 2, prec)
        big = max([n for n in sizes if n <= 36_000] or [36_000])
        d = pile_cache.get(big) or relaxed_pile(cfg, piles.pile_spec(cfg, big), piles_dir,
                                                log=bench.log)[0]
        bench.profile(f"pile_{big}", cfg, d, "team", 2, prec)
        bench.profile(f"pile_{big}", cfg, d, "parallel", 2, prec)
    bench.finish()

