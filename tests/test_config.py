"""Configuration: presets, TOML round trip, and a precise message for every bad value."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from taichi_dem import config
from taichi_dem.config import SceneConfig, Stage, from_dict, loads_toml, preset, to_toml
from taichi_dem.core.errors import ConfigError
from taichi_dem.setup.scene import initial_disks, seeded


def test_paper_preset_is_model_md():
    cfg = preset("paper")
    m, p, r = cfg.material, cfg.packing, cfg.run
    assert (m.k_n, m.k_t, m.k_wall, m.mu, m.mu_wall, m.density) == (1e7, 6.6e6, 1e7, 0.3, 0.3,
                                                                      1180.0)
    assert (m.gamma_t, m.gamma_r, m.zeta_n, m.zeta_t) == (0.2, 2e-5, 0.175, 0.175)
    assert (p.n_columns * p.n_rows, p.d_large, p.d_small, p.large_fraction) == (3600, 0.018,
                                                                                 0.016, 0.25)
    assert (r.dt, r.steps, r.gravity) == (5e-6, 300_000, 9.81)
    d = seeded(cfg)
    assert np.count_nonzero(d.radius == 0.009) == 900
    assert d.box[0] == pytest.approx(60 * 1.1 * 0.018)
    speed = np.linalg.norm(d.vel, axis=1)
    assert speed.max() <= 1.0 and speed.mean() == pytest.approx(0.5, abs=0.02)


def test_toml_round_trip():
    cfg = preset("small").replace(run={"dt": 2e-6, "integrator": "euler"})
    assert loads_toml(to_toml(cfg)) == cfg


def test_toml_preset_key_and_int_for_float():
    cfg = loads_toml('preset = "small"\n[material]\nk_n = 20000000\n')
    assert cfg.material.k_n == 2e7 and cfg.packing.n_columns == 20


@pytest.mark.parametrize("doc, words", [
    ({"material": {"k_n": -1.0}}, ["material.k_n", "-1.0", "> 0"]),
    ({"material": {"k_t": 0}}, ["material.k_t", "> 0"]),
    ({"material": {"density": 0.0}}, ["material.density", "> 0"]),
    ({"material": {"mu": -0.1}}, ["material.mu", "must lie in [0.0, 10.0]"]),
    ({"material": {"zeta_n": 1.0}}, ["material.zeta_n", "[0.0, 1.0)"]),
    ({"material": {"zeta_t": -0.2}}, ["material.zeta_t", "[0.0, 1.0)"]),
    ({"material": {"mass_model": "sphre"}}, ["material.mass_model", "did you mean 'sphere'"]),
    ({"packing": {"d_large": -0.01}}, ["packing.d_large", "> 0 m"]),
    ({"packing": {"d_small": 0.02}}, ["packing.d_small", "d_large"]),
    ({"packing": {"n_rows": 2.5}}, ["packing.n_rows", "integer"]),
    ({"run": {"dt": 0.0}}, ["run.dt", "> 0 s"]),
    ({"run": {"steps": "10"}}, ["run.steps", "integer", "str"]),
    ({"run": {"integrator": "verlett"}}, ["run.integrator", "did you mean 'verlet'"]),
    ({"run": {"dtt": 1e-6}}, ["unknown key 'dtt'", "did you mean 'dt'"]),
    ({"materail": {}}, ["unknown key 'materail'", "did you mean 'material'"]),
    ({"numerics": {"contact_slots": 0}}, ["numerics.contact_slots", "> 0"]),
    ({"run": {"frames": True}}, ["run.frames", "integer", "bool"]),
    ({"material": {"law": "hertz"}}, ["material.law", "did you mean 'hertz_mindlin'"]),
    ({"material": {"law": "hertz_mindlin"}}, ["material.youngs_modulus", "> 0 Pa"]),
    ({"material": {"law": "hertz_mindlin", "youngs_modulus": 1e8, "poisson_ratio": 0.5,
                   "restitution": 0.5}}, ["material.poisson_ratio", "[0.0, 0.5)"]),
    ({"material": {"law": "hertz_mindlin", "youngs_modulus": 1e8}},
     ["material.restitution", "(0.0, 1.0]"]),
    ({"material": {"youngs_modulus": 1e8}}, ["material.youngs_modulus", "hertz_mindlin"]),
    ({"material": {"rolling": "epsd2"}}, ["material.rolling", "did you mean 'epsd'"]),
    ({"material": {"mu_roll": 0.1}}, ["material.mu_roll", 'rolling = "epsd"']),
    ({"material": {"rolling": "epsd", "mu_roll": -0.1}}, ["material.mu_roll", "[0.0, 10.0]"]),
    ({"material": {"rolling": "epsd", "zeta_roll": 1.0}}, ["material.zeta_roll", "[0.0, 1.0)"]),
    ({"material": {"rolling": "epsd"}, "model": {"rotation": False}},
     ["material.rolling", "model.rotation"]),
])
def test_bad_values_name_key_and_range(doc, words):
    with pytest.raises(ConfigError) as err:
        from_dict(doc)
    for w in words:
        assert w in str(err.value)


def test_restitution_conversion_matches_model():
    zeta = config.damping_ratio_from_restitution(0.57)
    assert zeta == pytest.approx(0.1762, abs=1e-4)
    assert config.restitution_from_damping_ratio(zeta) == pytest.approx(0.57)
    with pytest.raises(ConfigError, match=r"\(0(\.0)?, 1(\.0)?\]"):
        config.damping_ratio_from_restitution(1.5)


def test_dt_above_critical_step_is_refused(rt):
    from taichi_dem.engine.simulation import Simulation

    cfg = preset("small").replace(run={"dt": 5e-5})
    with pytest.raises(ConfigError, match=r"run.dt.*dt/dt_crit = 3\.\d+.*allow_unstable_dt"):
        Simulation(cfg, rt)


def test_f32_warns_that_it_cannot_resolve_overlaps(make_rt):
    from taichi_dem.engine.simulation import Simulation
    from taichi_dem.setup.stability import PrecisionWarning

    rt = make_rt("f32")
    with pytest.warns(PrecisionWarning, match="--precision f64 or mixed"):
        Simulation(preset("small"), rt)


def test_particle_file_errors_name_the_line(tmp_path):
    good = "x,y,vx,vy,omega,radius\n0.1,0.1,0,0,0,0.008\n"
    cases = {
        "missing.csv": ("x,y,vx,vy,radius\n0.1,0.1,0,0,0.008\n", "lacks ['omega']"),
        "nan.csv": (good + "0.2,nan,0,0,0,0.008\n", "line 3: y = nan"),
        "neg.csv": (good + "0.3,0.1,0,0,0,-0.008\n", "line 3: radius = -0.008"),
        "text.csv": (good + "0.3,abc,0,0,0,0.008\n", "line 3: column 'y' = 'abc'"),
        "overlap.csv": (good + "0.105,0.1,0,0,0,0.008\n", "initial disks 0 and 1 overlap"),
        "outside.csv": (good + "0.95,0.1,0,0,0,0.008\n", "outside the box"),
    }
    for name, (text, words) in cases.items():
        f = tmp_path / name
        f.write_text(text)
        cfg = SceneConfig().replace(packing={"particle_file": str(f), "box_width": 0.5})
        with pytest.raises(ConfigError, match=words.replace("[", r"\[").replace("(", r"\(")):
            initial_disks(cfg)
    f = tmp_path / "ok.csv"
    f.write_text(good)
    no_width = SceneConfig().replace(packing={"particle_file": str(f)})
    with pytest.raises(ConfigError, match="box_width"):
        initial_disks(no_width)


def test_unknown_arch_lists_choices():
    from taichi_dem.engine.backend import runtime

    with pytest.raises(ConfigError, match="unknown; choose one of cpu"):
        runtime.init("tpu")


def test_missing_gpu_is_a_clear_error():
    import taichi as ti

    from taichi_dem.engine.backend import runtime

    if "cuda" in runtime.available_archs():
        pytest.skip("this machine has CUDA")
    with pytest.raises(ConfigError, match="not available on this machine.*available here: cpu"):
        runtime.init("cuda")
    ti.reset()


@pytest.mark.parametrize("env", [None, str(200 << 20)])
def test_the_kernel_cache_keeps_a_gigabyte_unless_told(monkeypatch, env):
    """Taichi's 100 MB default made each run evict kernels the next one compiled again."""
    import taichi as ti

    from taichi_dem.engine.backend import runtime

    # conftest sets the variable for the suite: take it away, or set another value
    monkeypatch.delenv("TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES", raising=False)
    if env is not None:
        monkeypatch.setenv("TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES", env)
    runtime.init("cpu")
    try:
        size = ti.lang.impl.current_cfg().offline_cache_max_size_of_files
        assert size == (runtime.KERNEL_CACHE_BYTES if env is None else int(env))
    finally:
        ti.reset()


@pytest.mark.parametrize("precision, real, pos", [("f64", "f64", "f64"), ("mixed", "f32", "f64"),
                                                  ("f32", "f32", "f32")])
def test_fields_have_the_precision_asked_for(make_rt, precision, real, pos):
    import warnings

    import taichi as ti

    from taichi_dem.engine.simulation import Simulation

    rt = make_rt(precision)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = Simulation(preset("small").replace(packing={"n_columns": 4, "n_rows": 4}), rt)
    types = {"f64": ti.f64, "f32": ti.f32}
    # positions, velocities and spins (what a step increments) in the wide type
    for f in (sim.state.pos, sim.props.radius, sim.state.vel, sim.state.omega):
        assert f.dtype == types[pos]
    for f in (sim.state.force, sim.state.torque, sim.table.xi, sim.table.f_pair):
        assert f.dtype == types[real]
    sim.advance(100)
    assert np.isfinite(sim.snapshot()["pos"]).all()


# -- [[stages]] -------------------------------------------------------------------------------

FILL = {"name": "fill", "steps": 30_000}
DRAIN = {"name": "discharge", "steps": 20_000, "orifice_diameters": 8}


def test_stages_round_trip_and_budget():
    cfg = from_dict({"preset": "small", "stages": [
        {**FILL, "settle_ke": 1e-12}, {**DRAIN, "stop_fraction_out": 0.3},
        {"name": "close", "steps": 5, "orifice": [0, 0]}]})
    assert [s.name for s in cfg.stages] == ["fill", "discharge", "close"]
    assert cfg.stages[2].orifice == (0.0, 0.0) and cfg.max_steps == 50_005
    assert loads_toml(to_toml(cfg)) == cfg
    assert cfg.replace(run={"dt": 4e-6}).stages == cfg.stages
    assert cfg.stages[1].orifice_in_metres(1.0, 0.02) == pytest.approx((0.42, 0.58))
    assert cfg.stages[0].orifice_in_metres(1.0, 0.02) is None


def test_no_stages_leaves_the_scene_file_as_it_was():
    cfg = preset("paper")
    assert cfg.stages == () and cfg.max_steps == cfg.run.steps
    assert "stages" not in to_toml(cfg)


@pytest.mark.parametrize("stages, words", [
    (3, ["stages = 3", "array of tables"]),
    ([3], ["stages[1] = 3", "must be a table"]),
    ([{"name": "a", "step": 3}], ["unknown key 'step'", "did you mean 'steps'"]),
    ([{"name": "a"}], ["stages[1]", "steps is required"]),
    ([{"steps": 3}], ["stages[1]", "name is required"]),
    ([{"name": "", "steps": 3}], ["stages[].name", "must not be empty"]),
    ([{"name": "a", "steps": 0}], ["stages[a].steps", "> 0"]),
    ([{"name": "a", "steps": 2.5}], ["stages[a].steps", "integer"]),
    ([{"name": "a", "steps": 3, "settle_ke": -1.0}], ["stages[a].settle_ke", ">= 0 J"]),
    ([{"name": "a", "steps": 3, "orifice": [0.1]}], ["stages[a].orifice", "[x0, x1]"]),
    ([{"name": "a", "steps": 3, "orifice": [0.3, 0.2]}], ["stages[a].orifice", "x0 <= x1"]),
    ([{"name": "a", "steps": 3, "orifice": ["x", 1]}], ["stages[a].orifice", "a number"]),
    ([{"name": "a", "steps": 3, "orifice": [0.1, 0.2], "orifice_diameters": 4}],
     ["stages[a].orifice_diameters", "both given"]),
    ([{"name": "a", "steps": 3, "orifice_diameters": -4}], ["orifice_diameters", ">= 0"]),
    ([{"name": "a", "steps": 3, "stop_fraction_out": 1.5}], ["stop_fraction_out", "[0.0, 1.0]"]),
    ([{"name": "a", "steps": 3}, {"name": "a", "steps": 4}], ["names two stages"]),
])
def test_bad_stages_name_key_and_range(stages, words):
    with pytest.raises(ConfigError) as err:
        from_dict({"stages": stages})
    for w in words:
        assert w in str(err.value)


_stage_values = st.one_of(st.integers(-3, 10**6), st.floats(allow_nan=True), st.text(max_size=4),
                          st.booleans(), st.lists(st.floats(-1, 2), max_size=3), st.none())


@settings(max_examples=300, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.dictionaries(st.sampled_from(sorted(config._STAGE_KEYS) + ["stepz"]),
                                _stage_values, max_size=5), max_size=3))
def test_fuzz_stage_tables(tables):
    """Any [[stages]] document: a valid config that round-trips, or ConfigError."""
    try:
        cfg = from_dict({"stages": tables})
    except ConfigError:
        return
    assert all(isinstance(s, Stage) for s in cfg.stages)
    assert loads_toml(to_toml(cfg)) == cfg
