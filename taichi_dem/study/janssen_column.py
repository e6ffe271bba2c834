"""Janssen's column over seeds (docs/ANALYSIS.md, section 5): the ``column`` preset deposited
with each seed, its floor lowered and the column settled again, as ``taichi-dem janssen``
does, then measured (:func:`taichi_dem.analysis.janssen.measure_column`). The numbers the doc
quotes are means and sample standard deviations over the seeds
(``python -m taichi_dem.study.docs_numbers --write --expensive`` regenerates them: about
2.5 minutes a seed on one core here).

Beside the fitted K (which only fixes mu_w K, and which the slices' balance fixes whatever
the contacts do) it reads Janssen's assumption off the wall contacts: the fraction of them at
the Coulomb limit in depth bins of ``BIN_D`` mean diameters (1 in every bin if the friction
were fully mobilised).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

SEEDS = (0, 1, 2, 3, 4)
FLOOR_DEPTH = 1e-4  # m, the floor lowered by (taichi-dem janssen's default)
RAMP_STEPS = 60_000
BIN_D = 20  # depth bins of the sliding profile, mean diameters


def settled_column(rt, seed: int, floor_depth: float = FLOOR_DEPTH,
                   ramp_steps: int = RAMP_STEPS) -> dict:
    """The ``column`` preset deposited with ``seed`` (serial mode, until at rest), its floor
    lowered by ``floor_depth`` m and settled: the state as ``taichi-dem janssen`` writes it
    to final.npz (the floor back at y = 0), read back."""
    from taichi_dem import config
    from taichi_dem.engine.simulation import Simulation
    from taichi_dem.files import io
    from taichi_dem.study import wall_friction

    cfg = config.preset("column").replace(run={"seed": int(seed)},
                                          numerics={"mode": "serial"})
    sim = Simulation(cfg, rt)
    sim.run(cfg.run.steps, settle_ke=cfg.run.settle_ke)
    _, shift = wall_friction.lower_floor(sim, floor_depth, ramp_steps,
                                         settle_ke=cfg.run.settle_ke, log=lambda m: None)
    snap = wall_friction.shift_up(sim.snapshot(), shift)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "final.npz"
        io.save_state(path, snap, cfg)
        return dict(io.load_state(path))


def measure(state) -> dict[str, float]:
    """One settled column's scalars: k_full (K fitted with mu_w fully mobilised), k_direct,
    k_wall, mobilised (sum F_t,y / sum F_n at the side walls) and its ratio to mu_w,
    k_mobilised (K fitted with that friction), sliding_pct (% of the wall contacts at the
    Coulomb limit over the fitted heights), sliding_max_pct (its largest value in a depth bin
    of BIN_D diameters), side_share_pct (% of the weight on the side walls), rms_rel_pct (the
    full fit's residual, % of the mean stress)."""
    from taichi_dem.analysis.janssen import measure_column, wall_sliding_profile
    from taichi_dem.analysis.stress import mean_diameter

    m = measure_column(state)
    lo, hi = m.heights
    edges = np.arange(lo, hi + 1e-12, BIN_D * mean_diameter(state))
    fraction, count = wall_sliding_profile(state, m.mu_w, edges)
    return {"k_full": m.fit.k, "k_direct": m.k_direct, "k_wall": m.k_wall,
            "mobilised": m.mobilised, "mobilised_ratio": m.mobilised / m.mu_w,
            "k_mobilised": m.fit_mobilised.k, "sliding_pct": 100.0 * m.sliding,
            "sliding_max_pct": (100.0 * float(np.nanmax(fraction)) if np.any(count)
                                else float("nan")),
            "side_share_pct": 100.0 * m.share.side_share, "rms_rel_pct": 100.0 * m.fit.rms_rel}


def summary(rt, seeds=SEEDS, log=print) -> dict[str, float]:
    """Each measure() key's mean and sample sd over the seeds (``<key>_mean``, ``<key>_sd``),
    each seed's value (``<key>_seed<s>``) and ``n_seeds``."""
    rows = []
    for s in seeds:
        rows.append(measure(settled_column(rt, s)))
        log(f"janssen column seed {s}: " + ", ".join(f"{k} {v:.4g}" for k, v in rows[-1].items()))
    out: dict[str, float] = {"n_seeds": float(len(rows))}
    for key in rows[0]:
        v = np.array([r[key] for r in rows], dtype=float)
        out[f"{key}_mean"] = float(np.mean(v))
        out[f"{key}_sd"] = float(np.std(v, ddof=1)) if len(v) > 1 else float("nan")
        out.update({f"{key}_seed{s}": float(x) for s, x in zip(seeds, v, strict=True)})
    return out
