"""The golden deposition: a short seeded f64 deposition on the CPU whose end state is stored in
``assets/golden_deposition.npz`` (test_golden.py compares every engine change against it).

    python -m tests.golden            # compare the current engine with the stored state
    python -m tests.golden --write    # store new golden states (after a deliberate change)
    python -m tests.golden --write-suite   # store the suite-compile state alone

10 x 12 disks of the paper's lattice (its two radii, contact law, damping and dt, seed 7), the
first 6,000 steps (0.03 s) of their fall: the lattice's touching pairs push apart and spin
the disks up (to 75 rad/s), a few reach the floor. It is that short because a deposition is
chaotic: a change in the last bit (another summation order: team and parallel modes) grows
to 8e-9 m by step 6,000 and to 4e-5 m by step 8,000, once the disks collide. Over these
6,000 steps a 1 % change of k_n or mu moves the disks by 1e-3 m, 1e4 times the tolerance.

Two stored states, one a compile: ``assets/golden_deposition.npz`` as production runs
compile, ``assets/golden_deposition_suite.npz`` as the suite compiles (no advanced IR
optimisation). The compiles differ at round-off, and by step 6,000 that has grown to 6.5e-5 m,
past the tolerance, so each compile has its own state. The suite compares with its own (the
production compile of the three modes took 30 s of a cold suite; tests/test_exact.py guards
the production compile to the bit); this command compares both.
"""

import sys
from pathlib import Path

import numpy as np

from .helpers import production_compile, suite_compile

ASSETS = Path(__file__).resolve().parents[1] / "assets"
GOLDEN = ASSETS / "golden_deposition.npz"  # compiled as production runs are
GOLDEN_SUITE = ASSETS / "golden_deposition_suite.npz"  # compiled as the suite compiles
STEPS = 6_000
KEYS = ("pos", "vel", "omega", "contact_i", "contact_j", "contact_force")


def golden_config(**material):
    from taichi_dem import config

    cfg = config.preset("paper").replace(
        packing={"n_columns": 10, "n_rows": 12}, run={"seed": 7, "steps": STEPS})
    return cfg.replace(material=material) if material else cfg


def run(mode: str = "serial", threads: int = 2, production: bool = False, **material) -> dict:
    """End state of the golden deposition (``ti.init`` and ``ti.reset`` around it), compiled
    as the suite compiles, or as production runs do (``production=True``)."""
    import taichi as ti

    from taichi_dem.engine.backend import runtime
    from taichi_dem.engine.simulation import Simulation

    with production_compile() if production else suite_compile():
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
    for path, production in ((GOLDEN, True), (GOLDEN_SUITE, False)):
        state = run(production=production)
        if "--write" in argv or ("--write-suite" in argv and not production):
            np.savez_compressed(path, **state)
            print(f"wrote {path} ({path.stat().st_size} bytes, "
                  f"{len(state['contact_i'])} contacts)")
            continue
        ref = np.load(path)
        for k in ("pos", "vel", "omega"):
            print(f"{path.name} {k}: largest difference {np.max(np.abs(state[k] - ref[k])):.3g}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
