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

from taichi_dem.analysis.forces import fit_exponential_tail, normalise_by_depth, normalise_global
from taichi_dem.analysis.fractal import (
    box_counting,
    correlation_dimension,
    null_networks,
    window_slopes,
)
from taichi_dem.analysis.network import strong_network
from taichi_dem.analysis.tails import compare_tails, fit_exponential_mle

STATS = ("beta", "weak_fraction", "fractal_dimension", "bottom_cv")
# Scalars of the extras that are also aggregated over realisations (a second table).
EXTRA_STATS = ("beta_least_squares", "beta_depth_normalised", "tail_stretched_alpha",
               "fractal_inner_half", "fractal_outer_half", "fractal_minus_shuffled",
               "correlation_dimension")
N_SHUFFLES = 5  # shuffled-force nulls per realisation for fractal_minus_shuffled
WEAK = 0.1  # weak forces: f < WEAK <f>
N_DEPTH_LAYERS = 8  # per-depth normalisation, as taichi_dem.analysis.summarise
_NAN = float("nan")


def _nan_if_fails(fn):
    try:
        return float(fn())
    except ValueError:  # too few samples for the fit
        return _NAN


def realisation_statistics(f, y, segments, bottom_fy, d, n_boot: int = 1000,
                           seed: int = 0) -> tuple[dict, dict]:
    """The four compared numbers of one network, and the extras.

    f, y: grain-grain |F| and heights; segments: (p0, p1, f) of all contacts, walls
    included; bottom_fy: vertical floor force per bottom grain; d: mean grain diameter.
    ``beta`` is the truncated-exponential MLE on [1, 4] of f / <f> (global mean);
    ``fractal_dimension`` the box-counting slope of the strong network over [d, extent/4].
    Extras: beta's bootstrap 95 % interval (``n_boot`` resamples, ``seed``), the
    least-squares beta of :func:`fit_exponential_tail` for comparison, the depth-normalised
    MLE beta, the stretched-exponential alpha and likelihood-ratio p-value, the inner- and
    outer-half box-counting slopes, D minus the mean D of N_SHUFFLES shuffled-force nulls of
    the same network (same range; seeds 0 ..), the correlation dimension over [d, r_max]
    (:func:`correlation_dimension`, default r_max) and the sample sizes.
    """
    f = np.asarray(f, dtype=float)
    f_norm = normalise_global(f)
    p0, p1, fs = strong_network(*segments)
    bottom_fy = np.asarray(bottom_fy, dtype=float)
    cv = (float(np.std(bottom_fy) / np.mean(bottom_fy))
          if bottom_fy.size and np.mean(bottom_fy) > 0 else _NAN)
    try:
        tail = compare_tails(f_norm, n_boot=n_boot, seed=seed)
        beta, ci = tail.exponential.beta, (tail.exponential.ci_low, tail.exponential.ci_high)
        alpha, p_lr, n_tail = tail.stretched.alpha, tail.p_value, tail.exponential.n_samples
    except ValueError:
        beta, ci, alpha, p_lr, n_tail = _NAN, (_NAN, _NAN), _NAN, _NAN, 0
    try:
        bc = box_counting(p0, p1, min_box=d)
        dim, inner, outer = bc.dimension, bc.inner, bc.outer
        shuffled = [box_counting(q0, q1, min_box=d, max_box=bc.fit_hi).dimension
                    for kind, _, q0, q1 in null_networks(*segments, n_seeds=N_SHUFFLES)
                    if kind == "shuffled"]
        excess = dim - float(np.mean(shuffled))
    except ValueError:
        dim = inner = outer = excess = _NAN
    corr = _nan_if_fails(lambda: correlation_dimension(p0, p1, r_min=d, seed=seed).dimension)
    main = {
        "beta": float(beta),
        "weak_fraction": float(np.mean(f_norm < WEAK)) if f.size else _NAN,
        "fractal_dimension": float(dim),
        "bottom_cv": cv,
    }
    extra = {
        "beta_ci95": [float(ci[0]), float(ci[1])],
        "beta_least_squares": _nan_if_fails(lambda: fit_exponential_tail(f_norm).beta),
        "beta_depth_normalised": _nan_if_fails(lambda: fit_exponential_mle(
            normalise_by_depth(f, np.asarray(y, dtype=float), N_DEPTH_LAYERS),
            n_boot=0).beta),
        "tail_stretched_alpha": float(alpha),
        "tail_lr_p_value": float(p_lr),
        "fractal_inner_half": float(inner),
        "fractal_outer_half": float(outer),
        "fractal_minus_shuffled": excess,
        "correlation_dimension": corr,
        "n_contacts": int(f.size),
        "n_tail": int(n_tail),
        "n_strong": int(fs.size),
    }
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
    {"real": row, "shuffled": [rows], "random": [rows]}, a row holding D, R^2, the inner-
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

    out = {"real": row(s0, s1, seed), "shuffled": [], "random": []}
    for kind, k, q0, q1 in null_networks(p0, p1, f, n_seeds=n_null_seeds, seed=seed):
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
        for kind in ("shuffled", "random"):
            s = {k: spread([r[k] for r in rows[kind]]) for k in FRACTAL_KEYS}
            cells = "".join(f"{s[k]['mean']:>9.3f} +-{s[k]['std']:.3f}" for k in FRACTAL_KEYS)
            lines.append(f"{'  ' + kind + ' null (' + str(s[FRACTAL_KEYS[0]]['n']) + ')':<26}"
                         + cells)
    real = next(iter(rows_by_model.values()))["real"]
    lines.append(f"box range [{real['box_range'][0]:.4g}, {real['box_range'][1]:.4g}], "
                 f"correlation range [{real['corr_range'][0]:.4g}, "
                 f"{real['corr_range'][1]:.4g}] (first network; m); +-: std over null seeds")
    return "\n".join(lines)
