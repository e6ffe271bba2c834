"""Input that must never run (docs/RELIABILITY.md, section 1): a scene name that is a path,
an empty scene file, physically absurd numbers, a lid inside the pile, a scene larger than
the machine's memory. Each is refused before Taichi starts, with one line and exit 2, and
leaves no folder behind. Most cases run in-process through the command's ``main``."""

import numpy as np
import pytest

from taichi_dem import config
from taichi_dem.cli import main as cli
from taichi_dem.config import SceneConfig
from taichi_dem.core.errors import ConfigError
from taichi_dem.core.placement import random_sequential
from taichi_dem.setup import memory

ESCAPES = ["/abs/path", "../../x", "..", ".", "a/b", "a\\b", "", "   ", "nul\0byte"]


@pytest.mark.parametrize("name", ESCAPES)
def test_a_scene_name_that_is_a_path_is_refused(name):
    with pytest.raises(ConfigError, match="^name = .*(is a path, not a name|must not be empty)"):
        SceneConfig(name=name)


@pytest.mark.parametrize("name", ["paper", "my-pile_2", "run.v2", "a..b", "héllo"])
def test_plain_names_are_kept(name):
    assert SceneConfig(name=name).name == name


def _call(capsys, *argv) -> tuple[int, str]:
    code = cli.main([str(a) for a in argv] + ["--quiet"])
    return code, capsys.readouterr().err.strip()


# Every subcommand that takes a scene, with the arguments that put its outputs under --out.
SCENE_COMMANDS = {
    "deposit": lambda scene, out: ["deposit", "--scene", scene],  # out/<name> by default
    "compare": lambda scene, out: ["compare", "--scene", scene, "--out", out],
    "repose": lambda scene, out: ["repose", "--scene", scene, "--out", out],
    "beverloo": lambda scene, out: ["beverloo", "--scene", scene, "--out", out],
    "export": lambda scene, out: ["export", scene, out],
    "interactive": lambda scene, out: ["interactive", "--scene", scene, "--offscreen",
                                       "--frames", "1", "--out", out],
}


@pytest.mark.parametrize("command", sorted(SCENE_COMMANDS))
@pytest.mark.parametrize("name", ["../../escaped", "/tmp/taichi_dem_escaped"])
def test_no_subcommand_writes_outside_its_folder(command, name, tmp_path, monkeypatch, capsys):
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    scene = work / "scene.toml"
    scene.write_text(f'name = {name!r}\npreset = "small"\n[run]\nsteps = 10\n')
    code, err = _call(capsys, *SCENE_COMMANDS[command](scene, work / "out"))
    assert code == 2, err
    assert err.splitlines()[-1].startswith(f"error: scene file {str(scene)!r}: name = ")
    assert "is a path, not a name" in err
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["a", "b", "scene.toml"]
    assert not (tmp_path.parent / "escaped").exists()


def test_an_empty_scene_file_is_refused_not_run_as_the_paper(tmp_path, capsys):
    empty = tmp_path / "empty.toml"
    empty.write_text("# a scene to fill in later\n\n")
    code, err = _call(capsys, "deposit", "--scene", empty, "--out", tmp_path / "out")
    assert code == 2
    assert err == (f"error: scene file {str(empty)!r}: sets nothing (empty, or comments only): to "
                   "run a preset, name it (--scene NAME, NAME one of paper, small, "
                   "frictionless, column, spheres, spheres-small), or begin the file with "
                   "preset = \"paper\" and change what differs")
    assert not (tmp_path / "out").exists()


def test_a_toml_error_names_the_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[run\nsteps = 1\n")
    with pytest.raises(ConfigError, match=f"^scene file {str(bad)!r}: not valid TOML"):
        config.load_toml(bad)


@pytest.mark.parametrize("table, key, value, words", [
    ("material", "mu", 1e300, "must lie in [0.0, 10.0]"),
    ("material", "mu_wall", 11.0, "must lie in [0.0, 10.0]"),
    ("material", "mu", -0.1, "must lie in [0.0, 10.0]"),
    ("material", "density", float("inf"), "must be finite"),
    ("material", "k_n", -1.0, "must be > 0"),
])
def test_absurd_material_values_are_refused(table, key, value, words):
    with pytest.raises(ConfigError) as err:
        config.preset("small").replace(**{table: {key: value}})
    assert f"{table}.{key} = " in str(err.value) and words in str(err.value)


def test_mu_roll_above_ten_is_refused():
    with pytest.raises(ConfigError, match=r"material.mu_roll = 20.0: must lie in \[0.0, 10.0\]"):
        config.preset("small").replace(material={"rolling": "epsd", "mu_roll": 20.0})


def _preflight(cfg, **opts):
    from taichi_dem.runs.deposition import Options, preflight

    return preflight(cfg, Options(progress=False, **opts), log=lambda msg: None)


def test_a_step_too_small_to_finish_in_a_year_is_refused():
    """The small scene falls through its 0.5 m box in 0.32 s: at dt = 1e-15 s that is 3e14
    steps of 400 disks, 3,900 years at 20 ns a disk-step. dt = 1e-9 s is a day: accepted."""
    with pytest.raises(ConfigError, match=r"^run.dt = 1e-15 s: so small that a fall through "
                                          r"the box .* years for 400 disks"):
        _preflight(config.preset("small").replace(run={"dt": 1e-15}))
    assert _preflight(config.preset("small").replace(run={"dt": 1e-9})).n == 400


def test_a_lid_inside_the_pile_is_refused_naming_the_clash():
    cfg = config.preset("small").replace(walls=[{"wall": "top", "position": 0.1}])
    with pytest.raises(ConfigError, match=r'^walls: the lid \(wall = "top", position = 0.1 m\) '
                                          r"cuts the initial disks: disk \d+ reaches 0.\d+ m"):
        _preflight(cfg)
    top = _preflight(config.preset("small"))
    above = float(np.max(top.pos[:, 1] + top.radius)) + 1e-3
    assert _preflight(config.preset("small").replace(
        walls=[{"wall": "top", "position": above}])).n == 400


def test_an_orifice_wider_than_the_floor_is_refused():
    stage = {"name": "drain", "steps": 10, "orifice": (0.1, 5.0)}
    with pytest.raises(ConfigError, match=r"^stages\[drain\].orifice = \[0.1, 5.0\]: the gap "
                                          r"must lie on the floor \[0, 0.396\] m"):
        _preflight(config.preset("small").replace(stages=[stage]))


def test_the_memory_estimate_is_what_the_engine_allocates(rt):
    """FIELD_BYTES against the fields of real Simulations (team mode, the largest) at two
    table widths: within 5 % before MARGIN (the estimate's own uncertainty is the grid)."""
    from taichi_dem.bench import field_bytes
    from taichi_dem.engine.simulation import Simulation

    for skin in (0.1, 0.6):
        cfg = config.preset("small").replace(numerics={"skin": skin, "mode": "team"})
        sim = Simulation(cfg, rt)
        real = sum(field_bytes(sim).values())
        assert sim.table.slots == memory.scene_slots(cfg)
        guess = memory.estimate(sim.n, sim.table.slots, "f64").field_bytes / memory.MARGIN
        assert abs(guess / real - 1.0) < 0.05, (skin, guess, real)


def test_a_scene_larger_than_the_memory_is_refused_with_the_estimate_and_the_limit():
    with pytest.raises(ConfigError) as err:
        memory.check_memory(20_000_000, 7, "f64", available=24e9)
    msg = str(err.value)
    assert msg.startswith("20000000 disks need about 43.8 GB (17.3 GB of fields at 866 bytes a "
                          "disk in f64 with 7 contact slots")
    assert "more than the 24 GB this machine has available" in msg
    memory.check_memory(20_000_000, 7, "f64", available=50e9)  # fits: no error


def test_a_hundred_million_disks_are_refused_at_once_not_placed(tmp_path, capsys):
    scene = tmp_path / "huge.toml"
    scene.write_text("[packing]\nn_columns = 10000\nn_rows = 10000\n[numerics]\n"
                     "contact_slots = 8\n")  # 220 GB, within Taichi's i32 indices
    code, err = _call(capsys, "deposit", "--scene", scene, "--out", tmp_path / "out")
    assert code == 2 and "100000000 disks need about" in err, err
    assert "this machine has available" in err and not (tmp_path / "out").exists()


def test_a_long_random_placement_reports_its_progress(monkeypatch):
    from taichi_dem.core import placement

    monkeypatch.setattr(placement, "PROGRESS_S", -1.0)  # report at every chance
    heard = []
    pos = random_sequential(np.full(3000, 0.01), 1.0, 1.0, np.random.default_rng(1),
                            progress=heard.append)
    assert pos.shape == (3000, 2)
    assert [m.rsplit(" in ", 1)[0] for m in heard] == [
        "placing disks at random: 0 of 3000 (0%)", "placing disks at random: 1024 of 3000 (34%)",
        "placing disks at random: 2048 of 3000 (68%)"]
