"""Movie frames of disks in the box, as RGB arrays, drawn with matplotlib's Agg canvas.

No pyplot: each frame is its own ``Figure`` on a ``FigureCanvasAgg``, so rendering holds no
global state and works headless. Disks are drawn to scale: an ``EllipseCollection`` in data
units (``units="xy"``) on equal-aspect axes, one draw call for all disks.

A periodic box (docs/MODEL.md 1.8) has no side walls: :func:`draw_box` then draws the floor
and marks the seam at x = 0 and x = W with thin dashed lines (where the picture repeats,
not a wall that holds disks); :func:`tiled` adds the image of each disk straddling the seam,
and :func:`clip_to_box` cuts disks and lines at the seam, so the picture tiles.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import EllipseCollection
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from taichi_dem.analysis.periodic import seam_images

# Pixels per inch of frame figures: size_px / _FRAME_DPI gives the figure size in inches.
_FRAME_DPI = 100
# Margin around the box, as a fraction of its width, so the walls' lines are not clipped.
_MARGIN = 0.02
WALL_COLOUR = "0.15"
DEFAULT_FACE = "#4c72b0"
# The seam of a periodic box: thin, light and dashed, so it reads as "the picture repeats
# here" and not as a wall.
SEAM_STYLE = {"color": "0.45", "linewidth": 0.7, "linestyle": (0, (4.0, 3.0))}


def disk_colour_values(state_like, colour_by: str) -> np.ndarray:
    """Per-disk values to colour by, shape (N,): "size" -> radius (m), "speed" -> |vel| (m/s)."""
    if colour_by == "size":
        return np.asarray(state_like["radius"], dtype=float)
    if colour_by == "speed":
        return np.linalg.norm(np.asarray(state_like["vel"], dtype=float).reshape(-1, 2), axis=1)
    raise ValueError(f'colour_by must be "size" or "speed"; got {colour_by!r}')


def add_disks(
    ax,
    pos,
    radius,
    facecolors=DEFAULT_FACE,
    edgecolors="none",
    linewidth=0.0,
    zorder: float = 2,
    **kwargs,
) -> EllipseCollection:
    """Add disks (pos (N, 2), radius (N,), data units) to ax, to scale; returns the collection.

    Extra keywords go to EllipseCollection (e.g. ``array``, ``cmap``, ``norm``, ``alpha``).
    """
    pos = np.asarray(pos, dtype=float).reshape(-1, 2)
    diam = 2.0 * np.asarray(radius, dtype=float).ravel()
    disks = EllipseCollection(
        diam,
        diam,
        np.zeros_like(diam),
        units="xy",
        offsets=pos,
        offset_transform=ax.transData,
        facecolors=facecolors,
        edgecolors=edgecolors,
        linewidths=linewidth,
        zorder=zorder,
        **kwargs,
    )
    ax.add_collection(disks)
    return disks


def draw_box(ax, width: float, height: float, color=WALL_COLOUR, linewidth: float = 1.5,
             periodic_x: bool = False):
    """Draw the floor (y = 0) and the two side walls (x = 0, x = width) up to ``height``;
    ``periodic_x``: the floor, and the seam at x = 0 and x = width dashed (SEAM_STYLE)."""
    if periodic_x:
        ax.plot([0.0, width], [0.0, 0.0], color=color, linewidth=linewidth, zorder=4)
        for x in (0.0, width):
            ax.plot([x, x], [0.0, height], zorder=4, **SEAM_STYLE)
        return
    ax.plot(
        [0.0, 0.0, width, width],
        [height, 0.0, 0.0, height],
        color=color,
        linewidth=linewidth,
        solid_joinstyle="miter",
        zorder=4,
    )


def tiled(pos, radius, period: float, *per_disk):
    """The disks with the images of those straddling the seam of a periodic box appended
    (:func:`taichi_dem.analysis.periodic.seam_images`; ``period`` 0: unchanged). Returns
    ``(pos, radius, *per_disk)``, each per-disk array (N, ...) extended to match; a scalar
    or None passes through as it is."""
    pos = np.asarray(pos, dtype=float).reshape(-1, 2)
    radius = np.asarray(radius, dtype=float).ravel()
    which, centres = seam_images(pos, radius, period)
    if which.size == 0:
        return (pos, radius, *per_disk)
    extended = []
    for values in per_disk:
        arr = None if values is None else np.asarray(values)
        if arr is None or arr.ndim == 0 or len(arr) != len(pos):
            extended.append(values)
        else:
            extended.append(np.concatenate([arr, arr[which]]))
    return (np.concatenate([pos, centres]), np.concatenate([radius, radius[which]]),
            *extended)


def clip_to_box(ax, artist, width: float):
    """Clip ``artist`` to 0 <= x <= width within the axes' present y limits (set them
    first), in data units: what crosses the seam of a periodic box is cut there (its image
    shows on the other side)."""
    y0, y1 = sorted(ax.get_ylim())
    artist.set_clip_path(Rectangle((0.0, y0), width, y1 - y0, transform=ax.transData))
    return artist


def set_box_view(ax, width: float, height: float) -> None:
    """Equal-aspect view of [0, width] x [0, height] with a small margin, no axes frame."""
    margin = _MARGIN * width
    ax.set_xlim(-margin, width + margin)
    ax.set_ylim(-margin, height + margin)
    ax.set_aspect("equal", adjustable="box")
    ax.set_axis_off()


def _even(n: int) -> int:
    """n rounded up to even (libx264 with yuv420p needs even frame sizes)."""
    return int(n) + int(n) % 2


def render_disks(
    pos: np.ndarray,
    radius: np.ndarray,
    box: np.ndarray,
    values: np.ndarray | None = None,
    cmap: str = "viridis",
    vmin: float | None = None,
    vmax: float | None = None,
    size_px: tuple[int, int] = (800, 600),
    title: str | None = None,
    periodic_x: bool = False,
    edges: bool = False,
) -> np.ndarray:
    """One frame of the disks in the box, shape (H, W, 3) uint8, white background.

    pos (N, 2) m, radius (N,) m, box (2,) = (W, H) m: the view is the whole box, so frames of
    one run share one scale. ``values`` (N,) colours the disks through ``cmap`` on
    [vmin, vmax] (defaults: the values' range; fix them for a movie so colours mean the same
    in every frame); without values all disks share one colour. ``size_px`` = (width, height)
    in pixels; odd sizes are rounded up to even. ``periodic_x``: the box wraps in x (no side
    walls; disks on the seam shown on both sides, the seam dashed). ``edges``: a thin dark
    outline on every disk (the front view of spheres, which overlap). About 0.025 s for 3600
    disks at 800 x 600 on one core of the development machine (see
    tests/test_render_figures.py, benchmark mark).
    """
    width_px, height_px = _even(size_px[0]), _even(size_px[1])
    fig = Figure(
        figsize=(width_px / _FRAME_DPI, height_px / _FRAME_DPI), dpi=_FRAME_DPI, facecolor="white"
    )
    canvas = FigureCanvasAgg(fig)
    top = 0.92 if title else 0.99
    ax = fig.add_axes((0.01, 0.01, 0.98, top - 0.01))
    box_w, box_h = float(box[0]), float(box[1])
    set_box_view(ax, box_w, box_h)
    if values is not None:
        values = np.asarray(values, dtype=float).ravel()
    pos, radius, values = tiled(pos, radius, box_w if periodic_x else 0.0, values)
    outline = {"edgecolors": "#333333", "linewidth": 0.4} if edges else {}
    if values is None:
        disks = add_disks(ax, pos, radius, facecolors=DEFAULT_FACE, **outline)
    else:
        lo = float(values.min()) if vmin is None and values.size else vmin
        hi = float(values.max()) if vmax is None and values.size else vmax
        disks = add_disks(ax, pos, radius, cmap=cmap, **outline)
        disks.set_array(values)
        disks.set_clim(lo, hi if hi is None or lo is None or hi > lo else lo + 1.0)
    if periodic_x:
        clip_to_box(ax, disks, box_w)
    draw_box(ax, box_w, box_h, periodic_x=periodic_x)
    if title:
        fig.text(0.5, 0.995, title, ha="center", va="top", fontsize=12)
    canvas.draw()
    frame = np.asarray(canvas.buffer_rgba())[..., :3].copy()
    if frame.shape[:2] != (height_px, width_px):  # figsize * dpi must land on whole pixels
        raise RuntimeError(f"frame is {frame.shape[:2]}, expected {(height_px, width_px)}")
    return frame
