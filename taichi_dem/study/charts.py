"""The study's charts, from the rows the study writes to CSV (lists of dicts). Drawing only.

Each function builds its own ``Figure`` on an Agg canvas (no pyplot state), saves a PNG and
returns its path.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..files.io import atomic_savefig
from .tradeoff import LABELS, OUTCOMES, TOLERANCE, pareto_front

DPI = 130
METHOD_STYLE = {"verlet": ("tab:blue", "o"), "euler": ("tab:orange", "s"),
                "pverlet": ("tab:green", "^"), "gear5": ("tab:red", "D")}
GROUP_STYLE = {"reference": ("black", "o"), "paper": ("tab:purple", "*"),
               "precision": ("tab:brown", "P"), "soft": ("tab:cyan", "v"),
               "rebuild": ("tab:olive", "X"), "feature": ("0.6", "h")}
PRECISION_LINE = {"f64": "-", "mixed": "-.", "f32": ":"}


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    atomic_savefig(fig, path, dpi=DPI)
    return path


def _f(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def stability_curves(curves: list[dict], table: list[dict], path: Path,
                     zeta: float = 0.175, paper_steps: float = 7.18) -> Path:
    """Restitution error of a head-on collision (damping ratio ``zeta``, and elastic; worst
    of four impact phases) and energy error of the undamped preloaded normal oscillator,
    against steps per contact (pi / (w_n dt) for the oscillator). One line per method and
    precision, a cross where the method fails (stability.csv), the paper's dt dotted."""
    fig = Figure(figsize=(16, 4.8))
    axes = fig.subplots(1, 3)
    panels = ((axes[0], "collision", zeta, "restitution_err",
               f"restitution error, collision, zeta = {zeta}", (1e-4, 30)),
              (axes[1], "collision", 0.0, "restitution_err",
               "restitution error, elastic collision", (1e-6, 30)),
              (axes[2], "normal", 0.0, "energy_err",
               "energy error, undamped two-disk oscillation", (1e-6, 1e3)))
    for ax, kind, z, key, title, ylim in panels:
        for method, (colour, _) in METHOD_STYLE.items():
            for precision, line in PRECISION_LINE.items():
                pts = [c for c in curves if c["method"] == method and c["precision"] ==
                       precision and c["kind"] == kind and math.isclose(_f(c["zeta"]), z)]
                if not pts:
                    continue
                x = np.array([_f(c["steps_per_contact"]) for c in pts])
                y = np.array([_f(c[key]) for c in pts])
                order = np.argsort(x)
                x, y = x[order], np.where(np.isfinite(y[order]), y[order], np.nan)
                ax.plot(x, np.clip(y, ylim[0], ylim[1]), line, color=colour, lw=1.4,
                        label=f"{method} {precision}")
                fail = [r for r in table if r["method"] == method and r["precision"] ==
                        precision and math.isclose(_f(r["zeta"]), z)]
                ratio = np.array([_f(c["ratio"]) for c in pts])[order]
                r_fail = _f(fail[0][f"{kind}_over_dt_crit"]) if fail else math.nan
                if math.isfinite(r_fail) and ratio.size:
                    # steps per contact is proportional to 1 / dt
                    x_fail = x[0] * ratio[0] / r_fail
                    up = np.argsort(ratio)
                    y_log = np.interp(r_fail, ratio[up],
                                      np.log10(np.clip(np.nan_to_num(y[up], nan=ylim[1]),
                                                       *ylim)))
                    ax.plot([x_fail], [10**y_log], "x", color=colour, ms=10, mew=2.5)
        ax.axvline(paper_steps, color="0.4", ls=":", lw=1)
        ax.text(paper_steps, ylim[0] * 1.5, " paper dt", color="0.4", fontsize=8)
        if key == "restitution_err":
            ax.axhline(0.05, color="0.6", lw=0.8)
        ax.set(xscale="log", yscale="log", ylim=ylim, title=title,
               xlabel="steps per contact", ylabel="relative error")
        ax.grid(True, which="both", alpha=0.2)
    axes[0].legend(fontsize=7, ncol=2, loc="lower left")
    fig.suptitle("Where the integrators fail (x: failure; dt_crit = 2 / w_max)")
    fig.tight_layout()
    return _save(fig, path)


def stability_map(table: list[dict], path: Path, paper_ratio: float = 0.338) -> Path:
    """Left: the step above which a contact's energy blows up (the smallest over the normal,
    tangential and wall modes) against the damping ratio, measured (markers) and the linear
    theory of the stiffest mode (thin dashed, f64 rows); right: the step above which a
    collision's restitution is off by more than 5 %. One line per method and precision."""
    fig = Figure(figsize=(12, 4.8))
    axes = fig.subplots(1, 2)
    for ax, key, title in ((axes[0], "unstable_over_dt_crit", "energy blows up above"),
                           (axes[1], "restitution_over_dt_crit",
                            "restitution off by more than 5 % above")):
        for method, (colour, marker) in METHOD_STYLE.items():
            for precision, line in PRECISION_LINE.items():
                rows = sorted((r for r in table if r["method"] == method and
                               r["precision"] == precision), key=lambda r: _f(r["zeta"]))
                if not rows:
                    continue
                z = [_f(r["zeta"]) for r in rows]
                ax.plot(z, [_f(r[key]) for r in rows], line, marker=marker, color=colour,
                        label=f"{method} {precision}")
                if precision == "f64" and key == "unstable_over_dt_crit":
                    theory = [min(_f(r["theory_tangential_over_dt_crit"]),
                                  _f(r["theory_normal_over_dt_crit"])) for r in rows]
                    ax.plot(z, theory, "--", color=colour, lw=0.8, alpha=0.8)
        ax.axhline(1.0, color="0.5", lw=0.8)
        ax.axhline(paper_ratio, color="tab:purple", lw=0.8, ls=":")
        ax.text(0.0, paper_ratio * 1.03, "paper dt", color="tab:purple", fontsize=8)
        ax.set(xlabel="damping ratio zeta (normal and tangential)", ylabel="dt / dt_crit",
               title=title, ylim=(0, None))
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    axes[0].text(0.99, 0.02, "thin dashed: linear theory (on the markers;\n"
                 "gear5: normal mode only, its tangential limit has none)",
                 transform=axes[0].transAxes, ha="right", va="bottom", fontsize=7)
    fig.suptitle("Stability map: dt_crit = 2 / w_max of the stiffest contact")
    fig.tight_layout()
    return _save(fig, path)


def speed_accuracy(points: list[dict], noise: dict, path: Path) -> Path:
    """Cost (CPU s per simulated s) against error, one panel per outcome and one for the
    worst outcome; Pareto front as a line, the paper's choice as a big star, the
    reference's seed-to-seed spread shaded (errors there are noise), the 2 % line dashed.
    Failed runs sit on the right edge."""
    keys = OUTCOMES + ("worst",)
    ncol = 3
    nrow = math.ceil((len(keys) + 1) / ncol)
    fig = Figure(figsize=(4.6 * ncol, 3.7 * nrow))
    axes = np.atleast_1d(fig.subplots(nrow, ncol)).ravel()
    # The physics switches change the model, not the numerics: drawn faint, not on the front.
    ok = [p for p in points if p["status"] == "ok" and p["group"] not in ("reference",
                                                                          "feature")]
    feats = [p for p in points if p["status"] == "ok" and p["group"] == "feature"]
    failed = [p for p in points if p["status"] != "ok"]
    for ax, key in zip(axes, keys, strict=False):
        err = np.array([_f(p.get(f"err_{key}")) for p in ok])
        cost = np.array([_f(p["cpu_per_sim_s"]) for p in ok])
        x_max = float(np.nanmax(err)) * 3 if err.size and np.isfinite(err).any() else 1.0
        for p, e, c in zip(ok, err, cost, strict=True):
            colour, marker = (METHOD_STYLE[p["integrator"]] if p["group"] == "dt"
                              else GROUP_STYLE.get(p["group"], ("0.3", "o")))
            big = p["group"] == "paper" and int(_f(p["seed"])) == 0
            ax.plot([max(e, 1e-5)], [c], marker, color=colour, ms=14 if big else 6,
                    mec="k" if big else colour, alpha=0.9)
        for p in feats:
            ax.plot([max(_f(p.get(f"err_{key}")), 1e-5)], [_f(p["cpu_per_sim_s"])], "h",
                    color="0.75", ms=4)
        for p in failed:
            colour, marker = (METHOD_STYLE.get(p["integrator"], ("0.3", "o"))
                              if p["group"] == "dt" else GROUP_STYLE.get(p["group"], ("0.3",
                                                                                     "o")))
            ax.plot([x_max], [_f(p["cpu_per_sim_s"]) if math.isfinite(
                _f(p["cpu_per_sim_s"])) else np.nanmin(cost)], "x", color=colour, ms=7)
        front = pareto_front(cost, err)
        if front.size:
            ax.step(np.maximum(err[front], 1e-5), cost[front], where="post", color="k",
                    lw=1, alpha=0.6)
        n = (np.nanmax([_f(noise.get(k)) for k in OUTCOMES]) if key == "worst"
             else _f(noise.get(key)))
        if math.isfinite(n):
            ax.axvspan(1e-5, n, color="0.85", zorder=0)
        ax.axvline(TOLERANCE, color="tab:red", ls="--", lw=0.8)
        finite = cost[np.isfinite(cost) & (cost > 0)]
        ylim = (finite.min() / 1.5, finite.max() * 1.5) if finite.size else (0.1, 100.0)
        ax.set(xscale="log", yscale="log", title=LABELS[key], xlabel="error vs reference",
               ylabel="CPU s per simulated s", ylim=ylim,
               xlim=(1e-5, max(1.0, x_max * 1.5) if math.isfinite(x_max) else 1.0))
        ax.grid(True, which="both", alpha=0.2)
    for ax in axes[len(keys):]:
        ax.axis("off")
    legend = axes[len(keys)]
    handles = []
    for method, (colour, marker) in METHOD_STYLE.items():
        handles.append(legend.plot([], [], marker, color=colour, label=f"dt grid: {method}")[0])
    for group, (colour, marker) in GROUP_STYLE.items():
        if group != "reference":
            handles.append(legend.plot([], [], marker, color=colour, label=group)[0])
    handles.append(legend.plot([], [], "x", color="0.3", label="failed (right edge)")[0])
    handles.append(legend.plot([], [], "-", color="k", label="Pareto front")[0])
    legend.legend(handles=handles, loc="center", fontsize=8,
                  title="grey band: seed-to-seed spread\nof the reference (noise);\n"
                        "red dashes: 2 %; faint: physics switches")
    fig.suptitle("Speed against accuracy: CPU time (one thread, serial mode) against error "
                 "in the outcomes; big star: the paper's choice")
    fig.tight_layout()
    return _save(fig, path)


def features(rows: list[dict], path: Path) -> Path:
    """Per switched-off feature: the change of the two outcomes the seeds reproduce best
    (packing fraction and mean coordination, signed, %) against the 2 % lines, and the CPU
    cost relative to the full model (settled pile, interleaved; whole deposition)."""
    fig = Figure(figsize=(11, 4.2))
    a0, a1 = fig.subplots(1, 2)
    labels = [r["feature"] for r in rows]
    y = np.arange(len(rows))
    for off, key, colour, name in ((-0.2, "change_packing_fraction", "tab:blue",
                                    "packing fraction"),
                                   (0.2, "change_mean_coordination", "tab:orange",
                                    "mean coordination")):
        a0.barh(y + off, [100 * _f(r[key]) for r in rows], height=0.38, color=colour,
                label=name)
    for x in (-100 * TOLERANCE, 100 * TOLERANCE):
        a0.axvline(x, color="tab:red", ls="--", lw=0.8)
    a0.axvline(0, color="k", lw=0.6)
    a0.set_yticks(y, labels, fontsize=8)
    a0.set(xlabel="change against the reference, %  (red: 2 %)",
           title="what switching it off changes")
    a0.legend(fontsize=8)
    a1.barh(y - 0.2, [_f(r["cost_ratio"]) for r in rows], height=0.38, color="tab:green",
            label="settled pile, interleaved")
    a1.barh(y + 0.2, [_f(r.get("run_cost_ratio", r["cost_ratio"])) for r in rows],
            height=0.38, color="tab:olive", label="whole deposition")
    a1.axvline(1.0, color="k", lw=0.8)
    a1.set_yticks(y, [""] * len(rows))
    a1.set(xlabel="CPU time / full model's", title="what it costs")
    a1.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    return _save(fig, path)
