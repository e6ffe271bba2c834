"""Angle of repose: disks poured onto the floor of a wide box from a narrow stream form a heap.

The scene (examples/repose.toml) gives the disks (its lattice's sizes, docs/MODEL.md 1.1)
and the box; this module pours them in small batches onto the middle of the floor, away
from the side walls, lets the heap settle, and measures its flanks
(:func:`taichi_dem.analysis.repose.repose_angle`). The floor is rough by default: one row
of the scene's disks, held in place (:meth:`Simulation.hold`), side by side from wall to
wall, as heap experiments and simulations glue grains to the base. On the flat floor a
heap of disks with no rolling resistance never forms: the bottom disks roll away.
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
from taichi_dem.setup.scene import Disks, seeded

MUS = (0.1, 0.3, 0.5)
MU_ROLLS = (0.0, 0.05, 0.1)


# The pour: batches of BATCH_COLUMNS x BATCH_ROWS disks on the scene's lattice pitch, started
# Pour.speed downward with their bottom Pour.gap mean diameters above the heap's top, each
# once the one before has fallen clear: a stream onto the apex, as from a hopper.
BATCH_COLUMNS, BATCH_ROWS = 8, 2
# Disks slower than this, and than half the pour speed, count for the heap's top (the
# falling stream is faster), m/s.
RESTING_SPEED = 0.3
POLL_STEPS = 500  # steps between looks for room to pour
# The rough base's disks stand this fraction of the smallest radius apart: never touching
# each other (no contacts between held disks), too close for a disk to fall between.
BASE_GAP = 0.01


def pour_sizes(cfg: SceneConfig) -> np.ndarray:
    """Radii of the disks to pour: the scene's seeded disks' (exactly round(large_fraction N)
    large, seeded shuffle, docs/MODEL.md 1.1), a small and a large one first (the first
    batch fixes the radii that later batches may have)."""
    r = seeded(cfg).radius
    first = [int(np.argmin(r)), int(np.argmax(r))]
    return np.concatenate([r[first], np.delete(r, first)])


@dataclass(frozen=True)
class Pour:
    """How the batches start: ``speed`` downward (m/s), ``gap`` (mean diameters) between
    their bottom and the resting heap's top. The defaults land a batch at about 0.7 m/s; a
    harder pour (1 m/s from 4 diameters, about 1.5 m/s at landing) spreads the heap into a
    skirt and halves its angle (docs/GALLERY.md)."""

    speed: float = 0.2
    gap: float = 1.5

    def __post_init__(self):
        if not (self.speed >= 0.1 and self.gap >= 1):
            raise ValueError(f"pour speed {self.speed} m/s, gap {self.gap} diameters: need a "
                             "speed >= 0.1 m/s (slower batches would pass for the resting "
                             "heap) and a gap >= 1 diameter")

    @property
    def resting_speed(self) -> float:
        """Disks slower than this count for the heap's top, m/s."""
        return min(RESTING_SPEED, 0.5 * self.speed)


def rough_base(cfg: SceneConfig, radius: np.ndarray, rng) -> tuple[np.ndarray, np.ndarray]:
    """A row of disks on the floor from wall to wall: positions (n, 2) and radii (n,), m.
    Their radii are drawn at random from ``radius`` (the poured disks': the base has the
    heap's two sizes in its proportions), each resting on the floor (y = r), BASE_GAP r_min
    apart; the last gap is spread over the row so that it ends on the right wall."""
    width = cfg.packing.box_width
    gap = BASE_GAP * float(radius.min())
    r = rng.choice(radius, size=int(np.ceil(width / (2 * radius.min()))) + 1)
    right = np.cumsum(2 * r + gap) - gap  # the right edge of each disk, from x = 0
    n = int(np.searchsorted(right, width, side="right"))
    r = r[:n]
    spread = (width - right[n - 1]) / max(n - 1, 1)  # >= 0: widen each gap a little
    x = np.cumsum(2 * r + gap + spread) - (gap + spread) - r
    return np.stack([x, r], axis=1), r


def _batch(cfg: SceneConfig, radius: np.ndarray, y_bottom: float, rng, speed: float) -> tuple:
    """Positions and velocities of one batch centred on the box's middle (m, m/s)."""
    k = np.arange(len(radius))
    pitch = cfg.packing.pitch
    x = 0.5 * cfg.packing.box_width + (k % BATCH_COLUMNS - 0.5 * (BATCH_COLUMNS - 1)) * pitch
    y = y_bottom + (k // BATCH_COLUMNS + 0.5) * pitch
    noise = cfg.packing.max_initial_speed * rng.uniform(-1.0, 1.0, (len(k), 2))
    return np.stack([x, y], axis=1), noise + np.array([0.0, -speed])


def _stream_top(sim, x_mid: float, half_width: float, resting: float) -> tuple[float, float]:
    """(top of the resting heap under the pour, top of anything in the pour's column), m."""
    view = sim.state_view()
    on = view.active
    pos = view.pos[on]
    top = pos[:, 1] + view.radius[on]
    under = np.abs(pos[:, 0] - x_mid) < half_width
    slow = np.linalg.norm(view.vel[on], axis=1) < resting
    heap = top[under & slow]
    return (float(heap.max()) if heap.size else 0.0,
            float(top[under].max()) if under.any() else 0.0)


def check_box(cfg: SceneConfig) -> None:
    """Refuse a box with no room for a heap (ValueError naming the keys)."""
    p = cfg.packing
    if p.box_width < 2 * (BATCH_COLUMNS + 2) * p.pitch or not p.box_height > 0:
        raise ValueError(f"packing.box_width = {p.box_width} m, box_height = {p.box_height} m:"
                         " a heap needs a wide box (say 3 m) and a set height (say 1 m)")


def pour_heap(cfg: SceneConfig, rt, log=print, pour: Pour = Pour(), rough: bool = True):
    """Pour the scene's disks in batches (module constants) into the middle of the box,
    onto a rough base (:func:`rough_base`: disks ``0 .. n_base - 1``, held) or, with
    ``rough=False``, the flat floor, then let the heap settle. Returns
    ``(sim, settled, n_base, floor)``, ``floor`` the base's mean top (m; 0 when flat);
    ``run.steps`` caps pour and settling together, ``run.settle_ke`` (trimmed, per poured
    disk: the held base's zero energies are not counted in the mean) ends the settling."""
    from taichi_dem.engine.simulation import Simulation

    p = cfg.packing
    radius = pour_sizes(cfg)
    n, per = len(radius), BATCH_COLUMNS * BATCH_ROWS
    check_box(cfg)
    rng = np.random.default_rng(cfg.run.seed)
    d_mean = 2.0 * float(radius.mean())
    half = 0.5 * BATCH_COLUMNS * p.pitch + d_mean
    base_pos, base_r = rough_base(cfg, radius, rng) if rough else (np.zeros((0, 2)),
                                                                    np.zeros(0))
    nb = len(base_r)
    floor = float(np.mean(2 * base_r)) if nb else 0.0
    base_top = float(np.max(2 * base_r)) if nb else 0.0
    pos, vel = _batch(cfg, radius[:per], base_top + pour.gap * d_mean, rng, pour.speed)
    first = Disks(np.concatenate([base_pos, pos]), np.concatenate([np.zeros((nb, 2)), vel]),
                  np.zeros(nb + per), np.concatenate([base_r, radius[:per]]),
                  (p.box_width, p.box_height))
    sim = Simulation(cfg, rt, first, spare=n - per, log=log)
    sim.hold(np.arange(nb))
    poured = per
    while poured < n and sim.step < cfg.run.steps:
        sim.advance(POLL_STEPS)
        heap_top, column_top = _stream_top(sim, 0.5 * p.box_width, half, pour.resting_speed)
        y_bottom = heap_top + pour.gap * d_mean
        if y_bottom + BATCH_ROWS * p.pitch > p.box_height:
            raise ValueError(f"packing.box_height = {p.box_height} m: the heap ({heap_top:.3g}"
                             " m) leaves no room above it to pour; raise box_height")
        if column_top < y_bottom - 0.2 * d_mean:  # the last batch has fallen clear
            k = min(per, n - poured)
            pos, vel = _batch(cfg, radius[poured:poured + k], y_bottom, rng, pour.speed)
            sim.activate(np.arange(nb + poured, nb + poured + k), pos, vel,
                         radius[poured:poured + k])
            poured += k
    log(f"poured {poured} of {n} disks by step {sim.step}"
        + (f", onto a base of {nb} held disks" if nb else ", onto the flat floor"))
    left = cfg.run.steps - sim.step
    settle_ke = cfg.run.settle_ke * n / (n + nb)  # the mean over the poured disks alone
    settled = poured == n and left > 0 and sim.run(left, settle_ke=settle_ke).settled
    return sim, settled, nb, floor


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
    n_base: int = 0  # held base disks: indices 0 .. n_base - 1 of the saved state

    def row(self) -> dict:
        a = self.angle
        return {"mu": self.mu, "mu_roll": self.mu_roll, "angle_deg": a.angle_deg,
                "spread_deg": a.spread_deg, "left_deg": a.left.angle_deg,
                "right_deg": a.right.angle_deg, "left_strips": int(a.left.x.size),
                "right_strips": int(a.right.x.size), "height_m": a.height,
                "peak_x_m": a.peak_x, "steps": self.steps, "settled": self.settled,
                "trimmed_ke_per_disk": self.trimmed_ke_per_disk,
                "wall_time_s": self.wall_time_s, "touches_side_wall": self.touches_side_wall,
                "n_base": self.n_base, "floor_m": a.floor}


def settle_heap(cfg: SceneConfig, rt, out: Path | None = None, log=print,
                pour: Pour = Pour(), rough: bool = True) -> HeapRun:
    """Pour and settle one heap (:func:`pour_heap`), measure it over the poured disks (the
    base's top the floor); with ``out``, write its ``final.npz`` there (base included)."""
    from taichi_dem.files import io

    start = time.perf_counter()
    sim, settled, nb, floor = pour_heap(cfg, rt, log, pour, rough)
    wall = time.perf_counter() - start
    snap = sim.snapshot()
    if out is not None:
        io.save_state(Path(out) / "final.npz", snap, cfg)
    pos, radius = snap["pos"][nb:], snap["radius"][nb:]
    width = float(snap["box"][0])
    # Disks within one diameter of a side wall: the heap was not free to spread.
    near_wall = bool(np.any((pos[:, 0] < 3 * radius) | (pos[:, 0] > width - 3 * radius)))
    ke = sim.trimmed_ke_per_disk() * (len(snap["radius"])) / max(len(radius), 1)
    run = HeapRun(cfg.material.mu, cfg.material.mu_roll,
                  repose_angle(pos, radius, floor=floor), sim.step, settled, ke, wall,
                  near_wall, nb)
    log(f"mu = {run.mu:g}, mu_roll = {run.mu_roll:g}: {run.angle.angle_deg:.2f} +- "
        f"{run.angle.spread_deg:.2f} deg after {run.steps} steps "
        f"({'settled' if run.settled else 'NOT settled'}, {wall:.0f} s)")
    return run


def sweep(cfg: SceneConfig, rt, out: Path, mus=MUS, mu_rolls=MU_ROLLS, log=print,
          pour: Pour = Pour(), rough: bool = True) -> list[HeapRun]:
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
            runs.append(settle_heap(one, rt, folder, log, pour, rough))
            write_table(out / "repose.json", cfg, runs, pour, rough)
    return runs


def write_table(path: Path, cfg: SceneConfig, runs: list[HeapRun], pour: Pour = Pour(),
                rough: bool = True) -> Path:
    """The sweep's rows as JSON, with the scene's size and the measuring band."""
    from taichi_dem.analysis import repose

    doc = {"scene": cfg.name, "n_disks": cfg.packing.n_columns * cfg.packing.n_rows,
           "pour_speed": pour.speed, "pour_gap": pour.gap,
           "floor": "rough base (held disks)" if rough else "flat",
           "band": [repose.LOW, repose.HIGH], "strip_diameters": repose.STRIP_DIAMETERS,
           "runs": [r.row() for r in runs]}
    Path(path).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    return Path(path)
