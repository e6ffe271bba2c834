"""``taichi-dem``: the parser, the subcommand table and the exit codes.

A subcommand is a module (``SUBCOMMANDS``) with ``HELP: str`` (one line), ``configure(parser)``
(adds its own arguments) and ``main(args) -> int`` (the exit code). Its module is imported
only to build its own parser, so ``taichi-dem --help`` imports no subcommand, and
``taichi-dem X --help`` only X (no Taichi). A module that is missing from this build is
reported as such, with exit code 5, without breaking the others.

Shared options come from parent parsers (``SHARED``): every subcommand gets ``-v/--verbose``,
``-q/--quiet`` and ``--version``; those that run a scene in this process (deposit,
interactive, compare) also ``--scene`` and ``--arch``, ``--precision``, ``--threads``,
``--no-progress``. The others take neither: bench's ``--threads`` and ``--precision`` are
lists of configurations to time, the study chooses its own scenes, export takes its scene as
a positional argument. A module may redefine a shared option (its own wins).

``-q`` also silences Taichi's own lines, its banner on import and "Starting on arch=..." at
``ti.init`` (taichi_dem.core.quiet: an environment variable set before Taichi is imported).

Exceptions a subcommand raises become exit codes here (``EXIT_CODES``, and the table in
README.md): ConfigError 2, SimulationError 3, OSError 4, KeyboardInterrupt 130, anything
else 1 with the traceback in run.log.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from ..core.quiet import silence_taichi
from . import (
    EXIT_CODES,
    EXIT_INPUT,
    EXIT_INTERNAL,
    EXIT_RUN,
    EXIT_SIGNAL,
    EXIT_SYSTEM,
    EXIT_UNAVAILABLE,
    runlog,
)

PROG = "taichi-dem"

SUBCOMMANDS = {
    "deposit": "taichi_dem.cli.deposit",
    "interactive": "taichi_dem.cli.interactive",
    "compare": "taichi_dem.cli.compare",
    "speed-accuracy": "taichi_dem.cli.speed_accuracy",
    "bench": "taichi_dem.cli.bench",
    "export": "taichi_dem.cli.export",
    "import": "taichi_dem.cli.import_run",
    "stress": "taichi_dem.cli.stress",
    "janssen": "taichi_dem.cli.janssen",
    "beverloo": "taichi_dem.cli.beverloo",
    "biaxial": "taichi_dem.cli.biaxial",
    "close-packing": "taichi_dem.cli.close_packing",
    "repose": "taichi_dem.cli.repose",
    "examples": "taichi_dem.cli.examples",
}

# Shared option groups of each subcommand (besides -v/-q/--version, which all have).
SHARED = {
    "deposit": ("scene", "runtime"),
    "interactive": ("scene", "runtime"),
    "compare": ("scene", "runtime"),  # the DEM run made when no --state is given
    "speed-accuracy": (),
    "bench": (),
    "export": (),  # its scene is a positional argument (export SCENE DIR)
    "import": (),
    "stress": (),
    "janssen": (),  # its scene and precision come from the checkpoint it continues
    "biaxial": (),  # the study builds its own scene
    "close-packing": (),  # the study builds its own scene
    "beverloo": ("scene", "runtime"),  # one runtime for the fill and every discharge
    "repose": ("scene", "runtime"),
    "examples": (),  # its folder is a positional argument (examples DIR)
}

# One line each for `taichi-dem --help`, which imports no subcommand: each module's HELP
# (its own --help shows that; tests/test_cli.py checks the two agree).
SUMMARY = {
    "deposit": "run a deposition: a pile settling under gravity, movie, figures, checkpoints",
    "interactive": "the live window: the pile, its force chains, mouse and sliders",
    "compare": "a DEM pile against the q-model, the alpha-model and a photoelastic image",
    "speed-accuracy": "the speed-accuracy study: stability map, cost against error, physics "
                      "switches",
    "bench": "taichi_dem against LAMMPS on the same scenes: timings, scaling, profiles",
    "export": "write a scene as a LAMMPS run (deck, data, dumps of pair and wall forces) for a "
              "cluster",
    "import": "read a LAMMPS run of an exported scene back into final.npz, summary and figures",
    "stress": "stress, fabric and Janssen's law of a settled state (final.npz, ours or LAMMPS's)",
    "janssen": "Janssen's column: lower the floor under a settled column, settle, fit Janssen's "
               "law",
    "biaxial": "the biaxial test: servo walls consolidate a sample, the lid shears it",
    "close-packing": "random close packing: equal spheres squeezed by a servo lid, released, "
                     "at rest",
    "beverloo": "Beverloo's law: a 2D silo discharged through slots of several widths, flow "
                "rates, fit",
    "repose": "angle of repose: heaps poured on a floor, swept over mu and mu_roll, flanks "
              "fitted",
    "examples": "copy the example scene files and the OVITO render script into a folder",
}

OUT_OF_MEMORY = ("out of memory (a smaller scene, fewer numerics.contact_slots, or "
                 "--precision mixed needs less)")


def _version() -> str:
    import taichi_dem

    return f"taichi_dem {taichi_dem.__version__}"


def _exit_table() -> str:
    import textwrap

    rows = [textwrap.fill(text, 88, initial_indent=f"  {code:>3}  ", subsequent_indent=" " * 7)
            for code, text in EXIT_CODES]
    return "exit codes (every subcommand):\n" + "\n".join(rows)


def _parents() -> dict[str, argparse.ArgumentParser]:
    common = argparse.ArgumentParser(add_help=False)
    loud = common.add_mutually_exclusive_group()
    loud.add_argument("-v", "--verbose", action="store_true",
                      help="also debug messages on the console")
    loud.add_argument("-q", "--quiet", action="store_true",
                      help="only warnings and errors on the console (no progress line, no "
                           "Taichi banner); run.log still gets everything")
    common.add_argument("--version", action="version", version=_version())
    scene = argparse.ArgumentParser(add_help=False)
    scene.add_argument("--scene", default=None,
                       help="paper, small (the default), frictionless, column, spheres, "
                            "spheres-small, or a scene .toml file")
    rt = argparse.ArgumentParser(add_help=False)
    from ..config import PRECISIONS

    rt.add_argument("--arch", default="cpu",
                    help="Taichi backend: cpu (default), gpu, cuda, vulkan, metal, ...; a GPU "
                         "that is not there is an error, never a silent CPU run")
    rt.add_argument("--precision", default="f64", choices=PRECISIONS,
                    help="f64 (default), mixed (f64 positions, velocities, spins and "
                         "overlaps; f32 forces and springs), f32")
    rt.add_argument("--threads", type=int, default=None, help="CPU threads (default: all)")
    rt.add_argument("--no-progress", action="store_true",
                    help="no progress line (stderr), the other messages as usual")
    return {"common": common, "scene": scene, "runtime": rt}


def _load(name: str):
    """The subcommand's module, or None where this build lacks it (see ``_missing``)."""
    return None if _missing(name) else importlib.import_module(SUBCOMMANDS[name])


def _missing(name: str) -> str | None:
    """Why the subcommand cannot be loaded here (its module, or a package it needs, is not
    installed), or None when it can."""
    path = SUBCOMMANDS[name]
    try:
        importlib.import_module(path)
    except ModuleNotFoundError as exc:
        if exc.name and path.startswith(exc.name):  # the module itself
            return f"its module {path} is not installed"
        return f"its module {path} needs {exc.name!r}, which is not installed"
    return None


def build_parser(wanted: str | None = None) -> argparse.ArgumentParser:
    """The whole parser; only ``wanted``'s module is imported (its arguments)."""
    parser = argparse.ArgumentParser(
        prog=PROG, description="taichi_dem: a Taichi discrete element simulator for 2D "
        "granular media.\nEach subcommand has its own help: taichi-dem deposit --help.",
        epilog=_exit_table() + "\n\nrun.log: a subcommand with an output folder (--out) "
        "writes one there:\nthe command line, versions, git revision and every message.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", metavar="SUBCOMMAND",
                                title="subcommands")
    parents = _parents()
    for name in SUBCOMMANDS:
        module = _load(name) if name == wanted else None
        text = getattr(module, "HELP", None) or SUMMARY.get(name, "")
        doc = (getattr(module, "__doc__", None) or "").strip()
        p = sub.add_parser(name, help=text, description=doc or text, conflict_handler="resolve",
                           parents=[parents["common"]]
                           + [parents[g] for g in SHARED.get(name, ())],
                           formatter_class=argparse.RawDescriptionHelpFormatter,
                           epilog=f"exit codes: the table in `{PROG} --help`")
        if module is not None:
            module.configure(p)
        p.set_defaults(_module=module)
    return parser


def _wanted(argv: list[str]) -> str | None:
    """The subcommand named on the command line (the first word that is one)."""
    return next((a for a in argv if a in SUBCOMMANDS), None)


def run(module, args, log) -> int:
    """The subcommand's exit code; its exceptions mapped to the exit codes above."""
    from ..core.errors import ConfigError, SimulationError

    try:
        return int(module.main(args))
    except ConfigError as exc:
        log.error(str(exc))
        return EXIT_INPUT
    except SimulationError as exc:
        log.error(str(exc))
        return EXIT_RUN
    except OSError as exc:
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        log.error(f"{where}{exc.strerror or exc}")
        return EXIT_SYSTEM
    except MemoryError:
        log.error(OUT_OF_MEMORY)
        return EXIT_INPUT
    except KeyboardInterrupt:
        log.error("interrupted before the run could stop cleanly (Ctrl-C before the run "
                  "started, or three times); files in the output folder are as the last "
                  "complete write left them")
        return EXIT_SIGNAL["SIGINT"]
    except Exception as exc:  # noqa: BLE001 - a bug: say so, keep the traceback in run.log
        log.error(f"internal error, please report it with the traceback (in run.log, or on "
                  f"the console with -v): {type(exc).__name__}: {exc}", exc_info=True)
        return EXIT_INTERNAL


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    name = _wanted(argv)
    why = _missing(name) if name is not None else None
    if why:
        print(f"error: subcommand {name} is not available in this build ({why})",
              file=sys.stderr)
        return EXIT_UNAVAILABLE
    parser = build_parser(name)
    args = parser.parse_args(argv)  # usage errors: exit 2, from argparse
    if args.command is None:
        parser.error(f"name a subcommand: {', '.join(SUBCOMMANDS)} (or --help)")
    session = runlog.start(1 if args.verbose else -1 if args.quiet else 0)
    log = session.log
    try:
        session.header(argv)
        if getattr(args, "out", None):
            session.use_folder(args.out)
        log.debug(f"arguments: {vars(args)}")
        # -q silences Taichi too: its banner is printed when Taichi is first imported, which
        # a subcommand does only inside its main (docs/ARCHITECTURE.md, "Lazy imports").
        with silence_taichi(args.quiet):
            code = run(args._module, args, log)
        session.file_only(f"exit code {code}")
        return code
    finally:
        runlog.stop()
