"""Checkpoints checked as data, and a full disk (docs/RELIABILITY.md, sections 2-3).

A checkpoint whose arrays hold NaN, a radius <= 0, a step < 0 or another disk count than its
scene is refused before any step (exit 2), and is never called "the last good checkpoint". A
state that is not finite is never written over a good checkpoint. A write that fails (a full
disk, simulated by a writer that raises ENOSPC half-way) names the file it could not write and
the last good checkpoint, and leaves no empty or cut-off figure or movie behind."""

import errno
import os
import shutil
import signal

import numpy as np
import pytest

from taichi_dem.cli import main as cli
from taichi_dem.core.errors import SimulationError
from taichi_dem.files import io

SCENE = """name = "ck"
preset = "small"
[packing]
n_columns = 6
n_rows = 6
[run]
steps = 2000
frames = 4
"""


def _call(capsys, *argv) -> tuple[int, str]:
    code = cli.main([str(a) for a in argv] + ["--quiet"])
    return code, capsys.readouterr().err.strip()


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A 36-disk run stopped by SIGTERM as it starts: its step-0 checkpoint, resumable (one
    Taichi run for the module)."""
    from taichi_dem.config import load_toml
    from taichi_dem.runs.deposition import Options, deposit

    root = tmp_path_factory.mktemp("ck")
    (root / "scene.toml").write_text(SCENE)

    def log(msg):
        if " disks, dt = " in msg:
            os.kill(os.getpid(), signal.SIGTERM)

    summary = deposit(load_toml(root / "scene.toml"), root / "run", Options(progress=False),
                      log=log)
    assert summary["interrupted"] and summary["steps"] == 0
    return root


def _damaged(run, tmp_path, change) -> tuple:
    """A copy of the run folder whose checkpoint is ``change(arrays)``, resumable (not done)."""
    folder = tmp_path / "damaged"
    shutil.copytree(run / "run", folder)
    arrays = dict(np.load(folder / "checkpoint.npz", allow_pickle=False))
    change(arrays)
    io.atomic_savez(folder / "checkpoint.npz", arrays)
    return folder


def _set(key, value):
    def change(arrays):
        arrays[key] = value(arrays[key]) if callable(value) else value
    return change


def _poison(key, index, value):
    def change(arrays):
        a = arrays[key].copy()
        a.reshape(-1)[index] = value
        arrays[key] = a
    return change


DAMAGE = [
    ("nan velocity", _poison("field.state.vel", 3, np.nan),
     "checkpoint field 'state.vel' holds 1 value(s) that are NaN or infinite"),
    ("inf position", _poison("field.state.pos", 0, np.inf),
     "checkpoint field 'state.pos' holds 1 value(s) that are NaN or infinite"),
    ("negative radius", _poison("field.props.radius", 5, -0.008),
     "checkpoint field 'props.radius' holds a radius <= 0 (smallest -0.008 m)"),
    ("negative step", _set("step", np.int64(-5)), "checkpoint step = -5: a run's step is >= 0"),
    ("nan time", _set("time", np.float64(np.nan)), "checkpoint time = "),
    ("more disks in the scene", _set("config_toml", lambda t: np.asarray(
        str(t).replace("n_rows = 6", "n_rows = 60"))),
     "the checkpoint holds 36 disks, its scene 6 x 60 = 360"),
    ("fewer disks in the scene", _set("config_toml", lambda t: np.asarray(
        str(t).replace("n_rows = 6", "n_rows = 3"))),
     "the checkpoint holds 36 disks, its scene 6 x 3 = 18"),
]


def test_the_undamaged_copy_resumes(run, tmp_path, capsys):
    folder = _damaged(run, tmp_path, lambda arrays: None)
    code, err = _call(capsys, "deposit", "--resume", folder)
    assert code == 0, err
    assert int(io.load_checkpoint(folder / "checkpoint.npz")["step"]) == 2000


@pytest.mark.parametrize("what, change, words", DAMAGE, ids=[d[0] for d in DAMAGE])
def test_a_damaged_checkpoint_is_refused_before_any_step(run, tmp_path, capsys, what, change,
                                                         words):
    folder = _damaged(run, tmp_path, change)
    before = (folder / "checkpoint.npz").read_bytes()
    code, err = _call(capsys, "deposit", "--resume", folder)
    assert code == 2, err
    assert words in err and "the file is damaged" in err, err
    assert "last good checkpoint" not in err
    assert (folder / "checkpoint.npz").read_bytes() == before  # nothing ran, nothing written


def test_a_state_that_is_not_finite_is_never_written_over_a_good_checkpoint(rt, run, tmp_path):
    from taichi_dem.config import load_toml
    from taichi_dem.engine.checkpoint import save_checkpoint
    from taichi_dem.engine.simulation import Simulation

    sim = Simulation(load_toml(run / "scene.toml"), rt)
    path = save_checkpoint(tmp_path / "checkpoint.npz", sim)
    before = path.read_bytes()
    vel = sim.state.vel.to_numpy()
    vel[7, 1] = np.nan
    sim.state.vel.from_numpy(vel)
    with pytest.raises(SimulationError, match=r"the state at step 0 holds NaN or infinite values "
                                              r"in state.vel: not written to"):
        save_checkpoint(path, sim)
    assert path.read_bytes() == before and io.stale_temporaries(tmp_path) == []


def _enospc():
    return OSError(errno.ENOSPC, "No space left on device")


def test_a_full_disk_at_a_figure_names_it_and_leaves_no_cut_off_picture(run, tmp_path,
                                                                        capsys, monkeypatch):
    from matplotlib.figure import Figure

    real = Figure.savefig

    def savefig(fig, fname, *args, **kwargs):
        where = os.readlink(f"/proc/self/fd/{fname.fileno()}") if hasattr(fname, "fileno") \
            else str(fname)
        if "force_chains.png" in where:
            fname.write(b"\x89PNG\r\n\x1a\n half a picture")
            raise _enospc()
        return real(fig, fname, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", savefig)
    out = tmp_path / "out"
    code, err = _call(capsys, "deposit", "--scene", run / "scene.toml", "--out", out,
                      "--steps", "500", "--frames", "0")
    assert code == 4
    assert err.splitlines()[-1] == (
        f"error: {out / 'force_chains.png'}: No space left on device (could not write "
        f"{out / 'force_chains.png'}); the last good checkpoint is {out / 'checkpoint.npz'} "
        "(step 500)")
    assert not (out / "force_chains.png").exists()
    assert (out / "settled.png").stat().st_size > 0  # written before the disk filled
    assert io.stale_temporaries(out) == [] and not list(out.glob("*tmp*"))


def test_a_full_disk_during_the_movie_leaves_no_movie(run, tmp_path, capsys, monkeypatch):
    from taichi_dem.render.movie import MovieWriter

    real = MovieWriter.append

    def append(writer, frame):
        if writer.n_frames == 2:
            raise _enospc()
        return real(writer, frame)

    monkeypatch.setattr(MovieWriter, "append", append)
    out = tmp_path / "out"
    code, err = _call(capsys, "deposit", "--scene", run / "scene.toml", "--out", out)
    assert code == 4
    assert "No space left on device" in err
    assert f"the last good checkpoint is {out / 'checkpoint.npz'} (step 0)" in err
    assert not (out / "movie.mp4").exists() and not list(out.glob("*tmp*"))
    assert int(io.load_checkpoint(out / "checkpoint.npz")["step"]) == 0
