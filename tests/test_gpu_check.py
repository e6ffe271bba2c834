"""The GPU check (taichi_dem/bench/gpu_check.py) on its CPU path with tiny sizes: it writes its
JSON and text reports, judges by the crosscheck tolerances, and records what its budget or
--parts left out. (End to end on --arch vulkan and with the default sizes: docs/PERFORMANCE.md.)
"""

import json
import subprocess
import sys
from pathlib import Path

from taichi_dem.bench import crosscheck, gpu_report

ROOT = Path(__file__).resolve().parents[1]


def _check(tmp_path, *args, arch="cpu"):
    out = tmp_path / "gpu"
    done = subprocess.run([sys.executable, "-m", "taichi_dem.bench.gpu_check", "--arch", arch,
                           "--out", str(out), *args], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)
    report = json.loads((out / "report.json").read_text())
    return done, report, (out / "report.txt").read_text()


def test_the_small_scene_part_passes_on_the_cpu_and_the_rest_is_recorded(tmp_path):
    done, report, text = _check(tmp_path, "--parts", "small-f64", "--quick")
    small = report["parts"]["small-f64"]
    assert small["status"] == "done" and small["pass"] is True, small
    assert small["result"]["mode"] == "parallel" and small["result"]["steps"] == 3000
    assert small["reference_source"].startswith("stored")
    assert report["parts"]["pile"] == {"status": "skipped", "why": "not in --parts"}
    assert "small-f64     PASS" in text and report["environment"]["taichi"].count(".") == 2
    assert done.returncode == 0, done.stdout + done.stderr


def test_a_spent_budget_skips_every_part_and_says_why(tmp_path):
    done, report, text = _check(tmp_path, "--budget", "1")
    assert done.returncode == 3
    for name in ("golden-f64", "small-mixed", "paper", "pile"):
        assert report["parts"][name]["status"] == "skipped"
        assert report["parts"][name]["why"].startswith("budget spent"), report["parts"][name]
    assert "SKIPPED: budget spent" in text


def test_a_gpu_arch_that_is_not_there_is_an_error_not_a_cpu_run(tmp_path):
    done, report, text = _check(tmp_path, "--budget", "1", arch="cuda")
    if report["probe"]["status"] == "done":  # a CUDA machine: it started on the GPU
        assert report["probe"]["result"]["arch"] == "cuda"
        return
    assert done.returncode == 2
    assert report["probe"]["status"] == "failed" and "not available" in report["probe"]["why"]
    assert all(p["status"] == "skipped" and "did not start" in p["why"]
               for p in report["parts"].values())
    assert "--arch cuda did not start" in text


def test_a_statistic_out_of_tolerance_fails_the_small_scene_part():
    ref = {"n_disks": 400, "weight_N": 10.98, "n_contacts": 644, "mean_coordination": 3.22,
           "packing_fraction": 0.8121, "height_m": 0.2832, "balance": 2e-3, "side_share": 0.02}
    good = dict(ref, n_contacts=655, packing_fraction=0.8140)  # +1.7 %, +0.23 %
    bad = dict(ref, packing_fraction=0.8121 * 1.006)  # +0.6 % > 0.5 %
    for stats, verdict in ((good, True), (bad, False)):
        out = {"status": "done", "result": {"stats": stats}, "reference": ref}
        gpu_report.judge("small-f64", out, {})
        assert out["pass"] is verdict, crosscheck.failures(out["checks"])
    # mixed precision: the same 0.5 % (f64 velocities and spins: RELIABILITY.md 5)
    for factor, verdict in ((1.004, True), (0.996, True), (1.006, False), (0.994, False)):
        stats = dict(ref, packing_fraction=0.8121 * factor)
        out = {"status": "done", "result": {"stats": stats}, "reference": ref}
        gpu_report.judge("small-mixed", out, {})
        assert out["pass"] is verdict, (factor, crosscheck.failures(out["checks"]))
