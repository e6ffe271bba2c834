"""Reproducibility on the CPU backend: the seed is a scene's only randomness, and a run in
parallel mode does not depend on the number of threads (gather-style force sums, serial
scatter). Same seed, same run, whatever the chunking: test_reliability_restart.py."""

import numpy as np
import taichi as ti

from taichi_dem import config
from taichi_dem.engine.backend import runtime
from taichi_dem.engine.simulation import Simulation
from taichi_dem.setup.scene import seeded

from .test_reliability_scenes import write_scene

KEYS = ("pos", "vel", "omega", "contact_force", "wall_force")


def _same(a, b) -> bool:
    return all(np.array_equal(a[k], b[k]) for k in KEYS)


def test_the_seed_is_the_only_randomness_of_a_scene():
    """The lattice is a function of the seed; the run draws nothing more (two processes with
    one seed end bit-identically: test_reliability_restart's SIGINT test; the steps' split
    into kernel calls changes nothing: its checkpoint test)."""
    cfg = config.preset("small").replace(packing={"n_columns": 6, "n_rows": 6})
    a, b, c = seeded(cfg), seeded(cfg), seeded(cfg.replace(run={"seed": 1}))
    for key in ("pos", "vel", "radius"):
        assert np.array_equal(getattr(a, key), getattr(b, key))
    assert not np.array_equal(a.vel, c.vel) and not np.array_equal(a.radius, c.radius)


def test_parallel_mode_on_the_cpu_does_not_depend_on_the_thread_count(tmp_path):
    cfg = config.load_toml(write_scene(tmp_path, steps=1500)).replace(
        numerics={"mode": "parallel", "steps_per_call": 50})
    snaps = []
    try:
        for threads in (1, 2):
            rt = runtime.init("cpu", "f64", threads=threads)
            sim = Simulation(cfg, rt)
            assert sim.mode == "parallel"
            sim.run(1500)
            snaps.append(sim.snapshot())
            ti.reset()
    finally:
        ti.reset()
    assert len(snaps[0]["contact_i"]) > 0 and _same(*snaps)
