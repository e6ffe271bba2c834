"""Console and ``run.log`` logging of the ``taichi-dem`` command, through ``logging``.

Every message a subcommand prints goes through the ``taichi_dem.cli`` logger: INFO and DEBUG
to stdout, warnings and errors to stderr as ``warning: ...`` / ``error: ...``. ``-v`` shows
DEBUG on the console, ``-q`` only warnings and errors. The file ``run.log`` in the run's
output folder always gets INFO and above, with a timestamp, after a header: the command
line, the versions of taichi_dem, taichi, numpy and Python, and the git revision of the
package's source tree.

The file is appended to (a resumed or repeated run adds its own section). It is opened only
once its folder exists, which the subcommand itself creates: records logged before then are
held and written when it opens, so a run refused before it made its folder writes no file
(its error is on the console only). Taichi's own banner and the progress line are written
by Taichi and by taichi_dem.engine.progress straight to the console, not here; ``-q`` turns
both off (taichi_dem.core.quiet, and no progress line).
"""

from __future__ import annotations

import logging
import shlex
import subprocess
import sys
import time
from pathlib import Path

LOGGER = "taichi_dem.cli"
LOG_FILE = "run.log"
_HEADER = "file_only"  # a record attribute: the header and the exit code go to the file only


def logger() -> logging.Logger:
    return logging.getLogger(LOGGER)


def log_function():
    """A ``log(msg)`` callable for library code (taichi_dem.runs.deposition takes one): INFO,
    or WARNING for a message that starts with ``warning:``."""
    log = logger()

    def emit(msg) -> None:
        text = str(msg)
        head = text.lstrip("\n")
        if head.lower().startswith("warning:"):
            log.warning(head[len("warning:"):].lstrip())
        else:
            log.info(text)

    return emit


class _Console(logging.Handler):
    """stdout below WARNING, stderr from WARNING; looks the streams up at each record, so
    a replaced sys.stdout (pytest's capture) is honoured."""

    def __init__(self, level: int):
        super().__init__(level)
        self.addFilter(lambda r: not getattr(r, _HEADER, False))

    def emit(self, record: logging.LogRecord) -> None:
        try:
            msg = record.getMessage()
            if record.levelno >= logging.WARNING:
                stream = sys.stderr
                msg = f"{'error' if record.levelno >= logging.ERROR else 'warning'}: {msg}"
            else:
                stream = sys.stdout
            if record.exc_info and self.level <= logging.DEBUG:
                msg += "\n" + logging.Formatter().formatException(record.exc_info)
            stream.write(msg + "\n")
            stream.flush()
        except Exception:  # noqa: BLE001 - logging must never stop a run
            self.handleError(record)


class _FileFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        stamp = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(record.created))
        lines = record.getMessage().strip("\n").splitlines() or [""]
        if record.exc_info:
            lines += self.formatException(record.exc_info).splitlines()
        return "\n".join(f"{stamp} {record.levelname:<7} {ln}" for ln in lines)


class DeferredFile(logging.Handler):
    """``run.log`` in a folder that may not exist yet: records wait in memory until it
    does (checked at each record and at close)."""

    def __init__(self):
        super().__init__(logging.INFO)
        self.setFormatter(_FileFormatter())
        self.folder: Path | None = None
        self.held: list[logging.LogRecord] = []
        self.stream = None

    @property
    def path(self) -> Path | None:
        return None if self.folder is None else self.folder / LOG_FILE

    def use_folder(self, folder) -> None:
        if self.stream is None:
            self.folder = Path(folder)

    def _open(self) -> bool:
        if self.stream is None and self.folder is not None and self.folder.is_dir():
            try:
                self.stream = self.path.open("a", encoding="utf-8")
            except OSError:
                self.folder = None  # an unwritable folder: the console has every message
                self.held.clear()
                return False
            for rec in self.held:
                self.stream.write(self.format(rec) + "\n")
            self.held.clear()
        return self.stream is not None

    def emit(self, record: logging.LogRecord) -> None:
        try:
            if self._open():
                self.stream.write(self.format(record) + "\n")
                self.stream.flush()
            else:
                self.held.append(record)
        except Exception:  # noqa: BLE001
            self.handleError(record)

    def close(self) -> None:
        try:
            self._open()
            if self.stream is not None:
                self.stream.close()
        finally:
            self.stream, self.held = None, []
            super().close()


class Session:
    """The handlers of one ``taichi-dem`` invocation; ``close`` removes them."""

    def __init__(self, verbosity: int = 0):
        self.log = logger()
        self.log.setLevel(logging.DEBUG)
        self.log.propagate = False
        level = logging.DEBUG if verbosity > 0 else logging.WARNING if verbosity < 0 \
            else logging.INFO
        self.console = _Console(level)
        self.file = DeferredFile()
        for h in (self.console, self.file):
            self.log.addHandler(h)

    def use_folder(self, folder) -> None:
        """Write run.log into ``folder`` (once it exists)."""
        self.file.use_folder(folder)
        self.log.debug(f"run log: {Path(folder) / LOG_FILE}")

    def header(self, argv: list[str]) -> None:
        """The command line, versions and git revision, into run.log only."""
        for line in header_lines(argv):
            self.file_only(line)

    def file_only(self, msg: str) -> None:
        self.log.info(msg, extra={_HEADER: True})

    def close(self) -> None:
        for h in (self.console, self.file):
            self.log.removeHandler(h)
            h.close()


_SESSION: Session | None = None


def start(verbosity: int = 0) -> Session:
    global _SESSION
    if _SESSION is not None:
        _SESSION.close()
    _SESSION = Session(verbosity)
    return _SESSION


def stop() -> None:
    global _SESSION
    if _SESSION is not None:
        _SESSION.close()
        _SESSION = None


def use_folder(folder) -> None:
    """For a subcommand: its run.log goes into ``folder`` (no-op outside ``taichi-dem``)."""
    if _SESSION is not None:
        _SESSION.use_folder(folder)


def _version(dist: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(dist)
    except PackageNotFoundError:
        return "not installed"


def git_revision(source: Path | None = None) -> str:
    """``git rev-parse HEAD`` of the package's source tree when that tree is a git checkout
    (its top level holds the package), else "not a git checkout". Never raises."""
    import taichi_dem

    root = (source or Path(taichi_dem.__file__).resolve().parents[1])

    def git(*cmd) -> str:
        done = subprocess.run(["git", "-C", str(root), *cmd], capture_output=True, text=True,
                              timeout=10)
        if done.returncode != 0:
            raise OSError(done.stderr.strip())
        return done.stdout.strip()

    try:
        if Path(git("rev-parse", "--show-toplevel")).resolve() != root.resolve():
            return "not a git checkout"  # an install inside some other repository
        rev = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
        return rev + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.SubprocessError, ValueError):
        return "not a git checkout"


def header_lines(argv: list[str]) -> list[str]:
    import platform

    import taichi_dem

    return [
        "=" * 24 + " taichi-dem " + "=" * 24,
        f"command: {shlex.join(['taichi-dem', *argv])}",
        f"working folder: {Path.cwd()}",
        f"taichi_dem {taichi_dem.__version__} ({Path(taichi_dem.__file__).parent}), "
        f"taichi {_version('taichi')}, numpy {_version('numpy')}, "
        f"python {platform.python_version()} ({sys.executable})",
        f"git revision: {git_revision()}",
    ]
