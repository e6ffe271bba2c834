#!/usr/bin/env python3
"""Headless deposition: a pile of disks settling under gravity, with movie and figures.

    python apps/deposit.py                      # the small scene, a few seconds
    python apps/deposit.py --scene paper        # docs/MODEL.md, 1.6: 3600 disks, 300,000 steps
    python apps/deposit.py --scene my.toml --arch gpu --out out/mine
    python apps/deposit.py --resume out/mine    # continue a run stopped by Ctrl-C

Writes into --out: movie.mp4, initial.png, settled.png, force_chains.png, force_pdf.png,
bottom_forces.png, final.npz, summary.json and checkpoint.npz (docs/FORMATS.md).

Exit status: 0 done (or settled); 2 bad input (the message says which value and why);
3 a run-time guard stopped the run (the message names the likely cause and the last good
checkpoint); 4 a file could not be read or written; 130 / 143 interrupted by SIGINT / SIGTERM
(a checkpoint and every output of the state reached were written: --resume continues).
"""

from __future__ import annotations

import argparse
import functools
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a clone, uninstalled

from taichi_dem.config import INTEGRATORS, PRECISIONS, load_scene  # noqa: E402
from taichi_dem.errors import ConfigError, SimulationError  # noqa: E402

EXIT_OK, EXIT_INPUT, EXIT_GUARD, EXIT_IO = 0, 2, 3, 4
EXIT_SIGNAL = {"SIGINT": 130, "SIGTERM": 143}  # 128 + signal number, as a shell reports it
# Options that define the run: a resumed run takes them from its checkpoint.
RUN_OPTIONS = ("scene", "steps", "dt", "integrator", "frames", "seed", "settle_ke",
               "dump_every")


def parse(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scene", default=None,
                   help="paper, small (default), frictionless, column, or a scene .toml file")
    p.add_argument("--arch", default="cpu", help="cpu, gpu, cuda, vulkan, metal, ...")
    p.add_argument("--precision", default="f64", choices=PRECISIONS)
    p.add_argument("--threads", type=int, default=None, help="CPU threads (default: all)")
    p.add_argument("--steps", type=int, help="override run.steps")
    p.add_argument("--dt", type=float, help="override run.dt, s")
    p.add_argument("--integrator", choices=INTEGRATORS, help="override run.integrator")
    p.add_argument("--frames", type=int, help="movie frames over the run (0: no movie)")
    p.add_argument("--seed", type=int, help="override run.seed")
    p.add_argument("--settle-ke", type=float,
                   help="stop once the trimmed kinetic energy per disk is below this, J")
    p.add_argument("--dump-every", type=int, help="steps between trajectory dumps: LAMMPS "
                   "and VTK files in OUT/trajectory (0: none; sets output.dump_every)")
    p.add_argument("--out", default=None, help="output folder (default: out/<scene>)")
    p.add_argument("--renderer", default="mpl", choices=("mpl", "ggui"))
    p.add_argument("--colour-by", default="size", choices=("size", "speed"))
    p.add_argument("--checkpoint-every", type=int, default=0, help="steps between checkpoints")
    p.add_argument("--checkpoint-minutes", type=float, default=10.0,
                   help="wall-clock minutes between checkpoints (default 10)")
    p.add_argument("--overwrite", action="store_true", help="replace results already in --out")
    p.add_argument("--resume", metavar="DIR", help="continue the run checkpointed in DIR")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    return p.parse_args(argv)


def _run(args, log) -> dict:
    from taichi_dem.deposition import Options, deposit

    opts = Options(arch=args.arch, precision=args.precision, threads=args.threads,
                   renderer=args.renderer, colour_by=args.colour_by, overwrite=args.overwrite,
                   checkpoint_every=args.checkpoint_every,
                   checkpoint_every_s=args.checkpoint_minutes * 60.0, progress=not args.quiet)
    if args.resume:
        given = [f"--{k.replace('_', '-')}" for k in RUN_OPTIONS if getattr(args, k) is not None]
        given += ["--out"] if args.out else []
        if given:
            raise ConfigError(f"--resume {args.resume}: continues the run exactly as its "
                              f"checkpoint configured it; drop {', '.join(given)}")
        return deposit(None, args.resume, opts, resume=True, log=log)
    cfg = load_scene(args.scene or "small")
    run = {k: v for k, v in (("steps", args.steps), ("dt", args.dt), ("seed", args.seed),
                             ("integrator", args.integrator), ("frames", args.frames),
                             ("settle_ke", args.settle_ke)) if v is not None}
    if run:
        cfg = cfg.replace(run=run)
    if args.dump_every is not None:
        cfg = cfg.replace(output={"dump_every": args.dump_every})
    out = Path(args.out) if args.out else Path("out") / cfg.name
    return deposit(cfg, out, opts, log=log)


def main(argv=None) -> int:
    args = parse(argv)
    log = functools.partial(print, flush=True)
    try:
        summary = _run(args, log)
    except (ConfigError, SimulationError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT if isinstance(exc, ConfigError) else EXIT_GUARD
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_IO
    except MemoryError:
        print("error: out of memory (a smaller scene, fewer numerics.contact_slots, or "
              "--precision mixed needs less)", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("error: interrupted before the run could stop cleanly (Ctrl-C before the run "
              "started, or three times); files in --out are as the last complete write left "
              "them", file=sys.stderr)
        return EXIT_SIGNAL["SIGINT"]
    keys = ("n_particles", "steps", "wall_time_s", "particle_steps_per_s", "n_contacts",
            "mean_coordination", "packing_fraction", "force_tail_beta", "force_tail_beta_local",
            "fractal_dimension")
    print("  ".join(f"{k}={summary.get(k):.4g}" if isinstance(summary.get(k), float)
                    else f"{k}={summary.get(k)}" for k in keys), flush=True)
    if summary.get("interrupted"):
        return EXIT_SIGNAL.get(summary.get("interrupted_by"), EXIT_SIGNAL["SIGINT"])
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
