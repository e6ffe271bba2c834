"""``taichi-dem import DIR --out OUT``: a LAMMPS run of an exported scene, read back.

Reads the frame of the dumps in DIR (the last one, or ``--step``) and writes OUT/final.npz
(docs/FORMATS.md: contacts once each with i < j, wall contacts with taichi_dem's wall ids, the
scene's configuration), OUT/summary.json and the figures force_chains.png, force_pdf.png and
bottom_forces.png, as a taichi_dem run does. ``final.npz`` then works with
``taichi-dem compare --state`` and as the next stage's ``packing.particle_file``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "read a LAMMPS run of an exported scene back into final.npz, summary and figures"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("folder", metavar="DIR", help="the folder `taichi-dem export` wrote "
                                                      "and LAMMPS ran in")
    parser.add_argument("--out", required=True, help="output folder (created)")
    parser.add_argument("--step", type=int, default=None,
                        help="the dumped step to import (default: the last)")
    parser.add_argument("--no-figures", action="store_true", help="only final.npz and "
                        "summary.json")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an earlier final.npz in --out")


def main(args: argparse.Namespace) -> int:
    from ..core.errors import ConfigError
    from ..interop.lammps_dump import MissingFileError
    from ..interop.lammps_import import import_run

    out = Path(args.out)
    try:
        if (out / "final.npz").exists() and not args.overwrite:
            raise ConfigError(f"{str(out)!r} already holds a final.npz; choose another --out "
                              f"or pass --overwrite")
        s = import_run(args.folder, out, args.step, figures=not args.no_figures)
    except MissingFileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 4
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: {exc.filename or out}: {exc.strerror or exc}", file=sys.stderr)
        return 4
    def g(key: str) -> str:  # NaN was written as null
        return "n/a" if s.get(key) is None else f"{s[key]:.4g}"

    print(f"step {s['steps']}: {s['n_particles']} disks, {s['n_contacts']} contacts, packing "
          f"fraction {g('packing_fraction')}, floor {g('bottom_wall_force_y')} N and side "
          f"walls {g('side_wall_force_y')} N of the weight {g('total_weight')} N; wrote "
          f"{out / 'final.npz'}")
    return 0
