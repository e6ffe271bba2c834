"""The taichi-dem command: its parser, help, version, exit codes and run.log (in-process, no
Taichi), and one non-editable install run from outside the repository (the one simulation
here: 2000 steps of the small scene, which also checks run.log end to end)."""

import logging
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import taichi_dem
from taichi_dem.cli import EXIT_CODES, EXIT_INPUT, EXIT_OK, EXIT_RUN, EXIT_UNAVAILABLE, main, runlog
from taichi_dem.cli import bench as bench_cli

ROOT = Path(__file__).resolve().parents[1]
PRESENT = [name for name in main.SUBCOMMANDS if main._load(name) is not None]
# Options each subcommand's --help must list: its own and the shared ones it takes.
OPTIONS = {
    "deposit": ["--scene", "--arch", "--precision", "--threads", "--steps", "--resume",
                "--out", "--overwrite", "--quiet", "--verbose", "--version"],
    "interactive": ["--scene", "--arch", "--offscreen", "--frames", "--screenshot", "--quiet"],
    "compare": ["--state", "--out", "--scene", "--arch", "--seed", "--fringes"],
    "speed-accuracy": ["--quick", "--smoke", "--out", "--jobs", "--replot", "--verbose"],
    "bench": ["--quick", "--full", "--threads", "--precision", "--ranks", "--repeats", "--out"],
    "beverloo": ["--scene", "--widths", "--clog-seconds", "--out", "--precision", "--threads"],
}


def _cli(capsys, *argv) -> tuple[int, str, str]:
    """Exit code, stdout and stderr of ``taichi-dem argv`` run in this process."""
    try:
        code = main.main([str(a) for a in argv])
    except SystemExit as exc:  # argparse: --help, --version, usage errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def test_top_level_help_lists_subcommands_and_exit_codes(capsys):
    code, out, _ = _cli(capsys, "--help")
    assert code == 0
    for name in main.SUBCOMMANDS:
        assert re.search(rf"^\s+{re.escape(name)}\b", out, re.M), name
    assert "exit codes" in out
    for value, _text in EXIT_CODES:
        assert re.search(rf"^\s+{value}\s+\S", out, re.M), value


def test_every_subcommand_of_the_table_is_in_this_build():
    """The help test below skips a subcommand whose module does not import (a branch built
    without it); in this build every entry of SUBCOMMANDS must import, with the three names
    a subcommand module exposes (docs/ARCHITECTURE.md, "The command"), so an import that
    breaks fails here instead of skipping there."""
    import importlib

    broken = {name: main._missing(name) for name in main.SUBCOMMANDS if main._missing(name)}
    assert not broken, broken
    assert PRESENT == list(main.SUBCOMMANDS)
    for name, path in main.SUBCOMMANDS.items():
        module = importlib.import_module(path)
        assert isinstance(module.HELP, str) and "\n" not in module.HELP.strip(), name
        assert callable(module.configure) and callable(module.main), name


@pytest.mark.parametrize("name", main.SUBCOMMANDS)
def test_subcommand_help_lists_its_options(capsys, name):
    if name not in PRESENT:
        pytest.skip(f"{main.SUBCOMMANDS[name]} is not in this build")
    code, out, _ = _cli(capsys, name, "--help")
    assert code == 0 and out.startswith(f"usage: taichi-dem {name}")
    for option in OPTIONS.get(name, ["--help", "--version"]):
        assert option in out, option
    # the one-line summary of `taichi-dem --help` is the module's own HELP
    assert main.SUMMARY[name] == main._load(name).HELP


def test_help_of_one_subcommand_does_not_import_taichi():
    code = ("import sys; from taichi_dem.cli import main\n"
            "try:\n    main.main(['deposit', '--help'])\nexcept SystemExit:\n    pass\n"
            "print('TAICHI' if 'taichi' in sys.modules else 'NO_TAICHI')")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert done.stdout.strip().endswith("NO_TAICHI"), done.stdout + done.stderr


def test_quiet_is_quiet_taichi_included(tmp_path):
    """-q: nothing on stdout, nothing on stderr for a run that went well: neither Taichi's
    banner on import ("[Taichi] version ...") nor its "[Taichi] Starting on arch=x64" line
    at ti.init, in this process or in the ones it starts (an environment variable)."""
    from .test_reliability_scenes import write_scene

    scene = write_scene(tmp_path, steps=200, frames=0)
    done = subprocess.run([sys.executable, "-m", "taichi_dem.cli", "deposit", "--scene", scene,
                           "--out", tmp_path / "o", "-q"], capture_output=True, text=True,
                          timeout=300, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert done.returncode == 0, done.stderr
    assert done.stdout == "" and done.stderr == "", done.stdout + done.stderr
    loud = subprocess.run([sys.executable, "-m", "taichi_dem.cli", "deposit", "--scene", scene,
                           "--out", tmp_path / "o", "--overwrite", "--no-progress"],
                          capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert loud.returncode == 0 and "[Taichi] version" in loud.stdout  # only -q hides it
    assert "done at step 200" in loud.stdout


def test_version_everywhere(capsys):
    want = f"taichi_dem {taichi_dem.__version__}"
    assert _cli(capsys, "--version")[:2] == (0, want + "\n")
    assert _cli(capsys, "deposit", "--version")[:2] == (0, want + "\n")
    for app in ("deposit", "bench"):  # the old apps' wrappers, as a user runs them
        done = subprocess.run([sys.executable, str(ROOT / "apps" / f"{app}.py"), "--version"],
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 0 and done.stdout.strip() == want, done.stderr


def test_bad_input_exits_2_with_one_message(capsys, tmp_path):
    code, _, err = _cli(capsys, "deposit", "--steps", "-5", "--out", tmp_path / "o", "-q")
    assert code == EXIT_INPUT and err == "error: run.steps = -5: must be > 0\n"
    assert not (tmp_path / "o").exists()  # refused before anything was written
    code, _, err = _cli(capsys, "deposit", "--no-such-option")
    assert code == 2 and "unrecognized arguments: --no-such-option" in err
    code, _, err = _cli(capsys, "deposit", "--precision", "f16")
    assert code == 2 and "invalid choice: 'f16'" in err
    code, _, err = _cli(capsys)
    assert code == 2 and "name a subcommand" in err
    code, _, err = _cli(capsys, "deposit", "-q", "-v")
    assert code == 2 and "not allowed with argument" in err


def test_deposit_thermo_every_sets_the_output_table(capsys, monkeypatch, tmp_path):
    """--thermo-every N sets output.thermo_every, as --dump-every sets output.dump_every;
    a resumed run keeps its checkpoint's, so the option is refused there."""
    from taichi_dem.runs import deposition

    seen = {}

    def fake_deposit(cfg, out, opts, resume=False, log=None):
        seen["output"] = cfg.output
        return {}

    monkeypatch.setattr(deposition, "deposit", fake_deposit)
    code, _, err = _cli(capsys, "deposit", "--dump-every", "20000", "--thermo-every", "500",
                        "--out", tmp_path / "o", "-q")
    assert code == EXIT_OK, err
    assert seen["output"].dump_every == 20_000 and seen["output"].thermo_every == 500
    code, _, err = _cli(capsys, "deposit", "--thermo-every", "-1", "--out", tmp_path / "o")
    assert code == EXIT_INPUT and "output.thermo_every = -1: must be >= 0 steps" in err
    code, _, err = _cli(capsys, "deposit", "--resume", tmp_path, "--thermo-every", "10")
    assert code == EXIT_INPUT and "drop --thermo-every" in err


def test_export_honours_quiet(capsys, tmp_path):
    """export's messages go through the run's log like every subcommand's: -q hides them,
    errors still come, one line, with their exit code."""
    code, out, err = _cli(capsys, "export", "small", tmp_path / "e", "--steps", "1000", "-q")
    assert code == EXIT_OK and (tmp_path / "e" / "in.deposit").is_file()
    assert out == "" and err == "", out + err
    code, out, err = _cli(capsys, "export", "small", tmp_path / "e", "--steps", "1000")
    assert code == EXIT_INPUT and out == "" and err.count("\n") == 1
    assert err.startswith("error: ") and "--overwrite" in err
    code, out, _ = _cli(capsys, "export", "small", tmp_path / "e", "--steps", "1000",
                        "--overwrite")
    assert code == EXIT_OK and out.startswith("wrote ")


@pytest.mark.parametrize("argv, option", [
    (["import", "{missing}", "--out", "{out}"], "DIR"),
    (["stress", "--state", "{missing}", "--out", "{out}"], "--state"),
    (["janssen", "--from", "{missing}", "--out", "{out}"], "--from"),
    (["compare", "--state", "{missing}", "--out", "{out}"], "--state"),
    (["deposit", "--resume", "{missing}"], "--resume"),
    (["interactive", "--offscreen", "--script", "{missing}"], "--script"),
])
def test_a_missing_input_is_bad_input_in_every_subcommand(capsys, tmp_path, argv, option):
    """A file or folder the user names that is not there: exit 2 (bad input), one line that
    names the option and the path, whichever subcommand (import once said 4)."""
    missing = tmp_path / "not_here"
    argv = [a.format(missing=missing, out=tmp_path / "out") for a in argv]
    code, _, err = _cli(capsys, *argv, "-q")
    assert code == EXIT_INPUT, err
    assert err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err
    assert f"{option} {str(missing)!r}" in err and "no such" in err, err


CUDA_HERE = shutil.which("nvidia-smi") is not None or Path("/dev/nvidia0").exists()


@pytest.mark.skipif(CUDA_HERE, reason="this machine has CUDA: --arch cuda would run")
def test_a_refused_arch_makes_no_output_folder(tmp_path):
    """--arch cuda where there is no CUDA: one line, exit 2, and no --out folder with a
    run.log in it (README: a run refused before it made its folder writes none)."""
    out = tmp_path / "o"
    done = subprocess.run([sys.executable, "-m", "taichi_dem.cli", "deposit", "--arch", "cuda",
                           "--out", out, "-q"], capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert done.returncode == EXIT_INPUT and done.stdout == ""
    assert done.stderr.startswith("error: --arch 'cuda' is not available on this machine")
    assert done.stderr.count("\n") == 1, done.stderr  # not Taichi's warnings before it
    assert not out.exists()


def _refuse_arch(arch, precision="f64", threads=None, **kwargs):
    from taichi_dem.core.errors import ConfigError

    raise ConfigError(f"--arch {arch!r} is not available on this machine (test)")


@pytest.mark.parametrize("argv", [
    ["deposit", "--arch", "cuda"],
    ["compare", "--arch", "cuda"],  # its DEM run, made without --state
    ["beverloo", "--arch", "cuda", "--scene", str(ROOT / "examples" / "silo.toml")],
    ["repose", "--arch", "cuda", "--scene", str(ROOT / "examples" / "repose.toml")],
    ["compare", "--state", "{missing}"],
])
def test_no_output_folder_before_the_input_is_accepted(capsys, monkeypatch, tmp_path, argv):
    """Whatever refuses the run (the arch, when Taichi starts; an input file), --out is not
    made, so no run.log is left behind."""
    from taichi_dem.engine.backend import runtime
    from taichi_dem.runs import deposition

    monkeypatch.setattr(runtime, "init", _refuse_arch)
    monkeypatch.setattr(deposition, "init_runtime", _refuse_arch)
    out = tmp_path / "o"
    argv = [a.format(missing=tmp_path / "absent.npz") for a in argv]
    code, _, err = _cli(capsys, *argv, "--out", out, "-q")
    assert code == EXIT_INPUT and err.startswith("error: ") and err.count("\n") == 1, err
    assert not out.exists()


def test_examples_copies_the_scenes_and_the_render_script(capsys, tmp_path):
    """`taichi-dem examples DIR`: every scene of the clone's examples/ and
    apps/render_trajectory_ovito.py, byte for byte, from the package's own copy (the clone's
    files are links to it, so there is one copy to edit)."""
    want = {p.name: p for p in (ROOT / "examples").glob("*.toml")}
    want["render_trajectory_ovito.py"] = ROOT / "apps" / "render_trajectory_ovito.py"
    assert len(want) >= 8
    data = ROOT / "taichi_dem" / "examples_data"
    for name, path in want.items():
        assert path.resolve() == (data / name).resolve(), f"{path} is not the package's copy"
    out = tmp_path / "ex"
    code, stdout, err = _cli(capsys, "examples", out, "-q")
    assert code == EXIT_OK and stdout == "" and err == "", err
    assert sorted(p.name for p in out.iterdir()) == sorted(want)
    for name, path in want.items():
        assert (out / name).read_bytes() == path.read_bytes(), name
    code, _, err = _cli(capsys, "examples", out)
    assert code == EXIT_INPUT and "--overwrite" in err and err.count("\n") == 1
    code, stdout, _ = _cli(capsys, "examples", out, "--overwrite")
    assert code == EXIT_OK and "silo.toml" in stdout


def test_a_missing_subcommand_module_is_reported_not_a_crash(capsys, monkeypatch, tmp_path):
    monkeypatch.setitem(main.SUBCOMMANDS, "ghost", "taichi_dem.cli.no_such_module")
    code, _, err = _cli(capsys, "ghost", "--out", "x")
    assert code == EXIT_UNAVAILABLE
    assert err == ("error: subcommand ghost is not available in this build (its module "
                   "taichi_dem.cli.no_such_module is not installed)\n")
    assert _cli(capsys, "--help")[0] == 0  # the others are unaffected
    # a module that is there but needs a package that is not
    (tmp_path / "ghost_subcommand.py").write_text("import no_such_package_xyz\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(main.SUBCOMMANDS, "ghost", "ghost_subcommand")
    code, _, err = _cli(capsys, "ghost")
    assert code == EXIT_UNAVAILABLE and err == (
        "error: subcommand ghost is not available in this build (its module ghost_subcommand "
        "needs 'no_such_package_xyz', which is not installed)\n")


FAKE = """
import errno
from taichi_dem.core.errors import ConfigError, SimulationError
HELP = "raises what it is told to"
def configure(parser):
    parser.add_argument("--raise", dest="what")
    parser.add_argument("--out")
def main(args):
    if args.what == "config":
        raise ConfigError("bad value")
    if args.what == "guard":
        raise SimulationError("NaN at step 7")
    if args.what == "file":
        raise OSError(errno.EACCES, "Permission denied", "/some/file")
    if args.what == "ctrl-c":
        raise KeyboardInterrupt
    if args.what == "bug":
        return 1 // 0
    return 0
"""


@pytest.mark.parametrize("what, code, message", [
    ("none", 0, ""),
    ("config", 2, "error: bad value\n"),
    ("guard", 3, "error: NaN at step 7\n"),
    ("file", 4, "error: /some/file: Permission denied\n"),
    ("ctrl-c", 130, "error: interrupted before the run could stop cleanly"),
    ("bug", 1, "error: internal error, please report it with the traceback"),
])
def test_exceptions_become_exit_codes(capsys, monkeypatch, tmp_path, what, code, message):
    (tmp_path / "fake_subcommand.py").write_text(FAKE)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(main.SUBCOMMANDS, "fake", "fake_subcommand")
    out = tmp_path / "out"
    out.mkdir()
    got, stdout, err = _cli(capsys, "fake", "--raise", what, "--out", out)
    assert got == code and err.startswith(message) and stdout == ""
    assert (err == "") == (code == 0) and "Traceback" not in err  # one line, no traceback
    log = (out / "run.log").read_text()
    assert f"exit code {code}" in log
    assert ("Traceback" in log and "ZeroDivisionError" in log) == (what == "bug")


def test_bench_exits_3_when_a_run_failed(capsys, monkeypatch, tmp_path):
    """The real bench loop on the paper scene, with the worker process replaced by one that
    fails: the failure is logged, the tables are still written, the exit code is 3."""
    def failing_worker(job, timeout=None):
        raise RuntimeError("taichi_dem worker failed (exit 1) for " + job.label())

    monkeypatch.setattr(bench_cli, "run_in_subprocess", failing_worker)
    monkeypatch.setattr(bench_cli, "wait_for_quiet", lambda *a, **k: 0.0)
    out = tmp_path / "bench"
    code, _, err = _cli(capsys, "bench", "--skip-piles", "--no-profile", "--no-lammps",
                        "--steps", "10", "--repeats", "1", "--threads", "1",
                        "--precision", "f64", "--out", out)
    assert code == EXIT_RUN
    assert "error: FAILED paper taichi_dem serial 1t f64 repeat 0" in err
    assert "1 run(s) FAILED" in err
    assert (out / "summary.json").exists() and (out / "report.md").exists()
    log = (out / "run.log").read_text()
    assert "command: taichi-dem bench --skip-piles" in log and "FAILED paper" in log
    assert "exit code 3" in log
    assert bench_cli.exit_code([]) == EXIT_OK and bench_cli.exit_code(["x: y"]) == EXIT_RUN


def test_run_log_waits_for_its_folder_and_keeps_info(capsys, tmp_path):
    """Records before the folder exists are held, then written; DEBUG stays out of the file;
    -q keeps INFO off the console but not out of the file; no folder, no file."""
    folder = tmp_path / "run"
    session = runlog.start(verbosity=-1)
    try:
        session.header(["deposit", "--out", str(folder)])
        session.use_folder(folder)
        log = runlog.log_function()
        log("before the folder")
        runlog.logger().debug("a debug line")
        folder.mkdir()
        log("warning: a warning")
        log("\nafter the folder")
    finally:
        runlog.stop()
    out, err = capsys.readouterr()
    assert out == "" and err == "warning: a warning\n"
    text = (folder / "run.log").read_text()
    assert f"command: taichi-dem deposit --out {folder}" in text
    assert f"taichi_dem {taichi_dem.__version__} (" in text and "numpy " in text
    assert "taichi " in text and "python " in text and "git revision: " in text
    lines = [ln.split(maxsplit=3)[2:] for ln in text.splitlines()]
    assert ["INFO", "before the folder"] in lines and ["INFO", "after the folder"] in lines
    assert ["WARNING", "a warning"] in lines and "a debug line" not in text
    assert not _ours()  # stop() removed them
    session = runlog.start()
    session.use_folder(tmp_path / "never_made")
    runlog.log_function()("nowhere to go")
    runlog.stop()
    assert not (tmp_path / "never_made").exists()
    assert not _ours()


def _ours() -> list:
    """This module's handlers on the logger (pytest adds its own capture handlers)."""
    return [h for h in logging.getLogger(runlog.LOGGER).handlers
            if isinstance(h, (runlog.DeferredFile, runlog._Console))]


def test_git_revision(tmp_path):
    assert runlog.git_revision(tmp_path) == "not a git checkout"
    rev = runlog.git_revision(ROOT)
    if (ROOT / ".git").exists():
        assert re.fullmatch(r"[0-9a-f]{40}( \(with uncommitted changes\))?", rev), rev
    else:
        assert rev == "not a git checkout"


def _install(tmp_path) -> Path:
    """``pip install --no-deps --target`` of a copy of the package (the source tree stays
    untouched by build/ and egg-info); returns the target."""
    src, target = tmp_path / "src", tmp_path / "site"
    shutil.copytree(ROOT / "taichi_dem", src / "taichi_dem",
                    ignore=shutil.ignore_patterns("__pycache__"))
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    try:
        import setuptools  # noqa: F401
        import wheel  # noqa: F401

        isolation = ["--no-build-isolation"]  # offline and faster: this venv's setuptools
    except ImportError:
        isolation = []  # pip fetches setuptools and wheel for the build
    done = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps",
                           *isolation, "--target", str(target), str(src)],
                          capture_output=True, text=True, timeout=300)
    if done.returncode != 0 and not isolation and "satisfies the requirement" in done.stderr:
        pytest.skip("pip could not fetch setuptools for an isolated build (offline?); "
                    "install setuptools and wheel in this environment: " + done.stderr[-300:])
    assert done.returncode == 0, done.stdout + done.stderr
    return target


def test_a_non_editable_install_runs_outside_the_repository(tmp_path):
    site = _install(tmp_path)
    exe = site / "bin" / "taichi-dem"
    assert exe.is_file(), "pip did not install the taichi-dem script ([project.scripts])"
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = dict(os.environ, PYTHONPATH=str(site))
    version = subprocess.run([str(exe), "--version"], capture_output=True, text=True,
                             cwd=work, env=env, timeout=60)
    assert version.returncode == 0 and version.stdout.strip() == \
        f"taichi_dem {taichi_dem.__version__}", version.stderr
    module = subprocess.run([sys.executable, "-m", "taichi_dem.cli", "--version"],
                            capture_output=True, text=True, cwd=work, env=env, timeout=60)
    assert module.returncode == 0 and module.stdout == version.stdout, module.stderr
    out = work / "X"
    done = subprocess.run([str(exe), "deposit", "--scene", "small", "--steps", "2000",
                           "--frames", "0", "--out", "X", "-q"], capture_output=True, text=True,
                          cwd=work, env=env, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert (out / "final.npz").is_file() and (out / "summary.json").is_file()
    log = (out / "run.log").read_text()
    assert "command: taichi-dem deposit --scene small --steps 2000 --frames 0 --out X -q" in log
    assert f"taichi_dem {taichi_dem.__version__} ({site / 'taichi_dem'})" in log  # from site
    assert "git revision: not a git checkout" in log
    assert re.search(r"INFO +done at step 2000 after", log) and "exit code 0" in log
    # the examples travel with the package (package data), not only with a clone
    assert (site / "taichi_dem" / "examples_data" / "silo.toml").is_file()
    done = subprocess.run([str(exe), "examples", "ex", "-q"], capture_output=True, text=True,
                          cwd=work, env=env, timeout=120)
    assert done.returncode == 0 and done.stdout == "", done.stdout + done.stderr
    copied = sorted(p.name for p in (work / "ex").iterdir())
    assert "render_trajectory_ovito.py" in copied and "silo.toml" in copied
    assert copied == sorted([p.name for p in (ROOT / "examples").glob("*.toml")]
                            + ["render_trajectory_ovito.py"])
