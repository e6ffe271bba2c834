"""Cohesion sjkr (taichi_dem/parts/cohesion_sjkr.py, docs/MODEL.md 3.10) against its analytic
results: the resting overlap and the pull-off force of a pair and of a disk on a wall, in
closed form for the linear law; a cohesive heap that stands steeper than a dry one; and its
bad input, its LAMMPS refusal and its mid-run changes."""

import math

import numpy as np
import pytest

from taichi_dem import api, config
from taichi_dem.analysis.repose import repose_angle
from taichi_dem.cli import main as cli
from taichi_dem.core.errors import ConfigError
from taichi_dem.interop import lammps_deck
from taichi_dem.setup.scene import initial_disks

from .helpers import pull_until_open, rest_and_pull_off

K_N = K_WALL = 1.0e7  # the paper's stiffnesses, N/m
R_PAIR, R_WALL = 0.008, 0.009  # m: the paper's two radii
K_C = 2.0e4  # N/m: a pull-off force 13 times a small disk's weight


def sjkr(k_c: float = K_C) -> dict:
    return {"cohesion": {"model": "sjkr", "energy_density": k_c}}


# docs/MODEL.md 3.10: under the linear law a pair of equal disks rests where k_n delta = k_c L,
# L = 2 sqrt(R delta - delta^2 / 4), a disk on a wall where k_w delta = 2 k_c sqrt(2 R delta -
# delta^2); the net pull k_c L - k delta is largest (the pull-off force) at one overlap.
def pair_rest(k_c=K_C, r=R_PAIR, k=K_N):
    return 4.0 * k_c**2 * r / (k**2 + k_c**2)


def wall_rest(k_c=K_C, r=R_WALL, k=K_WALL):
    return 8.0 * k_c**2 * r / (k**2 + 4.0 * k_c**2)


def pair_pull_off(k_c=K_C, r=R_PAIR, k=K_N):
    return 2.0 * r * (math.hypot(k, k_c) - k)


def wall_pull_off(k_c=K_C, r=R_WALL, k=K_WALL):
    return r * (math.hypot(k, 2.0 * k_c) - k)


def test_the_closed_forms_are_the_extremes_of_the_force_law():
    """The closed forms above against a brute-force scan of the chord formula (NumPy)."""
    d = np.linspace(1e-12, 4 * pair_rest(), 2_000_001)
    pull = K_C * 2 * np.sqrt(R_PAIR * d - d**2 / 4) - K_N * d
    assert pull.max() == pytest.approx(pair_pull_off(), rel=1e-9)
    assert d[1:][np.argmin(np.abs(pull[1:]))] == pytest.approx(pair_rest(), rel=1e-5)
    pull = K_C * 2 * np.sqrt(2 * R_WALL * d - d**2) - K_WALL * d
    assert pull.max() == pytest.approx(wall_pull_off(), rel=1e-9)


def _pull(material: dict, f_pair: float, f_wall: float, coarse: float = 0.0) -> tuple:
    """Two disks side by side (ids 0, 1) and one on the floor (id 2), no gravity: pressed
    into contact, released to rest, then pulled apart by a force that grows by 0.2 % of
    ``f_pair`` and ``f_wall`` (the expected pull-off forces: the ramp's scale) every 100
    steps, from ``coarse`` times them (reached in steps of 1 %). Returns the rest overlaps
    and the forces at which each contact opened, and the simulation."""
    pos = [[0.1 - R_PAIR, 0.1], [0.1 + R_PAIR, 0.1], [0.05, R_WALL]]
    scene = api.scene(pos, [R_PAIR, R_PAIR, R_WALL], (0.2, 0.2), gravity=0.0,
                      material=material, numerics={"mode": "serial"})
    sim = api.simulation(scene, api.init("cpu"))
    sim.set_external_force([0, 1, 2], [[1e-3, 0], [-1e-3, 0], [0, -1e-3]])
    sim.advance(2000)
    sim.clear_external_forces()
    sim.advance(4000)
    v = sim.state_view()
    out = {"pair_rest": 2 * R_PAIR - (v.pos[1, 0] - v.pos[0, 0]),
           "wall_rest": R_WALL - v.pos[2, 1]}
    ramp = [*np.arange(0.01, coarse, 0.01), *np.arange(max(coarse, 0.002), 1.2, 0.002)]
    out["pair_open"], out["wall_open"] = pull_until_open(sim, ramp, f_pair, f_wall, R_PAIR,
                                                         R_WALL)
    return out, sim


@pytest.fixture(scope="module")
def pulled():
    """:func:`_pull` under the linear law, with its mid-run changes tried after."""
    import taichi as ti

    try:
        out, sim = _pull(sjkr(), pair_pull_off(), wall_pull_off())
        with pytest.raises(ConfigError, match="material.cohesion.model cannot change during "
                                              "a run \\('sjkr' is compiled in\\)"):
            sim.set_material(cohesion="none")
        sim.set_material(cohesion=sjkr(3 * K_C)["cohesion"])  # its value may change
        out["changed"] = sim.params().cohesion_energy_density
        yield out
    finally:
        ti.reset()


def test_a_cohesive_pair_and_a_disk_on_a_wall_rest_at_the_analytic_overlap(pulled):
    assert pulled["pair_rest"] == pytest.approx(pair_rest(), rel=1e-6)
    assert pulled["wall_rest"] == pytest.approx(wall_rest(), rel=1e-6)


def test_the_pull_off_force_of_a_pair_and_of_a_wall_is_the_analytic_one_within_1_percent(
        pulled):
    assert pulled["pair_open"] == pytest.approx(pair_pull_off(), rel=0.01)
    assert pulled["wall_open"] == pytest.approx(wall_pull_off(), rel=0.01)
    assert pulled["changed"] == 3 * K_C


def _heap(rt, k_c: float, rows: int = 14):
    """A triangle of ``rows`` rows of the paper's two disk sizes (25 % large), stacked
    hexagonally at 1.02 large diameters on a held row of them, let fall and settle: its
    angle of repose (docs/ANALYSIS.md, "Angle of repose") and its height (m)."""
    rng = np.random.default_rng(1)
    width, pitch = 0.8, 0.018 * 1.02
    n_base = int(width / (0.018 * 1.01))
    r_base = rng.choice([0.008, 0.009], n_base)
    pos = [np.stack([(np.arange(n_base) + 0.5) * width / n_base, r_base], 1)]
    radius = [r_base]
    for k in range(rows):
        m = rows - k
        x = width / 2 + (np.arange(m) - (m - 1) / 2) * pitch
        pos.append(np.stack([x, np.full(m, 0.018 + 0.009 * 1.01 + k * pitch * 0.75**0.5)], 1))
        radius.append(rng.choice([0.008, 0.009], m, p=[0.75, 0.25]))
    pos, radius = np.concatenate(pos), np.concatenate(radius)
    scene = api.scene(pos, radius, (width, 0.6), material=sjkr(k_c) if k_c else {},
                      numerics={"mode": "serial"})
    sim = api.simulation(scene, rt)
    sim.hold(np.arange(n_base))
    api.run(sim, 150_000, settle_ke=1e-9)
    v = sim.state_view()
    floor = float(np.mean(v.pos[:n_base, 1] + v.radius[:n_base]))
    return repose_angle(v.pos[n_base:], v.radius[n_base:], floor=floor)


def test_a_cohesive_heap_stands_steeper_than_a_dry_one(rt):
    """At a Bond number of about 300 (pull-off over a small disk's weight) the triangle's 60
    degree flanks hold; dry, the same disks slump (docs/MODEL.md 3.10)."""
    k_c = 1.0e5
    weight = 4 / 3 * math.pi * 0.008**3 * 1180.0 * 9.81
    assert 250 < pair_pull_off(k_c) / weight < 400
    dry, wet = _heap(rt, 0.0), _heap(rt, k_c)
    assert wet.angle_deg > dry.angle_deg + 20.0, (dry.angle_deg, wet.angle_deg)
    assert wet.height > 1.5 * dry.height


def test_a_sjkr_table_without_its_energy_is_refused_in_one_line_exit_2(tmp_path, capsys):
    scene = tmp_path / "wet.toml"
    scene.write_text('preset = "small"\n[material.cohesion]\nmodel = "sjkr"\n')
    code = cli.main(["deposit", "--scene", str(scene), "--out", str(tmp_path / "out"), "-q"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err == (f"error: scene file {str(scene)!r}: material.cohesion: model = 'sjkr' needs "
                   "energy_density (k_c, the cohesion energy density: the pull per unit "
                   "contact length (2D) or area (3D), N/m or N/m^2); add energy_density = "
                   "<value> to [material.cohesion]")
    assert not (tmp_path / "out").exists()


def test_the_lammps_export_refuses_sjkr_with_its_reason():
    cfg = config.preset("small").replace(material=sjkr())
    with pytest.raises(ValueError, match="material.cohesion.model = 'sjkr': LAMMPS's pair "
                                         "granular has no simplified JKR"):
        lammps_deck.model(cfg, initial_disks(cfg), exact_damping=True)


# Hertz's law, for which LIGGGHTS derived sjkr: E = 1e10 Pa, nu = 0.3 (walls of the disks'
# material, docs/MODEL.md 3.7), so that a resting pair overlaps by 1e-3 of its radius.
HERTZ = {"law": "hertz_mindlin", "youngs_modulus": 1.0e10, "poisson_ratio": 0.3,
         "restitution": 0.5}


def _hertz_law(r_star: float):
    """The elastic normal force (4/3) E* sqrt(R*) delta^(3/2) of :data:`HERTZ`."""
    e_star = HERTZ["youngs_modulus"] / (2.0 * (1.0 - HERTZ["poisson_ratio"] ** 2))
    return lambda d: 4.0 / 3.0 * e_star * math.sqrt(r_star) * d**1.5


def _hertz_reference():
    """Resting overlaps and pull-off forces of the pair and the wall under :data:`HERTZ`, by
    NumPy: the root of pull = push (bisection), and the largest net pull (a fine scan)."""
    out = {}
    for key, chord2, push in (
            ("pair", lambda d: R_PAIR * d - d**2 / 4, _hertz_law(R_PAIR / 2)),
            ("wall", lambda d: 2 * R_WALL * d - d**2, _hertz_law(R_WALL))):
        def net(d, chord2=chord2, push=push):  # > 0: it pulls
            return 2 * K_C * np.sqrt(chord2(d)) - push(d)

        out[key + "_rest"], out[key + "_pull_off"] = rest_and_pull_off(net)
    return out


def test_under_hertz_the_pair_and_the_wall_rest_and_let_go_where_numpy_says():
    """sjkr with Hertz-Mindlin against NumPy's root and maximum of the same two force laws
    (no closed form: (4/3) E* sqrt(R*) delta^(3/2) against k_c L): the resting overlaps to
    1e-6, the pull-off forces within 1 %."""
    import taichi as ti

    ref = _hertz_reference()
    try:
        got, _ = _pull({**HERTZ, **sjkr()}, ref["pair_pull_off"], ref["wall_pull_off"],
                       coarse=0.8)
    finally:
        ti.reset()
    assert got["pair_rest"] == pytest.approx(ref["pair_rest"], rel=1e-6)
    assert got["wall_rest"] == pytest.approx(ref["wall_rest"], rel=1e-6)
    assert got["pair_open"] == pytest.approx(ref["pair_pull_off"], rel=0.01)
    assert got["wall_open"] == pytest.approx(ref["wall_pull_off"], rel=0.01)

