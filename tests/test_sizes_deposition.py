"""One short deposition of a polydisperse scene: the small preset's 400 disks with lognormal
diameters 10 to 28 mm (a size ratio of 2.8), placed at random at a packing fraction of 0.62,
at rest, packed by a gravity of 400 m/s^2 in 6,000 steps (a few hundred contacts, eight
neighbours within the skin at most). Run once for the module (docs/MODEL.md, 1.7). The
gravity and the time step are run-time values: no kernel compiles for them."""

import numpy as np
import pytest

from taichi_dem import config
from taichi_dem.core.sizes import neighbour_bound, scene_bound
from taichi_dem.setup.scene import touching_pairs

STEPS = 6_000
PACKING = {"sizes": "lognormal", "d_median": 0.016, "sigma_ln": 0.25, "d_min": 0.010,
           "d_max": 0.028, "placement": "random", "box_width": 0.25, "max_initial_speed": 0.0}
RUN = {"gravity": 400.0, "dt": 4e-6}  # dt: the 10 mm disks' stability limit is 5.3e-6 s


@pytest.fixture(scope="module")
def run():
    import taichi as ti

    from taichi_dem.engine.backend import runtime
    from taichi_dem.engine.simulation import Simulation

    cfg = config.preset("small").replace(packing=PACKING, run=RUN)
    rt = runtime.init("cpu", "f64", threads=2)
    try:
        sim = Simulation(cfg, rt)
        first = sim.snapshot()
        listed = []  # the most neighbours any disk listed, at every guard check

        def record(s):
            listed.append(int(s.table.count.to_numpy().max()))

        sim.run(STEPS, callback=record, callback_every=1000)
        return {"cfg": cfg, "slots": sim.table.slots, "first": first, "last": sim.snapshot(),
                "listed": listed, "skin": sim.skin}
    finally:
        ti.reset()


def test_the_table_has_the_bound_of_the_drawn_sizes(run):
    """The table is sized for the radii drawn (14 slots), within the distribution's bound
    (15, from the cut-offs: what the config checks) and below numerics.contact_slots."""
    cfg, r = run["cfg"], run["first"]["radius"]
    drawn = neighbour_bound(r.min(), r.max(), run["skin"], cfg.numerics.max_overlap_ratio)
    assert run["slots"] == drawn == 14
    assert scene_bound(cfg.packing, cfg.numerics) == 15 < cfg.numerics.contact_slots


def test_the_deposition_ran_without_slot_errors_and_used_the_table(run):
    assert len(run["listed"]) == STEPS // 1000
    assert max(run["listed"]) <= run["slots"]  # the half table lists j > i only
    last = run["last"]
    i, j, _ = touching_pairs(last["pos"], last["radius"], run["skin"])
    assert 6 <= np.bincount(np.r_[i, j]).max() <= run["slots"]  # all neighbours, brute force
    assert len(last["contact_i"]) > 200  # touching pairs carry forces


def test_the_sizes_are_the_drawn_ones(run):
    r = run["last"]["radius"]
    assert np.array_equal(r, run["first"]["radius"]) and len(r) == 400
    assert 0.005 <= r.min() and r.max() <= 0.014
    assert np.all(np.isfinite(run["last"]["pos"]))
