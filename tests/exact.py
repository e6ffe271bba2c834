"""Exact serial-mode states: the guard of engine refactors (``assets/exact_serial.npz``,
compiled as production runs are; ``assets/exact_serial_suite.npz``, compiled as the suite
compiles).

    python -m tests.exact            # compare the current engine with both stored sets
    python -m tests.exact --write    # store new states (only after a deliberate change of the
                                     # arithmetic, said so in the commit message)
    python -m tests.exact --write-suite   # store the suite-compile set alone, once the
                                          # production set is identical

A refactor of the engine must leave the serial mode's arithmetic unchanged to the last bit:
these end states are compared with ``==``, not within a tolerance. They validate nothing (the
physics tests do); they only prove that a reorganisation reorganised and changed nothing.
Each variant exercises another compiled path: the paper lattice for 20,000 steps (3,600
disks, the first collisions and rebuilds), every integrator, mixed precision, the model
switches off, an open orifice (walls with a gap, disks parked as they leave), and a small
lattice renumbered by cell as it falls (taichi_dem/engine/reorder.py).

Two compiles, two stored sets. Production runs compile with Taichi's advanced IR optimisation,
which changes the arithmetic at round-off (other fused and folded operations), so the bits
depend on the compile. From an empty kernel cache that compile takes 13 - 30 s a variant
against 3 - 5 s without it (measured 2026-12-23: 157 s for the nine, the largest single cost
of a cold suite), so tests/test_exact.py checks every variant under the suite's compile
(``assets/exact_serial_suite.npz``, generated from the engine that reproduced the production
set to the bit) and the PRODUCTION_CHECKED variant under the production compile as well. This
command checks all nine under both.
"""

import sys
from pathlib import Path

import numpy as np

from .helpers import production_compile, suite_compile

ASSETS = Path(__file__).resolve().parents[1] / "assets"
EXACT = ASSETS / "exact_serial.npz"  # compiled as production runs are
EXACT_SUITE = ASSETS / "exact_serial_suite.npz"  # compiled as the suite compiles
# The variant the suite also checks under the production compile: the paper lattice, the
# production path (collisions, rebuilds); each further one costs 15 - 20 s of a cold suite.
PRODUCTION_CHECKED = ("paper_20k",)
KEYS = ("pos", "vel", "omega", "contact_force", "wall_force")
SMALL = {"n_columns": 10, "n_rows": 12}


def variants() -> dict[str, tuple[str, dict, int, tuple | None]]:
    """name -> (precision, config changes, steps, orifice (x0, x1) or None)."""
    dt = 5.0e-6
    small = {"packing": SMALL, "run": {"seed": 7}}
    return {
        "paper_20k": ("f64", {"run": {"seed": 3}}, 20_000, None),
        "euler": ("f64", {**small, "run": {"seed": 7, "integrator": "euler"}}, 6_000, None),
        "pverlet": ("f64", {**small, "run": {"seed": 7, "integrator": "pverlet"}}, 6_000, None),
        "gear5": ("f64", {**small, "run": {"seed": 7, "integrator": "gear5", "dt": dt / 4}},
                  12_000, None),
        "mixed": ("mixed", small, 6_000, None),
        "switches_off": ("f64", {**small, "model": {"rotation": False, "wall_friction": False,
                                                    "global_damping": False}}, 6_000, None),
        "no_friction": ("f64", {**small, "model": {"friction": False}}, 6_000, None),
        "orifice": ("f64", {"packing": {"n_columns": 10, "n_rows": 6}, "run": {"seed": 7}},
                    30_000, (0.07, 0.13)),
        # the disks renumbered by cell every 2 table builds (the others never: they guard
        # the step's arithmetic in the lattice's own order)
        "sorted": ("f64", {**small, "numerics": {"sort_every": 2}}, 6_000, None),
    }


def run(name: str, production: bool = True) -> dict:
    """End state of one variant in serial mode (``ti.init`` and ``ti.reset`` around it),
    compiled as production runs are, or (``production=False``) as the suite compiles."""
    import taichi as ti

    from taichi_dem import config
    from taichi_dem.engine.backend import runtime
    from taichi_dem.engine.simulation import Simulation

    precision, changes, steps, orifice = variants()[name]
    with production_compile() if production else suite_compile():
        rt = runtime.init("cpu", precision, threads=2)
    try:
        sort_every = changes.get("numerics", {}).get("sort_every", 0)
        cfg = config.preset("paper").replace(**changes).replace(
            numerics={"mode": "serial", "sort_every": sort_every})
        sim = Simulation(cfg, rt, orifice_edges=orifice is not None)
        if orifice is not None:
            sim.set_orifice(*orifice)
        sim.advance(steps)
        snap = sim.snapshot()
        return {k: np.asarray(snap[k]) for k in KEYS}
    finally:
        ti.reset()


def main(argv) -> int:
    failed = False
    for path, production in ((EXACT, True), (EXACT_SUITE, False)):
        states = {f"{name}.{k}": v for name in variants()
                  for k, v in run(name, production).items()}
        if "--write" in argv or ("--write-suite" in argv and not production and not failed):
            np.savez_compressed(path, **states)
            print(f"wrote {path} ({path.stat().st_size} bytes)")
            continue
        ref = np.load(path)
        bad = [k for k in states if not np.array_equal(states[k], ref[k])]
        print(f"{path.name}: " + ("identical" if not bad else f"differ: {bad}"))
        failed |= bool(bad)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
