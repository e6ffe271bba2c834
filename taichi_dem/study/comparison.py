"""DEM against the lattice models with error bars: per-realisation statistics, ensemble
means with their spread, and the fractal table with null models (docs/MODELS.md).

Used by ``apps/compare_models.py``. Every number of a realisation comes from
:mod:`taichi_dem.analysis`; this module only applies the same recipe to each network and
aggregates over seeds. The spread of an ensemble is the sample standard deviation over its
realisations (ddof = 1); the standard error of the mean is that over sqrt(n).
"""

from __future__ import annotations

import math

import numpy as np

from taichi_dem.analysis.forces import fit_exponential_tail, normalise_by_bands, normalise_global
from taichi_dem.analysis.fractal import (
    box_counting,
    correlation_dimension,
    null_networks,
    window_slopes,
)
from taichi_dem.analysis.network import strong_network
from taichi_dem.study.referee import BAND, CSN_BOOT, SCALARS, tail_statistics

STATS = ("beta", "weak_fraction", "fractal_dimension", "bottom_cv")
# Scalars of the extras that are also aggregated over realisations (a second table).
EXTRA_STATS = (("beta_least_squares_global", "fractal_inner_half", "fractal_outer_half",
                "fractal_minus_shuffled", "fractal_minus_layered", "fractal_minus_random",
                "correlation_dimension") + tuple(k for k in SCALARS if k not in STATS))
N_SHUFFLES = 5  # null networks of each kind per realisation for fractal_minus_*
LAYER = 2.0  # layers of the layered null, grain diameters
_NAN = float("nan")


def _nan_if_fails(fn):
    try:
        return float(fn())
    except ValueError:  # too few samples for the fit
        return _NAN


def realisation_statistics(f, x, y, segments, bottom_fy, d, n_boot: int = 1000,
                           seed: int = 0, csn_boot: int = CSN_BOOT) -> tuple[dict, dict]:
    """The four compared numbers of one network, and the extras.

    f, x, y: grain-grain |F| and contact points; segments: (p0, p1, f) of all contacts,
    walls included; bottom_fy: vertical floor force per bottom grain; d: mean grain
    diameter. ``beta`` is the truncated-exponential MLE on [1, 4] and ``weak_fraction``
    P(f < 0.1) of the forces normalised by the mean of their depth band (BAND diameters:
    the primary view, :func:`taichi_dem.study.referee.tail_statistics`; the same with
    "_global", normalised by the global mean, among the extras); ``fractal_dimension`` the
    box-counting slope of the strong network over [d, extent/4]; ``bottom_cv`` std / mean of
    the floor profile (one depth: it needs no depth normalisation). Extras: everything of
    tail_statistics (block and naive intervals, plain and corrected LR test, CSN scan, band
    check), the least-squares beta (global, for comparison), the inner- and outer-half
    box-counting slopes, D minus the mean D of N_SHUFFLES nulls of each kind (forces
    shuffled globally, within LAYER-diameter layers, random segments; same range; seeds 0 ..),
    the correlation dimension over [d, r_max] and the sample sizes.
    """
    f = np.asarray(f, dtype=float)
    tails = tail_statistics(f, x, y, d, seed=seed, n_boot=n_boot, csn_boot=csn_boot)
    f_depth = normalise_by_bands(f, np.asarray(y, dtype=float), BAND * d)
    p0, p1, fs = strong_network(*segments)
    bottom_fy = np.asarray(bottom_fy, dtype=float)
    cv = (float(np.std(bottom_fy) / np.mean(bottom_fy))
          if bottom_fy.size and np.mean(bottom_fy) > 0 else _NAN)
    excess = {"shuffled": _NAN, "layered": _NAN, "random": _NAN}
    try:
        bc = box_counting(p0, p1, min_box=d)
        dim, inner, outer = bc.dimension, bc.inner, bc.outer
        nulls = {k: [] for k in excess}
        for kind, _, q0, q1 in null_networks(*segments, n_seeds=N_SHUFFLES, layer=LAYER * d):
            nulls[kind].append(box_counting(q0, q1, min_box=d, max_box=bc.fit_hi).dimension)
        excess = {k: dim - float(np.mean(v)) for k, v in nulls.items()}
    except ValueError:
        dim = inner = outer = _NAN
    corr = _nan_if_fails(lambda: correlation_dimension(p0, p1, r_min=d, seed=seed).dimension)
    main = {"beta": tails["beta"], "weak_fraction": tails["weak_fraction"],
            "fractal_dimension": float(dim), "bottom_cv": cv}
    extra = {k: v for k, v in tails.items() if k not in main}
    extra.update({
        "beta_least_squares_global": _nan_if_fails(
            lambda: fit_exponential_tail(normalise_global(f)).beta),
        "fractal_inner_half": float(inner),
        "fractal_outer_half": float(outer),
        "fractal_minus_shuffled": excess["shuffled"],
        "fractal_minus_layered": excess["layered"],
        "fractal_minus_random": excess["random"],
        "correlation_dimension": corr,
        "n_contacts": int(f.size),
        "n_tail": int(np.sum((f_depth >= 1.0) & (f_depth <= 4.0))),
        "n_strong": int(fs.size),
    })
    return main, extra


def spread(values) -> dict:
    """mean, std (ddof 1; NaN for one value), sem = std / sqrt(n) and n of the finite values."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    n = int(v.size)
    mean = float(v.mean()) if n else _NAN
    std = float(v.std(ddof=1)) if n > 1 else _NAN
    return {"mean": mean, "std": std, "sem": std / math.sqrt(n) if n > 1 else _NAN, "n": n}


def ensemble(rows: list[dict], keys=STATS) -> dict:
    """{key: spread(...)} over realisations (a list of statistics dicts)."""
    return {k: spread([r[k] for r in rows]) for k in keys}


def welch_t(a: dict, b: dict) -> float:
    """|mean_a - mean_b| / sqrt(sem_a^2 + sem_b^2): how many standard errors apart two
    ensembles are (NaN when either has fewer than two realisations)."""
    if a["n"] < 2 or b["n"] < 2:
        return _NAN
    return abs(a["mean"] - b["mean"]) / math.hypot(a["sem"], b["sem"])


def significance(summary: dict, keys=STATS, reference: str = "dem") -> dict:
    """{model: {key: welch_t(reference, model)}} for every model but the reference."""
    return {m: {k: welch_t(summary[reference][k], summary[m][k]) for k in keys}
            for m in summary if m != reference}


def format_table(summary: dict, labels: dict, keys=STATS) -> str:
    """Rows "mean +- std (n)" per model; the +- is the standard deviation over seeds."""
    head = f"{'model':<12}" + "".join(f"{k:>24}" for k in keys)
    lines = [head, "-" * len(head)]
    for model, label in labels.items():
        cells = []
        for k in keys:
            s = summary[model][k]
            cell = (f"{s['mean']:.3f}" + (f" +- {s['std']:.3f}" if s["n"] > 1 else "")
                    + f" ({s['n']})")
            cells.append(f"{cell:>24}")
        lines.append(f"{label:<12}" + "".join(cells))
    lines.append("+-: standard deviation over realisations (seeds); (n): realisations")
    return "\n".join(lines)


def fractal_rows(segments, d: float, n_null_seeds: int = 5, seed: int = 0) -> dict:
    """Box-counting and correlation dimensions of a network's strong part and of its nulls.

    segments: (p0, p1, f) of all contacts. The fit range is [d, extent/4] for box counting
    and [d, r_max] (a quarter of the smaller side, see :func:`correlation_dimension`) for
    the correlation dimension; the nulls use the real network's ranges. Returns
    {"real": row, "shuffled": [rows], "random": [rows], "layered": [rows]} (forces
    shuffled within LAYER-diameter depth layers), a row holding D, R^2, the inner-
    and outer-half slopes, D2 with its halves, the ranges, and local-slope curves for the
    figure: 3-size window slopes over a wider range, from d / 4 (where single segments,
    D = 1, show) to extent / 2 for box counting and to r_max for the correlation sum.
    """
    p0, p1, f = (np.asarray(a, dtype=float) for a in segments)
    s0, s1, _ = strong_network(p0, p1, f)
    bc = box_counting(s0, s1, min_box=d)  # ValueError: a network under 4 d across
    try:
        r_max = correlation_dimension(s0, s1, r_min=d, seed=seed).fit_hi
    except ValueError:  # too small for a ball of radius d away from the edges
        r_max = None

    def row(q0, q1, null_seed):
        b = box_counting(q0, q1, min_box=d, max_box=bc.fit_hi)
        wide_b = box_counting(q0, q1, min_box=0.25 * d, max_box=2.0 * bc.fit_hi, n_sizes=19)
        b_sizes, b_slopes = window_slopes(wide_b.sizes, wide_b.values, sign=-1.0)
        try:
            c = (correlation_dimension(q0, q1, r_min=d, r_max=r_max, seed=null_seed)
                 if r_max else None)
            wide_c = (correlation_dimension(q0, q1, r_min=0.25 * d, r_max=r_max, n_sizes=16,
                                            seed=null_seed) if r_max else None)
        except ValueError:
            c = wide_c = None
        c_sizes, c_slopes = (window_slopes(wide_c.sizes, wide_c.values) if wide_c else
                             (np.zeros(0), np.zeros(0)))
        return {
            "box_dimension": b.dimension, "box_r2": b.r2, "box_inner": b.inner,
            "box_outer": b.outer, "box_range": [b.fit_lo, b.fit_hi],
            "box_local_sizes": b_sizes.tolist(), "box_local_slopes": b_slopes.tolist(),
            "corr_dimension": c.dimension if c else _NAN, "corr_inner": c.inner if c else _NAN,
            "corr_outer": c.outer if c else _NAN,
            "corr_range": [c.fit_lo, c.fit_hi] if c else [_NAN, _NAN],
            "corr_local_sizes": c_sizes.tolist(), "corr_local_slopes": c_slopes.tolist(),
            "n_segments": int(len(q0)),
        }

    out = {"real": row(s0, s1, seed), "shuffled": [], "random": [], "layered": []}
    for kind, k, q0, q1 in null_networks(p0, p1, f, n_seeds=n_null_seeds, seed=seed,
                                         layer=LAYER * d):
        out[kind].append(row(q0, q1, k))
    return out


FRACTAL_KEYS = ("box_dimension", "box_inner", "box_outer", "corr_dimension", "corr_inner",
                "corr_outer")


def format_fractal_table(rows_by_model: dict, labels: dict) -> str:
    """One line per network and null: each dimension as value (real) or mean +- std (nulls)."""
    head = f"{'network':<26}" + "".join(f"{k:>17}" for k in FRACTAL_KEYS)
    lines = [head, "-" * len(head)]
    for model, label in labels.items():
        rows = rows_by_model[model]
        lines.append(f"{label:<26}" + "".join(f"{rows['real'][k]:>17.3f}" for k in FRACTAL_KEYS))
        for kind in ("shuffled", "layered", "random"):
            s = {k: spread([r[k] for r in rows[kind]]) for k in FRACTAL_KEYS}
            cells = "".join(f"{s[k]['mean']:>9.3f} +-{s[k]['std']:.3f}" for k in FRACTAL_KEYS)
            lines.append(f"{'  ' + kind + ' null (' + str(s[FRACTAL_KEYS[0]]['n']) + ')':<26}"
                         + cells)
    real = next(iter(rows_by_model.values()))["real"]
    lines.append(f"box range [{real['box_range'][0]:.4g}, {real['box_range'][1]:.4g}], "
                 f"correlation range [{real['corr_range'][0]:.4g}, "
                 f"{real['corr_range'][1]:.4g}] (first network; m); +-: std over null seeds")
    return "\n".join(lines)
