"""Checkpoints, interrupts and resume: a run stopped by a signal and resumed ends exactly where
the uninterrupted run ends (serial CPU mode: the same arithmetic in the same order), the
tangential history included; a crash while a checkpoint is written leaves the previous one."""

import io as pyio
import json
import os
import signal
import subprocess
import sys

import imageio.v2 as imageio
import numpy as np
import pytest

from taichi_dem import config
from taichi_dem.core.errors import ConfigError
from taichi_dem.engine.checkpoint import restore_checkpoint, save_checkpoint
from taichi_dem.engine.simulation import Simulation
from taichi_dem.files import io
from taichi_dem.runs.deposition import Options, deposit
from taichi_dem.setup.scene import disks_of_checkpoint

from .test_reliability_scenes import ROOT, app_cmd, run_app, write_scene


def _tangential_share(state) -> float:
    """Largest tangential force over largest force, disk-disk contacts of a snapshot."""
    i, j, f = state["contact_i"], state["contact_j"], state["contact_force"]
    n = state["pos"][j] - state["pos"][i]
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    f_t = f - np.sum(f * n, axis=1, keepdims=True) * n
    return float(np.linalg.norm(f_t, axis=1).max() / np.linalg.norm(f, axis=1).max())


def _frames(path) -> int:
    return len(imageio.mimread(path, memtest=False))


def test_sigint_then_resume_equals_the_uninterrupted_run(rt, tmp_path):
    """SIGINT once the checkpoint of step 6000 is announced (the pile has landed: its
    contacts carry tangential springs, so a resume that lost them would differ), a second
    SIGINT once the first is acknowledged; the run stops at the end of a chunk of 3000."""
    scene = write_scene(tmp_path, steps=12_000, frames=4, check_every=3000)
    out = tmp_path / "run"
    proc = subprocess.Popen(app_cmd("--scene", scene, "--out", out, "--checkpoint-every", 6000),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for line in proc.stdout:
            if line.startswith("checkpoint at step 6000"):
                break
        proc.send_signal(signal.SIGINT)
        for line in proc.stdout:  # the first is acknowledged: a second one is no longer merged
            if line.startswith("SIGINT: stopping"):
                break
        proc.send_signal(signal.SIGINT)
        rest, stderr = proc.communicate(timeout=240)
    finally:
        proc.kill()
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "already stopping" in rest
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True and summary["interrupted_by"] == "SIGINT"
    stopped = summary["steps"]
    assert stopped in (6000, 9000)  # the end of the chunk the signal came in
    assert int(io.load_checkpoint(out / "checkpoint.npz")["step"]) == stopped
    assert int(io.load_state(out / "final.npz")["step"]) == stopped
    assert _frames(out / "movie.mp4") == summary["movie_frames"] == stopped // 3000 + 1

    stray = out / "checkpoint.npz.k1ll3d.tmp"  # as a process killed mid-write leaves
    stray.write_bytes(b"partial")
    done = run_app("--resume", out)
    assert done.returncode == 0, done.stderr
    assert not stray.exists()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 12_000 and summary["interrupted"] is False
    assert summary["resumed_from_step"] == stopped
    assert _frames(out / "movie.mp4") == 5  # every 3000 steps from 0, as uninterrupted

    ref = Simulation(config.load_toml(scene), rt)
    ref.run()
    want, got = ref.snapshot(), io.load_state(out / "final.npz")
    for key in ("pos", "vel", "omega", "contact_i", "contact_j", "contact_force",
                "wall_force"):
        np.testing.assert_array_equal(got[key], want[key], err_msg=key)
    assert len(got["contact_i"]) > 30 and _tangential_share(got) > 1e-3  # friction matters

    again = run_app("--resume", out)
    assert again.returncode == 2 and "the run is complete (done at step 12000" in again.stderr


def test_sigterm_before_the_first_step_stops_cleanly(make_rt, tmp_path):
    """A signal that comes before the stepping starts still stops cleanly (Simulation.run
    would otherwise reset the stop flag), with a checkpoint a resume continues."""
    cfg = config.preset("small").replace(packing={"n_columns": 6, "n_rows": 6},
                                         run={"steps": 3000, "frames": 3})
    out = tmp_path / "run"
    lines = []

    def log(msg):
        lines.append(msg)
        if " disks, dt = " in msg:
            os.kill(os.getpid(), signal.SIGTERM)

    summary = deposit(cfg, out, Options(progress=False), log=log)
    assert summary["interrupted"] is True and summary["interrupted_by"] == "SIGTERM"
    assert summary["steps"] == 0 and _frames(out / "movie.mp4") == 1
    assert any(m.startswith("\nSIGTERM: stopping") for m in lines)
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # handlers restored
    with pytest.raises(ConfigError, match="already holds results .* --resume"):
        deposit(cfg, out, Options(progress=False), log=lines.append)
    ck = io.load_checkpoint(out / "checkpoint.npz")
    assert int(ck["step"]) == 0 and io.extra_of(ck)["frames_written"] == 1
    assert not io.extra_of(ck)["finished"]


def _broken_savez(real, fail_after: int = 0):
    """np.savez_compressed that writes half an archive and raises, after ``fail_after``
    good calls."""
    calls = {"n": 0}

    def savez(fh, **arrays):
        calls["n"] += 1
        if calls["n"] <= fail_after:
            return real(fh, **arrays)
        buf = pyio.BytesIO()
        real(buf, **arrays)
        fh.write(buf.getvalue()[: len(buf.getvalue()) // 2])
        raise OSError(28, "No space left on device")

    return savez


def test_crash_during_a_checkpoint_write_keeps_the_previous_one(rt, tmp_path, monkeypatch):
    cfg = config.load_toml(write_scene(tmp_path, steps=3000))
    sim = Simulation(cfg, rt)
    sim.advance(1000)
    path = save_checkpoint(tmp_path / "checkpoint.npz", sim)
    before = path.read_bytes()
    sim.advance(1000)
    monkeypatch.setattr(np, "savez_compressed", _broken_savez(np.savez_compressed))
    with pytest.raises(OSError, match="No space left"):
        save_checkpoint(path, sim)
    monkeypatch.undo()
    assert path.read_bytes() == before and int(io.load_checkpoint(path)["step"]) == 1000
    assert io.stale_temporaries(tmp_path) == []  # the half-written temporary was removed


def test_crash_of_a_checkpoint_mid_run_names_the_last_good_one(make_rt, tmp_path, monkeypatch):
    cfg = config.preset("small").replace(packing={"n_columns": 6, "n_rows": 6},
                                         run={"steps": 3000, "frames": 0})
    out = tmp_path / "run"
    lines = []
    monkeypatch.setattr(np, "savez_compressed", _broken_savez(np.savez_compressed, 1))
    with pytest.raises(OSError, match="No space left") as err:
        deposit(cfg, out, Options(progress=False, checkpoint_every=1000), log=lines.append)
    monkeypatch.undo()
    assert err.value.filename == str(out / "checkpoint.npz")
    assert err.value.strerror == (f"No space left on device (could not write "
                                  f"{out / 'checkpoint.npz'}); the last good checkpoint is "
                                  f"{out / 'checkpoint.npz'} (step 0)")
    assert int(io.load_checkpoint(out / "checkpoint.npz")["step"]) == 0


def test_process_killed_mid_write_leaves_the_previous_checkpoint(tmp_path):
    from .test_reliability_files import _fake_checkpoint

    path = _fake_checkpoint(tmp_path / "checkpoint.npz")
    before = path.read_bytes()
    code = f"""
import io as pyio, os, signal, sys
sys.path.insert(0, {str(ROOT)!r})
import numpy as np
from taichi_dem.files import io
real = np.savez_compressed
def dying(fh, **arrays):
    buf = pyio.BytesIO(); real(buf, **arrays)
    fh.write(buf.getvalue()[:len(buf.getvalue()) // 2]); fh.flush(); os.fsync(fh.fileno())
    os.kill(os.getpid(), signal.SIGKILL)
np.savez_compressed = dying
io.atomic_savez({str(path)!r}, {{"pos": np.ones((1000, 2))}})
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=60)
    assert done.returncode == -signal.SIGKILL
    assert path.read_bytes() == before and int(io.load_checkpoint(path)["step"]) == 5
    stale = io.stale_temporaries(tmp_path)
    assert len(stale) == 1 and stale[0].name.startswith("checkpoint.npz.")


def test_checkpoint_holds_every_field_and_the_history_matters(rt, tmp_path):
    """The checkpoint carries every Taichi field of the run; restoring it continues
    bit-identically (however the steps are split into kernel calls and chunks), and dropping
    the tangential springs from it does not (negative control: the restart tests would catch
    a checkpoint without contact history). A scene of another layout refuses it. (A fresh
    process restoring it: the SIGINT test above.)"""
    cfg = config.load_toml(write_scene(tmp_path, steps=8000))
    sim = Simulation(cfg, rt)
    sim.advance(6000)
    ck = io.load_checkpoint(save_checkpoint(tmp_path / "ck.npz", sim))
    assert {k[len(io.FIELD_PREFIX):] for k in ck if k.startswith(io.FIELD_PREFIX)} \
        == set(sim.fields())
    assert int(ck["step"]) == 6000 and int(ck["seed"]) == cfg.run.seed
    assert io.config_of(ck) == cfg and str(ck["taichi_dem_version"])
    springs = [k for k in ck if k.startswith(io.FIELD_PREFIX) and k.endswith("xi")]
    assert springs and any(np.abs(ck[k]).max() > 0 for k in springs)
    sim.advance(2000)
    straight = sim.snapshot()
    restore_checkpoint(sim, ck)
    assert sim.step == 6000
    sim.advance(777)  # other kernel calls than the straight run's 8 x 250: the same steps
    sim.run(1223)
    resumed = sim.snapshot()
    for key in ("pos", "vel", "omega", "contact_force", "wall_force"):
        np.testing.assert_array_equal(resumed[key], straight[key], err_msg=key)
    restore_checkpoint(sim, dict(ck, **{k: np.zeros_like(ck[k]) for k in springs}))
    sim.advance(2000)
    assert not np.array_equal(sim.snapshot()["pos"], straight["pos"])

    other = Simulation(cfg.replace(numerics={"contact_slots": 5}), rt,
                       disks_of_checkpoint(ck))
    with pytest.raises(ConfigError, match="checkpoint field table.* this scene needs"):
        restore_checkpoint(other, ck)
    renamed = {("field.table.renamed" if k == springs[0] else k): v for k, v in ck.items()}
    with pytest.raises(ConfigError, match="fields differ from this engine's .*renamed"):
        restore_checkpoint(sim, renamed)
