"""LAMMPS text dumps (``dump custom`` and ``dump local``): find a frame, read its columns.

A dump is a sequence of frames, each ``ITEM: TIMESTEP``, the step, ``ITEM: NUMBER OF ATOMS``
(or ``ENTRIES``), the count, ``ITEM: BOX BOUNDS ...`` and three lines, ``ITEM: ATOMS`` (or
``ENTRIES``) with the column names, then one row per atom or entry. The file is scanned once
for the frames' steps (rows are skipped, not parsed); only the chosen frame is parsed. Every
failure is a DumpError naming the file, the line and what was expected. NumPy only.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.errors import ConfigError


class DumpError(ConfigError):
    """A dump that cannot be read as the export wrote it."""


class MissingFileError(DumpError):
    """A file of the export folder or of the run is not there or cannot be opened."""


@dataclass(frozen=True)
class Frame:
    step: int
    columns: dict[str, np.ndarray]  # column name -> (rows,) float64
    path: Path

    def column(self, name: str, meaning: str) -> np.ndarray:
        """The column ``name``, or a DumpError that names the file, the column and its use."""
        if name not in self.columns:
            raise DumpError(f"{str(self.path)!r} (step {self.step}): no column {name!r} "
                            f"({meaning}); it has {', '.join(self.columns) or 'none'}. Was "
                            f"it written by the deck of `taichi-dem export`?")
        return self.columns[name]


@dataclass(frozen=True)
class _Index:
    step: int
    rows: int
    header_line: int  # 0-based line of ITEM: ATOMS / ENTRIES


def _fail(path: Path, line: int, what: str) -> DumpError:
    return DumpError(f"{str(path)!r} line {line + 1}: {what}; not a LAMMPS text dump of the "
                     f"expected shape (truncated, or binary/gzipped?)")


def _integer(path: Path, line: int, text: str) -> int:
    try:
        return int(text.split()[0])
    except (ValueError, IndexError):
        raise _fail(path, line - 1, f"{text.strip()[:40]!r} is not an integer") from None


def _scan(path: Path) -> list[_Index]:
    frames = []
    with path.open("r", encoding="utf-8", errors="replace") as fh:
        k = -1

        def next_line() -> str:
            nonlocal k
            k += 1
            line = fh.readline()
            if not line:
                raise _fail(path, k, "file ends inside a frame")
            return line

        while True:
            k += 1
            line = fh.readline()
            if not line:
                break
            if not line.strip():
                continue
            if not line.startswith("ITEM: TIMESTEP"):
                raise _fail(path, k, f"expected 'ITEM: TIMESTEP', found {line.strip()[:40]!r}")
            step = _integer(path, k + 1, next_line())
            if not next_line().startswith("ITEM: NUMBER OF"):
                raise _fail(path, k, "expected 'ITEM: NUMBER OF ATOMS' or 'ENTRIES'")
            rows = _integer(path, k + 1, next_line())
            line = next_line()
            if line.startswith("ITEM: BOX BOUNDS"):
                for _ in range(3):
                    next_line()
                line = next_line()
            if not line.startswith(("ITEM: ATOMS", "ITEM: ENTRIES")):
                raise _fail(path, k, "expected 'ITEM: ATOMS' or 'ITEM: ENTRIES'")
            frames.append(_Index(step, rows, k))
            for _ in range(rows):
                next_line()
    return frames


def steps(path: str | Path) -> list[int]:
    """The steps of the frames in the dump, in file order."""
    return [f.step for f in _scan(_existing(path))]


def _existing(path: str | Path) -> Path:
    path = Path(path)
    if not path.is_file():
        raise MissingFileError(f"{str(path)!r}: no such file (did the LAMMPS run finish, "
                               f"and is this the export folder?)")
    return path


def read_frame(path: str | Path, step: int | None = None) -> Frame:
    """The frame at ``step`` (default: the last one in the file)."""
    path = _existing(path)
    frames = _scan(path)
    if not frames:
        raise DumpError(f"{str(path)!r}: no frames (the run wrote nothing yet?)")
    if step is None:
        chosen = frames[-1]
    else:
        hits = [f for f in frames if f.step == step]
        if not hits:
            have = [f.step for f in frames]
            raise DumpError(f"{str(path)!r}: no frame at step {step}; it has steps "
                            f"{have[:5]}{' ...' if len(have) > 5 else ''} to {have[-1]}")
        chosen = hits[-1]
    with path.open("r", encoding="utf-8", errors="replace") as fh:
        for _ in range(chosen.header_line):
            fh.readline()
        names = fh.readline().split()[2:]
        body = [fh.readline() for _ in range(chosen.rows)]
    if len(set(names)) != len(names):
        raise _fail(path, chosen.header_line, f"repeated column names {names}")
    if chosen.rows == 0:
        table = np.zeros((0, len(names)))
    else:
        try:
            table = np.loadtxt(body, ndmin=2, dtype=np.float64)
        except ValueError as exc:
            raise _fail(path, chosen.header_line, f"rows that are not numbers ({exc})") from None
    if table.shape[1] != len(names):
        raise _fail(path, chosen.header_line, f"{table.shape[1]} values per row for "
                    f"{len(names)} columns")
    return Frame(chosen.step, {n: table[:, c].copy() for c, n in enumerate(names)}, path)
