"""``taichi-dem export SCENE DIR``: a production LAMMPS run of a scene, written into DIR.

DIR gets ``in.deposit`` (the deck: the same law and walls as taichi_dem, its differences in
comments; ``--lammps-form`` picks the modern or the 2021 form), ``in.resume`` (on from the
latest restart file), ``data.deposit``, ``scene.toml``, ``export.json`` and a README with the
``mpirun`` line; LAMMPS then writes the dumps of particles, pair forces and wall forces,
restart files and its log there. ``taichi-dem import DIR --out OUT`` reads the run back.

Exit status: 0 done; 2 bad input (a scene, an option, DIR holding an export already); 3
LAMMPS failed (--run); 4 a file could not be written.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from . import EXIT_OK, EXIT_RUN, runlog

HELP = "write a scene as a LAMMPS run (deck, data, dumps of pair and wall forces) for a cluster"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", metavar="SCENE",
                        help="paper, small, frictionless or a scene .toml file")
    parser.add_argument("folder", metavar="DIR", help="the export folder (created)")
    parser.add_argument("--steps", type=int, default=None,
                        help="steps to run (default: the scene's run.steps)")
    parser.add_argument("--dump-every", type=int, default=None,
                        help="steps between dumps; must divide --steps (default: steps / 10)")
    parser.add_argument("--thermo-every", type=int, default=None,
                        help="steps between thermo lines (default: steps / 100)")
    parser.add_argument("--restart-every", type=int, default=None,
                        help="steps between restart files, 0 for none but the final one "
                             "(default: steps / 4)")
    parser.add_argument("--ranks", type=int, default=4,
                        help="MPI ranks for the README's mpirun line and for --run "
                             "(default 4)")
    parser.add_argument("--lammps-form", choices=("modern", "2021", "auto"), default="modern",
                        help="the deck's form of the law: modern (one pair_coeff, damping "
                             "coeff_restitution, fix viscous/sphere: LAMMPS 2023 or later), "
                             "2021 (per atom type, for LAMMPS 29 Sep 2021), or auto (the one "
                             "the lmp here accepts) (default modern)")
    parser.add_argument("--gzip", action="store_true",
                        help="gzipped dumps (particles.dump.gz, ...; LAMMPS built with "
                             "-DLAMMPS_GZIP); import reads them")
    parser.add_argument("--run", action="store_true",
                        help="also run it here now with LAMMPS (lmp, mpirun) on --ranks ranks")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an earlier export in DIR")


def main(args: argparse.Namespace) -> int:
    """Errors raise (ConfigError 2, OSError 4: cli.main maps them); LAMMPS failing under
    --run is exit 3. Messages go through the run's log (-q hides them)."""
    from ..config import load_scene
    from ..core.errors import ConfigError
    from ..interop import lammps_export, lammps_layout

    log = runlog.log_function()
    folder = Path(args.folder)
    cfg = load_scene(args.scene)
    if (folder / lammps_layout.DECK).exists() and not args.overwrite:
        raise ConfigError(f"{str(folder)!r} already holds an export "
                          f"({lammps_layout.DECK}); choose another DIR or pass --overwrite")
    opt = lammps_export.ExportOptions(
        steps=args.steps, dump_every=args.dump_every, thermo_every=args.thermo_every,
        restart_every=args.restart_every, ranks=args.ranks, form=args.lammps_form,
        gzip=args.gzip)
    deck = lammps_export.export(cfg, folder, opt)
    log(f"wrote {deck} and its data, scene and README; on a cluster: cd {folder} && "
        f"mpirun -np {args.ranks} lmp -in {lammps_layout.DECK}")
    if args.run:
        try:
            wall = lammps_export.run_here(folder, args.ranks)
        except RuntimeError as exc:  # LAMMPS itself failed
            runlog.logger().error(str(exc))
            return EXIT_RUN
        log(f"LAMMPS ran in {wall:.1f} s; import with: taichi-dem import {folder} --out OUT")
    return EXIT_OK
