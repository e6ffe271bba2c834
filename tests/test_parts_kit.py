"""The contact-part kit (taichi_dem.parts, docs/ARCHITECTURE.md "Contact parts"): a part
registered from outside the package is checked, written back, refused or written by the
LAMMPS deck, and seen by the stable time step, all from its declaration alone. No kernels
compile here (the engine's side is tested with a real part, tests/test_cohesion_sjkr.py)."""

import copy
import math
import pickle

import numpy as np
import pytest

from taichi_dem import config
from taichi_dem.config import from_dict, loads_toml, to_toml
from taichi_dem.core.errors import ConfigError
from taichi_dem.interop import lammps_deck
from taichi_dem.parts import PARTS, History, Param, Part, Registry
from taichi_dem.setup.scene import initial_disks, mass_and_inertia
from taichi_dem.setup.stability import critical_step


def _no_kernels():
    raise AssertionError("no kernels are made here")


# A cohesive spring that stiffens the contact by k_glue and writes itself to LAMMPS.
GLUE = Part(family="cohesion", name="glue", doc="tests/test_parts_kit.py",
            params=(Param("k_glue", "N/m", "the glue's stiffness"),
                    Param("reach", "m", "how far it reaches", default=1e-4)),
            kernels=_no_kernels, stiffness=lambda v: v["k_glue"],
            lammps=lambda v: f"glue {v['k_glue']:g}")
# A part LAMMPS cannot say, with no stiffness.
DUST = Part(family="cohesion", name="dust", doc="tests/test_parts_kit.py",
            params=(Param("pull", "N", "the pull", hi=1.0, lo_open=False),),
            kernels=_no_kernels, no_stiffness_because="it pulls with a constant force",
            lammps_refusal="LAMMPS has no dust")


@pytest.fixture
def toy_parts():
    for part in (GLUE, DUST):
        PARTS.add(part)
    yield
    for part in (GLUE, DUST):
        PARTS.remove(part)


def test_a_part_from_outside_the_package_is_chosen_checked_and_written_back(toy_parts):
    cfg = loads_toml('preset = "small"\n[material.cohesion]\nmodel = "glue"\nk_glue = 5e5\n')
    assert cfg.material.cohesion == {"model": "glue", "k_glue": 5e5, "reach": 1e-4}
    assert loads_toml(to_toml(cfg)) == cfg  # the checkpoint's and final.npz's round trip
    assert config.preset("small").material.cohesion == {"model": "none"}
    with pytest.raises(ConfigError, match="needs pull"):  # a model's name alone
        from_dict({"material": {"cohesion": "dust"}})
    assert from_dict({"material": {"cohesion": {"model": "dust", "pull": 1}}}
                     ).material.cohesion["pull"] == 1.0


@pytest.mark.parametrize("table, words", [
    ({"model": "glu"}, "material.cohesion.model = 'glu': unknown; choose none, "),
    ({"model": "glu"}, "(did you mean 'glue'?)"),
    ({"model": "glue"}, "model = 'glue' needs k_glue (the glue's stiffness, N/m); add "
                        "k_glue = <value> to [material.cohesion]"),
    ({"model": "glue", "k_glue": 1.0, "rech": 1}, "unknown key 'rech' for model = 'glue' "
                                                  "(did you mean 'reach'?)"),
    ({"model": "glue", "k_glue": 0.0}, "material.cohesion.k_glue = 0.0: must lie in (0, inf)"),
    ({"model": "glue", "k_glue": "1e5"}, "must be a number (the glue's stiffness, N/m)"),
    ({"model": "glue", "k_glue": math.nan}, "must lie in"),
    ({"model": "dust", "pull": 2.0}, "material.cohesion.pull = 2.0: must lie in [0, 1] N"),
    ({"model": "none", "pull": 2.0}, 'model = "none" takes no parameters'),
    (3, "material.cohesion = 3: must be a table"),
])
def test_bad_part_tables_are_refused_in_one_line_with_the_fix(toy_parts, table, words):
    with pytest.raises(ConfigError) as err:
        from_dict({"material": {"cohesion": table}})
    assert words in str(err.value)
    assert "\n" not in str(err.value)


def test_a_part_must_say_its_stiffness_and_its_lammps_words_or_why_not():
    with pytest.raises(ValueError, match="declare its stiffness"):
        Part("cohesion", "x", "", (), _no_kernels, lammps_refusal="no")
    with pytest.raises(ValueError, match="declare its LAMMPS words"):
        Part("cohesion", "x", "", (), _no_kernels, no_stiffness_because="none")
    with pytest.raises(ValueError, match="family 'glue'"):
        Part("glue", "x", "", (), _no_kernels, no_stiffness_because="-", lammps_refusal="-")
    registry = Registry([GLUE])
    with pytest.raises(ValueError, match="exists already"):
        registry.add(GLUE)
    assert registry.names("cohesion") == ("none", "glue")


def test_a_stiffening_part_shortens_the_critical_step_by_its_declared_share(toy_parts):
    base = config.preset("small")
    glue = {"model": "glue", "k_glue": 3.0 * base.material.k_n}
    glued = base.replace(material={"cohesion": glue})
    dusty = base.replace(material={"cohesion": {"model": "dust", "pull": 0.5}})
    mass = mass_and_inertia(initial_disks(base).radius, base.material)[0]
    plain = critical_step(base.material, mass)
    assert plain.mode == "disk-disk tangential"  # the paper's law: k_t's mode is the stiffest
    glued_limit = critical_step(glued.material, mass)
    # the pair's normal mode, w^2 = (k_n + k_glue) / (m / 2) for the lightest disks, now is
    assert glued_limit.mode == "disk-disk normal"
    m = float(mass.min())
    assert glued_limit.dt_crit == pytest.approx(2.0 / math.sqrt(4.0 * base.material.k_n
                                                                / (m / 2.0)), rel=1e-12)
    assert critical_step(dusty.material, mass) == plain


def test_the_lammps_deck_writes_a_part_by_its_words_or_refuses_it_with_its_reason(toy_parts):
    base = config.preset("small")
    disks = initial_disks(base)
    glued = base.replace(material={"cohesion": {"model": "glue", "k_glue": 2e5}})
    lm = lammps_deck.model(glued, disks, exact_damping=True, form="modern")
    lines = lammps_deck.law_lines(glued, disks, lm)
    assert any(line.startswith("pair_coeff") and " 0.3 glue 200000 damping" in line
               for line in lines)
    assert all("glue 200000 limit_damping" in line for line in lines if "wall/gran" in line)
    with pytest.raises(ValueError, match="the benchmark's deck .* takes no sub-models"):
        lammps_deck.model(glued, disks)
    dusty = base.replace(material={"cohesion": {"model": "dust", "pull": 0.5}})
    with pytest.raises(ValueError, match=r"material.cohesion.model = 'dust': LAMMPS has no dust"):
        lammps_deck.model(dusty, disks, exact_damping=True)
    plain = lammps_deck.law_lines(base, disks, lammps_deck.model(base, disks, True, "modern"))
    assert not any("glue" in line for line in plain)


# -- a part's declared history in the engine ------------------------------------------------

def _quiet_kernels(dim: int):
    """A cohesion part that pulls with nothing: the engine compiles it in, and its declared
    history rides in the contact table."""
    import taichi as ti

    @ti.data_oriented
    class Quiet:
        @ti.func
        def pair(self, delta, r_i, r_j, p):
            return 0.0 * delta

        @ti.func
        def wall(self, delta, r_i, p):
            return 0.0 * delta

    return Quiet()


# Three components signed (a 3D vector: the width is the declaration's), one not.
QUIET = Part(family="cohesion", name="quiet", doc="tests/test_parts_kit.py", params=(),
             kernels=_quiet_kernels, history=(History("bond", 3, signed=True),
                                              History("age", 1, signed=False)),
             no_stiffness_because="it pulls with nothing", lammps_refusal="a test part")


def _bond(a, b):  # seen from a, of the pair (a, b): minus seen from b
    return np.stack([a - b, 2.0 * (a - b), 0.5 * (a - b)], axis=-1).astype(float)


def _listed(sim):
    """{(id_i, id_j): (bond, age)} of every listed slot, by the disks' ids."""
    arrays = sim.field_arrays()
    ids = sim.ids_of(np.arange(sim.n))
    out = {}
    for i in range(sim.n):
        for k in range(arrays["table.count"][i]):
            j = arrays["table.partner"][i, k]
            out[(int(ids[i]), int(ids[j]))] = (arrays["table.bond"][i, k],
                                               arrays["table.age"][i, k])
    return out


def _holds_the_written_history(sim, written: dict) -> None:
    listed = _listed(sim)
    assert listed, "no listed pair: vacuous"
    for (a, b), (bond, age) in listed.items():
        if (a, b) in written:
            assert np.array_equal(bond, written[(a, b)][0]) and age == written[(a, b)][1]
        else:  # the pair seen from its other side
            assert np.array_equal(bond, -written[(b, a)][0]) and age == written[(b, a)][1]


@pytest.fixture
def quiet_part():
    PARTS.add(QUIET)
    yield
    PARTS.remove(QUIET)


def test_a_declared_history_rides_a_rebuild_a_renumbering_and_a_change_of_kind(
        rt, quiet_part, tmp_path):
    from taichi_dem import api
    from taichi_dem.engine.checkpoint import restore_checkpoint, save_checkpoint
    from taichi_dem.files import io

    # a row of touching disks on the floor, numbered against the cell order
    r = 0.008
    x = 0.05 + 2 * r * (1 - 1e-7) * np.arange(6)[::-1]
    scene = api.scene(np.stack([x, np.full(6, r)], 1), r, (0.3, 0.3),
                      material={"cohesion": "quiet"}, numerics={"mode": "serial"})
    sim = api.simulation(scene, rt)
    assert sim.table.histories[1:] == QUIET.history
    assert sim.table.bond.n == 3  # the declared width
    arrays = sim.field_arrays()
    ids = sim.ids_of(np.arange(sim.n))
    bond, age, written = arrays["table.bond"], arrays["table.age"], {}
    for i in range(sim.n):
        for k in range(arrays["table.count"][i]):
            a, b = int(ids[i]), int(ids[arrays["table.partner"][i, k]])
            bond[i, k], age[i, k] = _bond(a, b), a + b
            written[(a, b)] = (bond[i, k].copy(), float(a + b))
    assert len(written) == 5
    sim.table.bond.from_numpy(bond)
    sim.table.age.from_numpy(age)
    sim.request_rebuild()
    sim.advance(1)
    _holds_the_written_history(sim, written)  # carried to the slots of the new build
    sim.reorder()
    assert sim.id_map.ids is not None, "already in cell order: the renumbering is vacuous"
    _holds_the_written_history(sim, written)
    ck = io.load_checkpoint(save_checkpoint(tmp_path / "ck.npz", sim))
    full = api.simulation(api.Scene(scene.config.replace(numerics={"mode": "parallel"}),
                                    scene.disks), rt)
    restore_checkpoint(full, ck)  # a half table into a full one: both sides of each pair
    listed = _listed(full)
    assert len(listed) == 2 * len(written)
    _holds_the_written_history(full, written)


def test_a_chosen_part_keeps_the_config_frozen_and_hashable(toy_parts):
    cfg = from_dict({"material": {"cohesion": {"model": "glue", "k_glue": 1.0}}})
    assert hash(cfg) == hash(loads_toml(to_toml(cfg)))
    assert hash(cfg) != hash(config.SceneConfig())
    with pytest.raises(TypeError, match="cannot change"):
        cfg.material.cohesion["k_glue"] = 2.0
    assert pickle.loads(pickle.dumps(cfg)) == cfg and copy.deepcopy(cfg) == cfg
