"""Janssen's column: lower the floor under a settled column, then fit Janssen's law.

    taichi-dem deposit --scene column --out out/column          # the settled column
    taichi-dem janssen --from out/column --out out/janssen      # lower the floor, settle, fit

Reads ``checkpoint.npz`` of the settled run in --from, lowers the floor by --floor-depth m
over --ramp-steps steps and settles (taichi_dem.study.wall_friction: the grains slide down
the walls, which mobilises the wall friction upward, as Janssen assumes; ``--method
gravity`` cycles g -> --low g -> g instead, which measured too weak), writes ``final.npz``
(the floor shifted back to y = 0) into --out and then everything
``taichi-dem stress --janssen`` writes (stress maps, stress against depth, the Janssen fit,
stress.json). Exit status: 0 done, 2 bad input, 3 the run was stopped by a guard (cli.main
maps the exceptions).
"""

from __future__ import annotations

from pathlib import Path

from ..core.errors import ConfigError
from . import EXIT_OK, runlog

HELP = "Janssen's column: lower the floor under a settled column, settle, fit Janssen's law"


def configure(p) -> None:
    p.add_argument("--from", dest="source", required=True, help="folder of a settled run")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--method", choices=("floor", "gravity"), default="floor",
                   help="lower the floor (default) or cycle the gravity")
    p.add_argument("--floor-depth", type=float, default=1e-4, help="floor lowered by, m")
    p.add_argument("--low", type=float, default=0.5, help="unloaded gravity, fraction of g")
    p.add_argument("--ramp-steps", type=int, default=60_000)
    p.add_argument("--hold-steps", type=int, default=20_000)
    p.add_argument("--threads", type=int, default=None)


def main(args) -> int:
    from ..config import loads_toml
    from ..engine.backend.runtime import init
    from ..engine.checkpoint import restore_checkpoint
    from ..engine.simulation import Simulation
    from ..files import io
    from ..setup.scene import disks_of_checkpoint
    from ..study import wall_friction

    first = f"taichi-dem deposit --scene column --out {args.source}"
    ck_path = io.require_input(args.source, "--from", "folder", f"run {first} first") \
        / "checkpoint.npz"
    if not ck_path.is_file():
        raise ConfigError(f"--from {args.source!r}: no checkpoint.npz there (run {first} "
                          f"first)")
    ck = io.load_checkpoint(ck_path)
    cfg = loads_toml(ck["config_toml"])
    rt = init("cpu", str(ck["precision"]), args.threads)
    sim = Simulation(cfg, rt, disks_of_checkpoint(ck), log=runlog.log_function())
    restore_checkpoint(sim, ck)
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
    runlog.use_folder(out)
    log = runlog.log_function()
    snap = wall_friction.shift_up(sim.snapshot(), snapshot_shift)
    io.save_state(out / "final.npz", snap, cfg)
    log(f"wrote {out / 'final.npz'}")
    from ..render.stress import write_stress_report

    write_stress_report(io.load_state(out / "final.npz"), out, janssen=True, log=log)
    return EXIT_OK
