"""Pictures of the angle-of-repose sweep (docs/GALLERY.md, "Angle of repose"): one heap with
its fitted flanks, and the sweep's angles against the rolling resistance. The numbers come
from :mod:`taichi_dem.analysis.repose`; this module only draws."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from taichi_dem.analysis.repose import ReposeAngle
from taichi_dem.files.io import atomic_savefig
from taichi_dem.render.frames import add_disks

DPI = 150
_FACE, _EDGE, _FIT, _BASE = "#a6cee3", "0.2", "#d62728", "0.55"


def _save(fig: Figure, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_savefig(fig, path, dpi=DPI, bbox_inches="tight", facecolor="white")
    return path


def _extent(state, angle: ReposeAngle, n_base: int) -> tuple[float, float, float]:
    pos, radius = np.asarray(state["pos"])[n_base:], np.asarray(state["radius"])[n_base:]
    lo, hi = pos[:, 0].min() - 2 * radius.max(), pos[:, 0].max() + 2 * radius.max()
    return lo, hi, angle.floor + angle.height * 1.15


def save_heap(state, angle: ReposeAngle, path, n_base: int = 0, title: str = "") -> Path:
    """The heap's disks to scale (the first ``n_base``, a held rough base, in grey), the
    fitted strips' surface points, each flank's line over its band, and the band's limits
    (dotted)."""
    lo, hi, top = _extent(state, angle, n_base)
    fig = Figure(figsize=(10.0, max(2.0, 10.0 * top / (hi - lo) + 0.8)), facecolor="white")
    FigureCanvasAgg(fig)
    draw_heap(fig.add_subplot(1, 1, 1), state, angle, title, n_base)
    return _save(fig, path)


def draw_heap(ax, state, angle: ReposeAngle, title: str = "", n_base: int = 0) -> None:
    """:func:`save_heap`'s drawing on ``ax``."""
    pos, radius = np.asarray(state["pos"]), np.asarray(state["radius"])
    lo, hi, top = _extent(state, angle, n_base)
    seen = (pos[:n_base, 0] > lo - radius[:n_base]) & (pos[:n_base, 0] < hi + radius[:n_base])
    if seen.any():
        add_disks(ax, pos[:n_base][seen], radius[:n_base][seen], facecolors=_BASE,
                  edgecolors=_EDGE, linewidth=0.3)
    add_disks(ax, pos[n_base:], radius[n_base:], facecolors=_FACE, edgecolors=_EDGE,
              linewidth=0.3)
    ax.plot([lo, hi], [0.0, 0.0], color="0.3", linewidth=1.5)
    for y in angle.band:
        ax.axhline(y, color="0.5", linewidth=0.6, linestyle=":")
    for side, flank in (("left", angle.left), ("right", angle.right)):
        x = np.array([flank.x.min(), flank.x.max()])
        ax.plot(flank.x, flank.h, "o", color=_FIT, markersize=2.5, zorder=5)
        ax.plot(x, flank.intercept + flank.slope * x, color=_FIT, linewidth=1.5, zorder=6,
                label=f"{side}: {flank.angle_deg:.1f} deg")
    ax.set_xlim(lo, hi)
    ax.set_ylim(-0.01, top)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper right", frameon=False, fontsize=8)
    ax.set_title(title or f"angle {angle.angle_deg:.1f} +- {angle.spread_deg:.1f} deg")


def save_angles(rows: list[dict], path) -> Path:
    """Angle against mu_roll, one line per mu, error bars the flanks' spread; unsettled runs
    drawn hollow."""
    fig = Figure(figsize=(5.5, 4.0), facecolor="white")
    FigureCanvasAgg(fig)
    draw_angles(fig.add_subplot(1, 1, 1), rows)
    return _save(fig, path)


def save_summary(rows: list[dict], state, angle: ReposeAngle, path, n_base: int = 0,
                 title: str = "") -> Path:
    """One picture of a sweep: a heap with its fitted flanks above the sweep's angles."""
    fig = Figure(figsize=(9.0, 6.5), facecolor="white")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 1, height_ratios=(1.0, 1.6))
    draw_heap(fig.add_subplot(grid[0]), state, angle, title, n_base)
    draw_angles(fig.add_subplot(grid[1]), rows)
    return _save(fig, path)


def draw_angles(ax, rows: list[dict]) -> None:
    """:func:`save_angles`'s drawing on ``ax``."""
    for mu in sorted({r["mu"] for r in rows}):
        mine = sorted((r for r in rows if r["mu"] == mu), key=lambda r: r["mu_roll"])
        x = [r["mu_roll"] for r in mine]
        y = [r["angle_deg"] for r in mine]
        bars = ax.errorbar(x, y, yerr=[r["spread_deg"] for r in mine], marker="o",
                           capsize=3, label=f"mu = {mu:g}")
        hollow = [r for r in mine if not r["settled"]]
        if hollow:
            ax.plot([r["mu_roll"] for r in hollow], [r["angle_deg"] for r in hollow], "o",
                    markerfacecolor="white", color=bars.lines[0].get_color(), zorder=5)
    ax.set_xlabel("rolling resistance mu_roll (hollow: not settled at the step cap)")
    ax.set_ylabel("angle of repose (deg)")
    ax.legend(frameon=False)
    ax.grid(alpha=0.3)
