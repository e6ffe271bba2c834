"""The 3D keys and what a 3D scene cannot have yet: each bad value is one ConfigError line with
the key, the value, the reason and the fix, and the command exits 2 with it (docs/MODEL.md 9).
No Taichi here."""

from __future__ import annotations

import pytest

from taichi_dem import config
from taichi_dem.cli import main
from taichi_dem.core.errors import ConfigError
from taichi_dem.core.sizes import neighbour_bound_3d

SPHERES = {"preset": "small", "packing": {"dim": 3, "n_columns": 4, "n_rows": 4},
           "numerics": {"contact_slots": 26}}


def scene(**groups):
    doc = {k: dict(v) if isinstance(v, dict) else v for k, v in SPHERES.items()}
    for group, values in groups.items():
        if isinstance(values, dict):
            doc.setdefault(group, {}).update(values)
        else:
            doc[group] = values
    return config.from_dict(doc)


@pytest.mark.parametrize("groups, needle", [
    ({"packing": {"dim": 4}}, "packing.dim = 4: must be 2 (disks) or 3 (spheres)"),
    ({"packing": {"dim": 2, "n_depth": 3}}, "packing.n_depth = 3: is a key of 3D scenes"),
    ({"packing": {"dim": 2, "periodic_y": True}}, "set packing.dim = 3, or leave periodic_y out"),
    ({"packing": {"n_depth": -1}}, "packing.n_depth = -1: must be >= 0"),
    ({"packing": {"box_depth": -0.1}}, "packing.box_depth = -0.1: must be >= 0 m"),
    ({"packing": {"particle_file": "x.csv"}}, "3D scenes are seeded only"),
    ({"material": {"mass_model": "disc"}}, 'set mass_model = "sphere"'),
    ({"walls": [{"wall": "right", "motion": "servo", "target_force": 1.0}]},
     'walls.motion = \'servo\': in a 3D scene only the lid moves, as a servo'),
    ({"walls": [{"wall": "top", "motion": "velocity", "position": 1.0}]},
     'give wall = "top" with motion = "servo" or "fixed"'),
    ({"packing": {"dim": 2}, "material": {"twisting": "marshall"}},
     'material.twisting = \'marshall\': twisting turns a contact about its normal'),
    ({"material": {"twisting": "sds"}}, "material.twisting = 'sds'"),
    ({"material": {"twisting": "marshall"}, "model": {"rotation": False}},
     'set twisting = "none" or rotation = true'),
    ({"numerics": {"contact_slots": 16}}, "raise numerics.contact_slots to 26"),
])
def test_a_bad_3d_value_is_one_line_with_its_fix(groups, needle):
    with pytest.raises(ConfigError) as err:
        scene(**groups)
    msg = str(err.value)
    assert needle in msg and "\n" not in msg, msg


def test_a_good_3d_scene_and_its_lattice():
    cfg = scene(packing={"n_depth": 3, "periodic_y": True},
                walls=[{"wall": "top", "motion": "fixed", "position": 1.0}])
    p = cfg.packing
    assert p.columns_y == 3 and p.n_seeded == 4 * 3 * 4
    assert config.loads_toml(config.to_toml(cfg)) == cfg  # the 3D keys round-trip
    from taichi_dem.setup.scene import seeded

    d = seeded(cfg)
    assert d.pos.shape == (48, 3) and d.omega.shape == (48, 3) and len(d.box) == 3
    assert d.box[1] == pytest.approx(3 * p.pitch)
    speeds = __import__("numpy").linalg.norm(d.vel, axis=1)
    assert speeds.max() <= p.max_initial_speed


def test_the_3d_slot_bound():
    # equal spheres: 12 can touch; within the default skin (0.2 R) the caps bound gives 22
    assert 12 <= neighbour_bound_3d(1.0, 1.0, 0.0, 0.0) <= 14
    assert neighbour_bound_3d(1.0, 1.0, 0.2, 0.1) == 22


def test_the_command_refuses_a_bad_3d_scene_with_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('preset = "small"\n[packing]\ndim = 3\n[material]\nmass_model = "disc"\n')
    try:
        code = main.main(["deposit", "--scene", str(bad), "--out", str(tmp_path / "o"), "-q"])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2
    assert 'material.mass_model = \'disc\': a 3D scene\'s bodies are spheres' in err
    assert err.count("\n") == 1, err


def test_a_part_without_3d_kernels_is_refused_in_3d_and_sjkr_is_not():
    from taichi_dem.parts import PARTS, Part

    flat = Part(family="cohesion", name="flat", doc="tests/test_config_3d.py", params=(),
                kernels=lambda dim: None, no_stiffness_because="a test part",
                lammps_refusal="a test part")  # dims: (2,), the default
    PARTS.add(flat)
    try:
        with pytest.raises(ConfigError) as err:
            scene(material={"cohesion": {"model": "flat"}})
        assert "this part has kernels for disks only (its dimensions: 2)" in str(err.value)
    finally:
        PARTS.remove(flat)
    cfg = scene(material={"cohesion": {"model": "sjkr", "energy_density": 1e7}})
    assert cfg.material.cohesion["model"] == "sjkr"


def test_what_is_2d_only_refuses_a_3d_scene_where_it_starts():
    """The window and the GGUI renderer; the LAMMPS export writes spheres since
    (tests/test_lammps_3d.py)."""
    from taichi_dem.interactive.controller import Controller

    cfg = scene()
    with pytest.raises(ConfigError, match="the interactive window shows 2D scenes only"):
        Controller(cfg, rt=None)
    from taichi_dem.runs.deposition import Options, preflight

    with pytest.raises(ConfigError, match="--renderer ggui draws 2D scenes"):
        preflight(cfg, Options(renderer="ggui"))


def test_the_sphere_presets():
    """``spheres-small`` is examples/spheres.toml under another name (the README's numbers
    are its); ``spheres`` is the same pile grown to 22 x 22 x 21 = 10,164 spheres."""
    from pathlib import Path

    example = config.load_scene(str(Path(__file__).resolve().parents[1] / "examples"
                                     / "spheres.toml"))
    small = config.load_scene("spheres-small")
    assert small.replace(name="spheres") == example
    big = config.preset("spheres")
    assert big.packing.dim == 3
    assert big.packing.n_columns * big.packing.n_depth * big.packing.n_rows == 10_164
    assert big.replace(packing={"n_columns": 12, "n_depth": 12, "n_rows": 12},
                       run={"steps": small.run.steps}, name=small.name) == small


def test_the_window_refuses_a_3d_scene_before_taichi_starts():
    """One line, exit 2, and no Taichi banner: the check comes before Taichi is imported."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-m", "taichi_dem.cli", "interactive", "--offscreen",
                           "--scene", "spheres-small", "--frames", "1"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert "the interactive window shows 2D scenes only" in done.stderr
    assert "[Taichi]" not in done.stdout + done.stderr
