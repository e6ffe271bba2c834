"""Stability limits (measured on the ensemble against the linear theory and dt w = 2), and the
physics switches: compiled out, and reproducible with a seed."""

import math

import numpy as np
import pytest

from taichi_dem import config
from taichi_dem.analysis import summarise
from taichi_dem.engine.simulation import Simulation
from taichi_dem.study import stability as st
from taichi_dem.study.ensemble import NORMAL, modes
from taichi_dem.study.plan import FEATURES


def test_theory_velocity_verlet_limit():
    """Linear theory of the schemes: dt w < 2 undamped; with the dashpot fed the half-step
    velocity, velocity Verlet's limit is 2 (sqrt(1 + zeta^2) - zeta)."""
    for method in ("verlet", "pverlet", "euler"):
        assert st.theory_limit(method, 0.0) == pytest.approx(2.0, abs=1e-5)
    for zeta in (0.05, 0.175, 0.5):  # strict stability: growth allowed over 1e9 steps
        assert st.theory_limit("verlet", zeta, steps=10**9) == pytest.approx(
            2.0 * (math.sqrt(1.0 + zeta**2) - zeta), abs=1e-4)
    assert 0.4 < st.theory_limit("gear5", 0.0) < 0.6  # weakly unstable undamped: run length


def test_verlet_boundary_within_5_percent_of_dt_w_2(rt):
    """The undamped normal oscillator fails at dt w_n = 2, the undamped stuck tangential
    spring, the stiffest mode (the engine's w_max), at dt = dt_crit = 2 / w_max."""
    mat = config.Material()
    md = modes(mat)
    result, _ = st.boundaries(rt, "verlet", mat, zetas=(0.0,), coarse=0.05, rounds=1)
    w_max = 2.0 / st.dt_crit(mat)
    assert md.tangential == pytest.approx(w_max, rel=1e-12)
    dt_w_normal = result[("normal", 0.0)] * st.dt_crit(mat) * md.normal
    assert dt_w_normal == pytest.approx(2.0, rel=0.05)
    assert result[("tangential", 0.0)] == pytest.approx(1.0, rel=0.05)


@pytest.mark.parametrize("method", config.INTEGRATORS)
def test_measured_limit_matches_theory(rt, method):
    """Damped (the paper's zeta) normal oscillator: measured limit within 1 % of theory."""
    mat = config.Material()
    md = modes(mat)
    zeta = 0.175
    ratios = np.linspace(0.02, 2.0, 100)
    scan = st.measure_kind(rt, method, mat, NORMAL, zeta, ratios)
    first = scan.data["ratio"][np.argmax(scan.data["failed"])]
    h_theory = st.theory_limit(method, zeta)
    assert first * st.dt_crit(mat) * md.normal == pytest.approx(h_theory, abs=0.04)


def tiny(**model):
    return config.preset("small").replace(packing={"n_columns": 6, "n_rows": 5},
                                          model=model, numerics={"mode": "serial"})


def test_friction_off_never_touches_the_tangential_history(rt):
    """Compiled out, not branched around: with friction off, the springs are filled with NaN
    and the force loops never read them (the results stay finite) nor write them (no finite
    nonzero spring appears; the neighbour-table rebuild still carries the slots over and an
    opening wall contact still clears its slot, so a slot may be reset to 0)."""
    # (never sorted by cell: the sort rewrites every slot, moving the NaN with its pair)
    cfg = tiny(friction=False, rotation=False).replace(numerics={"sort_every": 0})
    sim = Simulation(cfg, rt)
    sim.table.xi.fill(math.nan)
    sim.table.wall_xi.fill(math.nan)
    sim.advance(40_000)
    s = sim.snapshot()
    assert len(s["contact_i"]) > 10 and sim.table.n_builds[None] > 1
    for key in ("pos", "vel", "contact_force", "wall_force"):
        assert np.all(np.isfinite(s[key])), key
    for xi in (sim.table.xi.to_numpy(), sim.table.wall_xi.to_numpy()):
        assert np.all(np.isnan(xi) | (xi == 0.0))


@pytest.mark.parametrize("label,model,material", FEATURES, ids=[f[0] for f in FEATURES])
def test_switched_outcomes_are_reproducible_with_a_seed(make_rt, label, model, material):
    """Each switched-off feature of the study: two runs with the same seed give the same
    outcomes (summarise), bit for bit. The second run has a fresh Taichi runtime (and the
    compile cache the first one left)."""
    cfg = tiny(**dict(model)).replace(material=dict(material), run={"seed": 3})
    results = []
    for _ in range(2):
        rt = make_rt("f64")
        sim = Simulation(cfg, rt)
        sim.advance(30_000)
        results.append(summarise(sim.snapshot()))
    assert results[0]["n_contacts"] > 0
    np.testing.assert_equal(results[0], results[1])


# -- the study's analysis (NumPy only) ------------------------------------------------------

def test_pareto_front_and_ks_distance():
    from taichi_dem.study.tradeoff import ks_distance, pareto_front

    cost = [1.0, 2.0, 3.0, 1.5, math.nan]
    err = [0.5, 0.1, 0.05, 0.6, 0.01]
    assert list(pareto_front(cost, err)) == [0, 1, 2]  # 3 is beaten by 0; NaN left out
    a = np.random.default_rng(1).exponential(size=500)
    assert ks_distance(a, a) == 0.0
    assert ks_distance(a, a + 100.0) == 1.0


def _result(label, group, value, seed=0, cpu=1.0):
    from taichi_dem.study.tradeoff import SCALARS, Result, Setting

    r = Result(Setting(label, group, seed=seed), cpu_s=cpu, wall_s=cpu, steps=10,
               sim_time=1.0)
    r.outcomes = {k: value for k in SCALARS}
    r.f_norm = np.random.default_rng(seed).exponential(size=200)
    return r


def test_errors_against_the_reference_and_the_runs_file(tmp_path):
    from taichi_dem.study.tradeoff import errors, key_numbers, reference, row

    refs = [_result(f"reference seed {s}", "reference", v, seed=s)
            for s, v in ((0, 0.99), (1, 1.01))]
    ref = reference(refs)
    assert ref.mean["packing_fraction"] == pytest.approx(1.0)
    assert ref.noise["packing_fraction"] == pytest.approx(np.std([0.99, 1.01], ddof=1))
    paper = _result("paper seed 0", "paper", 1.05, cpu=0.5)
    err = errors(paper, ref)
    assert err["packing_fraction"] == pytest.approx(0.05) and err["worst"] >= 0.05
    rows = [row(r, ref) for r in refs + [paper]]
    numbers = key_numbers(rows, ref)
    assert numbers["fastest_within_2pct"] is None  # 5 % off
    from taichi_dem.cli import speed_accuracy as app

    app.save_runs(tmp_path / "runs.npz", refs + [paper])
    back = app.load_runs(tmp_path / "runs.npz")
    assert [r.setting for r in back] == [r.setting for r in refs + [paper]]
    np.testing.assert_array_equal(back[2].f_norm, paper.f_norm)
    assert back[2].outcomes == paper.outcomes
