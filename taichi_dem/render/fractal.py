"""Local slopes of the box-counting and correlation curves, real networks against their
null models (the numbers come from :func:`taichi_dem.study.comparison.fractal_rows`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

_NULL_STYLE = {"shuffled": ("--", "shuffled forces"), "random": (":", "random segments")}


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
    a line, its nulls' range over seeds as shaded bands with their mean as a dashed (shuffled)
    or dotted (random) line. A fractal would show a flat local slope over the range."""
    fig = Figure(figsize=(11, 4.6), constrained_layout=True)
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
                        ms=3, color=colour, label=label)
            for kind, (style, name) in _NULL_STYLE.items():
                band = _band(rows[kind], sizes_key, slopes_key)
                if band is None:
                    continue
                s, lo, hi = band
                ax.fill_between(s / grain_diameter, lo, hi, color=colour, alpha=0.12, lw=0)
                ax.plot(s / grain_diameter, 0.5 * (lo + hi), style, color=colour, lw=1,
                        label=f"{label}: {name} (range over seeds)")
        for level in (1.0, 2.0):
            ax.axhline(level, color="grey", lw=0.6)
        ax.set_xscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_ylim(0.6, 2.4)
        ax.grid(alpha=0.3, which="both")
    axes[0].set_title("box counting, strong network")
    axes[1].set_title("correlation sum, strong network")
    axes[0].legend(fontsize=6.5, loc="lower right", ncol=1)
    fig.savefig(path, dpi=dpi)
    return Path(path)
