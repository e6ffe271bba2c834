"""An mp4 writer for RGB frames: imageio's ffmpeg plugin, libx264, yuv420p (plays everywhere).

The imageio-ffmpeg wheel ships its own ffmpeg binary, so no system ffmpeg is needed
(the project's machine has none; the movies are written with the wheel's binary).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

# imageio's quality scale runs 0..10 (10 best); 7 keeps disk edges sharp at moderate size.
_QUALITY = 7


class MovieWriter:
    """Write frames (H, W, 3) uint8 to an mp4 file, one ``append`` per frame.

    ``MovieWriter(path, fps=20)``; use as a context manager or call ``close()`` (idempotent).
    The file is opened at the first frame: a writer that receives no frame writes nothing, and
    ``close()`` with zero frames removes any partial file it started. All frames must share
    one shape, with even height and width (yuv420p; :func:`render_disks` makes even frames).

    Interrupts: ``close()`` finalises the mp4 (ffmpeg writes its index at the end), so a run
    stopped by an exception or Ctrl-C inside ``with MovieWriter(...)`` (or whose handler
    calls ``close()``) leaves a playable file holding every frame appended so far. Only a
    process killed outright (SIGKILL, power loss) leaves an unplayable file.

    Attributes: ``path`` (Path), ``fps``, ``n_frames`` (frames written so far).
    """

    def __init__(self, path, fps: float = 20):
        if not fps > 0:
            raise ValueError(f"fps must be > 0; got {fps}")
        self.path = Path(path)
        self.fps = fps
        self.n_frames = 0
        self._writer = None
        self._shape = None
        self._closed = False
        self._started_file = False

    def _open(self) -> None:
        import imageio.v2 as imageio  # deferred: importing the plugin costs ~0.1 s

        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._started_file = True
        self._writer = imageio.get_writer(
            self.path,
            format="FFMPEG",
            mode="I",
            fps=self.fps,
            codec="libx264",
            pixelformat="yuv420p",
            quality=_QUALITY,
            macro_block_size=2,  # even sizes only; the default (16) would rescale frames
        )

    def append(self, frame: np.ndarray) -> None:
        """Append one frame, shape (H, W, 3), dtype uint8, H and W even."""
        if self._closed:
            raise ValueError(f"MovieWriter for {self.path} is closed")
        frame = np.asarray(frame)
        if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
            raise ValueError(f"frame must be (H, W, 3) uint8; got {frame.shape} {frame.dtype}")
        if frame.shape[0] % 2 or frame.shape[1] % 2:
            raise ValueError(f"frame height and width must be even (yuv420p); got {frame.shape}")
        if self._shape is None:
            self._shape = frame.shape
            self._open()
        elif frame.shape != self._shape:
            raise ValueError(f"frame shape {frame.shape} differs from the first {self._shape}")
        self._writer.append_data(frame)
        self.n_frames += 1

    def close(self) -> None:
        """Finalise the file (idempotent). With zero frames, leave no file behind."""
        if self._closed:
            return
        self._closed = True
        writer, self._writer = self._writer, None
        try:
            if writer is not None:
                writer.close()
        finally:
            if self.n_frames == 0 and self._started_file and self.path.exists():
                os.remove(self.path)

    def __enter__(self) -> MovieWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()

    def __del__(self):
        # Last resort for writers dropped without close(): finalise what was written.
        if not getattr(self, "_closed", True):
            try:
                self.close()
            except Exception:  # noqa: BLE001 - never raise from a finaliser
                pass
