"""LAMMPS text dumps (``dump custom`` and ``dump local``): find a frame, read its columns.

A dump is a sequence of frames, each ``ITEM: TIMESTEP``, the step, ``ITEM: NUMBER OF ATOMS``
(or ``ENTRIES``), the count, ``ITEM: BOX BOUNDS ...`` and three lines, ``ITEM: ATOMS`` (or
``ENTRIES``) with the column names, then one row per atom or entry. The file is scanned once
for the frames' steps (rows are skipped, not parsed); only the chosen frame is parsed. A file
whose name ends in ``.gz`` is read through Python's gzip (LAMMPS writes one when the dump's
name ends so). A last frame cut short (the run killed, or still writing) leaves the frames
before it readable: only asking for the cut one fails. Every failure is a DumpError naming
the file, the line and what was expected. NumPy only.
"""

from __future__ import annotations

import gzip
import zlib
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
    whole: bool = True  # False: the file ends inside this frame (the last one)


class _CutShortError(Exception):
    """The file ends inside a frame (raised inside :func:`_scan`)."""


def _open(path: Path):
    """The dump as text lines: gzip-decompressed where the name ends in .gz."""
    if path.suffix == ".gz":
        return gzip.open(path, "rt", encoding="utf-8", errors="replace")
    return path.open("r", encoding="utf-8", errors="replace")


def _fail(path: Path, line: int, what: str) -> DumpError:
    return DumpError(f"{str(path)!r} line {line + 1}: {what}; not a LAMMPS text dump of the "
                     f"expected shape (truncated, or binary/gzipped?)")


def _integer(path: Path, line: int, text: str) -> int:
    try:
        return int(text.split()[0])
    except (ValueError, IndexError):
        raise _fail(path, line - 1, f"{text.strip()[:40]!r} is not an integer") from None


def _scan(path: Path) -> list[_Index]:
    """The frames of the file, in order; the last one with ``whole=False`` where the file
    ends inside it (mid-row included: a row without its newline)."""
    frames = []
    try:
        with _open(path) as fh:
            _scan_lines(path, fh, frames)
    except _CutShortError:
        pass
    except gzip.BadGzipFile as exc:
        raise DumpError(f"{str(path)!r}: not readable as gzip ({exc}); a .gz dump must be "
                        f"what LAMMPS wrote") from None
    except (EOFError, zlib.error):  # a .gz cut short (or damaged) after these frames
        if frames and frames[-1].whole:
            frames.append(_Index(-1, 0, -1, whole=False))
    return frames


def _scan_lines(path: Path, fh, frames: list[_Index]) -> None:
    k = -1

    def next_line() -> str:
        nonlocal k
        k += 1
        line = fh.readline()
        if not line.endswith("\n"):
            raise _CutShortError
        return line

    while True:
        k += 1
        line = fh.readline()
        if not line:
            break
        if not line.endswith("\n"):  # the file ends inside this line
            frames.append(_Index(-1, 0, k, whole=False))
            raise _CutShortError
        if not line.strip():
            continue
        if not line.startswith("ITEM: TIMESTEP"):
            raise _fail(path, k, f"expected 'ITEM: TIMESTEP', found {line.strip()[:40]!r}")
        start = len(frames)
        frames.append(_Index(-1, 0, k, whole=False))  # begun: cut short until its last row
        step = _integer(path, k + 1, next_line())
        frames[start] = _Index(step, 0, k, whole=False)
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
        header = k
        frames[start] = _Index(step, rows, header, whole=False)
        for _ in range(rows):
            next_line()
        frames[start] = _Index(step, rows, header)


def steps(path: str | Path) -> list[int]:
    """The steps of the whole frames in the dump, in file order."""
    return [f.step for f in _scan(_existing(path)) if f.whole]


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
    whole = [f for f in frames if f.whole]
    if step is None:
        chosen = frames[-1]
    else:
        hits = [f for f in frames if f.step == step]
        if not hits:
            have = [f.step for f in whole] or ["none"]
            raise DumpError(f"{str(path)!r}: no frame at step {step}; it has steps "
                            f"{have[:5]}{' ...' if len(have) > 5 else ''} to {have[-1]}")
        chosen = hits[-1]
    if not chosen.whole:
        at = f"at step {chosen.step}" if chosen.step >= 0 else "after the last whole one"
        last = (f"the last whole frame is step {whole[-1].step} (--step {whole[-1].step})"
                if whole else "it has no whole frame")
        raise DumpError(f"{str(path)!r}: the frame {at} is cut short (the file ends inside "
                        f"it: the LAMMPS run was stopped or is still writing); {last}")
    with _open(path) as fh:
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


def read_frame_of(paths: list[Path], step: int | None = None) -> Frame:
    """The frame at ``step`` of a dump written in parts (the export's first run, then each
    ``in.resume``: ``paths`` oldest first): from the newest part that has that step, or the
    last frame of the newest part (default). The first part must exist."""
    paths = [Path(p) for p in paths]
    _existing(paths[0])
    parts = [p for p in paths if p.is_file()]
    if step is None or len(parts) == 1:
        return read_frame(parts[-1] if step is None else parts[0], step)
    have = []
    for path in reversed(parts):
        frames = _scan(path)
        if any(f.step == step for f in frames):
            return read_frame(path, step)
        have = [f.step for f in frames if f.whole] + have
    have = sorted(set(have)) or ["none"]
    raise DumpError(f"{str(parts[0])!r} and its {len(parts) - 1} resumed part(s): no frame at "
                    f"step {step}; they have steps {have[:5]}{' ...' if len(have) > 5 else ''} "
                    f"to {have[-1]}")
