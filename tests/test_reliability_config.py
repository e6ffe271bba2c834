"""Validation rules of issue 6 that tests/test_config.py does not already cover: each bad value
raises ConfigError naming the key, the value and the accepted range (and the fix where useful),
before any kernel compiles."""

import math

import numpy as np
import pytest

from taichi_dem import config
from taichi_dem.config import SceneConfig, from_dict, loads_toml
from taichi_dem.core.errors import ConfigError
from taichi_dem.runs.deposition import Options, check_options, preflight
from taichi_dem.setup.scene import initial_disks

TINY = {"packing": {"n_columns": 6, "n_rows": 6}, "run": {"steps": 3000}}


def _message(doc) -> str:
    with pytest.raises(ConfigError) as err:
        from_dict(doc)
    return str(err.value)


@pytest.mark.parametrize("doc, words", [
    # non-positive stiffness, density, radius, dt (k_n, k_t, density, d_large, dt = 0: test_config)
    ({"material": {"k_wall": 0.0}}, ["material.k_wall = 0.0", "> 0"]),
    ({"material": {"k_n": float("inf")}}, ["material.k_n = inf", "finite"]),
    ({"material": {"density": -1180.0}}, ["material.density = -1180.0", "> 0"]),
    ({"packing": {"d_small": 0.0, "d_large": 0.018}}, ["packing.d_small = 0.0", "> 0 m"]),
    ({"run": {"dt": -5e-6}}, ["run.dt = -5e-06", "> 0 s"]),
    ({"run": {"dt": float("nan")}}, ["run.dt = nan", "finite"]),
    # friction < 0 (mu: test_config)
    ({"material": {"mu_wall": -0.3}}, ["material.mu_wall = -0.3", "[0.0, 10.0]"]),
    # damping ratio outside [0, 1) (1.0 and -0.2: test_config)
    ({"material": {"zeta_n": 1.5}}, ["material.zeta_n = 1.5", "[0.0, 1.0)", "restitution"]),
    ({"material": {"zeta_t": float("nan")}}, ["material.zeta_t = nan", "finite"]),
    # wrong types of every kind
    ({"material": {"k_n": "1e7"}}, ["material.k_n = '1e7'", "a number, not str"]),
    ({"material": {"mu": [0.3]}}, ["material.mu = [0.3]", "a number, not list"]),
    ({"material": {"mu": True}}, ["material.mu = True", "a number, not bool"]),
    ({"material": {"density": {"value": 1}}}, ["material.density", "a number, not dict"]),
    ({"packing": {"n_columns": 6.0}}, ["packing.n_columns = 6.0", "an integer, not float"]),
    ({"run": {"seed": False}}, ["run.seed = False", "an integer, not bool"]),
    ({"run": {"integrator": 1}}, ["run.integrator = 1", "one of verlet, euler"]),
    ({"numerics": {"mode": "paralel"}}, ["numerics.mode", "did you mean 'parallel'"]),
    ({"material": {"clamp_normal": "yes"}}, ["material.clamp_normal = 'yes'", "true or false"]),
    ({"run": {"allow_unstable_dt": 1}}, ["run.allow_unstable_dt = 1", "true or false"]),
    ({"packing": {"particle_file": 3}}, ["packing.particle_file = 3", "path string"]),
    ({"name": 7}, ["name = 7", "string"]),
    # huge numbers
    ({"material": {"k_n": 10**400}}, ["material.k_n", "finite (too large for a float)"]),
    ({"run": {"steps": 2**70}}, ["run.steps", f"<= {2**63 - 1}"]),
    ({"numerics": {"steps_per_call": 2**40}}, ["numerics.steps_per_call", f"<= {2**31 - 1}"]),
    ({"numerics": {"contact_slots": 10**6}}, ["numerics.contact_slots", "<= 4096"]),
    ({"packing": {"n_columns": 100_000, "n_rows": 100_000}},
     ["packing.n_columns * packing.n_rows = 10000000000", "i32", "contact_slots"]),
    # unknown keys at every level, and keys that are not strings
    ({"numerics": {"check_evry": 10}}, ["[numerics] unknown key 'check_evry'",
                                        "did you mean 'check_every'"]),
    ({"presett": "small"}, ["unknown key 'presett'", "did you mean 'preset'"]),
    ({"preset": "papr"}, ["preset = 'papr'", "did you mean 'paper'"]),
    ({3: {}}, ["key 3", "keys must be strings"]),
    ({"run": {3: 1}}, ["[run] key 3", "keys must be strings"]),
    # not a table of tables
    ({"material": 5}, ["material = 5", "must be a table"]),
    ({"run": ["dt", 1e-6]}, ["run = ['dt', 1e-06]", "must be a table"]),
    # a global damping faster than one step
    ({"material": {"gamma_t": 4e5}}, ["material.gamma_t = 400000.0", "gamma_t * run.dt = 2",
                                      "< 1", "lower gamma_t or run.dt"]),
    ({"material": {"gamma_r": 2e5}}, ["material.gamma_r", "gamma_r * run.dt = 1", "< 1"]),
])
def test_bad_values_name_key_value_and_range(doc, words):
    msg = _message(doc)
    for w in words:
        assert w in msg, (w, msg)


def test_a_scene_that_is_not_a_table_of_tables():
    assert "table of tables, not list" in _message([1, 2])
    for text, words in [("material = 5", "material = 5: must be a table"),
                        ("[run]\ndt = 1979-05-27", "run.dt = datetime.date(1979, 5, 27)"),
                        ("a = " + "[" * 2000 + "]" * 2000, "nested too deeply"),
                        ("[material\nk_n = 1", "not valid TOML"),
                        ("[material]\nk_n = nan", "material.k_n = nan: must be finite")]:
        with pytest.raises(ConfigError, match=words.replace("(", r"\(").replace(")", r"\)")
                           .replace("[", r"\[")):
            loads_toml(text)


def test_restitution_outside_zero_one_names_key_and_range():
    for e in (0.0, -0.2, 1.5, float("nan"), "0.5"):
        with pytest.raises(ConfigError) as err:
            config.damping_ratio_from_restitution(e)
        msg = str(err.value)
        assert msg.startswith(f"restitution = {e!r}")
        assert "(0.0, 1.0]" in msg or "finite" in msg or "not str" in msg
    assert config.damping_ratio_from_restitution(1.0) == 0.0
    with pytest.raises(ConfigError, match=r"zeta = 1.0: must lie in \[0.0, 1.0\)"):
        config.restitution_from_damping_ratio(1.0)


def test_dataclasses_built_directly_are_checked_too():
    with pytest.raises(ConfigError, match="material = 5: must be a Material"):
        SceneConfig(material=5)
    with pytest.raises(ConfigError, match="material.k_t = -1"):
        config.Material(k_t=-1)
    with pytest.raises(ConfigError, match="run = 'x': must be a table"):
        SceneConfig().replace(run="x")


@pytest.mark.parametrize("material, mode", [
    ({"k_wall": 1e9}, "disk-wall normal"),
    ({"k_t": 1e5}, "disk-disk normal"),
    ({}, "disk-disk tangential"),
])
def test_dt_above_the_critical_step_names_the_stiffest_contact(material, mode):
    """Checked by preflight, before Taichi starts: ratio, mode and the way to force it."""
    cfg = config.preset("small").replace(material=material, packing=TINY["packing"],
                                         run={"dt": 1e-3, "steps": 3000})
    with pytest.raises(ConfigError) as err:
        preflight(cfg, Options())
    msg = str(err.value)
    assert msg.startswith("run.dt = 0.001 s: exceeds the critical step")
    assert f"({mode})" in msg and "dt/dt_crit = " in msg and "allow_unstable_dt" in msg
    ratio = float(msg.split("dt/dt_crit = ")[1].split(";")[0])
    assert ratio > 1
    forced = cfg.replace(run={"allow_unstable_dt": True})
    assert preflight(forced, Options()).n == 36


def test_lattice_outside_the_box_or_box_not_finite():
    cfg = config.preset("small").replace(packing={"n_columns": 6, "n_rows": 6,
                                                  "box_width": 0.05})
    with pytest.raises(ConfigError, match=r"initial disk \d+ .* lies outside the box \[0, 0.05\]"):
        initial_disks(cfg)
    cfg = config.preset("small").replace(packing={"n_columns": 6, "n_rows": 6,
                                                  "box_height": 0.05})
    with pytest.raises(ConfigError, match=r"outside the box .* x \[0, 0.05\] m"):
        initial_disks(cfg)
    cfg = config.preset("small").replace(packing={"n_columns": 6, "n_rows": 6,
                                                  "max_initial_speed": 1e200})
    with pytest.raises(ConfigError, match="box is .* x inf m: both sides must be finite"):
        initial_disks(cfg)


def test_masses_and_grids_beyond_the_arithmetic_are_refused():
    tiny = config.preset("small").replace(packing={"n_columns": 6, "n_rows": 6})
    with pytest.raises(ConfigError, match="material.density = 1e-300 .* out of floating-point"):
        initial_disks(tiny.replace(material={"density": 1e-300}))
    with pytest.raises(ConfigError, match="radii 5e-121 to 5e-121 m .* out of floating-point"):
        initial_disks(tiny.replace(packing={"d_large": 1e-120, "d_small": 1e-120,
                                            "max_initial_speed": 0.0}))
    with pytest.raises(ConfigError, match="cells of one largest diameter .*packing.box_width"):
        initial_disks(tiny.replace(packing={"box_width": 1e6}))


@pytest.mark.parametrize("field, value, words", [
    ("arch", "tpu", ["--arch 'tpu'", "choose one of cpu"]),
    ("precision", "f16", ["--precision 'f16'", "f64, mixed, f32"]),
    ("threads", 0, ["--threads 0", "positive integer"]),
    ("threads", True, ["--threads True", "positive integer"]),
    ("renderer", "vtk", ["--renderer 'vtk'", "mpl or ggui"]),
    ("colour_by", "mass", ["--colour-by 'mass'", "size or speed"]),
    ("checkpoint_every", -1, ["--checkpoint-every -1", ">= 0 steps"]),
    ("checkpoint_every_s", 0.0, ["--checkpoint-minutes 0.0", "> 0 minutes"]),
])
def test_options_are_checked_before_taichi_starts(field, value, words):
    with pytest.raises(ConfigError) as err:
        check_options(Options(**{field: value}))
    for w in words:
        assert w in str(err.value)


def test_valid_scenes_still_pass():
    """The checks refuse only what is wrong: presets and a tiny scene are accepted as is."""
    for name in ("paper", "small"):
        cfg = config.preset(name)
        assert loads_toml(config.to_toml(cfg)) == cfg
    d = preflight(config.preset("small").replace(**TINY), Options())
    assert d.n == 36 and np.all(np.isfinite(d.pos)) and math.isfinite(d.box[1])
