"""Janssen's law for a walled column: the fit, the direct K, the walls' share of the weight.

NumPy in, NumPy out (docs/ANALYSIS.md, section 5). In a column of width W whose grains lean
on walls of friction mu_w fully mobilised upward, with sigma_xx = K sigma_yy, the mean
vertical stress at depth z below the fill height H (compression positive, N/m in 2D) is

    sigma_v(z) = (rho_b g W / (2 mu_w K)) (1 - exp(-2 mu_w K z / W)),

hydrostatic rho_b g z near the top, saturating at rho_b g W / (2 mu_w K) below a few
W / (2 mu_w K). rho_b is the bulk mass per area (:func:`taichi_dem.analysis.stress.bulk`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from taichi_dem.analysis.forces import state_array
from taichi_dem.core.walls import WALL_BOTTOM, WALL_LEFT, WALL_RIGHT


def janssen_sigma(z: np.ndarray, k: float, rho_g: float, width: float, mu_w: float
                  ) -> np.ndarray:
    """Janssen's sigma_v(z), N/m; rho_g = rho_b g (N/m^3 in 2D: N/m per m of depth)."""
    z = np.asarray(z, dtype=float)
    if mu_w * k == 0.0:
        return rho_g * z
    a = 2.0 * mu_w * k / width
    return rho_g / a * -np.expm1(-a * z)


@dataclass(frozen=True)
class JanssenFit:
    """k: fitted K; rms: rms residual, N/m; rms_rel: rms / mean |sigma_v|; saturation: the
    asymptotic stress rho_b g W / (2 mu_w K), N/m; length: W / (2 mu_w K), m."""

    k: float
    rms: float
    rms_rel: float
    saturation: float
    length: float


def fit_janssen(z: np.ndarray, sigma_v: np.ndarray, rho_g: float, width: float, mu_w: float,
                k_range: tuple[float, float] = (1e-3, 20.0)) -> JanssenFit:
    """Least-squares K of :func:`janssen_sigma` to data (z m, sigma_v N/m), rho_g, W, mu_w
    given. The residual is unimodal in K (sigma_v falls monotonically with K at every z), so
    a log-spaced scan and a golden-section refinement find the minimum to ~1e-10."""
    z = np.asarray(z, dtype=float).ravel()
    s = np.asarray(sigma_v, dtype=float).ravel()
    good = np.isfinite(z) & np.isfinite(s)
    z, s = z[good], s[good]
    if len(z) < 3:
        raise ValueError(f"a Janssen fit needs at least 3 finite points, got {len(z)}")
    if not (rho_g > 0 and width > 0 and mu_w > 0):
        raise ValueError(f"rho_g = {rho_g}, width = {width} and mu_w = {mu_w} must be > 0 "
                         f"(with mu_w = 0 the law is hydrostatic and K is not defined)")

    def cost(log_k):
        return float(np.sum((janssen_sigma(z, math.exp(log_k), rho_g, width, mu_w) - s) ** 2))

    lo, hi = math.log(k_range[0]), math.log(k_range[1])
    grid = np.linspace(lo, hi, 200)
    best = int(np.argmin([cost(g) for g in grid]))
    a, b = grid[max(best - 1, 0)], grid[min(best + 1, len(grid) - 1)]
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(80):
        c, d = b - ratio * (b - a), a + ratio * (b - a)
        if cost(c) < cost(d):
            b = d
        else:
            a = c
    k = math.exp(0.5 * (a + b))
    rms = math.sqrt(cost(math.log(k)) / len(z))
    length = width / (2.0 * mu_w * k)
    return JanssenFit(k, rms, rms / float(np.mean(np.abs(s))), rho_g * length, length)


@dataclass(frozen=True)
class WallShare:
    """Vertical wall forces, N: floor, side walls (upward positive), the weight, and
    side / weight (the walls' share; Janssen's column hands most of its weight to them)."""

    floor: float
    sides: float
    weight: float
    side_share: float


def wall_share(state) -> WallShare:
    """The floor's and the side walls' vertical force sums against the weight."""
    wid = state_array(state, "wall_id").astype(np.int64)
    fy = state_array(state, "wall_force").reshape(-1, 2)[:, 1]
    weight = float(np.sum(state["mass"]) * np.linalg.norm(np.asarray(state["gravity"])))
    sides = float(fy[(wid == WALL_LEFT) | (wid == WALL_RIGHT)].sum())
    return WallShare(float(fy[wid == WALL_BOTTOM].sum()), sides, weight,
                     sides / weight if weight > 0 else float("nan"))


def wall_pressure(state, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Side-wall normal stress and friction mobilisation in height bins (edges, m).

    Returns ``(p, mobilised)``, each (B,): p the mean of the two walls' normal force per
    height in the bin (N/m, the grains' sigma_xx at the wall); mobilised the bin's upward
    wall friction over its normal force, sum F_t,y / sum F_n (mu_w when the friction is
    fully mobilised upward, as Janssen assumes; negative when the walls hold the grains
    down; NaN in an empty bin)."""
    wid = state_array(state, "wall_id").astype(np.int64)
    wi = state_array(state, "wall_contact_i").astype(np.int64)
    f = state_array(state, "wall_force").reshape(-1, 2)
    side = (wid == WALL_LEFT) | (wid == WALL_RIGHT)
    y = np.asarray(state["pos"], dtype=float).reshape(-1, 2)[wi[side], 1]
    fn, ft = np.abs(f[side, 0]), f[side, 1]
    edges = np.asarray(edges, dtype=float)
    k = np.digitize(y, edges) - 1
    nb = len(edges) - 1
    inside = (k >= 0) & (k < nb)
    fn_sum = np.bincount(k[inside], fn[inside], nb)
    ft_sum = np.bincount(k[inside], ft[inside], nb)
    p = fn_sum / (2.0 * np.diff(edges))
    with np.errstate(invalid="ignore", divide="ignore"):
        mobilised = np.where(fn_sum > 0, ft_sum / fn_sum, np.nan)
    return p, mobilised


def wall_sliding_fraction(state, mu_w: float, y_range: tuple[float, float],
                          tol: float = 1e-3) -> float:
    """Fraction of side-wall contacts with centres in ``y_range`` (m) at the Coulomb limit,
    |F_t| >= (1 - tol) mu_w F_n (NaN if none; the others stick or roll along the wall)."""
    wid = state_array(state, "wall_id").astype(np.int64)
    wi = state_array(state, "wall_contact_i").astype(np.int64)
    f = state_array(state, "wall_force").reshape(-1, 2)
    y = np.asarray(state["pos"], dtype=float).reshape(-1, 2)[wi, 1]
    pick = ((wid == WALL_LEFT) | (wid == WALL_RIGHT)) & (y >= y_range[0]) & (y < y_range[1])
    if not pick.any():
        return float("nan")
    return float(np.mean(np.abs(f[pick, 1]) >= (1.0 - tol) * mu_w * np.abs(f[pick, 0])))


def wall_sliding_profile(state, mu_w: float, edges: np.ndarray, tol: float = 1e-3
                         ) -> tuple[np.ndarray, np.ndarray]:
    """The Coulomb-limit fraction of :func:`wall_sliding_fraction` in height bins (edges, m):
    ``(fraction, count)``, each (B,), the fraction of the side-wall contacts with centres in
    the bin that slide (NaN where a bin has none) and how many contacts the bin has.
    Janssen's full mobilisation means every wall contact slides upward, at every depth: a
    fraction of 1 in every bin. Unlike the fitted mu K, which the slices' balance fixes
    whatever the contacts do, this reads the contacts themselves."""
    wid = state_array(state, "wall_id").astype(np.int64)
    wi = state_array(state, "wall_contact_i").astype(np.int64)
    f = state_array(state, "wall_force").reshape(-1, 2)
    side = (wid == WALL_LEFT) | (wid == WALL_RIGHT)
    y = np.asarray(state["pos"], dtype=float).reshape(-1, 2)[wi[side], 1]
    slides = np.abs(f[side, 1]) >= (1.0 - tol) * mu_w * np.abs(f[side, 0])
    edges = np.asarray(edges, dtype=float)
    k = np.digitize(y, edges) - 1
    inside = (k >= 0) & (k < len(edges) - 1)
    count = np.bincount(k[inside], minlength=len(edges) - 1)
    sliding = np.bincount(k[inside], slides[inside].astype(float), len(edges) - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        fraction = np.where(count > 0, sliding / count, np.nan)
    return fraction, count


@dataclass(frozen=True)
class ColumnMeasurement:
    """Janssen's analysis of a settled column (docs/ANALYSIS.md, section 5).

    Arrays over height samples: y (m), z = H - y (m), sigma_v and sigma_h (the width-averaged
    sigma_yy and sigma_xx, N/m), wall_p (side walls' normal stress, N/m, NaN where no wall
    contact), fit_mask (the samples fitted). Scalars: rho_b (kg/m^2), g (m/s^2), H (m),
    width W (m), mu_w, fit (:class:`JanssenFit`), k_direct = sum sigma_h / sum sigma_v over
    the fitted samples (K from the stress tensor of the bulk), k_wall = the same with the
    walls' normal stress, mobilised = sum F_t,y / sum F_n over the side-wall contacts there
    (mu_w when fully mobilised upward), sliding (the fraction of those contacts at the
    Coulomb limit: :func:`wall_sliding_fraction`), fit_mobilised (the fit with mu_w replaced by that
    measured mobilised friction: Janssen's law fixes only the product mu K), share
    (:class:`WallShare`), heights (lo, hi) m: the range those wall quantities are summed
    over, the fitted samples' (``floor_margin`` diameters above the floor, ``top_margin``
    below H)."""

    y: np.ndarray
    z: np.ndarray
    sigma_v: np.ndarray
    sigma_h: np.ndarray
    wall_p: np.ndarray
    fit_mask: np.ndarray
    rho_b: float
    g: float
    H: float
    width: float
    mu_w: float
    fit: JanssenFit
    k_direct: float
    k_wall: float
    mobilised: float
    sliding: float
    fit_mobilised: JanssenFit
    share: WallShare
    heights: tuple[float, float]


def wall_friction_of(state) -> float:
    """mu_wall of the state's scene (``config_toml``), 0 where wall friction is compiled out."""
    from taichi_dem.config import loads_toml

    if "config_toml" not in state:
        raise ValueError("the state carries no config_toml: pass mu_w")
    cfg = loads_toml(str(state["config_toml"]))
    return cfg.material.mu_wall if (cfg.model.friction and cfg.model.wall_friction) else 0.0


def measure_column(state, mu_w: float | None = None, width: float = 1.0,
                   floor_margin: float = 4.0, top_margin: float = 3.0) -> ColumnMeasurement:
    """Fit Janssen's K to a settled column and measure K directly.

    The stress profile (:func:`taichi_dem.analysis.stress.stress_profile`, Gaussian sd
    ``width`` mean diameters) is sampled every half diameter; the fit and the direct K use
    the samples more than ``floor_margin`` diameters above the floor (where the kernel
    reaches below it) and ``top_margin`` below the fill height H. mu_w defaults to the
    scene's wall friction."""
    from taichi_dem.analysis.stress import bulk, mean_diameter, stress_profile

    if mu_w is None:
        mu_w = wall_friction_of(state)
    d = mean_diameter(state)
    b = bulk(state)
    box_w = float(np.asarray(state["box"])[0])
    g = float(np.linalg.norm(np.asarray(state["gravity"])))
    y = np.arange(0.25 * d, b.fill_height + 2.0 * d, 0.5 * d)
    prof = stress_profile(state, y, width)
    sv, sh = prof.sigma[:, 1, 1], prof.sigma[:, 0, 0]
    z = b.fill_height - y
    mask = (y > floor_margin * d) & (z > top_margin * d)
    edges = np.concatenate([y - 0.25 * d, [y[-1] + 0.25 * d]])
    p_bins, _ = wall_pressure(state, edges)
    # Wall pressure in 2-diameter windows: a half-diameter bin holds zero or one contact.
    win = 4
    kernel = np.ones(win)
    p_wall = np.convolve(p_bins, kernel, "same") / np.convolve(np.ones_like(p_bins), kernel,
                                                               "same")
    heights = (floor_margin * d, b.fill_height - top_margin * d)
    _, mob_all = wall_pressure(state, np.array(heights))
    none = JanssenFit(float("nan"), float("nan"), float("nan"), float("inf"), float("inf"))
    mobilised = float(mob_all[0])
    fit = fit_janssen(z[mask], sv[mask], b.rho_b * g, box_w, mu_w) if mu_w > 0 else none
    fit_mob = (fit_janssen(z[mask], sv[mask], b.rho_b * g, box_w, mobilised)
               if mobilised > 0 else none)
    return ColumnMeasurement(
        y, z, sv, sh, p_wall, mask, b.rho_b, g, b.fill_height, box_w, float(mu_w), fit,
        float(sh[mask].sum() / sv[mask].sum()), float(p_wall[mask].sum() / sv[mask].sum()),
        mobilised, wall_sliding_fraction(state, mu_w, heights), fit_mob, wall_share(state),
        heights)
