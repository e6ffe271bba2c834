"""Angle of repose: disks poured into heaps on a floor, swept over mu and mu_roll.

    taichi-dem repose --scene examples/repose.toml --out out/repose
    taichi-dem repose --scene examples/repose.toml --out out/quick --mu 0.3 --mu-roll 0 0.1

The scene's disks (its lattice's sizes) are poured in batches of 8 x 2 onto the middle of
its floor from just above the heap (taichi_dem.study.repose) and settle. The floor is a
rough base, a row of the scene's disks held in place from wall to wall (--flat-floor: the
box's bare floor, where disks with no rolling resistance roll away and form no heap), (the scene's
run.steps at most for pour and settling, its run.settle_ke), once for every
(mu, mu_roll): mu on the disks and the walls alike, mu_roll the EPSD rolling resistance
(docs/MODEL.md 3.8; 0: none compiled in). Each flank's free surface is fitted by a line
(taichi_dem.analysis.repose: strips one mean diameter wide, heights between 20 % and 80 % of
the heap's). Writes into --out: one folder per heap (final.npz, heap.png with the fitted
flanks), repose.json (the table, rewritten after each heap), repose_angles.png (angle
against mu_roll, one line per mu) and repose_summary.png (the steepest heap above the
angles). Exit status: 0 done, 2 bad input, 3 a run-time guard
stopped a run (cli.main maps the exceptions).
"""

from __future__ import annotations

from pathlib import Path

from ..core.errors import ConfigError
from . import EXIT_OK, runlog

HELP = "angle of repose: heaps poured on a floor, swept over mu and mu_roll, flanks fitted"


def configure(p) -> None:
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--mu", type=float, nargs="+", default=None,
                   help="friction coefficients, disks and walls (default 0.1 0.3 0.5)")
    p.add_argument("--mu-roll", type=float, nargs="+", default=None,
                   help="rolling-resistance coefficients (default 0 0.05 0.1)")
    p.add_argument("--pour-speed", type=float, default=0.2,
                   help="downward speed of each poured batch, m/s (default 0.2)")
    p.add_argument("--pour-gap", type=float, default=1.5,
                   help="batches start this many mean diameters above the heap (default 1.5)")
    p.add_argument("--steps", type=int, default=None, help="override run.steps (a cap)")
    p.add_argument("--seed", type=int, default=None,
                   help="override run.seed (the disks' sizes and the pour's noise)")
    p.add_argument("--flat-floor", action="store_true",
                   help="pour onto the bare floor instead of a rough base of held disks")
    p.add_argument("--overwrite", action="store_true", help="replace results in --out")


def main(args) -> int:
    import dataclasses

    from ..config import load_scene
    from ..engine.backend.runtime import init
    from ..files import io
    from ..render.repose import save_angles, save_heap, save_summary
    from ..study import repose

    if args.scene is None:
        raise ConfigError("--scene: give the heap's scene, e.g. --scene examples/repose.toml "
                          "(outside a clone, taichi-dem examples DIR copies it into DIR)")
    cfg = load_scene(args.scene)
    if args.steps is not None:
        if args.steps < 1:
            raise ConfigError(f"--steps {args.steps}: must be a positive number of steps")
        cfg = dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, steps=args.steps))
    if args.seed is not None:
        if args.seed < 0:
            raise ConfigError(f"--seed {args.seed}: must be >= 0")
        cfg = dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, seed=args.seed))
    mus = tuple(args.mu or repose.MUS)
    rolls = tuple(repose.MU_ROLLS if args.mu_roll is None else args.mu_roll)
    if any(m < 0 for m in mus) or any(r < 0 for r in rolls):
        raise ConfigError(f"--mu {list(mus)} --mu-roll {list(rolls)}: coefficients must be "
                          ">= 0")
    try:
        repose.check_box(cfg)
    except ValueError as exc:
        raise ConfigError(f"--scene {args.scene}: {exc}") from None
    try:
        pour = repose.Pour(args.pour_speed, args.pour_gap)
    except ValueError as exc:
        raise ConfigError(f"--pour-speed / --pour-gap: {exc}") from None
    out = Path(args.out)
    if (out / "repose.json").exists() and not args.overwrite:
        raise ConfigError(f"--out {out}: holds a sweep already (repose.json); pass "
                          "--overwrite or another folder")
    io.check_creatable(out)
    rt = init(args.arch, args.precision, args.threads)
    out.mkdir(parents=True, exist_ok=True)  # once the arch is accepted: a refusal makes none
    runlog.use_folder(out)
    log = runlog.log_function()
    try:
        runs = repose.sweep(cfg, rt, out, mus, rolls, log=log, pour=pour,
                            rough=not args.flat_floor)
    except ValueError as exc:  # a box the heap outgrew: the scene's to change
        raise ConfigError(f"--scene {args.scene}: {exc}") from None
    for run in runs:
        name = repose.with_friction(cfg, run.mu, run.mu_roll).name
        state = io.load_state(out / name / "final.npz")
        save_heap(state, run.angle, out / name / "heap.png", run.n_base,
                  f"mu = {run.mu:g}, mu_roll = {run.mu_roll:g}: {run.angle.angle_deg:.1f} "
                  f"+- {run.angle.spread_deg:.1f} deg")
    rows = [r.row() for r in runs]
    save_angles(rows, out / "repose_angles.png")
    steepest = max(runs, key=lambda r: r.angle.angle_deg)
    name = repose.with_friction(cfg, steepest.mu, steepest.mu_roll).name
    save_summary(rows, io.load_state(out / name / "final.npz"), steepest.angle,
                 out / "repose_summary.png", steepest.n_base,
                 f"the steepest heap: mu = {steepest.mu:g}, mu_roll = {steepest.mu_roll:g}")
    log(f"wrote {out / 'repose.json'}, {out / 'repose_angles.png'} and "
        f"{out / 'repose_summary.png'}")
    return EXIT_OK
