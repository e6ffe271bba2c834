"""Exact serial-mode states: the guard of engine refactors (``assets/exact_serial.npz``).

    python -m tests.exact            # compare the current engine with the stored states
    python -m tests.exact --write    # store new states (only after a deliberate change of the
                                     # arithmetic, said so in the commit message)

A refactor of the engine must leave the serial mode's arithmetic unchanged to the last bit:
these end states are compared with ``==``, not within a tolerance. They validate nothing (the
physics tests do); they only prove that a reorganisation reorganised and changed nothing.
Each variant exercises another compiled path: the paper lattice for 20,000 steps (3,600
disks, the first collisions and rebuilds), every integrator, mixed precision, the model
switches off, an open orifice (walls with a gap, disks parked as they leave), and a small
lattice renumbered by cell as it falls (taichi_dem/engine/reorder.py).
"""

import sys
from pathlib import Path

import numpy as np

from .helpers import production_compile

EXACT = Path(__file__).resolve().parents[1] / "assets" / "exact_serial.npz"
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


def run(name: str) -> dict:
    """End state of one variant in serial mode (``ti.init`` and ``ti.reset`` around it)."""
    import taichi as ti

    from taichi_dem import config
    from taichi_dem.engine.backend import runtime
    from taichi_dem.engine.simulation import Simulation

    precision, changes, steps, orifice = variants()[name]
    with production_compile():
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
    states = {f"{name}.{k}": v for name in variants() for k, v in run(name).items()}
    if "--write" in argv:
        np.savez_compressed(EXACT, **states)
        print(f"wrote {EXACT} ({EXACT.stat().st_size} bytes)")
        return 0
    ref = np.load(EXACT)
    bad = [k for k in states if not np.array_equal(states[k], ref[k])]
    print("identical" if not bad else f"differ: {bad}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
