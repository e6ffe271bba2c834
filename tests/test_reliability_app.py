"""The deposit app prints the error message alone (no traceback) and exits non-zero: 2 for bad
input, 3 for a run-time guard, 4 for a file it cannot write. These cases fail before Taichi
starts, so they run in-process through ``main``; one runs as a real subprocess."""

import importlib.util

import pytest

from .test_reliability_scenes import APP, run_app, write_scene

spec = importlib.util.spec_from_file_location("deposit_app", APP)
deposit_app = importlib.util.module_from_spec(spec)
spec.loader.exec_module(deposit_app)


def _main(capsys, *argv) -> tuple[int, str]:
    rc = deposit_app.main([str(a) for a in argv] + ["--quiet"])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return rc, err.strip()


def test_a_bad_scene_file_in_a_real_process(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('preset = "small"\n[material]\nzeta_n = 1.2\n')
    done = run_app("--scene", bad, "--out", tmp_path / "out")
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1] == (
        f"error: scene file {str(bad)!r}: material.zeta_n = 1.2: must lie in [0.0, 1.0) (a "
        "damping ratio; restitution e gives zeta = |ln e|/sqrt(pi^2+ln^2 e))")
    assert "Traceback" not in done.stderr and not (tmp_path / "out").exists()


@pytest.mark.parametrize("argv, words", [
    (["--scene", "smal"], ["--scene 'smal'", "did you mean 'small'"]),
    (["--steps", "-5"], ["run.steps = -5", "> 0"]),
    (["--dt", "nan"], ["run.dt = nan", "finite"]),
    (["--dt", "1e-3"], ["run.dt = 0.001 s: exceeds the critical step", "dt/dt_crit = 6"]),
    (["--frames", "-1"], ["run.frames = -1", ">= 0"]),
    (["--arch", "tpu"], ["--arch 'tpu'", "choose one of cpu"]),
    (["--threads", "0"], ["--threads 0", "positive integer"]),
    (["--checkpoint-every", "-3"], ["--checkpoint-every -3", ">= 0"]),
    (["--checkpoint-minutes", "0"], ["--checkpoint-minutes 0.0", "> 0 minutes"]),
])
def test_bad_arguments_print_one_message(capsys, tmp_path, argv, words):
    rc, err = _main(capsys, *argv, "--out", tmp_path / "out")
    assert rc == 2 and err.startswith("error: ") and "\n" not in err
    for w in words:
        assert w in err, err
    assert not (tmp_path / "out").exists()


def test_unknown_key_in_a_scene_file(capsys, tmp_path):
    path = write_scene(tmp_path)
    path.write_text(path.read_text().replace("check_every", "check_evry"))
    rc, err = _main(capsys, "--scene", path, "--out", tmp_path / "out")
    assert rc == 2 and "[numerics] unknown key 'check_evry' (did you mean 'check_every'?)" in err


def test_unwritable_out_is_an_io_error_naming_the_path(capsys, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    rc, err = _main(capsys, "--scene", write_scene(tmp_path), "--out", blocker / "sub")
    assert rc == 4 and err == f"error: {blocker / 'sub'}: Not a directory"
    rc, err = _main(capsys, "--scene", write_scene(tmp_path), "--out", blocker)
    assert rc == 2 and "is a file, not a folder" in err


def test_resume_errors(capsys, tmp_path):
    rc, err = _main(capsys, "--resume", tmp_path / "absent")
    assert rc == 2 and "--resume" in err and "no such folder" in err
    rc, err = _main(capsys, "--resume", tmp_path)
    assert rc == 2 and "holds no checkpoint.npz (nothing to resume" in err
    rc, err = _main(capsys, "--resume", tmp_path, "--dt", "1e-6", "--out", tmp_path)
    assert rc == 2 and "exactly as its checkpoint configured it; drop --dt, --out" in err
    (tmp_path / "checkpoint.npz").write_bytes(b"PK\x03\x04 truncated")
    rc, err = _main(capsys, "--resume", tmp_path)
    assert rc == 2 and "not a readable npz file" in err and "truncated" in err


def test_a_garbage_checkpoint_is_named_damaged_without_numpys_advice(capsys, tmp_path):
    """Random bytes named checkpoint.npz: np.load would say "Cannot load file containing
    pickled data when allow_pickle=False", advice that does not apply; the message says the
    file is not an npz archive, so not a checkpoint: damaged."""
    import numpy as np

    (tmp_path / "checkpoint.npz").write_bytes(np.random.default_rng(0).bytes(4096))
    rc, err = _main(capsys, "--resume", tmp_path)
    assert rc == 2 and err.startswith("error: --resume ") and "\n" not in err
    assert "not an npz file" in err and "not a checkpoint" in err and "damaged" in err, err
    assert "pickle" not in err
