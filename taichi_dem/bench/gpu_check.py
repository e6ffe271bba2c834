"""The GPU check: correctness against the CPU first, then speed, in one command that finishes
within its budget (default 450 s: under 8 minutes on one GPU, docs/PERFORMANCE.md).

    python -m taichi_dem.bench.gpu_check --arch cuda                # on the GPU machine
    python -m taichi_dem.bench.gpu_check --arch vulkan --quick      # small sizes (lavapipe)
    python -m taichi_dem.bench.gpu_check --arch cpu --quick         # the same path on the CPU

Parts, in this order, each in its own process and time box (a part that runs out of time is
killed and recorded as such, with what it had done; a part that no budget is left for is
recorded as skipped, with why):

1. ``golden-f64``, ``golden-mixed``: the golden start (tests/golden.py: 10 x 12 paper disks)
   for its first 1,000 steps in the parallel mode, position by position against the CPU's
   serial run stored in assets/gpu_check_golden.npz (tolerances and why 1,000 steps:
   taichi_dem/bench/crosscheck.py, GPU_GOLDEN_TOLERANCE).
2. ``small-f64``, ``small-mixed``: the ``small`` scene (400 disks, 120,000 steps) against the
   CPU's serial run of the same precision and steps, by the statistics and tolerances of
   docs/RELIABILITY.md section 5 (taichi_dem/bench/crosscheck.py), at rest (a pile still
   moving goes on, up to 1.5 times the steps: SETTLE_KE). The CPU reference is read from
   assets/gpu_check_reference.json when it holds these steps, else computed here first.
3. ``paper``: the paper scene (3,600 disks), 300,000 steps: setup (compile) and loop wall time,
   steps per second, and its statistics beside the stored CPU reference (reported, not
   judged: the 400-disk tolerances are not the paper scene's).
4. ``pile``: a 1,000,000-disk benchmark pile (bench/piles.py): particle-steps per second, the
   fields' bytes and, on NVIDIA, the device memory the process holds.

Writes into --out (default out/gpu_check): report.json (everything) and report.txt (short).
The card, driver and Taichi versions come first in both. Exit status 0: every part ran and
passed; 3: a correctness part failed, or a part timed out or was skipped; 2: bad input, or
the arch did not start (a GPU arch that is not there is never replaced by the CPU).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from . import crosscheck, gpu_parts
from .gpu_env import environment
from .gpu_report import judge, text_report

REFERENCE = crosscheck.ROOT / "assets" / "gpu_check_reference.json"
PARTS = ("golden-f64", "golden-mixed", "small-f64", "small-mixed", "paper", "pile")
# seconds: each part's time box (the whole run is bounded by --budget as well)
CAPS = {"golden-f64": 60, "golden-mixed": 60, "small-f64": 75, "small-mixed": 75,
        "paper": 120, "pile": 150, "reference": 120}
MIN_START_S = 15  # a part is not started with less time left than this
# J: the small scene is compared at rest. Its CPU runs are at 1.5e-14 J a disk (trimmed) by
# 120,000 steps; a Vulkan run still held 7.9e-10 J there after a late rearrangement (615
# contacts against 644, outside the tolerance) while the same run nudged by 1e-12 m was at
# rest with 639. Below this, or after 1.5 times the steps, the statistics are taken.
SETTLE_KE = 1e-11


def parse_args(argv):
    p = argparse.ArgumentParser(prog="python -m taichi_dem.bench.gpu_check",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--arch", default="cuda", help="cuda (default), vulkan, metal, gpu, cpu")
    p.add_argument("--out", default="out/gpu_check", help="folder for report.json and .txt")
    p.add_argument("--quick", action="store_true",
                   help="small sizes to test the check itself: small scene 3,000 steps, paper "
                        "scene 2,000, a 20,000-disk pile for 200 steps")
    p.add_argument("--parts", default=",".join(PARTS), help="comma-separated subset of "
                   + ", ".join(PARTS))
    p.add_argument("--budget", type=float, default=450.0, help="seconds for the whole check")
    p.add_argument("--time-box", action="append", default=[], metavar="PART=SECONDS",
                   help="one part's time box instead of its default (repeatable), e.g. "
                        "small-f64=600; the part 'reference' is the CPU reference run")
    p.add_argument("--small-steps", type=int, help="steps of the small scene (120,000)")
    p.add_argument("--paper-steps", type=int, help="steps of the paper scene (300,000)")
    p.add_argument("--paper-precision", default="f64", choices=("f64", "mixed", "f32"))
    p.add_argument("--pile-n", type=int, help="disks in the benchmark pile (1,000,000)")
    p.add_argument("--pile-steps", type=int, help="timed steps on the pile (2,000)")
    p.add_argument("--pile-precision", default="f64", choices=("f64", "mixed", "f32"))
    p.add_argument("--write-reference", nargs="?", const="all", choices=("all", "mixed", "golden"),
                   help="compute the CPU references (serial mode) and store them in "
                        f"{REFERENCE.relative_to(crosscheck.ROOT)} and "
                        f"{crosscheck.GPU_GOLDEN.relative_to(crosscheck.ROOT)}, then stop "
                        "(mixed: the mixed-precision references and the latter; golden: only "
                        "the latter)")
    args = p.parse_args(argv)
    quick = args.quick
    args.small_steps = args.small_steps or (3_000 if quick else 120_000)
    args.paper_steps = args.paper_steps or (2_000 if quick else 300_000)
    args.pile_n = args.pile_n or (20_000 if quick else 1_000_000)
    args.pile_steps = args.pile_steps or (200 if quick else 2_000)
    args.parts = [x.strip() for x in args.parts.split(",") if x.strip()]
    bad = [x for x in args.parts if x not in PARTS]
    for name, v in (("--small-steps", args.small_steps), ("--paper-steps", args.paper_steps),
                    ("--pile-n", args.pile_n), ("--pile-steps", args.pile_steps),
                    ("--budget", args.budget)):
        if v <= 0:
            p.error(f"{name} {v}: must be positive")
    if bad:
        p.error(f"--parts: unknown {', '.join(bad)}; choose from {', '.join(PARTS)}")
    for item in args.time_box:
        name, _, value = item.partition("=")
        try:
            seconds = float(value)
        except ValueError:
            seconds = -1.0
        if name not in CAPS or not seconds > 0:
            p.error(f"--time-box {item!r}: expected PART=SECONDS with PART one of "
                    f"{', '.join(CAPS)} and SECONDS > 0")
        CAPS[name] = seconds
    return args


class Runner:
    """Runs parts in worker processes within the budget; keeps every outcome."""

    def __init__(self, budget: float, log=print):
        self.deadline = time.monotonic() + budget
        self.log = log

    def left(self) -> float:
        return self.deadline - time.monotonic()

    def run(self, name: str, part: str, kwargs: dict, always: bool = False) -> dict:
        """``always``: run even with the budget spent (the arch probe, a few seconds)."""
        cap = CAPS.get(name, 120)
        box = cap if always else min(cap, self.left())
        if box < MIN_START_S:
            self.log(f"  {name}: skipped ({self.left():.0f} s of the budget left)")
            return {"status": "skipped", "why": f"budget spent ({self.left():.0f} s left, a "
                    f"part needs {MIN_START_S} s)"}
        self.log(f"  {name}: running (time box {box:.0f} s)")
        t0 = time.monotonic()
        out = _spawn(part, kwargs, box)
        out["wall_s"], out["time_box_s"] = time.monotonic() - t0, box
        self.log(f"  {name}: {out['status']} in {out['wall_s']:.1f} s"
                 + (f" ({out['why']})" if out.get("why") else ""))
        return out


def _spawn(part: str, kwargs: dict, timeout: float) -> dict:
    import os
    import subprocess

    cmd = [sys.executable, "-m", "taichi_dem.bench.gpu_parts", part, json.dumps(kwargs)]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env,
                              cwd=str(crosscheck.ROOT))
        stdout, stderr, code = done.stdout, done.stderr, done.returncode
        status = "done" if code == 0 else "failed"
    except subprocess.TimeoutExpired as exc:
        stdout = exc.stdout.decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        stderr = exc.stderr.decode() if isinstance(exc.stderr, bytes) else (exc.stderr or "")
        status, code = "timed out", None
    lines = stdout.splitlines()
    result = [json.loads(ln[len(gpu_parts.PREFIX_RESULT):]) for ln in lines
              if ln.startswith(gpu_parts.PREFIX_RESULT)]
    progress = [json.loads(ln[len(gpu_parts.PREFIX_PROGRESS):]) for ln in lines
                if ln.startswith(gpu_parts.PREFIX_PROGRESS)]
    out = {"status": status if (result or status != "done") else "failed"}
    if result:
        out["result"] = result[-1]
    if progress:
        out["last_progress"] = progress[-1]
    if status == "timed out":
        out["why"] = f"ran past its {timeout:.0f} s time box"
    elif out["status"] == "failed":
        tail = (stdout + stderr).strip().splitlines()[-6:]
        out["why"] = f"exit {code}: " + " | ".join(tail)
    return out


def load_reference() -> dict:
    return json.loads(REFERENCE.read_text()) if REFERENCE.exists() else {}


def ref_key(scene: str, precision: str, steps: int) -> str:
    return f"{scene}/{precision}/{steps}"


def cpu_reference(runner: Runner, stored: dict, scene: str, precision: str, steps: int):
    """(stats, source) of the CPU serial run: stored, else computed now (time-boxed)."""
    key = ref_key(scene, precision, steps)
    if key in stored:
        return stored[key]["stats"], f"stored ({REFERENCE.name})"
    out = runner.run("reference", "scene", {"arch": "cpu", "precision": precision,
                                            "scene": scene, "steps": steps, "reference": True,
                                            "chunk": 10_000})
    if out["status"] != "done":
        return None, f"CPU reference not computed: {out.get('why', out['status'])}"
    return out["result"]["stats"], "computed now on the CPU"


def check(args, log=print) -> dict:
    runner = Runner(args.budget, log)
    stored = load_reference()
    report = {"started_utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime()),
              "arch_requested": args.arch, "quick": args.quick, "budget_s": args.budget,
              "environment": environment(args.arch), "parts": {}}
    log(f"GPU check on --arch {args.arch}: {report['environment'].get('device', '?')}")
    CAPS.setdefault("probe", 120)
    started = runner.run("probe", "probe", {"arch": args.arch}, always=True)
    report["probe"] = started
    chunk = 10_000
    for name in PARTS:
        if name not in args.parts:
            report["parts"][name] = {"status": "skipped", "why": "not in --parts"}
            continue
        if started["status"] != "done":
            report["parts"][name] = {"status": "skipped", "why": f"--arch {args.arch} did not "
                                     f"start: {started.get('why', started['status'])}"}
            continue
        if name.startswith("golden"):
            prec = name.split("-")[1]
            out = runner.run(name, "golden", {"arch": args.arch, "precision": prec})
        elif name.startswith("small"):
            prec = name.split("-")[1]
            ref, source = cpu_reference(runner, stored, "small", prec, args.small_steps)
            settle = SETTLE_KE if args.small_steps >= 60_000 else 0.0  # quick: a falling pile
            out = runner.run(name, "scene", {"arch": args.arch, "precision": prec,
                                             "scene": "small", "steps": args.small_steps,
                                             "reference": False, "chunk": chunk,
                                             "settle_ke": settle,
                                             "max_steps": int(1.5 * args.small_steps)})
            out["reference"], out["reference_source"] = ref, source
        elif name == "paper":
            key = ref_key("paper", args.paper_precision, args.paper_steps)
            out = runner.run(name, "scene", {"arch": args.arch,
                                             "precision": args.paper_precision,
                                             "scene": "paper", "steps": args.paper_steps,
                                             "reference": False, "chunk": chunk})
            out["reference"] = stored.get(key, {}).get("stats")
            out["reference_source"] = "stored" if out["reference"] else "none stored"
        else:
            out = runner.run(name, "pile", {"arch": args.arch,
                                            "precision": args.pile_precision,
                                            "n": args.pile_n, "steps": args.pile_steps,
                                            "warmup": 20, "chunk": 500,
                                            "cache": str(Path(args.out) / "piles")})
        judge(name, out, stored)
        report["parts"][name] = out
    report["total_s"] = args.budget - runner.left()
    return report


def write_reference(which: str = "all", log=print) -> Path:
    """The CPU serial references the check compares with (the default and quick step
    counts); ``which="mixed"``: only the mixed-precision ones; ``"golden"``: only the golden
    start's states (which are rewritten in every case)."""
    runner = Runner(3600.0, log)
    CAPS["reference"] = 1800
    data = load_reference()
    scenes = (("small", "f64", 3_000), ("small", "mixed", 3_000), ("small", "f64", 120_000),
              ("small", "mixed", 120_000), ("paper", "f64", 300_000))
    for scene, prec, steps in scenes:
        if which == "golden" or (which == "mixed" and prec != "mixed"):
            continue
        out = runner.run("reference", "scene", {"arch": "cpu", "precision": prec,
                                                "scene": scene, "steps": steps,
                                                "reference": True, "chunk": 10_000})
        if out["status"] == "done":
            data[ref_key(scene, prec, steps)] = {k: out["result"][k] for k in
                                                 ("stats", "mode", "steps", "loop_s")}
    states = {}
    for prec in ("f64", "mixed"):
        path = Path(crosscheck.GPU_GOLDEN).with_suffix(f".{prec}.tmp.npz")
        out = runner.run("reference", "golden", {"arch": "cpu", "precision": prec,
                                                 "mode": "serial", "save": str(path)})
        if out["status"] == "done":
            with np.load(path) as f:
                states.update({f"{prec}_{k}": f[k] for k in f.files})
            path.unlink()
    if len(states) == 6:
        np.savez_compressed(crosscheck.GPU_GOLDEN, **states)
    data.pop("golden/mixed", None)
    data["_about"] = ("CPU serial-mode references of taichi_dem.bench.gpu_check, written by "
                      "--write-reference (with gpu_check_golden.npz: the golden start's state "
                      "after 1,000 steps, f64 and mixed)")
    REFERENCE.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    return REFERENCE


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    if args.write_reference:
        print(f"wrote {write_reference(args.write_reference)}")
        return 0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    report = check(args)
    (out / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    text = text_report(report)
    (out / "report.txt").write_text(text)
    print(text, end="")
    print(f"wrote {out / 'report.json'} and {out / 'report.txt'}")
    if report["probe"]["status"] != "done":
        return 2  # the arch is not there (never a silent CPU run)
    ok = all(p["status"] == "done" and p.get("pass") is not False
             for p in report["parts"].values() if p.get("why") != "not in --parts")
    return 0 if ok else 3


if __name__ == "__main__":
    sys.exit(main())
