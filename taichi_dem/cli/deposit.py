"""Headless deposition: a pile of disks settling under gravity, with movie and figures.

    taichi-dem deposit                          # the small scene, a few seconds
    taichi-dem deposit --scene paper            # docs/MODEL.md, 1.6: 3600 disks, 300,000 steps
    taichi-dem deposit --scene my.toml --arch gpu --out out/mine
    taichi-dem deposit --resume out/mine        # continue a run stopped by Ctrl-C

Writes into --out: movie.mp4, initial.png, settled.png, force_chains.png, force_pdf.png,
bottom_forces.png, final.npz, summary.json, checkpoint.npz (docs/FORMATS.md) and run.log;
a scene with ``[[stages]]`` also stage_<k>_<name>.png at each stage's end and, when an
orifice was open, discharge.csv (disks and mass out over time).

Exit status: 0 done (or settled); 2 bad input (the message says which value and why);
3 a run-time guard stopped the run (the message names the likely cause and the last good
checkpoint); 4 a file could not be read or written; 130 / 143 interrupted by SIGINT / SIGTERM
(a checkpoint and every output of the state reached were written: --resume continues).
"""

from __future__ import annotations

from pathlib import Path

from ..config import INTEGRATORS, load_scene
from ..config.run import MODES
from ..core.errors import ConfigError
from . import EXIT_OK, EXIT_SIGNAL, runlog

HELP = "run a deposition: a pile settling under gravity, movie, figures, checkpoints"
# Options that define the run: a resumed run takes them from its checkpoint.
RUN_OPTIONS = ("scene", "steps", "dt", "integrator", "frames", "seed", "settle_ke",
               "dump_every", "thermo_every", "mode")


def configure(p) -> None:
    """Deposit's own options (--scene, --arch, --precision, --threads, -q: cli.main)."""
    p.add_argument("--steps", type=int, help="override run.steps")
    p.add_argument("--dt", type=float, help="override run.dt, s")
    p.add_argument("--integrator", choices=INTEGRATORS, help="override run.integrator")
    p.add_argument("--frames", type=int, help="movie frames over the run (0: no movie)")
    p.add_argument("--seed", type=int, help="override run.seed")
    p.add_argument("--mode", choices=MODES, help="override numerics.mode (serial: the same "
                   "schedule on any load, for a run that must rerun bit for bit; auto picks "
                   "team or serial by a probe of the machine's load)")
    p.add_argument("--settle-ke", type=float,
                   help="stop once the trimmed kinetic energy per disk is below this, J")
    p.add_argument("--dump-every", type=int, help="steps between trajectory dumps: LAMMPS "
                   "and VTK files in OUT/trajectory (0: none; sets output.dump_every)")
    p.add_argument("--thermo-every", type=int, help="steps between thermo.csv rows (0: about "
                   "200 rows a run, the default, whatever --dump-every; sets "
                   "output.thermo_every)")
    p.add_argument("--out", default=None, help="output folder (default: out/<scene>)")
    p.add_argument("--renderer", default="mpl", choices=("mpl", "ggui"))
    p.add_argument("--colour-by", default="size", choices=("size", "speed"))
    p.add_argument("--checkpoint-every", type=int, default=0, help="steps between checkpoints")
    p.add_argument("--checkpoint-minutes", type=float, default=10.0,
                   help="wall-clock minutes between checkpoints (default 10)")
    p.add_argument("--overwrite", action="store_true", help="replace results already in --out")
    p.add_argument("--resume", metavar="DIR", help="continue the run checkpointed in DIR")


def _options(args):
    """The run's Options. Importing the run layer imports Taichi (and prints its banner), so
    it comes after the scene and the arguments are checked: a bad input is one line."""
    from taichi_dem.runs.deposition import Options

    return Options(arch=args.arch, precision=args.precision, threads=args.threads,
                   renderer=args.renderer, colour_by=args.colour_by, overwrite=args.overwrite,
                   checkpoint_every=args.checkpoint_every,
                   checkpoint_every_s=args.checkpoint_minutes * 60.0,
                   progress=not (args.quiet or args.no_progress))


def _run(args, log) -> dict:
    if args.resume:
        given = [f"--{k.replace('_', '-')}" for k in RUN_OPTIONS if getattr(args, k) is not None]
        given += ["--out"] if args.out else []
        if given:
            raise ConfigError(f"--resume {args.resume}: continues the run exactly as its "
                              f"checkpoint configured it; drop {', '.join(given)}")
        opts = _options(args)
        runlog.use_folder(args.resume)
        from taichi_dem.runs.deposition import deposit

        return deposit(None, args.resume, opts, resume=True, log=log)
    cfg = load_scene(args.scene or "small")
    per_stage = [f"--{k.replace('_', '-')}" for k in ("steps", "settle_ke")
                 if getattr(args, k) is not None]
    if cfg.stages and per_stage:
        raise ConfigError(f"{', '.join(per_stage)}: the scene {cfg.name!r} has [[stages]], "
                          "each with its own steps and settle_ke; change them in the scene file")
    run = {k: v for k, v in (("steps", args.steps), ("dt", args.dt), ("seed", args.seed),
                             ("integrator", args.integrator), ("frames", args.frames),
                             ("settle_ke", args.settle_ke)) if v is not None}
    if run:
        cfg = cfg.replace(run=run)
    output = {k: v for k, v in (("dump_every", args.dump_every),
                                ("thermo_every", args.thermo_every)) if v is not None}
    if output:
        cfg = cfg.replace(output=output)
    if args.mode is not None:
        cfg = cfg.replace(numerics={"mode": args.mode})
    out = Path(args.out) if args.out else Path("out") / cfg.name
    opts = _options(args)
    runlog.use_folder(out)
    from taichi_dem.runs.deposition import deposit

    return deposit(cfg, out, opts, log=log)


def main(args) -> int:
    """Errors raise (ConfigError, SimulationError, OSError): cli.main maps them to codes."""
    log = runlog.log_function()
    summary = _run(args, log)
    keys = ("n_particles", "steps", "wall_time_s", "particle_steps_per_s", "n_contacts",
            "mean_coordination", "packing_fraction", "force_tail_beta", "force_tail_beta_local",
            "fractal_dimension")
    log("  ".join(f"{k}={summary.get(k):.4g}" if isinstance(summary.get(k), float)
                  else f"{k}={summary.get(k)}" for k in keys
                  if k in summary))  # a 3D summary has no depth tails nor fractal dimension
    if summary.get("interrupted"):
        return EXIT_SIGNAL.get(summary.get("interrupted_by"), EXIT_SIGNAL["SIGINT"])
    return EXIT_OK

