"""Cell-ordered memory (taichi_dem/engine/reorder.py): renumbering the slots changes no physics.

The reference is the run that was not renumbered: the pairs, their forces and springs must be
the same pairs with the same values, the next step's forces must agree to round-off (another
summation order), and every public view (snapshots, checkpoints, park/activate/hold) must
speak of the same disks by the same ids.
"""

import numpy as np
import pytest

from taichi_dem.engine import reorder
from taichi_dem.engine.checkpoint import restore_checkpoint, save_checkpoint
from taichi_dem.engine.simulation import Simulation
from taichi_dem.files import io
from taichi_dem.setup.scene import disks_of_checkpoint

from .helpers import fresh_runtime
from .test_resume_modes import _pile

KEYS = ("contact_i", "contact_j", "contact_force", "wall_contact_i", "wall_id", "wall_force")


def _pairs(partner, count, xi, perm=None):
    """{(id a, id b): spring seen from a} for every listed pair, a < b."""
    n, slots = partner.shape
    ids = np.arange(n) if perm is None else perm  # slot -> id
    out = {}
    for i in range(n):
        for k in range(count[i]):
            a, b, v = ids[i], ids[partner[i, k]], xi[i, k]
            out[(a, b) if a < b else (b, a)] = tuple(v if a < b else -v)
    return out


def _random_table(rng, n, slots, half):
    partner = np.zeros((n, slots), np.int32)
    count = np.zeros(n, np.int32)
    xi = np.zeros((n, slots, 2))
    for i in range(n):
        pool = np.arange(i + 1, n) if half else np.delete(np.arange(n), i)
        js = rng.choice(pool, size=min(len(pool), rng.integers(0, 4)), replace=False)
        count[i] = len(js)
        partner[i, :len(js)] = js
        xi[i, :len(js)] = rng.normal(size=(len(js), 2))
    if not half:  # both sides of a pair, exactly opposite
        for i in range(n):
            for k in range(count[i]):
                j = partner[i, k]
                if j not in partner[j, :count[j]]:
                    partner[j, count[j]], xi[j, count[j]] = i, -xi[i, k]
                    count[j] += 1
    return partner, count, xi


@pytest.mark.parametrize("half", [True, False])
def test_renumbered_table_holds_the_same_pairs_and_springs(half):
    rng = np.random.default_rng(4)
    n, slots = 40, 12
    partner, count, xi = _random_table(rng, n, slots, half)
    perm = rng.permutation(n)
    out = reorder.permute_table({"partner": partner, "count": count, "xi": xi,
                                 "touching": np.ones((n, slots), np.int32)}, perm, half,
                                signed=("xi",), symmetric=("touching",))
    assert _pairs(out["partner"], out["count"], out["xi"], perm) == _pairs(partner, count, xi)
    listed = np.arange(slots)[None, :] < out["count"][:, None]
    if half:  # each pair once, on the row of its lower slot
        assert np.all(out["partner"][listed] > np.nonzero(listed)[0])
    assert int(out["count"].sum()) == int(count.sum())


def test_cell_order_sorts_by_cell_keeps_ties_and_puts_parked_last():
    pos = np.array([[0.9, 0.1], [0.1, 0.1], [0.5, 0.9], [0.15, 0.12], [0.2, 0.2]])
    perm = reorder.cell_order(pos, np.array([1, 1, 1, 1, 0]), 2, 2, 0.5, 0.5)
    assert perm.tolist() == [1, 3, 0, 2, 4]


class _HalfTable:
    """What permute_fields reads of a contact table, for a table with no fields but these."""

    kind, signed_slots, symmetric_slots, disk_rows = "half", ("xi",), ("touching",), ()


def test_a_per_disk_field_of_the_wrong_length_is_refused():
    with pytest.raises(ValueError, match="state.odd"):
        reorder.permute_fields({"table.partner": np.zeros((3, 2), np.int32),
                                "table.count": np.zeros(3, np.int32),
                                "state.odd": np.zeros(4)}, np.arange(3), _HalfTable())


def _shuffled_pile():
    """test_resume_modes' loaded triangle of 12 disks, numbered top row first (its own
    numbering is already the cell order)."""
    cfg, d = _pile()
    p = np.argsort(-d.pos[:, 1], kind="stable")
    return cfg, type(d)(d.pos[p], d.vel[p], d.omega[p], d.radius[p], d.box)


def _run(rt, mode, renumber: bool):
    cfg, d = _shuffled_pile()
    sim = Simulation(cfg.replace(numerics={"mode": mode, "sort_every": 0}), rt, d)
    sim.advance(3000)
    before = sim.snapshot()
    if renumber:
        sim.reorder()
        assert sim.id_map.ids is not None, "the pile's cell order is its own: the test is vacuous"
    return sim, before


@pytest.mark.parametrize("mode", ["serial", "team", "parallel"])
def test_renumbered_run_continues_as_the_unrenumbered_one(rt, mode):
    ref, springs = _run(rt, mode, False)
    assert np.abs(ref.table.xi.to_numpy()).max() > 1e-9, "no loaded spring: vacuous"
    ref.advance(200)
    a = ref.snapshot()
    # the renumbered run in a runtime of its own: it loads the kernels ref compiled
    sim, _ = _run(fresh_runtime(), mode, True)
    now = sim.snapshot()  # the same contacts, by id, before any step
    for key in KEYS:
        if key == "contact_force" and mode == "parallel":  # a full table lists both sides,
            # opposite up to the last bit of a fused multiply-add: the other side may be read
            scale = np.abs(springs[key]).max()
            assert np.abs(now[key] - springs[key]).max() < 1e-14 * scale
        else:
            assert np.array_equal(now[key], springs[key]), key
    sim.advance(200)
    b = sim.snapshot()
    scale = np.abs(a["contact_force"]).max()
    assert np.array_equal(a["contact_i"], b["contact_i"])
    assert np.abs(a["contact_force"] - b["contact_force"]).max() < 1e-9 * scale
    assert np.abs(a["pos"] - b["pos"]).max() < 1e-12
    assert np.abs(a["omega"] - b["omega"]).max() < 1e-9 * max(1.0, np.abs(a["omega"]).max())


def test_ids_survive_renumbering_in_checkpoints_and_controls(rt, tmp_path):
    sim, _ = _run(rt, "serial", True)
    ck = io.load_checkpoint(save_checkpoint(tmp_path / "ck.npz", sim))
    assert np.array_equal(ck["pos"], sim.snapshot()["pos"])  # readers see ids in order
    cfg, _ = _pile()
    again = Simulation(cfg.replace(numerics={"mode": "serial", "sort_every": 0}), rt,
                       disks_of_checkpoint(ck))
    restore_checkpoint(again, ck)
    for s in (sim, again):
        s.advance(50)
    for key in ("pos", "vel", "omega", "contact_force"):
        assert np.array_equal(sim.snapshot()[key], again.snapshot()[key]), key
    # the controls name disks by id: disk 3 and disk 7, wherever their slots now are
    sim.hold([3])
    assert sim.by_id(sim.props.inv_mass.to_numpy())[3] == 0.0
    assert np.count_nonzero(sim.props.inv_mass.to_numpy() == 0.0) == 1
    sim.park([7])
    assert sim.free_slots().tolist() == [7]
    assert len(sim.snapshot()["pos"]) == 11
    sim.activate([7], [[0.25, 0.2]], radius=0.008)
    assert np.allclose(sim.snapshot()["pos"][7], [0.25, 0.2])


def test_bulk_copies_are_each_fields_own_to_numpy_and_back(rt):
    """Simulation.field_arrays() and its write-back (taichi_dem/engine/backend/transfer.py: one
    kernel per dtype) against each field's own to_numpy() / from_numpy(): 0-d, scalar, vector, 2-D
    and the team's (threads, N) fields, bit for bit."""
    cfg, d = _shuffled_pile()
    sim = Simulation(cfg.replace(numerics={"mode": "team", "sort_every": 0}), rt, d)
    assert sim.team is not None
    sim.advance(300)
    fields = sim.fields()
    bulk = sim.field_arrays()
    assert set(bulk) == set(fields)
    for key, f in fields.items():
        own = f.to_numpy()
        assert bulk[key].dtype == own.dtype and np.array_equal(bulk[key], own), key
    rng = np.random.default_rng(1)
    changed = {k: (rng.random(a.shape) * 50).astype(a.dtype) for k, a in bulk.items()}
    sim._bulk().from_numpy(changed)
    for key, f in fields.items():
        assert np.array_equal(f.to_numpy(), changed[key]), key
    with pytest.raises(ValueError, match="order.ids"):  # the last dtype group's field
        sim._bulk().from_numpy({**bulk, "order.ids": changed["order.ids"][:-1]})
    for key, f in fields.items():  # refused before any field was written
        assert np.array_equal(f.to_numpy(), changed[key]), key
    with pytest.raises(KeyError, match="state.vel"):
        sim._bulk().from_numpy({k: v for k, v in changed.items() if k != "state.vel"})


@pytest.mark.parametrize("precision", ["f64", "mixed"])
def test_a_snapshot_copied_in_bulk_is_the_one_read_field_by_field(make_rt, precision):
    """Simulation.snapshot() copies its fields in bulk (one kernel per dtype): the same
    snapshot, bit for bit, as each field's own to_numpy gives, here renumbered and with a
    parked disk (f64 and mixed precision: one or two float groups)."""
    from taichi_dem.engine import observables

    cfg, d = _shuffled_pile()
    sim = Simulation(cfg, make_rt(precision), d)
    sim.advance(300)
    sim.reorder()
    sim.park([3])
    sim.advance(100)
    bulk = sim.snapshot()
    each = observables.snapshot(sim.state, sim.props, sim.table, {}, ids=sim.id_map.ids)
    assert len(bulk["contact_i"]) > 10
    for key, a in each.items():
        assert bulk[key].dtype == a.dtype and np.array_equal(bulk[key], a), key
    assert np.array_equal(bulk["wall_origin"], sim.walls.origin.to_numpy().astype(np.float64))


@pytest.mark.parametrize("renumber", [False, True])
def test_the_team_folds_every_disk_a_lower_thread_lists(rt, renumber):
    """Each thread folds the cross buffers of its disks up to the highest partner of a lower
    thread's disks (team.find_windows), recomputed at every build and launch: here against
    the table read back, in the pile's scrambled order and after renumbering it."""
    cfg, d = _shuffled_pile()
    sim = Simulation(cfg.replace(numerics={"mode": "team", "sort_every": 0}), rt, d)
    sim.advance(200)
    if renumber:
        sim.reorder()
    sim.advance(200)
    lo = sim.team.lo.to_numpy()
    partner, count = sim.table.partner.to_numpy(), sim.table.count.to_numpy()
    recv = sim.team._recv_end.to_numpy()
    T = sim.team.threads
    assert recv[0] == lo[0]
    for t in range(1, T):
        listed = [partner[i, k] for i in range(lo[t]) for k in range(count[i])]
        ours = [j for j in listed if lo[t] <= j < lo[t + 1]]
        assert ours, "no pair across the threads' boundary: the test would be vacuous"
        assert recv[t] == max(ours) + 1
