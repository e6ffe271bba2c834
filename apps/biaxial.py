#!/usr/bin/env python3
"""`taichi-dem biaxial` from a clone, uninstalled: `python apps/biaxial.py --help`."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this clone's taichi_dem first

from taichi_dem.cli.main import main as _main  # noqa: E402


def main(argv=None) -> int:
    return _main(["biaxial", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
