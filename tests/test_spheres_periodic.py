"""A sphere layer periodic in x and y (examples/periodic_layer_3d.toml, shrunk to 6 x 6 x 5
spheres, the same 1 s): with no side walls the floor alone carries the weight, sum m g. Its
vertical push, averaged over the next 0.1 s, is the weight less the spheres' mean d p_z / dt
over that time: within 1e-4 (the issue's figure; measured in the print). Spheres still roll
on the floor (nothing resists rolling and no wall stops them), which moves no weight."""

from pathlib import Path

import pytest
import taichi as ti

from taichi_dem import config
from taichi_dem.analysis.summary import summarise
from taichi_dem.engine.simulation import Simulation

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SAMPLES, SAMPLE_EVERY = 100, 200  # 100 x 200 steps of 5 us: 0.1 s


def test_the_floor_of_a_periodic_sphere_layer_carries_all_its_weight():
    from taichi_dem.engine.backend import runtime

    cfg = config.load_toml(EXAMPLES / "periodic_layer_3d.toml").replace(
        packing={"n_columns": 6, "n_depth": 6, "n_rows": 5}, numerics={"mode": "serial"},
        run={"steps": 200_000})
    rt = runtime.init("cpu", "f64", threads=2)
    try:
        sim = Simulation(cfg, rt)
        assert sim.wall_names == ("bottom",)  # x and y wrap: no side walls
        result = sim.run()
        carried = 0.0
        for _ in range(SAMPLES):
            sim.advance(SAMPLE_EVERY)
            carried += float(sim.wall("bottom").force_vector[2]) / SAMPLES
        stats = summarise(sim.snapshot())
    finally:
        ti.reset()
    weight = stats["total_weight"]
    print(f"{sim.n} spheres after {result.steps} steps: the floor "
          f"carries {carried:.8g} N of {weight:.8g} N ({carried / weight - 1:+.2e}); packing "
          f"{stats['packing_fraction']:.4f}, coordination {stats['mean_coordination']:.3f}")
    assert result.steps == 200_000
    assert carried == pytest.approx(weight, rel=1e-4)
    assert stats["side_wall_force_z"] == 0.0
