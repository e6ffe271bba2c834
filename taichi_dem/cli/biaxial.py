"""The biaxial test: consolidate a sample between servo walls, shear it with the lid.

    taichi-dem biaxial --out out/biaxial                 # dense and loose, mu 0.5
    taichi-dem biaxial --out out/biaxial --mu 0.3 --loose-only

Writes into --out: ``biaxial_<sample>.csv`` (step, axial and volumetric strain, sigma_1,
sigma_3, friction angle), ``biaxial.json`` (the settings, the consolidation steps, the peak
and residual friction angles, the volumetric strains, the inertial number, wall times),
``biaxial.png`` (the curves) and ``run.log``. The method: taichi_dem.study.biaxial. Exit
status: 0 done, 2 bad input, 3 a guard stopped the run (a servo wall lost its sample).
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import asdict, replace
from pathlib import Path

from ..core.errors import ConfigError
from . import EXIT_OK, runlog

HELP = "the biaxial test: servo walls consolidate a sample, the lid shears it"


def configure(p) -> None:
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--mu", type=float, default=0.5, help="disk-disk friction in the shear")
    p.add_argument("--n", type=int, default=20, help="disks per side of the lattice")
    p.add_argument("--strain", type=float, default=0.15, help="final axial strain")
    p.add_argument("--strain-rate", type=float, default=0.05, help="axial strain rate, 1/s")
    p.add_argument("--confining", type=float, default=1.0e4, help="confining stress, N/m")
    p.add_argument("--integral-time", type=float, default=0.0,
                   help="the side walls' servo integral time T_i, s (0: proportional)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--dense-only", action="store_true")
    g.add_argument("--loose-only", action="store_true")
    p.add_argument("--seed", type=int, default=0,
                   help="run.seed: another random placement of the sample's disks")
    p.add_argument("--threads", type=int, default=None)


def main(args) -> int:
    import taichi as ti

    from ..engine.backend.runtime import init
    from ..engine.simulation import Simulation
    from ..render.biaxial import curves
    from ..study import biaxial

    if not (0.0 < args.strain < 0.5 and args.strain_rate > 0 and args.confining > 0
            and args.n >= 4 and args.mu >= 0 and args.seed >= 0 and args.integral_time >= 0):
        raise ConfigError("biaxial: need 0 < --strain < 0.5, --strain-rate > 0, "
                          "--confining > 0, --n >= 4, --mu >= 0, --seed >= 0, "
                          "--integral-time >= 0")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log = runlog.log_function()
    base = biaxial.Biaxial(n_columns=args.n, n_rows=args.n, mu=args.mu, strain=args.strain,
                           strain_rate=args.strain_rate, confining=args.confining,
                           seed=args.seed, integral_time=args.integral_time)
    samples = [s for s in ("dense", "loose")
               if not (args.dense_only and s == "loose") and not (args.loose_only and
                                                                  s == "dense")]
    report, runs = {"settings": asdict(base)}, {}
    for name in samples:
        b = replace(base, dense=name == "dense")
        t0 = time.perf_counter()
        rt = init("cpu", "f64", args.threads)
        try:
            sim = Simulation(biaxial.scene(b), rt, log=log)
            steps = biaxial.consolidate(sim, b, log)
            log(f"{name}: consolidated in {steps} steps")
            rows = biaxial.shear(sim, b, log)
            inertial = biaxial.inertial_number(b, sim)
        finally:
            ti.reset()
        runs[f"{name} (mu {b.mu:g})"] = rows
        with (out / f"biaxial_{name}.csv").open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        report[name] = {"consolidation_steps": steps, "inertial_number": inertial,
                        "wall_s": time.perf_counter() - t0, **biaxial.friction_angles(rows)}
        log(f"{name}: {json.dumps(report[name])}")
    curves(runs, out / "biaxial.png", f"biaxial test, {args.n}x{args.n} disks, "
           f"confining {args.confining:g} N/m")
    (out / "biaxial.json").write_text(json.dumps(report, indent=1))
    return EXIT_OK
