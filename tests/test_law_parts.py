"""The contact law composed of parts (taichi_dem.parts; docs/MODEL.md, section 3): each
combination the presets do not cover, against its closed form.

- The tangential parts under Hertz's normal spring: a disk resting on the floor under a
  sideways force F below the Coulomb limit, spins off, settles where its tangential spring
  holds F: the displacement F / k_t with ``linear_history`` (the constant k_t) and
  F / (8 G* a) with ``mindlin``, a = sqrt(R delta) at Hertz's static overlap
  delta = (W / ((4/3) E* sqrt(R)))^(2/3) (Johnson, "Contact Mechanics", 11.4; docs/MODEL.md
  3.7). Tolerance 1e-6: the ring-down's remainder after the run (measured in the print).
- The damping parts: ``coeff_restitution`` on the linear spring restitutes the e asked for
  (the closed form of a linear spring-dashpot, unclamped: e = exp(-pi zeta / sqrt(1 -
  zeta^2)) at zeta = |ln e| / sqrt(pi^2 + ln^2 e)); ``viscoelastic`` on Hertz's spring, a
  dashpot 2 zeta_n sqrt(S m*) of Tsuji's form, restitutes the same at every speed, the e
  whose Tsuji factor is 2 zeta_n (``Material.dashpot_restitution``, checked against an RK4
  integration of the contact). Tolerance 2e-3: the step's error at 250 steps a contact.
"""

import math

import numpy as np
import pytest

from taichi_dem import config
from taichi_dem.core.contact_math import hertz_moduli, tsuji_factor
from taichi_dem.core.errors import ConfigError
from taichi_dem.engine.simulation import Simulation
from taichi_dem.parts import LAW_FAMILIES, PARTS
from taichi_dem.setup.scene import mass_and_inertia

from .helpers import disks, scene
from .test_hertz_mindlin import NU, E, hertz_bounce, impact

R = 0.008
G = 9.81


@pytest.mark.parametrize("tangential", ["linear_history", "mindlin"])
def test_a_tangential_part_under_hertz_holds_a_resting_disk_where_its_stiffness_says(
        rt, tangential):
    e_mod = 1.0e8
    e_star, g_star = hertz_moduli(e_mod, NU)
    cfg = scene(material={"law": "hertz_mindlin", "youngs_modulus": e_mod, "poisson_ratio": NU,
                          "restitution": 0.3, "tangential": tangential, "gamma_t": 20.0,
                          "k_t": 1.0e4},  # near Mindlin's here: the same step serves both
                run={"gravity": G, "dt": 1e-5})
    cfg = cfg.replace(model={"rotation": False})
    m = float(mass_and_inertia(np.array([R]), cfg.material)[0][0])
    weight = m * G
    delta = (weight / (4.0 / 3.0 * e_star * math.sqrt(R))) ** (2.0 / 3.0)
    k_t = cfg.material.k_t if tangential == "linear_history" else 8.0 * g_star * math.sqrt(
        R * delta)
    force = 0.1 * cfg.material.mu_wall * weight  # well inside the Coulomb limit: it sticks
    sim = Simulation(cfg, rt, disks([[0.5, R - delta]], radius=R))
    sim.set_external_force([0], (force, 0.0))
    sim.advance(20_000)
    shift = float(sim.state_view().pos[0, 0]) - 0.5
    print(tangential, "shift", shift, "theory", force / k_t, "rel", shift * k_t / force - 1)
    assert shift == pytest.approx(force / k_t, rel=1e-6)


def test_viscoelastic_damping_on_hertz_restitutes_its_tsuji_equivalent_at_every_speed(rt):
    zeta = 0.2
    mat = {"damping": "viscoelastic", "zeta_n": zeta, "restitution": 0.0}
    expected = config.Material(law="hertz_mindlin", youngs_modulus=E, poisson_ratio=NU,
                               damping="viscoelastic", zeta_n=zeta, clamp_normal=False
                               ).dashpot_restitution()
    assert expected == pytest.approx(hertz_bounce(2.0 * zeta, clamp=False), abs=1e-6)
    assert tsuji_factor(expected) == pytest.approx(2.0 * zeta, rel=1e-12)
    got = [impact(rt, "pair", v, clamp=False, material=mat)["e"] for v in (0.2, 2.0)]
    print("viscoelastic on hertz: e =", got, "expected", expected)
    for e in got:
        assert e == pytest.approx(expected, abs=2e-3)


def test_coeff_restitution_on_the_linear_spring_restitutes_the_e_asked_for(rt):
    e_in = 0.6
    cfg = scene(material={"damping": "coeff_restitution", "restitution": e_in,
                          "clamp_normal": False, "mu": 0.0})
    m = float(mass_and_inertia(np.array([R]), cfg.material)[0][0])
    zeta = config.damping_ratio_from_restitution(e_in)
    t_c = math.pi / (math.sqrt(cfg.material.k_n / (m / 2.0)) * math.sqrt(1.0 - zeta**2))
    cfg = cfg.replace(run={"dt": t_c / 250})
    v = 0.5
    sim = Simulation(cfg, rt, disks([[0.5 - R - 1e-5, 0.5], [0.5 + R + 1e-5, 0.5]],
                                    [[v / 2, 0.0], [-v / 2, 0.0]], radius=R))
    sim.advance(1000)  # the contact lasts 250 steps
    vel = sim.state_view().vel
    e = (vel[1, 0] - vel[0, 0]) / v
    print("coeff_restitution on linear: e =", e)
    assert cfg.material.dashpot_restitution() == e_in
    assert e == pytest.approx(e_in, abs=2e-3)


@pytest.mark.parametrize("material, words", [
    ({"damping": "tsuji", "restitution": 0.5},
     ["material.damping = 'tsuji'", "needs normal = 'hertz'", "coeff_restitution"]),
    ({"tangential": "mindlin"}, ["material.tangential = 'mindlin'", "needs normal = 'hertz'",
                                 'tangential = "linear_history"']),
    ({"normal": "hetz"}, ["material.normal = 'hetz'", "did you mean 'hertz'"]),
    ({"damping": "tsuj"}, ["material.damping = 'tsuj'", "did you mean 'tsuji'"]),
    ({"normal": "none"}, ["material.normal = 'none'", "must be one of linear, hertz"]),
    ({"restitution": 0.5}, ["material.restitution = 0.5", 'damping = "tsuji"',
                            'damping = "coeff_restitution"']),
    ({"damping": "coeff_restitution"}, ["material.restitution = 0.0", "(0.0, 1.0]"]),
])
def test_a_bad_composition_is_one_line_with_its_fix(material, words):
    with pytest.raises(ConfigError) as err:
        config.from_dict({"material": material})
    msg = str(err.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_the_law_preset_fills_the_families_not_given_and_round_trips():
    cfg = config.from_dict({"material": {"law": "hertz_mindlin", "youngs_modulus": 1e8,
                                         "poisson_ratio": 0.3, "zeta_n": 0.2,
                                         "damping": "viscoelastic"}})
    m = cfg.material
    assert [m.model_of(f) for f in LAW_FAMILIES] == ["hertz", "viscoelastic", "mindlin",
                                                     "none", "none"]
    assert config.loads_toml(config.to_toml(cfg)) == cfg
    # another preset over a composed law keeps the family chosen by name
    lin = cfg.replace(material={"law": "linear", "youngs_modulus": 0.0, "poisson_ratio": 0.0,
                                "normal": "", "tangential": ""})
    assert [lin.material.model_of(f) for f in LAW_FAMILIES[:3]] == [
        "linear", "viscoelastic", "linear_history"]


def test_the_material_s_defaults_are_the_parts_declared_ones():
    fields = config.Material()
    for family in LAW_FAMILIES:
        for name in PARTS.names(family):
            part = PARTS.get(family, name)
            for p in part.params if part else ():
                want = 0.0 if p.default is None else p.default
                assert getattr(fields, p.name) == want, (part.name, p.name)


def test_the_lammps_deck_says_a_restitution_dashpot_as_its_damping_ratio_and_refuses_hertz():
    """The deck reads the parts' declarations: coeff_restitution on the linear spring is the
    viscoelastic dashpot at zeta(e) (the same lines), Hertz's parts are refused with their
    declared reason."""
    from taichi_dem.interop import lammps_deck
    from taichi_dem.setup.scene import initial_disks

    base = config.preset("small")
    e = 0.6
    by_e = base.replace(material={"damping": "coeff_restitution", "restitution": e})
    by_zeta = base.replace(material={"zeta_n": config.damping_ratio_from_restitution(e)})
    disks = initial_disks(base)
    for form in ("2021", "modern"):
        lines = [lammps_deck.law_lines(c, disks, lammps_deck.model(c, disks, True, form))
                 for c in (by_e, by_zeta)]
        assert lines[0] == lines[1]
    hertz = base.replace(material={"law": "hertz_mindlin", "youngs_modulus": 1e8,
                                   "poisson_ratio": 0.3, "restitution": 0.5})
    with pytest.raises(ValueError, match="material.normal = 'hertz': not mapped yet"):
        lammps_deck.model(hertz, disks, True)


def test_a_bad_composition_in_a_real_process_is_one_line_and_exit_2(tmp_path):
    from .test_reliability_scenes import run_app

    bad = tmp_path / "bad.toml"
    bad.write_text('preset = "small"\n[material]\ntangential = "mindlin"\n')
    done = run_app("--scene", bad, "--out", tmp_path / "out")
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1] == (
        f"error: scene file {str(bad)!r}: material.tangential = 'mindlin': needs normal = "
        "'hertz', not 'linear': Mindlin's stiffness takes Hertz's contact radius and moduli; "
        'with the linear spring choose tangential = "linear_history"')
    assert "Traceback" not in done.stderr
    assert "[Taichi]" not in done.stdout + done.stderr  # refused before Taichi is imported
