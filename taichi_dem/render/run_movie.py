"""The movie of a deposition run, and its continuation on resume: the frames of the
interrupted run up to its checkpoint are copied into a new file, which replaces the old one
when the resumed run closes it (:mod:`taichi_dem.runs.deposition`). Every movie is written
beside its name and renamed over it when closed, as the checkpoints are: a run that fails to
write (a full disk) discards it, and leaves no cut-off movie behind."""

from __future__ import annotations

from pathlib import Path

import numpy as np

MOVIE_TMP = ".writing.tmp.mp4"  # the movie being written, renamed over movie.mp4 when closed


def open_movie(path: Path, fps: int, resume: bool, frames_written: int, log):
    """A writer for the run's movie; on resume, one that first holds the earlier frames."""
    from .movie import MovieWriter

    if not resume or frames_written == 0:
        return _RenamingMovie(MovieWriter(_temporary(path), fps=fps), path)
    try:
        return _reopen_movie(path, fps, frames_written)
    except Exception as exc:  # noqa: BLE001 - a damaged mp4 costs its frames, not the run
        log(f"warning: the earlier movie {path} cannot be read ({type(exc).__name__}); the "
            f"resumed movie holds only the frames from here on")
        return _RenamingMovie(MovieWriter(_temporary(path), fps=fps), path)


def _temporary(path: Path) -> Path:
    return path.with_name(path.stem + MOVIE_TMP)


def _reopen_movie(path: Path, fps: int, frames_written: int):
    """A new writer holding the first ``frames_written`` frames of an earlier, interrupted
    run's movie (those up to its checkpoint; frames past it are rendered again)."""
    import imageio.v2 as imageio

    from .movie import MovieWriter

    reader = imageio.get_reader(path, format="FFMPEG")
    movie = MovieWriter(_temporary(path), fps=fps)
    try:
        for k, f in enumerate(reader):
            if k >= frames_written:
                break
            movie.append(np.asarray(f)[..., :3])
    finally:
        reader.close()
    return _RenamingMovie(movie, path)


class _RenamingMovie:
    """Writes beside the old movie and replaces it on close."""

    def __init__(self, movie, path):
        self.movie, self.path = movie, path

    @property
    def n_frames(self) -> int:
        return self.movie.n_frames

    def append(self, frame):
        self.movie.append(frame)

    def close(self):
        self.movie.close()
        if self.movie.path.exists():
            self.movie.path.replace(self.path)

    def discard(self):
        """Close and delete what was written (a write failed: the file may be cut off)."""
        try:
            self.movie.close()
        except OSError:
            pass
        self.movie.path.unlink(missing_ok=True)
