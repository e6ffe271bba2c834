"""Copy the example scenes and the OVITO render script out of the installed package.

    taichi-dem examples my_examples               # the scenes and the render script
    taichi-dem deposit --scene my_examples/polydisperse.toml
    python my_examples/render_trajectory_ovito.py out/small_frames/trajectory frame.png

A pip install carries no clone's examples/ or apps/: the package holds its own copy
(taichi_dem/examples_data, package data; a clone's examples/*.toml and
apps/render_trajectory_ovito.py are links to it). DIR gets every scene file (*.toml: the
silo, the heaps, the piston, the periodic layer, ...; docs/GALLERY.md) and
render_trajectory_ovito.py; files already there are kept unless --overwrite.

Exit status: 0 done; 2 bad input (DIR is a file, or already holds one of the files and
--overwrite was not given); 4 a file could not be written.
"""

from __future__ import annotations

import argparse
import shutil
from importlib import resources
from pathlib import Path

from ..core.errors import ConfigError
from . import EXIT_OK, runlog

HELP = "copy the example scene files and the OVITO render script into a folder"
RENDER_SCRIPT = "render_trajectory_ovito.py"


def data_folder() -> Path:
    """The package's folder of examples (scene files and the render script)."""
    return Path(str(resources.files("taichi_dem") / "examples_data"))


def example_files() -> list[Path]:
    """The files ``taichi-dem examples`` copies: the scenes, then the render script."""
    folder = data_folder()
    return sorted(folder.glob("*.toml")) + [folder / RENDER_SCRIPT]


def example_scene(name: str) -> str:
    """``examples/<name>`` where this folder has it (a clone), else the package's copy."""
    local = Path("examples") / name
    return str(local) if local.is_file() else str(data_folder() / name)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("folder", metavar="DIR", help="where to copy them (created)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace files of the same names already in DIR")


def main(args: argparse.Namespace) -> int:
    """Errors raise (ConfigError 2, OSError 4): cli.main maps them to codes."""
    folder = Path(args.folder)
    files = example_files()
    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"DIR {str(folder)!r}: a file, not a folder; name a folder to copy "
                          f"the examples into")
    there = [f.name for f in files if (folder / f.name).exists()]
    if there and not args.overwrite:
        raise ConfigError(f"DIR {str(folder)!r} already holds {', '.join(there)}; choose "
                          f"another folder or pass --overwrite to replace them")
    folder.mkdir(parents=True, exist_ok=True)
    for f in files:
        shutil.copyfile(f, folder / f.name)
    runlog.log_function()(
        f"wrote {len(files) - 1} scene files ({', '.join(f.name for f in files[:-1])}) and "
        f"{RENDER_SCRIPT} into {folder}; e.g. taichi-dem deposit --scene "
        f"{folder / 'polydisperse.toml'}")
    return EXIT_OK
