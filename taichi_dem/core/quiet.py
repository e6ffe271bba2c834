"""Taichi's own console lines, silenced for a quiet run (``taichi-dem -q``). No Taichi here:
the switch has to be set before Taichi is imported.

Taichi 1.7 prints its banner ("[Taichi] version 1.7.4, llvm ...") when it is imported,
unless the environment variable ``ENABLE_TAICHI_HEADER_PRINT`` is false
(taichi/_lib/utils.py), and "[Taichi] Starting on arch=x64" with ``print`` at every
``ti.init``, whatever its log level (taichi/lang/misc.py). :func:`silence_taichi` sets the
variable (processes started after inherit it: bench's workers, the study's pool), and
:func:`taichi_dem.engine.backend.runtime.init` drops the Starting line while it is set.
"""

from __future__ import annotations

import contextlib
import os

BANNER_SWITCH = "ENABLE_TAICHI_HEADER_PRINT"
_OFF = ("false", "0", "f")  # what Taichi reads as off


def taichi_silenced() -> bool:
    """Whether Taichi's banner is switched off (so its Starting line is dropped too)."""
    return os.environ.get(BANNER_SWITCH, "True").lower() in _OFF


@contextlib.contextmanager
def silence_taichi(on: bool = True):
    """Within: Taichi's banner and Starting lines are off (``on``), as the variable was after."""
    before = os.environ.get(BANNER_SWITCH)
    if on:
        os.environ[BANNER_SWITCH] = "0"
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(BANNER_SWITCH, None)
        else:
            os.environ[BANNER_SWITCH] = before
