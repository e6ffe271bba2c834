"""Disks, walls and the force-chain overlay drawn with Taichi GGUI; an offscreen frame renderer.

GGUI needs Vulkan, and only for the window: the simulation may run on any arch, the CPU
included (measured here: ``ti.init(arch=ti.cpu)`` with ``ti.ui.Window`` works, the window
making its own Vulkan device). Without a GPU, Debian's ``mesa-vulkan-drivers`` gives a software
Vulkan (lavapipe) with which ``show_window=False`` renders offscreen with no display at all.

GGUI conventions (measured, Taichi 1.7.4): canvas coordinates are [0, 1]^2 from the
bottom-left corner; circle radii are fractions of the window height; the image buffer is
(width, height, 4) float, y upwards; reading it (or ``save_image``) offscreen consumes the
frame, so draw, then read once.

Drawing takes NumPy at frame cadence (like the matplotlib frames) and copies it into f32
fields owned here; :class:`DiskLayer` is shared by the movie renderer below and the
interactive window (taichi_dem/interactive/window.py).
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np
import taichi as ti

from ..core.errors import ConfigError

VULKAN_PACKAGE = "mesa-vulkan-drivers"
BACKGROUND = (1.0, 1.0, 1.0)
WALL_COLOUR = (0.15, 0.15, 0.15)  # as render/frames.py's WALL_COLOUR "0.15"
CHAIN_COLOUR = (0.05, 0.05, 0.05)
# With the overlay on, disk colours are blended this far towards white so chains stand out.
OVERLAY_FADE = 0.35
WALL_PX = 3.0  # drawn wall thickness, pixels
# Widest chain segment as a fraction of the smallest disk diameter on screen: chains stay
# inside the disks they join.
CHAIN_WIDTH_OF_DIAMETER = 0.5
# Live views scale widths to this quantile of |F| (with at least CHAIN_REF_MIN segments):
# the few strongest contacts, often impacts while the pile falls, are drawn at the widest
# instead of shrinking every other chain to a hairline.
CHAIN_REF_QUANTILE, CHAIN_REF_MIN = 0.98, 50
_OFF_CANVAS = -10.0  # where unused circle slots are put (radius 0 as well)
_LOG_LEVELS = ("trace", "debug", "info", "warn", "error", "critical")


class VulkanUnavailableError(RuntimeError):
    """GGUI could not open: no Vulkan device here."""


def vulkan_help(reason: str = "") -> str:
    why = f" (Taichi said: {reason})" if reason else ""
    return (f"Taichi GGUI needs Vulkan and none was found{why}. On a machine without a GPU "
            f"install a software Vulkan: `sudo apt-get install {VULKAN_PACKAGE}` (Debian, "
            f"Ubuntu; mesa's lavapipe); with a GPU, install its Vulkan driver")


@contextlib.contextmanager
def quiet_taichi():
    """Silence Taichi's warnings for a block (GGUI's staging kernels warn "f32 <- f64" when
    default_fp is f64: harmless, the vertex buffers are f32), then restore the level."""
    level = next((lv for lv in _LOG_LEVELS if ti.is_logging_effective(lv)), "warn")
    ti.set_logging_level("error")
    try:
        yield
    finally:
        ti.set_logging_level(level)


def open_window(title: str, res: tuple[int, int], show: bool) -> ti.ui.Window:
    """A GGUI window (``show=False``: offscreen); :class:`VulkanUnavailableError` if it cannot."""
    try:
        with quiet_taichi():
            return ti.ui.Window(title, tuple(int(r) for r in res), vsync=False,
                                show_window=show)
    except RuntimeError as exc:
        if "vulkan" in str(exc).lower():
            raise VulkanUnavailableError(vulkan_help(str(exc))) from None
        raise


def image_from_buffer(buf: np.ndarray) -> np.ndarray:
    """GGUI's (W, H, 4) float buffer, y up, as an (H, W, 3) uint8 image, row 0 on top."""
    rgb = np.flipud(np.asarray(buf)[..., :3].transpose(1, 0, 2))
    return np.ascontiguousarray(np.clip(rgb * 255.0 + 0.5, 0, 255).astype(np.uint8))


def colour_map(values, vmin: float, vmax: float, cmap: str = "viridis") -> np.ndarray:
    """RGB in [0, 1], shape (N, 3) float32, of ``values`` on [vmin, vmax] through ``cmap``."""
    from matplotlib import colormaps

    values = np.asarray(values, dtype=np.float64).ravel()
    span = vmax - vmin if vmax > vmin else 1.0
    t = np.clip((values - vmin) / span, 0.0, 1.0)
    return colormaps[cmap](t)[:, :3].astype(np.float32)


def segment_widths(f, max_width: float, f_ref: float | None = None) -> np.ndarray:
    """Widths proportional to force, the rule of render/network.py's draw_force_network:
    ``max_width * f / f_ref``, f_ref defaulting to max(f); zero or negative f gives 0."""
    f = np.asarray(f, dtype=np.float64).ravel()
    if f_ref is None:
        f_ref = float(f.max()) if f.size else 1.0
    if not f_ref > 0:
        return np.zeros_like(f)
    return max_width * np.clip(f, 0.0, None) / f_ref


def chain_widths(f, max_width: float) -> np.ndarray:
    """Widths proportional to |F| up to the CHAIN_REF_QUANTILE of f, the widest beyond it."""
    f = np.asarray(f, dtype=np.float64).ravel()
    if f.size < CHAIN_REF_MIN:
        return segment_widths(f, max_width)
    f_ref = float(np.quantile(f, CHAIN_REF_QUANTILE))
    return segment_widths(np.minimum(f, f_ref), max_width, f_ref) if f_ref > 0 else \
        segment_widths(f, max_width)


@dataclass(frozen=True)
class View:
    """World (m) to window pixels and to GGUI canvas coordinates, equal aspect.

    ``res``: window (width, height) px; ``scale``: px per m; ``origin``: the pixel of world
    (0, 0), pixels counted from the bottom-left corner like the canvas.
    """

    res: tuple[int, int]
    scale: float
    origin: tuple[float, float]

    @classmethod
    def fit(cls, res, lo, hi, viewport=None, margin_px: float = 10.0) -> View:
        """The world rectangle [lo, hi] (m) centred in ``viewport`` = (x0, y0, w, h) px
        (default: the whole window), as large as fits with ``margin_px`` around it."""
        x0, y0, w, h = viewport if viewport is not None else (0, 0, res[0], res[1])
        span = np.asarray(hi, float) - np.asarray(lo, float)
        scale = min((w - 2 * margin_px) / span[0], (h - 2 * margin_px) / span[1])
        ox = x0 + 0.5 * (w - scale * span[0]) - scale * lo[0]
        oy = y0 + 0.5 * (h - scale * span[1]) - scale * lo[1]
        return cls((int(res[0]), int(res[1])), float(scale), (float(ox), float(oy)))

    def to_px(self, xy) -> np.ndarray:
        return np.asarray(xy, float) * self.scale + np.asarray(self.origin)

    def to_canvas(self, xy) -> np.ndarray:
        return self.to_px(xy) / np.asarray(self.res, float)

    def to_world(self, uv) -> np.ndarray:
        """Canvas coordinates (GGUI's cursor position) to metres."""
        return (np.asarray(uv, float) * np.asarray(self.res, float)
                - np.asarray(self.origin)) / self.scale

    def radius_to_canvas(self, r) -> np.ndarray:
        """A length in m as GGUI's circle radius (a fraction of the window height)."""
        return np.asarray(r, float) * self.scale / self.res[1]


def quad_vertices(a_px: np.ndarray, b_px: np.ndarray, width_px: np.ndarray, res) -> np.ndarray:
    """Each segment a_px[k]-b_px[k] (pixels) as a rectangle ``width_px[k]`` wide: two triangles,
    vertices (6M, 2) in canvas coordinates. GGUI's ``canvas.lines`` has one width for all lines;
    quads keep the width of each segment. Zero-length or zero-width segments are degenerate
    (they draw nothing)."""
    a_px = np.asarray(a_px, float).reshape(-1, 2)
    b_px = np.asarray(b_px, float).reshape(-1, 2)
    d = b_px - a_px
    length = np.linalg.norm(d, axis=1)
    half = 0.5 * np.asarray(width_px, float).ravel() / np.where(length > 0, length, 1.0)
    n = np.stack([-d[:, 1], d[:, 0]], axis=1) * half[:, None]
    corners = (a_px + n, a_px - n, b_px - n, a_px + n, b_px - n, b_px + n)
    return (np.stack(corners, axis=1).reshape(-1, 2) / np.asarray(res, float)).astype(np.float32)


def wall_quads(view: View, box, orifice=None, thickness_px: float = WALL_PX) -> np.ndarray:
    """The floor and the two side walls as quads (canvas vertices, (6K, 2)); the floor has a
    gap over ``orifice`` = (x0, x1) m when given."""
    w, h = float(box[0]), float(box[1])
    t = thickness_px / view.scale
    rects = [(-t, 0.0, 0.0, h), (w, 0.0, w + t, h)]  # (x_lo, y_lo, x_hi, y_hi), m
    if orifice is None:
        rects.append((-t, -t, w + t, 0.0))
    else:
        rects += [(-t, -t, float(orifice[0]), 0.0), (float(orifice[1]), -t, w + t, 0.0)]
    # A rectangle is a "segment" along its vertical centre line, as wide as the rectangle.
    a = np.array([[0.5 * (x0 + x1), y0] for x0, y0, x1, y1 in rects])
    b = np.array([[0.5 * (x0 + x1), y1] for x0, y0, x1, y1 in rects])
    width = np.array([(x1 - x0) * view.scale for x0, y0, x1, y1 in rects])
    return quad_vertices(view.to_px(a), view.to_px(b), width, view.res)


class _Vertices:
    """An f32 vertex field for ``canvas.triangles`` that grows (doubling) as needed; unused
    vertices are zero, so their triangles are degenerate and draw nothing."""

    def __init__(self, capacity: int):
        self.capacity = 0
        self.field = None
        self._grow(max(6, capacity))

    def _grow(self, capacity: int) -> None:
        self.capacity = int(capacity)
        self.field = ti.Vector.field(2, ti.f32, shape=self.capacity)

    def set(self, vertices: np.ndarray):
        m = len(vertices)
        if m > self.capacity:
            self._grow(max(2 * self.capacity, m))
        buf = np.zeros((self.capacity, 2), np.float32)
        buf[:m] = vertices
        self.field.from_numpy(buf)
        return self.field


class DiskLayer:
    """The drawing fields of up to ``capacity`` disks and their force chains, and ``draw``."""

    def __init__(self, capacity: int):
        self.capacity = int(capacity)
        self.centres = ti.Vector.field(2, ti.f32, shape=self.capacity)
        self.radii = ti.field(ti.f32, shape=self.capacity)
        self.colours = ti.Vector.field(3, ti.f32, shape=self.capacity)
        self._chains = _Vertices(6 * 3 * self.capacity)  # ~3 segments per disk to start
        self._walls = _Vertices(6 * 4)

    def draw(self, canvas, view: View, box, pos, radius, rgb, segments=None, orifice=None,
             chain_width_px: float | None = None) -> None:
        """Draw disks (pos (N, 2) m, radius (N,) m, rgb (N, 3) in [0, 1]), the walls, and the
        force chains ``segments`` = (p0, p1, f) from analysis.network.contact_segments (width
        proportional to f, see :func:`chain_widths`; the widest ``chain_width_px``, default
        CHAIN_WIDTH_OF_DIAMETER of the smallest disk's diameter on screen)."""
        pos = np.asarray(pos, float).reshape(-1, 2)
        n = len(pos)
        if n > self.capacity:
            raise ValueError(f"{n} disks to draw, the layer holds {self.capacity}")
        rgb = np.asarray(rgb, np.float32).reshape(-1, 3)
        if segments is not None:
            rgb = rgb + OVERLAY_FADE * (1.0 - rgb)
        centres = np.full((self.capacity, 2), _OFF_CANVAS, np.float32)
        radii = np.zeros(self.capacity, np.float32)
        colours = np.ones((self.capacity, 3), np.float32)
        centres[:n] = view.to_canvas(pos)
        radii[:n] = view.radius_to_canvas(radius)
        colours[:n] = rgb
        self.centres.from_numpy(centres)
        self.radii.from_numpy(radii)
        self.colours.from_numpy(colours)
        with quiet_taichi():
            canvas.set_background_color(BACKGROUND)
            canvas.circles(self.centres, radius=0.0, per_vertex_color=self.colours,
                           per_vertex_radius=self.radii)
            if segments is not None:
                p0, p1, f = segments
                if chain_width_px is None:
                    r_min = float(np.min(radius)) if n else 0.0
                    chain_width_px = CHAIN_WIDTH_OF_DIAMETER * 2.0 * r_min * view.scale
                widths = chain_widths(f, chain_width_px)
                verts = quad_vertices(view.to_px(p0), view.to_px(p1), widths, view.res)
                canvas.triangles(self._chains.set(verts), color=CHAIN_COLOUR)
            canvas.triangles(self._walls.set(wall_quads(view, box, orifice)), color=WALL_COLOUR)


def box_view(res, box, viewport=None) -> View:
    """The whole box [0, W] x [0, H] with room for the walls' thickness."""
    pad = 2.0 * WALL_PX
    return View.fit(res, (0.0, 0.0), (float(box[0]), float(box[1])), viewport, margin_px=pad + 6)


class GGUIFrameRenderer:
    """Movie frames by GGUI offscreen: ``GGUIFrameRenderer(box, radius, frame_size,
    colour_by)``, then ``render(pos, vel, t)`` (or call it) -> (H, W, 3) uint8.

    The same picture as render/frames.py's ``render_disks``: the whole box, disks to scale,
    coloured by size (radius range) or speed (0 to 1 m/s, as deposition.py's matplotlib
    frames), and the time. Needs Vulkan (not a display): a ConfigError naming the package
    otherwise. ``close()`` releases the window.
    """

    SPEED_RANGE = (0.0, 1.0)  # m/s, as deposition.py's matplotlib frames

    def __init__(self, box, radius, frame_size=(960, 720), colour_by: str = "size"):
        if colour_by not in ("size", "speed"):
            raise ConfigError(f"colour_by {colour_by!r}: choose size or speed")
        self.box = (float(box[0]), float(box[1]))
        self.radius = np.asarray(radius, float).ravel()
        self.colour_by = colour_by
        w, h = (int(s) + int(s) % 2 for s in frame_size)  # even: libx264 with yuv420p
        self.size = (w, h)
        try:
            self.window = open_window("taichi_dem frames", self.size, show=False)
        except VulkanUnavailableError as exc:
            raise ConfigError(f"--renderer ggui: {exc}; or use --renderer mpl") from None
        self.canvas = self.window.get_canvas()
        self.view = box_view(self.size, self.box)
        self.layer = DiskLayer(len(self.radius))
        # ImGui lays a new window out on its first frame and shows it from the second: draw
        # one frame here so that every movie frame has its time label.
        self._label(0.0)
        self.window.get_image_buffer_as_numpy()

    def _label(self, t: float) -> None:
        with quiet_taichi():
            with self.window.get_gui().sub_window(f"t = {t:.3f} s###time", 0.01, 0.01,
                                                  0.22, 0.07) as panel:
                panel.text(f"{len(self.radius)} disks")

    def render(self, pos, vel, t: float) -> np.ndarray:
        pos = np.asarray(pos, float).reshape(-1, 2)
        if self.colour_by == "size":
            lo, hi = float(self.radius.min()), float(self.radius.max()) + 1e-12
            rgb = colour_map(self.radius, lo, hi)
        else:
            rgb = colour_map(np.linalg.norm(np.asarray(vel, float).reshape(-1, 2), axis=1),
                             *self.SPEED_RANGE)
        self.layer.draw(self.canvas, self.view, self.box, pos, self.radius, rgb)
        self._label(t)
        with quiet_taichi():
            return image_from_buffer(self.window.get_image_buffer_as_numpy())

    __call__ = render

    def close(self) -> None:
        if getattr(self, "window", None) is not None:
            self.window.destroy()
            self.window = None
