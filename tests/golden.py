"""The golden deposition: a short seeded f64 deposition on the CPU whose end state is stored in
``assets/golden_deposition.npz`` (test_golden.py compares every engine change against it).

    python -m tests.golden            # compare the current engine with the stored state
    python -m tests.golden --write    # store a new golden state (after a deliberate change)

10 x 12 disks of the paper's lattice (its two radii, contact law, damping and dt, seed 7), the
first 6,000 steps (0.03 s) of their fall: the lattice's touching pairs push apart and spin
the disks up (to 75 rad/s), a few reach the floor. It is that short because a deposition is
chaotic: a change in the last bit (another summation order: team and parallel modes) grows
to 8e-9 m by step 6,000 and to 4e-5 m by step 8,000, once the disks collide. Over these
6,000 steps a 1 % change of k_n or mu moves the disks by 1e-3 m, 1e4 times the tolerance.
"""

import sys
from pathlib import Path

import numpy as np

from .helpers import production_compile

GOLDEN = Path(__file__).resolve().parents[1] / "assets" / "golden_deposition.npz"
STEPS = 6_000
KEYS = ("pos", "vel", "omega", "contact_i", "contact_j", "contact_force")


def golden_config(**material):
    from taichi_dem import config

    cfg = config.preset("paper").replace(
        packing={"n_columns": 10, "n_rows": 12}, run={"seed": 7, "steps": STEPS})
    return cfg.replace(material=material) if material else cfg


def run(mode: str = "serial", threads: int = 2, **material) -> dict:
    """End state of the golden deposition (``ti.init`` and ``ti.reset`` around it)."""
    import taichi as ti

    from taichi_dem.engine.backend import runtime
    from taichi_dem.engine.simulation import Simulation

    with production_compile():
        rt = runtime.init("cpu", "f64", threads=threads)
    try:
        cfg = golden_config(**material).replace(numerics={"mode": mode})
        sim = Simulation(cfg, rt)
        sim.advance(STEPS)
        assert sim.mode == mode, sim.mode
        snap = sim.snapshot()
        return {k: snap[k] for k in KEYS}
    finally:
        ti.reset()


def main(argv) -> int:
    state = run()
    if "--write" in argv:
        np.savez_compressed(GOLDEN, **state)
        print(f"wrote {GOLDEN} ({GOLDEN.stat().st_size} bytes, "
              f"{len(state['contact_i'])} contacts)")
        return 0
    ref = np.load(GOLDEN)
    for k in ("pos", "vel", "omega"):
        print(f"{k}: largest difference {np.max(np.abs(state[k] - ref[k])):.3g}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
