"""The Beverloo figure: the silo draining through its slot, the flow rates against the slot
width with both fits, and log W against log (D - k d) (docs/GALLERY.md, "Silo discharge");
and :func:`save_silo`, the silo alone (a stage's end in a deposition).

Draws what :mod:`taichi_dem.study.beverloo` measured (its result dict) and one snapshot; the
numbers come from :mod:`taichi_dem.analysis.discharge`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter, ScalarFormatter

from taichi_dem.render.frames import WALL_COLOUR, add_disks

from ..files.io import atomic_savefig

DPI = 110


def _law(a: float, k: float, n: float, width, d: float) -> np.ndarray:
    x = np.asarray(width, dtype=float) - k * d
    return a * np.where(x > 0, np.abs(x), 0.0) ** n


def _silo(fig, ax, snap, gap: tuple[float, float]) -> None:
    """The disks coloured by speed (the flowing zone over the slot stands out), the floor
    drawn with its gap [lo, hi] (m)."""
    pos, radius = np.asarray(snap["pos"]), np.asarray(snap["radius"])
    width = float(np.asarray(snap["box"])[0])
    top = float(np.max(pos[:, 1] + radius)) if radius.size else 1.0
    speed = np.linalg.norm(np.asarray(snap["vel"]).reshape(-1, 2), axis=1)
    vmax = max(0.05, float(np.percentile(speed, 99))) if speed.size else 1.0
    disks = add_disks(ax, pos, radius, edgecolors="0.3", linewidth=0.15, cmap="viridis")
    disks.set_array(speed)
    disks.set_clim(0.0, vmax)
    fig.colorbar(disks, ax=ax, shrink=0.8, label="speed (m/s)")
    lo, hi = gap
    for xs, ys in (([0, 0, lo], [top, 0, 0]), ([hi, width, width], [0, 0, top])):
        ax.plot(xs, ys, color=WALL_COLOUR, linewidth=1.5, solid_joinstyle="miter", zorder=4)
    ax.set_xlim(-0.01 * width, 1.01 * width)
    ax.set_ylim(-0.03 * width, top * 1.02)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"slot D = {(hi - lo) * 1e3:.0f} mm, t = {float(snap['time']):.2f} s",
                 fontsize=9)


def save_silo(snap, gap: tuple[float, float], path, title: str) -> Path:
    """One panel: the disks of ``snap`` coloured by speed over a floor with the gap
    [lo, hi] (m); a deposition draws it at the end of a stage with an open orifice."""
    fig = Figure(figsize=(6.4, 5.2), facecolor="white")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    _silo(fig, ax, snap, gap)
    ax.set_title(title, fontsize=9)
    return _save(fig, path)


def _save(fig, path) -> Path:
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_savefig(fig, path, dpi=DPI, facecolor="white")
    return path


def save_beverloo(snap, slot_m: float, result: dict, path) -> Path:
    """Three panels: ``snap`` (a state dict, after a discharge through a slot ``slot_m`` m
    wide), W(D) with the fits, and the log-log plot. ``result``: the study's dict."""
    fig = Figure(figsize=(13.0, 4.4), facecolor="white")
    FigureCanvasAgg(fig)
    ax0, ax1, ax2 = (fig.add_subplot(1, 3, i) for i in (1, 2, 3))
    width = float(np.asarray(snap["box"])[0])
    _silo(fig, ax0, snap, (0.5 * (width - slot_m), 0.5 * (width + slot_m)))
    d = result["d_mean_m"]
    rows = result["discharges"]
    used = np.array([r["used_in_fit"] for r in rows], dtype=bool)
    wd = np.array([r["width_d"] for r in rows])
    w = np.array([r["rate_kg_s"] for r in rows], dtype=float)
    e = np.array([r["rate_err_kg_s"] for r in rows], dtype=float)
    ax1.errorbar(wd[used], w[used], yerr=e[used], fmt="o", color="k", ms=4, capsize=2,
                 label="measured")
    if np.any(~used):  # a clogged slot has no steady rate: marked on the axis
        ax1.plot(wd[~used], np.where(np.isfinite(w[~used]), w[~used], 0.0), "x", color="r",
                 ms=7, clip_on=False, label="clogged or too short: not fitted")
    grid = np.linspace(0.0, wd.max() * 1.05, 300)
    fixed, free = result.get("fit_fixed"), result.get("fit_free")
    for fit, style, label in ((fixed, "-", "n = 3/2: C = {C:.3f}, k = {k:.2f}"),
                              (free, "--", "free n = {n:.2f}, k = {k:.2f}")):
        if fit:
            ax1.plot(grid, _law(fit["a"], fit["k"], fit["n"], grid * d, d), style,
                     label=label.format(**fit))
    ax1.set_xlabel("slot width D / d")
    ax1.set_ylabel("mass flow rate W (kg/s)")
    ax1.set_xlim(0, grid[-1])
    ax1.set_ylim(0, None)
    ax1.legend(fontsize=8, frameon=False)
    ax1.set_title(r"$W = C\,\rho_{2D}\sqrt{g}\,(D - k d)^{3/2}$", fontsize=10)
    if fixed:
        x = wd[used] - fixed["k"]
        ax2.errorbar(x, w[used], yerr=e[used], fmt="o", color="k", ms=4, capsize=2)
        xs = np.geomspace(x.min() * 0.9, x.max() * 1.1, 50)
        ax2.plot(xs, fixed["a"] * (xs * d) ** 1.5, "-", label="slope 3/2 (fit, n fixed)")
        ax2.set_xscale("log")
        ax2.set_yscale("log")
        nice = np.array([0.1, 0.2, 0.3, 0.5, 1, 2, 3, 4, 5, 6, 8, 10, 15, 20, 30, 50])
        for axis, lo, hi in ((ax2.xaxis, xs[0], xs[-1]),
                             (ax2.yaxis, *ax2.get_ylim())):
            axis.set_minor_formatter(NullFormatter())
            axis.set_ticks(nice[(nice >= lo) & (nice <= hi)])
            axis.set_major_formatter(ScalarFormatter())
        ax2.legend(fontsize=8, frameon=False)
    ax2.set_xlabel(f"(D - k d) / d, k = {fixed['k']:.2f}" if fixed else "(D - k d) / d")
    ax2.set_ylabel("W (kg/s)")
    if free:
        ax2.set_title(f"free exponent n = {free['n']:.2f} $\\pm$ {free['n_err']:.2f}",
                      fontsize=10)
    return _save(fig, path)
