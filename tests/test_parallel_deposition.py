"""The parallel mode (the one a GPU runs) against the serial mode on the CPU, over a whole
deposition, by statistics (docs/RELIABILITY.md, section 5).

The scene: the ``small`` preset's 400 disks falling from their lattice under 10 g with a
global damping of 20 1/s, so that the whole deposition (fall, impact, settling) fits in
30,000 steps (at 1 g it takes 120,000, and the parallel mode's launch per step costs about
0.5 ms here). Gravity and damping are run-time values: the kernels are the small scene's.

Tolerances: measured over six serial runs whose first disk was moved by k * 1e-12 m (k = 0..5,
perturbations of the size of round-off) at 30,000 steps: contacts 616 to 654, packing
fraction 0.7891 to 0.8002, pile height 0.2720 to 0.2782 m, static balance -6.4e-3 to -2.5e-4
of the weight, side walls' share -0.014 to 0.013. The largest deviation of a nudged run from
the unnudged one, times 1.5: contacts and coordination 5 %, packing fraction 1.8 %, height
2 %, the side walls' share 0.05 of the weight (docs/RELIABILITY.md's own); the balance is
checked on each run (within 1e-2: the pile is not quite at rest). A fast 10 g deposition
packs more variably than the 1 g one of docs/RELIABILITY.md (packing fraction within 0.5 %
there), hence the wider limits. The parallel run (640 contacts, 0.7957) fell inside the
nudged range on every statistic.
"""

import pytest
import taichi as ti

from taichi_dem.bench import crosscheck
from taichi_dem.engine.backend import runtime
from taichi_dem.engine.simulation import Simulation

STEPS = 30_000
TOLERANCES = {
    "packing_fraction": ("rel", 0.018),
    "n_contacts": ("rel", 0.05),
    "mean_coordination": ("rel", 0.05),
    "height_m": ("rel", 0.02),
    "side_share": ("weight", 0.05),
}


def _deposit(mode: str) -> dict:
    rt = runtime.init("cpu", "f64", threads=2)
    try:
        cfg = crosscheck.small_config(STEPS).replace(
            run={"gravity": 98.1}, material={"gamma_t": 20.0},
            # unsorted, as the runs the tolerances were measured on: sorting by cell changes
            # a deposition as a nudge of round-off does (this parallel run, sorted every 100
            # builds, ends with 600 contacts, three nudged ones with 643 - 655)
            numerics={"mode": mode, "sort_every": 0})
        sim = Simulation(cfg, rt)
        assert sim.mode == mode
        sim.advance(STEPS)
        return crosscheck.pile_statistics(sim.snapshot())
    finally:
        ti.reset()


@pytest.mark.slow  # about 30 s here: the parallel mode launches a kernel per step
def test_parallel_mode_deposits_the_small_scene_as_the_serial_mode_does():
    serial, parallel = _deposit("serial"), _deposit("parallel")
    rows = crosscheck.compare(parallel, serial, TOLERANCES)
    assert not crosscheck.failures(rows), crosscheck.failures(rows)
    for stats in (serial, parallel):
        assert abs(stats["balance"]) < 1e-2, stats  # the floor and walls carry the weight
        assert stats["n_contacts"] > 550  # settled: about 3.2 contacts a disk
