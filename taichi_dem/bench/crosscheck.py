"""One backend against another by statistics (docs/RELIABILITY.md, section 5): the scenes, the
statistics and the tolerances that the Vulkan test and the GPU check share.

Two runs whose sums are added in another order (CPU serial and parallel mode, CPU and GPU) part
ways within about 0.1 s of a deposition, so they are compared by statistics of the pile, with
the tolerances measured between runs that differ only in round-off (400 disks):
:data:`TOLERANCES`. ``rel`` is relative to the reference, ``weight`` a fraction of the
pile's weight.

The scenes: the ``small`` preset (400 disks, 120,000 steps to settle); the golden start of
tests/golden.py (10 x 12 paper disks, 6,000 steps, compared position by position); and the
*quenched pile*: the ``small`` scene's 400 disks deposited by drop and roll
(:func:`taichi_dem.bench.piles.drop_and_roll`) into its box, then relaxed under gravity with
a strong global damping (``gamma_t = gamma_r = 300 1/s``), at rest within 4,000 steps. It is
the Vulkan test's scene: on lavapipe a step of 400 disks costs about 2 ms, so a deposition
from the lattice (120,000 steps) is out of reach, and an undamped relaxation is still ringing
after 8,000 steps (contacts 532 to 608 over six runs nudged by k * 1e-12 m).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = ROOT / "assets" / "golden_deposition.npz"
GOLDEN_STEPS = 6_000
GOLDEN_TOLERANCE = {"pos": 1e-7, "vel": 1e-4, "omega": 1e-2}  # m, m/s, rad/s (test_golden)
# The GPU check compares the golden start's first 1,000 steps with the CPU's serial run
# (assets/gpu_check_golden.npz): on lavapipe the runs agree bit for bit for 10 steps, differ
# in the last bit by step 100 (another arithmetic's round-off; two Vulkan runs are identical),
# and by 6,000 steps that has grown to 4e-5 m, above what a 1 % stiffer contact moves the
# disks by then; at 1,000 steps, measured here: Vulkan f64 against
# the CPU 0 m, 1.4e-16 m/s, 2.5e-14 rad/s (the CPU's parallel mode 4.5e-17 m, 1.9e-13 m/s,
# 1.1e-12 rad/s), Vulkan mixed against the CPU's mixed 6.9e-10 m, 7.2e-7 m/s, 5.2e-5 rad/s
# (1.2e-9 m, 1.4e-6 m/s, 8.4e-5 rad/s with the f32 velocities of before), and a 1 % stiffer
# contact 2.5e-5 m, 2.5e-2 m/s, 1.4 rad/s.
GPU_GOLDEN = ROOT / "assets" / "gpu_check_golden.npz"
GPU_GOLDEN_STEPS = 1_000
GPU_GOLDEN_TOLERANCE = {  # m, m/s, rad/s: 1e3 to 1e5 x below a 1 % stiffer contact
    "f64": {"pos": 1e-11, "vel": 1e-8, "omega": 1e-6},
    "mixed": {"pos": 2.5e-8, "vel": 3e-5, "omega": 2e-3},  # ~40 x Vulkan's
}

# docs/RELIABILITY.md, section 5 (400 disks): (kind, limit)
TOLERANCES = {
    "packing_fraction": ("rel", 0.005),
    "n_contacts": ("rel", 0.03),
    "mean_coordination": ("rel", 0.03),
    "height_m": ("rel", 0.03),
    "balance": ("weight", 3e-3),  # (floor + side walls) / weight - 1
    "side_share": ("weight", 0.05),  # side walls' share of the weight
}
# Mixed precision is held to the same limits: since its velocities and spins are kept in
# f64, its settled packing no longer moves with how the compiler rounds the f32 arithmetic
# (it moved by 0.3 - 0.4 % either way: docs/RELIABILITY.md, section 5).
QUENCH_DAMPING = 300.0  # 1/s, gamma_t and gamma_r of the quenched pile
QUENCH_STEPS = 4_000


def golden_config(steps: int = GOLDEN_STEPS):
    """The golden start's scene (tests/golden.py): the paper's disks, 10 x 12, seed 7."""
    from .. import config

    return config.preset("paper").replace(
        packing={"n_columns": 10, "n_rows": 12}, run={"seed": 7, "steps": steps})


def small_config(steps: int | None = None):
    from .. import config

    cfg = config.preset("small")
    return cfg if steps is None else cfg.replace(run={"steps": int(steps)})


def quenched_pile(seed: int = 1):
    """(cfg, Disks): the ``small`` scene's disks, deposited by drop and roll into its box (at
    rest, no overlaps, numbered row by row), and the scene with the quenching damping."""
    from ..setup.scene import Disks, initial_disks
    from . import piles

    cfg = small_config().replace(material={"gamma_t": QUENCH_DAMPING,
                                           "gamma_r": QUENCH_DAMPING})
    lattice = initial_disks(cfg)
    pos = piles.drop_and_roll(lattice.radius, lattice.box[0], np.random.default_rng(seed))
    order = piles.row_order(pos, lattice.radius)
    n = len(pos)
    return cfg, Disks(pos[order], np.zeros((n, 2)), np.zeros(n), lattice.radius[order].copy(),
                      lattice.box)


def pile_statistics(snap: dict) -> dict:
    """The compared statistics of a snapshot (Simulation.snapshot()): NumPy only."""
    from ..analysis.summary import summarise
    from .piles import pile_stats

    s = summarise(snap)
    p = pile_stats(snap["pos"], snap["radius"], float(snap["box"][0]))
    weight = s["total_weight"]
    return {
        "n_disks": int(len(snap["radius"])),
        "n_contacts": s["n_contacts"],
        "mean_coordination": s["mean_coordination"],
        "packing_fraction": s["packing_fraction"],
        "height_m": p["height_m"],
        "weight_N": weight,
        "balance": (s["bottom_wall_force_y"] + s["side_wall_force_y"]) / weight - 1.0,
        "side_share": s["side_wall_force_y"] / weight,
    }


def compare(stats: dict, ref: dict, tolerances: dict | None = None) -> list[dict]:
    """One row per compared statistic: value, reference, difference (relative or in weights),
    limit and ok. The disk count and the weight must be equal (exact, docs/RELIABILITY.md)."""
    rows = []
    for key in ("n_disks",):
        rows.append({"key": key, "value": stats[key], "ref": ref[key], "diff": 0.0,
                     "limit": 0.0, "kind": "exact", "ok": stats[key] == ref[key]})
    rows.append({"key": "weight_N", "value": stats["weight_N"], "ref": ref["weight_N"],
                 "diff": abs(stats["weight_N"] / ref["weight_N"] - 1.0), "limit": 1e-6,
                 "kind": "rel", "ok": abs(stats["weight_N"] / ref["weight_N"] - 1.0) <= 1e-6})
    for key, (kind, limit) in (tolerances or TOLERANCES).items():
        v, r = _number(stats[key]), _number(ref[key])
        if v != v or r != r:  # undefined (NaN, or None in JSON): equal only if both are
            diff = 0.0 if (v != v and r != r) else float("inf")
        elif kind == "rel":
            diff = abs(v / r - 1.0) if r else (0.0 if v == r else float("inf"))
        else:
            diff = abs(v - r)
        rows.append({"key": key, "value": v, "ref": r, "diff": diff, "limit": limit,
                     "kind": kind, "ok": bool(diff <= limit)})
    return rows


def _number(v) -> float:
    return float("nan") if v is None else float(v)


def failures(rows: list[dict]) -> list[str]:
    return [f"{r['key']}: {r['value']:.6g} against {r['ref']:.6g} (difference {r['diff']:.3g}"
            f", limit {r['limit']:.3g})" for r in rows if not r["ok"]]


def golden_differences(state: dict, precision: str, path: Path = None) -> dict:
    """Largest |difference| of pos, vel and omega from the stored CPU state of the golden start
    at :data:`GPU_GOLDEN_STEPS` steps in ``precision`` (assets/gpu_check_golden.npz)."""
    ref = np.load(path or GPU_GOLDEN)
    return {k: float(np.max(np.abs(np.asarray(state[k]) - ref[f"{precision}_{k}"])))
            for k in GOLDEN_TOLERANCE}
