"""What the interactive window draws of a live simulation: the disks' colour values (by size,
speed or contact pressure), the force-chain segments, the mouse spring, the orifice.

Pure functions of the engine's state, so the controller (controller.py) stays the run's
controls and the window (window.py) only paints the dict that :func:`frame_view` returns.
"""

from __future__ import annotations

import math

import numpy as np

COLOUR_MODES = ("size", "speed", "pressure")
SPEED_RANGE = (0.0, 1.0)  # m/s, the colour scale of "speed" (as deposition.py's frames)


def contact_pressure(snap: dict) -> np.ndarray:
    """Per-disk contact pressure, N/m: the sum of |F| over the disk's contacts (disks and
    walls) divided by its circumference 2 pi R, shape (N,). From a snapshot's contact lists
    (docs/FORMATS.md)."""
    radius = np.asarray(snap["radius"], float)
    n = len(radius)
    f = np.linalg.norm(np.asarray(snap["contact_force"], float).reshape(-1, 2), axis=1)
    fw = np.linalg.norm(np.asarray(snap["wall_force"], float).reshape(-1, 2), axis=1)
    total = (np.bincount(snap["contact_i"], f, n) + np.bincount(snap["contact_j"], f, n)
             + np.bincount(snap["wall_contact_i"], fw, n))
    return total / (2.0 * math.pi * radius)


def colour_values(snap: dict, mode: str, size_range: tuple[float, float]):
    """(values, vmin, vmax) of colour ``mode`` for the disks of ``snap``: radius over the
    scene's ``size_range`` (m), speed over SPEED_RANGE, or contact pressure up to its 99th
    percentile."""
    if mode not in COLOUR_MODES:
        raise ValueError(f"colour mode {mode!r}: one of {', '.join(COLOUR_MODES)}")
    radius = snap["radius"].astype(float)
    if mode == "size":
        return radius, size_range[0], size_range[1] + 1e-12
    if mode == "speed":
        return np.linalg.norm(snap["vel"], axis=1), *SPEED_RANGE
    values = contact_pressure(snap)
    hi = float(np.percentile(values, 99)) if len(values) else 1.0
    return values, 0.0, hi if hi > 0 else 1.0


def frame_view(sim, active: np.ndarray, colour_mode: str, overlay: bool,
               size_range: tuple[float, float], spring, orifice, box) -> dict:
    """The active disks of ``sim`` and what to draw: pos (N, 2), radius (N,), values (N,) of
    the colour mode with vmin, vmax; segments (p0, p1, f) with the overlay on
    (analysis.network.contact_segments), else None; ``spring`` (disk centre, cursor) or
    None, ``orifice`` and ``box`` passed through. A full snapshot (with contacts) is taken
    only when the overlay or the pressure colours need it."""
    from ..analysis.network import contact_segments

    if overlay or colour_mode == "pressure":
        snap = sim.snapshot()
    else:
        view = sim.state_view()
        snap = {"pos": view.pos[active], "radius": view.radius[active], "vel": view.vel[active]}
    values, lo, hi = colour_values(snap, colour_mode, size_range)
    return {"pos": snap["pos"].astype(float), "radius": snap["radius"].astype(float),
            "values": values, "vmin": lo, "vmax": hi,
            "segments": contact_segments(snap) if overlay else None,
            "spring": spring, "orifice": orifice, "box": box}
