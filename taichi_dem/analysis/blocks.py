"""Intervals and tests that count the spatial correlation of contact forces.

Neighbouring contacts of a pile share their load (a force chain runs through several), so
its forces are not independent samples: a bootstrap that redraws single contacts, or a
likelihood-ratio test that takes each contact as one independent sample, is too confident.

* **Depth-stratified spatial block bootstrap.** The plane is cut into square cells of side
  ``cell`` (about 8 grain diameters: longer than a force chain's correlation length, short
  enough to leave tens of cells); cells are grouped in depth bands (the rows of cells); a
  bootstrap set redraws, with replacement, m_s - 1 of the m_s cells of each band s from that
  band, and takes all the contacts of every drawn cell. Drawing m_s - 1 rather than m_s
  (McCarthy & Snowden 1985) makes the bootstrap variance of a mean the unbiased one,
  s^2 / m_s: with the 6-9 cells a band of a pile holds, drawing m_s would shrink it by
  (m_s - 1) / m_s and under-cover. The depth profile of the pile is kept (no
  band is ever over- or under-represented) and the correlation inside a cell is kept whole
  (Kunsch 1989; Lahiri, "Resampling methods for dependent data", 2003, ch. 12 for spatial
  blocks). For statistics of sample means (the tail MLE beta is a function of one) each set
  costs two sums per cell.
* **Design effect.** The variance of a sum of n correlated contributions r_i over its
  independent value n Var(r) (Kish's design effect), with the block-bootstrap variance in
  the numerator: sum_s m_s s_s^2(R_c), R_c the cells' totals and s_s^2 their sample
  variance (ddof 1) within band s, the unbiased estimate; no Monte Carlo is needed.
* **Likelihood-ratio test corrected for correlation.** Under the exponential, the LR
  statistic of the stretched against the exponential form is the square of the efficient
  score for alpha at alpha = 1 over its independent-sample variance. With correlated samples
  the score's variance is deff times larger and LR ~ deff chi^2_1 (Rao & Scott 1981 for the
  same correction of chi^2 tests). deff itself is estimated from few cells, so LR / deff is
  compared with F(1, nu), nu = cells - bands, the degrees of freedom of the variance
  estimate (Rao & Scott's F form; chi^2_1 for nu -> infinity). The score
  contributions are r_i = u_i - b f_i, u = f ln f (the derivative of -c f^alpha in alpha at
  alpha = 1, up to the factor -c), with b the regression of u on f (the part along the
  nuisance parameter c projected out).

NumPy in, NumPy out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from taichi_dem.analysis.tails import (
    DEFAULT_RANGE,
    TailComparison,
    beta_from_mean,
    chi2_1dof_sf,
    compare_tails,
)

CELL_DIAMETERS = 8.0  # default cell side in grain diameters
_T_NODES, _T_WEIGHTS = np.polynomial.legendre.leggauss(200)  # for f1_sf, computed once


@dataclass(frozen=True)
class Blocks:
    """Cell and depth-band labels of samples: cell (M,) in [0, n_cells), band_of_cell
    (n_cells,) in [0, n_bands); cells with no sample are dropped from the numbering."""

    cell: np.ndarray
    band_of_cell: np.ndarray

    @property
    def n_cells(self) -> int:
        return int(self.band_of_cell.size)


def make_blocks(x, y, cell: float) -> Blocks:
    """Square cells of side ``cell`` (m, or any unit of x and y) from the lower-left sample;
    the depth band of a cell is its row. ValueError for a non-positive cell."""
    if not (math.isfinite(cell) and cell > 0):
        raise ValueError(f"block cell side must be > 0; got {cell}")
    x, y = np.asarray(x, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
    if x.shape != y.shape:
        raise ValueError(f"x and y must have the same shape; got {x.shape} and {y.shape}")
    if x.size == 0:
        return Blocks(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
    col = np.floor((x - x.min()) / cell).astype(np.int64)
    row = np.floor((y - y.min()) / cell).astype(np.int64)
    key = row * (int(col.max()) + 1) + col
    uniq, cell_id = np.unique(key, return_inverse=True)
    return Blocks(cell_id.astype(np.int64), (uniq // (int(col.max()) + 1)).astype(np.int64))


def resampled_totals(values, blocks: Blocks, n_boot: int, seed: int = 0) -> np.ndarray:
    """(n_boot, K) totals of the K columns of ``values`` (M, K) over the block-bootstrap sets
    (m_s - 1 of each band's m_s cells redrawn with replacement; a band of one cell is
    always taken whole: it adds no variance, and drops out of nothing)."""
    v = np.asarray(values, dtype=float).reshape(blocks.cell.size, -1)
    per_cell = np.zeros((blocks.n_cells, v.shape[1]))
    np.add.at(per_cell, blocks.cell, v)
    rng = np.random.default_rng(seed)
    totals = np.zeros((n_boot, v.shape[1]))
    for band in np.unique(blocks.band_of_cell):
        members = np.flatnonzero(blocks.band_of_cell == band)
        if members.size == 1:
            totals += per_cell[members[0]]
            continue
        draw = members[rng.integers(0, members.size, size=(n_boot, members.size - 1))]
        # scaled by m_s / (m_s - 1): the band keeps its weight in the totals
        totals += per_cell[draw].sum(axis=1) * (members.size / (members.size - 1))
    return totals


def design_effect(r, blocks: Blocks) -> float:
    """Between-cell variance of sum(r) (sum over bands of m_s times the cell totals' sample
    variance) over its independent value n Var(r). 1 for independent samples on average;
    NaN when Var(r) = 0 or no band has two cells."""
    r = np.asarray(r, dtype=float).ravel()
    n = r.size
    var_iid = n * r.var()
    if n < 2 or not var_iid > 0:
        return float("nan")
    per_cell = np.bincount(blocks.cell, weights=r, minlength=blocks.n_cells)
    var_block, used = 0.0, False
    for band in np.unique(blocks.band_of_cell):
        totals = per_cell[blocks.band_of_cell == band]
        if totals.size > 1:
            var_block += totals.size * totals.var(ddof=1)
            used = True
    return float(var_block / var_iid) if used else float("nan")


def degrees_of_freedom(blocks: Blocks) -> int:
    """Cells minus bands (each band's mean uses one): the design effect's degrees of
    freedom."""
    return int(blocks.n_cells - np.unique(blocks.band_of_cell).size)


def f1_sf(x: float, nu: float) -> float:
    """P(F(1, nu) > x) = P(|t_nu| > sqrt(x)), by Gauss-Legendre integration of Student's t
    density on [0, sqrt(x)] (200 nodes in arctan-stretched coordinates: < 1e-10 of the
    tail for nu >= 2); chi^2_1 for nu = inf."""
    if x <= 0:
        return 1.0
    if not math.isfinite(nu):
        return chi2_1dof_sf(x)
    if nu < 1:
        return float("nan")
    t = math.sqrt(x)
    # u = arctan(s / sqrt(nu)) maps [0, t] to [0, arctan(t / sqrt(nu))]: a smooth integrand
    # cos(u)^(nu - 1) (the t density times ds/du), integrated on that interval
    u_hi = math.atan(t / math.sqrt(nu))
    nodes, weights = _T_NODES, _T_WEIGHTS
    u = 0.5 * u_hi * (nodes + 1.0)
    log_c = math.lgamma(0.5 * (nu + 1)) - math.lgamma(0.5 * nu) - 0.5 * math.log(math.pi)
    inside = float(np.dot(0.5 * u_hi * weights, np.cos(u) ** (nu - 1.0))) * math.exp(log_c)
    return max(0.0, 1.0 - 2.0 * inside)


@dataclass(frozen=True)
class BlockInterval:
    """beta with the block-bootstrap percentile interval and the naive (contact) one."""

    beta: float
    ci_low: float
    ci_high: float
    naive_low: float
    naive_high: float
    confidence: float
    n_samples: int
    n_cells: int


def beta_block_interval(f_norm, x, y, cell: float, lo: float = DEFAULT_RANGE[0],
                        hi: float = DEFAULT_RANGE[1], n_boot: int = 1000,
                        confidence: float = 0.95, seed: int = 0) -> BlockInterval:
    """The truncated-exponential MLE beta on [lo, hi] with its block-bootstrap interval.

    The normalised forces are taken as given (the per-depth means are not re-estimated in
    each set). The naive interval redraws single in-range samples, as
    :func:`taichi_dem.analysis.tails.fit_exponential_mle` does. A set with one cell per
    band (a pile narrower than two cells) has no block interval: NaN bounds."""
    f = np.asarray(f_norm, dtype=float).ravel()
    keep = np.isfinite(f) & (f >= lo) & (f <= hi)
    if keep.sum() < 10:
        raise ValueError(f"tail MLE needs >= 10 samples in [{lo}, {hi}]; got {keep.sum()}")
    blocks = make_blocks(np.asarray(x, dtype=float).ravel()[keep],
                         np.asarray(y, dtype=float).ravel()[keep], cell)
    fk = f[keep]
    length = hi - lo
    beta = float(beta_from_mean(fk.mean() - lo, length))
    totals = resampled_totals(np.column_stack([np.ones_like(fk), fk - lo]), blocks, n_boot,
                              seed)
    boot = beta_from_mean(totals[:, 1] / np.maximum(totals[:, 0], 1.0), length)
    rng = np.random.default_rng(seed + 1)
    means = np.empty(n_boot)
    chunk = max(1, 2_000_000 // fk.size)  # bounded memory for the index draws
    for start in range(0, n_boot, chunk):
        idx = rng.integers(0, fk.size, size=(min(chunk, n_boot - start), fk.size))
        means[start:start + idx.shape[0]] = fk[idx].mean(axis=1)
    naive = beta_from_mean(means - lo, length)
    q = [0.5 * (1.0 - confidence), 0.5 * (1.0 + confidence)]
    b_lo, b_hi = (float(v) for v in np.quantile(boot, q))
    if degrees_of_freedom(blocks) < 1:  # one cell per band: no replicate to redraw
        b_lo = b_hi = float("nan")
    n_lo, n_hi = (float(v) for v in np.quantile(naive, q))
    return BlockInterval(beta, b_lo, b_hi, n_lo, n_hi, confidence, int(fk.size),
                         blocks.n_cells)


def alpha_score(f) -> np.ndarray:
    """The efficient-score contributions for alpha at alpha = 1 (module docstring), centred."""
    f = np.asarray(f, dtype=float).ravel()
    u = f * np.log(f)
    fc, uc = f - f.mean(), u - u.mean()
    var_f = float(np.dot(fc, fc))
    b = float(np.dot(uc, fc)) / var_f if var_f > 0 else 0.0
    return uc - b * fc


@dataclass(frozen=True)
class CorrectedLR:
    """The tail comparison with its LR statistic divided by the design effect; p_value from
    F(1, dof)."""

    comparison: TailComparison
    design_effect: float
    dof: int
    statistic: float
    p_value: float
    preferred: str
    n_cells: int


def corrected_lr(f_norm, x, y, cell: float, lo: float = DEFAULT_RANGE[0],
                 hi: float = DEFAULT_RANGE[1], level: float = 0.05) -> CorrectedLR:
    """:func:`taichi_dem.analysis.tails.compare_tails` on [lo, hi], with LR / deff against
    F(1, cells - bands) (deff of the alpha score over the spatial cells; deff below 1, which
    only noise gives, is kept: the correction is not one-sided)."""
    f = np.asarray(f_norm, dtype=float).ravel()
    keep = np.isfinite(f) & (f >= lo) & (f <= hi)
    comparison = compare_tails(f, lo, hi, level=level, n_boot=0)
    blocks = make_blocks(np.asarray(x, dtype=float).ravel()[keep],
                         np.asarray(y, dtype=float).ravel()[keep], cell)
    deff = design_effect(alpha_score(f[keep]), blocks)
    dof = degrees_of_freedom(blocks)
    stat = comparison.statistic / deff if deff > 0 else float("nan")
    p = f1_sf(stat, dof) if math.isfinite(stat) and dof >= 1 else float("nan")
    return CorrectedLR(comparison, deff, dof, float(stat), float(p),
                       "stretched" if p < level else "exponential", blocks.n_cells)
