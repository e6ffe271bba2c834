"""The tail statistics of one force network, per depth (primary) and global (secondary),
and the tables of docs/MODELS.md ("Measured: what differs beyond the noise").

Issue 27: under gravity the mean force grows with depth, so a PDF normalised by the pile's
global mean mixes depth scales. The primary view divides each force by the mean of its depth
band (``band`` grain diameters, :func:`taichi_dem.analysis.forces.normalise_by_bands`); the
global normalisation is kept as the labelled secondary view. For each view: the
truncated-exponential MLE beta on [1, 4] with its depth-stratified block-bootstrap interval
(cells of ``cell`` diameters, :mod:`taichi_dem.analysis.blocks`) beside the naive one, the
weak-force fraction, the likelihood-ratio test of the stretched form (plain, and divided by
the design effect of the spatial correlation), and the Clauset-Shalizi-Newman f_min scan with
its p-value (:mod:`taichi_dem.analysis.tailscan`). NumPy in, NumPy out.
"""

from __future__ import annotations

import math

import numpy as np

from taichi_dem.analysis.blocks import beta_block_interval, corrected_lr
from taichi_dem.analysis.forces import (
    normalise_by_bands,
    normalise_by_depth_profile,
    normalise_global,
)
from taichi_dem.analysis.tails import fit_exponential_mle
from taichi_dem.analysis.tailscan import scan_with_p_value

BAND = 4.0  # depth band of the primary normalisation, grain diameters
BAND_CHECK = (2.0, 8.0)  # the other widths, to show the result does not hang on it
PROFILE_CHECK = (2.0, 4.0, 8.0)  # the interpolated band-mean profile at these widths
CELL = 8.0  # block-bootstrap cells, grain diameters
WEAK = 0.1  # weak forces: f < WEAK <f>
CSN_BOOT = 200  # CSN synthetic sets per scan
LEVEL = 0.05
_NAN = float("nan")

# The scalars aggregated over realisations; "_global": the secondary view.
VIEW_KEYS = ("beta", "weak_fraction", "beta_block_low", "beta_block_high", "beta_naive_low",
             "beta_naive_high", "lr_statistic", "lr_p", "lr_design_effect", "lr_p_corrected",
             "stretched_alpha", "csn_f_min", "csn_beta", "csn_p")
SCALARS = (tuple(VIEW_KEYS) + tuple(f"{k}_global" for k in VIEW_KEYS)
           + tuple(f"beta_band{w:g}" for w in BAND_CHECK)
           + tuple(f"weak_fraction_band{w:g}" for w in BAND_CHECK)
           + tuple(f"beta_profile{w:g}" for w in PROFILE_CHECK))


def view_statistics(f_norm, x, y, d, seed: int = 0, n_boot: int = 1000,
                    csn_boot: int = CSN_BOOT) -> dict:
    """The VIEW_KEYS of one normalised force set (positions x, y in m, d the diameter)."""
    f_norm = np.asarray(f_norm, dtype=float)
    out = dict.fromkeys(VIEW_KEYS, _NAN)
    out["csn_curve"] = None
    if f_norm.size == 0:
        return out
    out["weak_fraction"] = float(np.mean(f_norm < WEAK))
    try:
        iv = beta_block_interval(f_norm, x, y, cell=CELL * d, n_boot=n_boot, seed=seed)
        out.update(beta=iv.beta, beta_block_low=iv.ci_low, beta_block_high=iv.ci_high,
                   beta_naive_low=iv.naive_low, beta_naive_high=iv.naive_high)
        lr = corrected_lr(f_norm, x, y, cell=CELL * d, level=LEVEL)
        out.update(lr_statistic=lr.comparison.statistic, lr_p=lr.comparison.p_value,
                   lr_design_effect=lr.design_effect, lr_p_corrected=lr.p_value,
                   stretched_alpha=lr.comparison.stretched.alpha)
    except ValueError:  # too few forces in [1, 4]
        pass
    try:
        fit = scan_with_p_value(f_norm, n_boot=csn_boot, seed=seed)
        out.update(csn_f_min=fit.f_min, csn_beta=fit.beta, csn_p=fit.p_value)
        out["csn_curve"] = {"f_min": fit.curve_f_min.tolist(), "beta": fit.curve_beta.tolist(),
                            "ks": fit.curve_ks.tolist(), "n_tail": fit.curve_n.tolist()}
    except ValueError:  # too few forces for a scan
        pass
    return {k: (float(v) if k != "csn_curve" else v) for k, v in out.items()}


def tail_statistics(f, x, y, d, seed: int = 0, n_boot: int = 1000,
                    csn_boot: int = CSN_BOOT) -> dict:
    """Both views of grain-grain forces f at contact points (x, y), m; d the grain diameter.

    Keys: VIEW_KEYS (per depth, bands of BAND d), the same with "_global", beta and the weak
    fraction for the bands of BAND_CHECK, beta with the forces over the interpolated profile
    of band means (:func:`~taichi_dem.analysis.forces.normalise_by_depth_profile`) for the
    widths of PROFILE_CHECK, and the CSN curves ("csn_curve",
    "csn_curve_global") for the beta(f_min) figure."""
    f = np.asarray(f, dtype=float)
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    per_depth = view_statistics(normalise_by_bands(f, y, BAND * d), x, y, d, seed, n_boot,
                                csn_boot)
    glob = view_statistics(normalise_global(f), x, y, d, seed, n_boot, csn_boot)
    out = {**per_depth, **{f"{k}_global": v for k, v in glob.items()}}
    for w in BAND_CHECK:
        fn = normalise_by_bands(f, y, w * d)
        out[f"weak_fraction_band{w:g}"] = float(np.mean(fn < WEAK)) if f.size else _NAN
        try:
            out[f"beta_band{w:g}"] = fit_exponential_mle(fn, n_boot=0).beta
        except ValueError:
            out[f"beta_band{w:g}"] = _NAN
    for w in PROFILE_CHECK:
        try:
            out[f"beta_profile{w:g}"] = fit_exponential_mle(
                normalise_by_depth_profile(f, y, w * d), n_boot=0).beta
        except ValueError:
            out[f"beta_profile{w:g}"] = _NAN
    return out


def _spread(values) -> dict:
    """mean, std (ddof 1) and n of the finite values, as study.comparison.spread (which
    imports this module: no import back)."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    return {"mean": float(v.mean()) if v.size else _NAN,
            "std": float(v.std(ddof=1)) if v.size > 1 else _NAN, "n": int(v.size)}


def _cell(s: dict, digits: int = 3) -> str:
    if s["n"] == 0 or not math.isfinite(s["mean"]):
        return "-"
    sd = f" +- {s['std']:.{digits}f}" if s["n"] > 1 and math.isfinite(s["std"]) else ""
    return f"{s['mean']:.{digits}f}{sd}"


def _rejections(rows: list[dict], key: str) -> str:
    p = [r[key] for r in rows if r.get(key) is not None and math.isfinite(r[key])]
    return f"{sum(v < LEVEL for v in p)}/{len(p)}"


def markdown_tables(summary: dict, rows: dict, t: dict, labels: dict, fractal_excess: dict,
                    fractal_first: dict) -> str:
    """The tables of docs/MODELS.md from compare's ensemble ``summary`` ({model: {key:
    spread}}), its ``rows`` ({model: [per-realisation dicts]}), the t values ``t``
    ({model: {key: t}}), the D - D(null) spreads over realisations and the first
    realisation's fractal rows (:func:`taichi_dem.study.comparison.fractal_rows`)."""
    n = {m: summary[m]["beta"]["n"] for m in labels}
    lines = [f"Per depth (bands of {BAND:g} d; primary) and global (secondary); mean +- sd "
             f"over realisations; LR: piles rejecting the exponential on [1, 4] at "
             f"{LEVEL:g}, plain / corrected for correlation (cells of {CELL:g} d).", "",
             "| | view | beta (MLE, [1, 4]) | weak fraction | stretched alpha | LR rejects "
             "(plain / corrected) | design effect |", "|---|---|---|---|---|---|---|"]
    for m, label in labels.items():
        for view, suffix in (("per depth", ""), ("global", "_global")):
            s = summary[m]
            lines.append(
                f"| {label} ({n[m]}) | {view} | {_cell(s['beta' + suffix])} | "
                f"{_cell(s['weak_fraction' + suffix])} | {_cell(s['stretched_alpha' + suffix], 2)}"
                f" | {_rejections(rows[m], 'lr_p' + suffix)} / "
                f"{_rejections(rows[m], 'lr_p_corrected' + suffix)} | "
                f"{_cell(s['lr_design_effect' + suffix], 2)} |")
    for m, label in labels.items():
        if m in t:
            lines.append(f"| t, DEM vs {label} | per depth / global | "
                         f"{t[m]['beta']:.1f} / {t[m]['beta_global']:.1f} | "
                         f"{t[m]['weak_fraction']:.1f} / {t[m]['weak_fraction_global']:.1f} | "
                         f"{t[m]['stretched_alpha']:.1f} / {t[m]['stretched_alpha_global']:.1f}"
                         " | | |")
    lines += ["", f"Band-width check (per depth): beta and weak fraction for bands of "
              f"{BAND_CHECK[0]:g}, {BAND:g} and {BAND_CHECK[1]:g} d.", "",
              "| | beta, " + " / ".join(f"{w:g} d" for w in (BAND_CHECK[0], BAND, BAND_CHECK[1]))
              + " | weak fraction, same bands | beta over the interpolated profile, "
              + " / ".join(f"{w:g} d" for w in PROFILE_CHECK) + " |", "|---|---|---|---|"]
    for m, label in labels.items():
        s = summary[m]
        b = [s[f"beta_band{BAND_CHECK[0]:g}"], s["beta"], s[f"beta_band{BAND_CHECK[1]:g}"]]
        w = [s[f"weak_fraction_band{BAND_CHECK[0]:g}"], s["weak_fraction"],
             s[f"weak_fraction_band{BAND_CHECK[1]:g}"]]
        pr = [s[f"beta_profile{v:g}"] for v in PROFILE_CHECK]
        lines.append(f"| {label} | " + " / ".join(_cell(v) for v in b) + " | "
                     + " / ".join(_cell(v) for v in w) + " | "
                     + " / ".join(_cell(v) for v in pr) + " |")
    lines += ["", "CSN scan (KS-minimising f_min of the exponential above it, p-value from "
              f"{CSN_BOOT} semi-parametric synthetic sets; p <= 0.1 rules it out):", "",
              "| | view | f_min | beta(f_min) | p | piles with p <= 0.1 |",
              "|---|---|---|---|---|---|"]
    for m, label in labels.items():
        for view, suffix in (("per depth", ""), ("global", "_global")):
            s = summary[m]
            p = [r["csn_p" + suffix] for r in rows[m] if math.isfinite(r["csn_p" + suffix])]
            lines.append(f"| {label} | {view} | {_cell(s['csn_f_min' + suffix], 2)} | "
                         f"{_cell(s['csn_beta' + suffix])} | {_cell(s['csn_p' + suffix], 2)} | "
                         f"{sum(v <= 0.1 for v in p)}/{len(p)} |")
    lines += ["", "Intervals of beta (per depth) of the first realisation: block bootstrap "
              "against the naive one, and the spread over realisations:", "",
              "| | beta | block 95 % | naive 95 % | width ratio | 3.92 sd over realisations |",
              "|---|---|---|---|---|---|"]
    for m, label in labels.items():
        r = rows[m][0]
        ratio = ((r["beta_block_high"] - r["beta_block_low"])
                 / (r["beta_naive_high"] - r["beta_naive_low"]))
        lines.append(f"| {label} | {r['beta']:.3f} | [{r['beta_block_low']:.3f}, "
                     f"{r['beta_block_high']:.3f}] | [{r['beta_naive_low']:.3f}, "
                     f"{r['beta_naive_high']:.3f}] | {ratio:.2f} | "
                     f"{3.92 * summary[m]['beta']['std']:.3f} |")
    lines += ["", "Box-counting D of the strong network, first realisation, and its three "
              "nulls (mean +- sd over null seeds); D - D(null) over realisations:", "",
              "| | D | shuffled | layered (2 d) | random segments | D - shuffled | "
              "D - layered | D - random |", "|---|---|---|---|---|---|---|---|"]
    for m, label in labels.items():
        fr = fractal_first[m]
        cells = [_cell(_spread([row["box_dimension"] for row in fr[k]]))
                 for k in ("shuffled", "layered", "random")]
        ex = [_cell(fractal_excess[m][k]) for k in ("shuffled", "layered", "random")]
        lines.append(f"| {label} | {fr['real']['box_dimension']:.3f} | " + " | ".join(cells)
                     + " | " + " | ".join(ex) + " |")
    return "\n".join(lines) + "\n"
