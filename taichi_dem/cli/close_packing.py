"""Random close packing: equal spheres squeezed by a servo lid, released, at rest.

    taichi-dem close-packing --out out/close_packing                  # mu 0 and 0.5, seed 0
    taichi-dem close-packing --out out/close_packing --seeds 0,1,2
    taichi-dem close-packing --out out/close_packing --mu 0 --n-side 8 --n-layers 16

Writes into --out: ``close_packing.json`` (the settings; per run the core's packing
fraction, contacts a non-rattler, rattler share, contact histogram, the lid's pressure, the
steps and wall time; per mu their mean and sd over the seeds), ``close_packing.png`` (a
slice through each mu's first packing and the contact histograms), the packings at rest
(``state_mu<mu>_seed<s>.npz``, final.npz's arrays) and ``run.log``. The method:
taichi_dem.study.close_packing. Exit status: 0 done, 2 bad input, 3 not at rest in time.
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..core.errors import ConfigError
from . import EXIT_OK, runlog
from .seeds import parse_seeds

HELP = "random close packing: equal spheres squeezed by a servo lid, released, at rest"


def configure(p) -> None:
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--mu", type=float, action="append", default=None,
                   help="sphere-sphere friction; repeat for several (default: 0 and 0.5)")
    p.add_argument("--seeds", default="0",
                   help="run.seed of each packing: other random placements, e.g. 0,1,2")
    p.add_argument("--n-side", type=int, default=12, help="lattice pitches across the box")
    p.add_argument("--n-layers", type=int, default=28, help="lattice pitches of height")
    p.add_argument("--margin", type=float, default=3.0,
                   help="the core's distance from every wall and the lid, in diameters")
    p.add_argument("--threads", type=int, default=None)


def main(args) -> int:
    import taichi as ti

    from ..engine.backend.runtime import init
    from ..engine.simulation import Simulation
    from ..render.close_packing import figure
    from ..study import close_packing as cp

    seeds = parse_seeds(args.seeds)
    mus = args.mu if args.mu is not None else [0.0, 0.5]
    if not (args.n_side >= 4 and args.n_layers >= 4 and args.margin >= 0
            and all(0 <= m <= 2 for m in mus) and len(set(mus)) == len(mus)):
        raise ConfigError("close-packing: need --n-side >= 4, --n-layers >= 4, --margin >= 0 "
                          "and each --mu in [0, 2], none repeated")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log = runlog.log_function()
    base = cp.ClosePacking(n_side=args.n_side, n_layers=args.n_layers, margin=args.margin)
    report = {"settings": cp.settings(base), "runs": {}, "ensemble": {}}
    panels, histograms = [], {}
    for mu in mus:
        runs = []
        for seed in seeds:
            c = replace(base, mu=mu, seed=seed)
            label = f"mu{mu:g}_seed{seed}"
            t0 = time.perf_counter()
            rt = init("cpu", "f64", args.threads)
            try:
                sim = Simulation(cp.scene(c), rt, log=log)
                steps = cp.compress(sim, c, log)
                state = sim.snapshot()
            finally:
                ti.reset()
            np.savez_compressed(out / f"state_{label}.npz", **state)
            run = {"mu": mu, "seed": seed, **steps, "wall_s": time.perf_counter() - t0,
                   **cp.measure(state, c)}
            report["runs"][label] = run
            runs.append(run)
            log(f"{label}: {json.dumps(run)}")
            # written after each run: a long study stopped midway keeps what it measured
            (out / "close_packing.json").write_text(json.dumps(report, indent=1))
            if seed == seeds[0]:
                panels.append((state, run, f"mu = {mu:g}, seed {seed}: phi {run['fraction']:.3f}"
                                           f", Z {run['contacts']:.2f}"))
        report["ensemble"][f"mu{mu:g}"] = cp.ensemble(runs)
        histograms[f"mu = {mu:g}"] = [r["histogram"] for r in runs]
        log(f"mu {mu:g} over seeds {args.seeds}: {json.dumps(report['ensemble'][f'mu{mu:g}'])}")
    figure(panels, histograms, out / "close_packing.png",
           f"{args.n_side} x {args.n_side} x {args.n_layers} pitches of equal spheres, "
           f"squeezed, released to {base.hold_force:g} N; core {args.margin:g} d from the walls")
    (out / "close_packing.json").write_text(json.dumps(report, indent=1))
    return EXIT_OK
