#!/usr/bin/env python3
"""Janssen's column: lower the floor under a settled column, then fit Janssen's law.

    python apps/deposit.py --scene column --out out/column          # the settled column
    python apps/janssen.py --from out/column --out out/janssen      # cycle, settle, analyse

Reads ``checkpoint.npz`` of the settled run in --from, lowers the floor by --floor-depth m
over --ramp-steps steps and settles (taichi_dem.study.wall_friction: the grains slide down
the walls, which mobilises the wall friction upward, as Janssen assumes; ``--method
gravity`` cycles g -> --low g -> g instead, which measured too weak), writes ``final.npz``
(the floor shifted back to y = 0) into --out and then everything
``apps/stress.py --janssen`` writes (stress maps, stress against depth, the Janssen fit,
stress.json). Exit status: 0 done, 2 bad input, 3 the run was stopped by a guard.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run from a clone, uninstalled

from taichi_dem.errors import ConfigError, SimulationError  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--from", dest="source", required=True, help="folder of a settled run")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--method", choices=("floor", "gravity"), default="floor",
                   help="lower the floor (default) or cycle the gravity")
    p.add_argument("--floor-depth", type=float, default=1e-4, help="floor lowered by, m")
    p.add_argument("--low", type=float, default=0.5, help="unloaded gravity, fraction of g")
    p.add_argument("--ramp-steps", type=int, default=60_000)
    p.add_argument("--hold-steps", type=int, default=20_000)
    p.add_argument("--threads", type=int, default=None)
    args = p.parse_args(argv)
    try:
        from taichi_dem import io
        from taichi_dem.config import loads_toml
        from taichi_dem.runtime import init
        from taichi_dem.simulation import Simulation
        from taichi_dem.study import wall_friction

        ck_path = Path(args.source) / "checkpoint.npz"
        if not ck_path.is_file():
            raise ConfigError(f"--from {args.source!r}: no checkpoint.npz there (run "
                              f"apps/deposit.py --scene column --out {args.source} first)")
        ck = io.load_checkpoint(ck_path)
        cfg = loads_toml(ck["config_toml"])
        rt = init("cpu", str(ck["precision"]), args.threads)
        sim = Simulation(cfg, rt, io.disks_of_checkpoint(ck))
        io.restore(sim, ck)
        settle_ke = cfg.run.settle_ke or 1e-14
        snapshot_shift = 0.0
        if args.method == "floor":
            _, snapshot_shift = wall_friction.lower_floor(
                sim, args.floor_depth, args.ramp_steps, settle_ke=settle_ke)
        else:
            wall_friction.gravity_cycle(sim, args.low, args.ramp_steps, args.hold_steps,
                                        settle_ke=settle_ke)
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        snap = wall_friction.shift_up(sim.snapshot(), snapshot_shift)
        io.save_state(out / "final.npz", snap, cfg)
        print(f"wrote {out / 'final.npz'}")
        from taichi_dem.render.stress import write_stress_report

        write_stress_report(io.load_state(out / "final.npz"), out, janssen=True, log=print)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except SimulationError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 3
    return 0


if __name__ == "__main__":
    sys.exit(main())
