"""Whole runs: static balance of the settled small pile, restart, and the app's outputs."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from taichi_dem import config
from taichi_dem.engine.checkpoint import restore_checkpoint, save_checkpoint
from taichi_dem.engine.simulation import Simulation
from taichi_dem.files import io
from taichi_dem.setup.scene import disks_of_checkpoint

from .helpers import fresh_runtime

ROOT = Path(__file__).resolve().parents[1]


def test_settled_small_pile_is_in_static_balance(rt):
    """Bottom-wall vertical force plus side-wall vertical friction carries the total weight
    (global damping drags nothing at rest; rolling floor disks do not accelerate)."""
    cfg = config.preset("small")
    sim = Simulation(cfg, rt)
    # The README's settle criterion: trimmed kinetic energy per disk under 1e-14 J (a few
    # floor disks may still roll). Chaos decides when a given pile gets there: 0.6-0.9 s.
    result = sim.run(400_000, settle_ke=1e-14)
    assert result.settled
    s = sim.snapshot()
    weight = s["mass"].sum() * 9.81
    wall_y = s["wall_force"][:, 1]
    bottom, side = wall_y[s["wall_id"] == 2].sum(), wall_y[s["wall_id"] < 2].sum()
    assert (bottom + side) / weight == pytest.approx(1.0, abs=1e-3)
    assert 3.0 < 2 * len(s["contact_i"]) / sim.n < 4.0  # a jammed frictional pile
    assert sim.check().max_overlap < 1e-3  # overlaps stay tiny with k_n = 1e7


def test_restart_is_bit_identical(rt, tmp_path):
    """N steps, checkpoint, restore into a fresh simulation, N more == 2N straight (serial
    CPU: the same arithmetic in the same order), tangential history included."""
    cfg = config.preset("small").replace(packing={"n_columns": 10, "n_rows": 10})
    a = Simulation(cfg, rt)
    a.advance(50_000)  # landing: many sliding and sticking contacts
    path = save_checkpoint(tmp_path / "ck.npz", a)
    a.advance(10_000)
    sa = a.snapshot()
    ck = io.load_checkpoint(path)
    b = Simulation(cfg, fresh_runtime(), disks_of_checkpoint(ck))  # as a later resume is
    restore_checkpoint(b, ck)
    b.advance(10_000)
    sb = b.snapshot()
    assert np.count_nonzero(np.linalg.norm(sa["contact_force"], axis=1)) > 50
    for key in ("pos", "vel", "omega", "contact_force", "wall_force"):
        np.testing.assert_array_equal(sa[key], sb[key], err_msg=key)


def test_deposit_app_writes_every_output(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, str(ROOT / "apps" / "deposit.py"), "--scene", "small", "--steps",
           "6000", "--frames", "4", "--out", str(out), "--quiet"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    for name in ("movie.mp4", "initial.png", "settled.png", "force_chains.png",
                 "force_pdf.png", "bottom_forces.png", "final.npz", "summary.json"):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    for key in ("n_particles", "steps", "dt", "sim_time", "wall_time_s", "particle_steps_per_s",
                "arch", "precision", "kinetic_energy", "max_overlap_ratio", "n_contacts",
                "mean_coordination", "packing_fraction", "force_tail_beta",
                "force_tail_beta_local", "fractal_dimension", "total_weight",
                "bottom_wall_force_y", "side_wall_force_y"):
        assert key in summary, key
    assert summary["n_particles"] == 400 and summary["steps"] == 6000
    state = io.load_state(out / "final.npz")
    assert state["pos"].shape == (400, 2) and state["contact_force"].shape[1] == 2
    assert io.config_of(state).packing.n_columns == 20
    import imageio.v2 as imageio

    assert len(imageio.mimread(out / "movie.mp4", memtest=False)) == 5  # t = 0 and 4 more
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert again.returncode == 2 and "--overwrite" in again.stderr
    assert "Traceback" not in again.stderr


def test_the_kernel_compile_is_announced_and_timed(rt, tmp_path):
    """A cold kernel cache makes the first run compile for tens of seconds: the Simulation
    says so before its first kernel and says when they are ready, through the log it is
    given (none: silent, as every other test's Simulation); deposit passes its own log."""
    import re

    from taichi_dem.runs.deposition import Options, deposit

    from .test_reliability_scenes import write_scene

    cfg = config.load_toml(write_scene(tmp_path, steps=500, frames=0))
    lines = []
    Simulation(cfg, rt, log=lines.append)
    assert lines[0] == "compiling kernels (first run only)..."
    assert re.fullmatch(r"kernels ready in \d+\.\d s", lines[1]), lines
    assert len(lines) == 2
    lines.clear()
    deposit(cfg, tmp_path / "run", Options(progress=False), log=lines.append)
    at = lines.index("compiling kernels (first run only)...")
    assert re.fullmatch(r"kernels ready in \d+\.\d s", lines[at + 1]), lines
