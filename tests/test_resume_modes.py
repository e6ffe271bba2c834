"""A checkpoint resumed in another mode (a GPU run, parallel mode, continued on a laptop in
serial or team mode, and back).

Serial and team modes keep a half contact table (each pair once, its spring as seen from the
lower index), parallel mode a full one (both sides). Restored as it was, a table of the other
kind loses one side of every pair, or counts it twice, until some disk has moved skin/2: in
a settled pile, perhaps never. :meth:`Simulation.load_fields` converts the table, carrying
every spring over. The reference is the uninterrupted run: the next step's forces must agree
to round-off (another summation order), the tangential springs included.
"""

import numpy as np
import pytest

from taichi_dem.engine.checkpoint import restore_checkpoint, save_checkpoint
from taichi_dem.engine.simulation import Simulation
from taichi_dem.files import io
from taichi_dem.setup.scene import disks_of_checkpoint

from .helpers import disks, fresh_runtime, scene

R = 0.008


def _pile():
    """A triangle of touching disks (rows of 5, 4, 3, hexagonally stacked) on the floor, under
    gravity, with friction: it sags and slides a little, so the pairs and the floor contacts
    carry loaded tangential springs."""
    cfg = scene(material={"gamma_t": 0.2}, run={"gravity": 9.81})
    pitch = 2 * R * (1 - 1e-7)  # overlaps of about the weight over k_n: all touch at once
    pos = [[0.1 + R * row + pitch * k, R * (1 - 1e-7) + row * pitch * np.sqrt(3) / 2]
           for row, count in enumerate((5, 4, 3)) for k in range(count)]
    return cfg, disks(pos, radius=R, box=(0.3, 0.3))


def _forces(sim):
    return sim.state.force.to_numpy(), sim.state.torque.to_numpy()


@pytest.mark.parametrize("first, second", [("serial", "parallel"), ("parallel", "serial")])
def test_a_checkpoint_resumes_in_the_other_mode(rt, tmp_path, first, second):
    cfg, d = _pile()
    sim = Simulation(cfg.replace(numerics={"mode": first}), rt, d)
    sim.advance(3000)
    ck = io.load_checkpoint(save_checkpoint(tmp_path / "ck.npz", sim))
    springs = sim.snapshot()
    assert len(springs["contact_i"]) >= 10 and len(springs["wall_contact_i"]) >= 4
    xi = sim.table.xi.to_numpy()
    assert np.abs(xi).max() > 1e-9, "no loaded spring: the test would be vacuous"
    builds = int(sim.table.n_builds[None])
    sim.advance(1)
    want_f, want_t = _forces(sim)
    assert int(sim.table.n_builds[None]) == builds  # the reference step did not rebuild

    other = Simulation(cfg.replace(numerics={"mode": second}), rt, d)
    restore_checkpoint(other, ck)
    assert other.table.kind != str(ck["table_kind"])
    restored = other.snapshot()  # the contact list as it was, before any step
    for key in ("contact_i", "contact_j", "contact_force", "wall_contact_i", "wall_force"):
        assert np.array_equal(restored[key], springs[key]), key
    other.advance(1)
    got_f, got_t = _forces(other)
    scale = np.abs(want_f).max()
    assert np.abs(got_f - want_f).max() <= 1e-9 * scale
    assert np.abs(got_t - want_t).max() <= 1e-9 * np.abs(want_t).max()

    # Negative control: the table loaded as it is, no conversion (the engine before the fix).
    raw = Simulation(cfg.replace(numerics={"mode": second}), rt, d)
    fields = {k[len(io.FIELD_PREFIX):]: v for k, v in ck.items()
              if k.startswith(io.FIELD_PREFIX)}
    raw.load_fields(fields, raw.table.kind)
    raw.advance(1)
    bad_f, _ = _forces(raw)
    assert np.abs(bad_f - want_f).max() > 0.1 * scale


def test_a_team_checkpoint_resumes_bit_for_bit_with_its_work_split(rt, tmp_path):
    """The team's split (team.lo, rebalanced at every build) travels in the checkpoint and is
    loaded back by a team of the same threads: the continuation is the uninterrupted run's,
    to the last bit (another split would sum the cross shares in another order)."""
    cfg, d = _pile()
    # the pile, then 8 lone disks high above it: by cost the split is uneven
    lone = [[0.03 + 0.03 * k, 0.25] for k in range(8)]
    d = disks(np.vstack([d.pos, lone]), radius=R, box=(0.3, 0.3))
    cfg = cfg.replace(numerics={"mode": "team", "sort_every": 0})
    sim = Simulation(cfg, rt, d)
    assert sim.team is not None
    sim.advance(3000)
    lo = sim.team.lo.to_numpy()
    assert lo.tolist() != [0, 10, 20], "the split is the even one: the test would be vacuous"
    ck = io.load_checkpoint(save_checkpoint(tmp_path / "ck.npz", sim))
    sim.advance(500)
    straight = sim.snapshot()
    again = Simulation(cfg, fresh_runtime(), disks_of_checkpoint(ck))  # loads sim's kernels
    restore_checkpoint(again, ck)
    assert again.team.lo.to_numpy().tolist() == lo.tolist()
    again.advance(500)
    for key in ("pos", "vel", "omega", "contact_force"):
        assert np.array_equal(straight[key], again.snapshot()[key]), key
