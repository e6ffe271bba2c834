"""Angle of repose: a column of disks collapses into a heap on the floor of a wide box.

The scene (examples/repose.toml) is a narrow lattice block, tall against its width; this
module moves it to the middle of the box, away from the side walls, lets it collapse and
settle, and measures the heap's flanks (:func:`taichi_dem.analysis.repose.repose_angle`).
:func:`sweep` repeats that over the friction coefficient (disks and walls alike) and the
rolling-resistance coefficient (docs/MODEL.md, sections 3.3 and 3.8; mu_roll = 0 runs the
paper's law, with no rolling term compiled in). docs/GALLERY.md, "Angle of repose".
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from taichi_dem.analysis.repose import ReposeAngle, repose_angle
from taichi_dem.config import SceneConfig
from taichi_dem.scene import Disks, lattice

MUS = (0.1, 0.3, 0.5)
MU_ROLLS = (0.0, 0.05, 0.1)


def centred_block(cfg: SceneConfig) -> Disks:
    """The scene's lattice (docs/MODEL.md, 1.2) moved right so that it stands in the middle
    of the box: ``packing.box_width`` must leave room on both sides."""
    d = lattice(cfg)
    block = cfg.packing.n_columns * cfg.packing.pitch
    if cfg.packing.box_width < 3.0 * block:
        raise ValueError(f"packing.box_width = {cfg.packing.box_width} m: a heap needs room to "
                         f"spread; set it to at least 3 block widths ({3.0 * block:.3g} m)")
    pos = d.pos + np.array([0.5 * (d.box[0] - block), 0.0])
    return dataclasses.replace(d, pos=pos)


def with_friction(cfg: SceneConfig, mu: float, mu_roll: float) -> SceneConfig:
    """The scene with friction ``mu`` on disks and walls and rolling resistance ``mu_roll``
    (EPSD, the scene's zeta_roll; none at all for mu_roll = 0)."""
    rolling = "epsd" if mu_roll > 0 else "none"
    material = dataclasses.replace(cfg.material, mu=mu, mu_wall=mu, rolling=rolling,
                                   mu_roll=mu_roll if mu_roll > 0 else 0.0)
    return dataclasses.replace(cfg, material=material,
                               name=f"{cfg.name}_mu{mu:g}_roll{mu_roll:g}")


@dataclass(frozen=True)
class HeapRun:
    """One settled heap: its friction, the measured angle, and how the run went."""

    mu: float
    mu_roll: float
    angle: ReposeAngle
    steps: int
    settled: bool
    trimmed_ke_per_disk: float
    wall_time_s: float
    touches_side_wall: bool

    def row(self) -> dict:
        a = self.angle
        return {"mu": self.mu, "mu_roll": self.mu_roll, "angle_deg": a.angle_deg,
                "spread_deg": a.spread_deg, "left_deg": a.left.angle_deg,
                "right_deg": a.right.angle_deg, "left_strips": int(a.left.x.size),
                "right_strips": int(a.right.x.size), "height_m": a.height,
                "peak_x_m": a.peak_x, "steps": self.steps, "settled": self.settled,
                "trimmed_ke_per_disk": self.trimmed_ke_per_disk,
                "wall_time_s": self.wall_time_s, "touches_side_wall": self.touches_side_wall}


def settle_heap(cfg: SceneConfig, rt, out: Path | None = None, log=print) -> HeapRun:
    """Collapse and settle one heap (``run.steps`` at most, ``run.settle_ke`` trimmed), measure
    it; with ``out``, write its ``final.npz`` there."""
    from taichi_dem import io
    from taichi_dem.simulation import Simulation

    sim = Simulation(cfg, rt, centred_block(cfg))
    start = time.perf_counter()
    result = sim.run()
    wall = time.perf_counter() - start
    snap = sim.snapshot()
    if out is not None:
        io.save_state(Path(out) / "final.npz", snap, cfg)
    pos, radius = snap["pos"], snap["radius"]
    width = float(snap["box"][0])
    # Disks within one diameter of a side wall: the heap was not free to spread.
    near_wall = bool(np.any((pos[:, 0] < 3 * radius) | (pos[:, 0] > width - 3 * radius)))
    run = HeapRun(cfg.material.mu, cfg.material.mu_roll, repose_angle(pos, radius), sim.step,
                  result.settled, sim.trimmed_ke_per_disk(), wall, near_wall)
    log(f"mu = {run.mu:g}, mu_roll = {run.mu_roll:g}: {run.angle.angle_deg:.2f} +- "
        f"{run.angle.spread_deg:.2f} deg after {run.steps} steps "
        f"({'settled' if run.settled else 'NOT settled'}, {wall:.0f} s)")
    return run


def sweep(cfg: SceneConfig, rt, out: Path, mus=MUS, mu_rolls=MU_ROLLS, log=print
          ) -> list[HeapRun]:
    """Every (mu, mu_roll) heap of the scene, each written to ``out/<name>/final.npz``, the
    table to ``out/repose.json`` (rewritten after each heap, so a stopped sweep keeps its
    finished rows)."""
    out = Path(out)
    runs: list[HeapRun] = []
    for mu in mus:
        for mu_roll in mu_rolls:
            one = with_friction(cfg, mu, mu_roll)
            folder = out / one.name
            folder.mkdir(parents=True, exist_ok=True)
            runs.append(settle_heap(one, rt, folder, log))
            write_table(out / "repose.json", cfg, runs)
    return runs


def write_table(path: Path, cfg: SceneConfig, runs: list[HeapRun]) -> Path:
    """The sweep's rows as JSON, with the scene's size and the measuring band."""
    from taichi_dem.analysis import repose

    doc = {"scene": cfg.name, "n_disks": cfg.packing.n_columns * cfg.packing.n_rows,
           "band": [repose.LOW, repose.HIGH], "strip_diameters": repose.STRIP_DIAMETERS,
           "runs": [r.row() for r in runs]}
    Path(path).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    return Path(path)
