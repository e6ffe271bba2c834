"""Does load break the default? The paper scene in every CPU mode, quiet and beside a busy core.

    python -m taichi_dem.bench.load                      # 300,000 steps, out/bench/load
    python -m taichi_dem.bench.load --steps 30000 --repeats 3

For each condition (quiet; one busy loop in another process) and each ``numerics.mode``
(auto, serial, team) on 2 threads, a fresh process runs the paper scene from its lattice
(the harness of :mod:`taichi_dem.bench`): the wall time of the timed steps, the mode that
ran and auto's probe (taichi_dem/engine/schedules/calibrate.py). Quiet runs wait for a quiet machine
first (below ``--quiet-below`` cores of others). Writes ``load.json`` and ``load.md`` (a table:
the median wall time, and auto's time over serial's in each condition). The goal
(issue 15): under one busy core, auto no more than 10 % slower than serial.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

from ..engine.schedules.cpu_load import cpu_busy_seconds
from . import TaichiJob, median, run_in_subprocess, wait_for_quiet, write_scene

MODES = ("auto", "serial", "team")
BUSY = "while True: pass"  # one core of other load


def _run(scene: Path, steps: int, mode: str) -> dict:
    b0, t0 = cpu_busy_seconds(), time.monotonic()
    res = run_in_subprocess(TaichiJob(str(scene), steps, threads=2, mode=mode))
    cores = (cpu_busy_seconds() - b0) / (time.monotonic() - t0)
    others = cores - res.cpu_s / res.wall_s  # the machine's CPU use less this process's
    return {"mode": mode, "mode_ran": res.mode_ran, "probe": res.mode_probe,
            "loop_s": res.loop_s, "setup_s": res.setup_s, "others_cores": max(0.0, others),
            "contacts": res.stats.get("engine_contacts")}


def measure(steps: int, repeats: int, out: Path, quiet_below: float, log=print) -> dict:
    from ..config import preset
    from ..setup.scene import initial_disks

    cfg = preset("paper")
    scene = write_scene(out / "paper_scene", cfg, initial_disks(cfg))
    rows = []
    for condition in ("quiet", "one busy core"):
        busy = None
        if condition == "quiet":
            log(f"waiting for a quiet machine (below {quiet_below} cores): "
                f"{wait_for_quiet(quiet_below, 600):.2f} cores")
        else:
            busy = subprocess.Popen([sys.executable, "-c", BUSY])
        try:
            for r in range(repeats):
                for mode in MODES:
                    row = {"condition": condition, "repeat": r, **_run(scene, steps, mode)}
                    rows.append(row)
                    log(f"{condition}, {mode} (ran {row['mode_ran']}): {row['loop_s']:.2f} s, "
                        f"others {row['others_cores']:.2f} cores")
        finally:
            if busy is not None:
                busy.kill()
                busy.wait()
    doc = {"scene": "paper", "steps": steps, "threads": 2, "rows": rows,
           "table": table(rows)}
    (out / "load.json").write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    (out / "load.md").write_text(markdown(doc) + "\n", encoding="utf-8")
    return doc


def table(rows: list[dict]) -> list[dict]:
    out = []
    for condition in dict.fromkeys(r["condition"] for r in rows):
        mine = [r for r in rows if r["condition"] == condition]
        med = {m: median([r["loop_s"] for r in mine if r["mode"] == m]) for m in MODES}
        ran = sorted({r["mode_ran"] for r in mine if r["mode"] == "auto"})
        out.append({"condition": condition, **{f"{m}_s": med[m] for m in MODES},
                    "auto_ran": ran, "auto_over_serial": med["auto"] / med["serial"],
                    "others_cores": median([r["others_cores"] for r in mine])})
    return out


def markdown(doc: dict) -> str:
    lines = [f"Paper scene, {doc['steps']:,} steps, 2 threads; medians of the timed steps' wall "
             "time (s)", "",
             "| condition | auto (ran) | serial | team | auto / serial | others' cores |",
             "|---|---|---|---|---|---|"]
    for t in doc["table"]:
        lines.append(f"| {t['condition']} | {t['auto_s']:.2f} ({', '.join(t['auto_ran'])}) | "
                     f"{t['serial_s']:.2f} | {t['team_s']:.2f} | {t['auto_over_serial']:.2f} | "
                     f"{t['others_cores']:.2f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300_000)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--quiet-below", type=float, default=0.3,
                    help="cores of other load below which the machine counts as quiet")
    ap.add_argument("--out", default="out/bench/load")
    args = ap.parse_args(argv)
    if args.steps < 1 or args.repeats < 1:
        ap.error("--steps and --repeats must be >= 1")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(markdown(measure(args.steps, args.repeats, out, args.quiet_below)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
