"""Local slopes of the box-counting and correlation curves, real networks against their
null models (the numbers come from :func:`taichi_dem.study.comparison.fractal_rows`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import NullLocator

from ..files.io import atomic_savefig

_TICKS = (0.25, 0.5, 1, 2, 4, 8, 16, 32)  # sizes in grain diameters
_NULL_STYLE = {"shuffled": ("--", "shuffled forces"), "random": (":", "random segments"),
               "layered": ("-.", "forces shuffled within depth layers")}


def _band(rows, sizes_key, slopes_key):
    """(sizes, min, max) of the local slopes over null seeds (their sizes are the same)."""
    rows = [r for r in rows if r[slopes_key]]
    if not rows:
        return None
    slopes = np.array([r[slopes_key] for r in rows])
    return np.asarray(rows[0][sizes_key]), slopes.min(axis=0), slopes.max(axis=0)


def save_local_slopes(path, rows_by_model: dict, labels: dict, colours: dict,
                      grain_diameter: float, dpi: int = 110) -> Path:
    """Two panels, box counting (d log N / d log(1/s)) and correlation sum
    (d log C / d log r), against the size in grain diameters: each network's local slope as
    a line, its nulls' range over seeds as shaded bands with their midpoint as a dashed
    (shuffled) or dotted (random) line; the fit range shaded. A fractal would show a flat
    local slope over a range; a set of segments filling the plane rises from 1 to 2. The
    layered null (dash-dot), when present, holds the depth profile of the force fixed."""
    fig = Figure(figsize=(11, 5.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2, sharey=True)
    panels = (("box", "box side s / d", "local slope  d log N / d log(1/s)"),
              ("corr", "radius r / d", "local slope  d log C / d log r"))
    for ax, (prefix, xlabel, ylabel) in zip(axes, panels, strict=True):
        sizes_key, slopes_key = f"{prefix}_local_sizes", f"{prefix}_local_slopes"
        for model, label in labels.items():
            rows = rows_by_model[model]
            colour = colours[model]
            real = rows["real"]
            if real[slopes_key]:
                ax.plot(np.asarray(real[sizes_key]) / grain_diameter, real[slopes_key], "o-",
                        ms=3, color=colour, label=label if prefix == "box" else None)
            for kind, (style, _) in _NULL_STYLE.items():
                band = _band(rows.get(kind, []), sizes_key, slopes_key)
                if band is None:
                    continue
                s, lo, hi = band
                ax.fill_between(s / grain_diameter, lo, hi, color=colour, alpha=0.12, lw=0)
                ax.plot(s / grain_diameter, 0.5 * (lo + hi), style, color=colour, lw=1)
        lo_fit, hi_fit = rows_by_model[next(iter(labels))]["real"][f"{prefix}_range"]
        if np.isfinite(lo_fit) and np.isfinite(hi_fit):
            ax.axvspan(lo_fit / grain_diameter, hi_fit / grain_diameter, color="gold",
                       alpha=0.12, lw=0, label="fit range" if prefix == "box" else None)
        for level in (1.0, 2.0):
            ax.axhline(level, color="grey", lw=0.6)
        ax.set_xscale("log")
        ax.xaxis.set_minor_locator(NullLocator())
        ax.set_xticks(_TICKS, [f"{t:g}" for t in _TICKS])
        ax.set_xlim(0.2, 40.0 if prefix == "box" else 12.0)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_ylim(0.5, 2.5)
        ax.grid(alpha=0.3, which="both")
    axes[0].set_title("box counting, strong network")
    axes[1].set_title("correlation sum, strong network")
    for style, name in _NULL_STYLE.values():
        axes[0].plot([], [], style, color="grey", label=f"{name} null (band: range over seeds)")
    fig.legend(loc="outside lower center", ncol=4, fontsize=8)
    atomic_savefig(fig, path, dpi=dpi)
    return Path(path)
