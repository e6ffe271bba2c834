"""Silo discharge: the steady mass flow rate of a discharge table, and Beverloo's law.

NumPy in, NumPy out (docs/ANALYSIS.md, section 7). A discharge table is the mass out
(kg) and disks out against time (s) since the orifice opened (:mod:`taichi_dem.runs.stages`).
In 2D, the mass per unit time through a slot of width D is Beverloo's law

    W = C rho_2D sqrt(g) (D - k d)^(3/2),

rho_2D the areal bulk density (kg/m^2: the packing fraction times the disks' mass per
area), d the mean disk diameter; C and k are fitted. The exponent 3/2 is dimensional
analysis (W / rho_2D has units m^(3/2) s^-1 in 2D): :func:`fit_beverloo` with
``exponent=None`` fits it too, as a test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# The steady window, in fractions of the disks present when the orifice opened: from the
# time WINDOW[0] of them have left (the start-up transient is over: the flow has developed
# over the orifice) to the time WINDOW[1] have (the pile is still tall enough that the rate
# does not depend on its height).
WINDOW = (0.05, 0.25)
BLOCKS = 5  # independent sub-windows whose spread gives the rate's uncertainty


@dataclass(frozen=True)
class FlowRate:
    """rate: least-squares slope of mass out against time in [t0, t1], kg/s; err: its
    standard error from the spread of the rates of ``BLOCKS`` equal sub-windows (NaN with
    too few rows); complete: the table reached the window's end; disks: disks out in it."""

    rate: float
    err: float
    t0: float
    t1: float
    complete: bool
    disks: int


def flow_rate(t, mass_out, disks_out, n0: int, window: tuple[float, float] = WINDOW,
              blocks: int = BLOCKS) -> FlowRate:
    """The steady mass flow rate of a discharge table (t s, mass_out kg, disks_out, all
    (K,), t increasing), ``n0`` the disks present when the orifice opened. A table that
    stops before ``window[1] * n0`` disks have left is measured from ``window[0]`` to its
    end (``complete`` False). Rows with fewer than 3 points in the window give NaN."""
    t, m, n = (np.asarray(a, dtype=float).ravel() for a in (t, mass_out, disks_out))
    lo, hi = window[0] * n0, window[1] * n0
    started = np.flatnonzero(n >= lo)
    if started.size == 0:
        return FlowRate(math.nan, math.nan, math.nan, math.nan, False, 0)
    i0 = int(started[0])
    reached = np.flatnonzero(n >= hi)
    complete = reached.size > 0
    i1 = int(reached[0]) if complete else len(t) - 1
    tw, mw = t[i0:i1 + 1], m[i0:i1 + 1]
    disks = int(n[i1] - n[i0])
    if tw.size < 3 or tw[-1] <= tw[0]:
        return FlowRate(math.nan, math.nan, float(t[i0]), float(t[i1]), complete, disks)
    rate = float(np.polyfit(tw, mw, 1)[0])
    edges = np.linspace(tw[0], tw[-1], blocks + 1)
    if tw.size >= 2 * blocks:
        me = np.interp(edges, tw, mw)
        rates = np.diff(me) / np.diff(edges)
        err = float(np.std(rates, ddof=1) / math.sqrt(blocks))
    else:
        err = math.nan
    return FlowRate(rate, err, float(tw[0]), float(tw[-1]), complete, disks)


def clogged(t, disks_out, quiet_s: float) -> bool:
    """No disk has left over the last ``quiet_s`` seconds of the table (an arch spans the
    orifice; in 2D that happens for D below about 5 d)."""
    t, n = np.asarray(t, dtype=float), np.asarray(disks_out, dtype=float)
    if t.size < 2 or t[-1] - t[0] < quiet_s:
        return False
    before = np.flatnonzero(t <= t[-1] - quiet_s)
    return bool(before.size and n[before[-1]] == n[-1])


def areal_density(packing_fraction: float, mass, radius) -> float:
    """rho_2D, kg/m^2: the packing fraction times the disks' mass per disk area (sum m /
    sum pi R^2; with material.mass_model = "sphere", m = 4/3 pi rho R^3, so 4/3 rho R)."""
    mass, radius = np.asarray(mass, dtype=float), np.asarray(radius, dtype=float)
    return float(packing_fraction * mass.sum() / (math.pi * np.sum(radius**2)))


@dataclass(frozen=True)
class BeverlooFit:
    """W = a (D - k d)^n with a = C rho_2D sqrt(g). c, k, n and their standard errors
    (n_err 0 when fixed), cov: covariance of (ln a, k, n) (or of (ln a, k)), chi2_red: the
    reduced chi-square with the rates' errors; the errors are scaled by sqrt(max(1,
    chi2_red)), so scatter beyond the stated errors widens them."""

    c: float
    c_err: float
    k: float
    k_err: float
    n: float
    n_err: float
    a: float
    chi2_red: float
    dof: int
    cov: np.ndarray

    def predict(self, width, d: float) -> np.ndarray:
        x = np.asarray(width, dtype=float) - self.k * d
        return self.a * np.where(x > 0, np.abs(x), 0.0) ** self.n


def _model(p, width, d):
    ln_a, k, n = p
    x = width - k * d
    w = np.exp(ln_a) * x**n
    jac = np.stack([w, -n * d * w / x, w * np.log(x)], axis=1)
    return w, jac


def fit_beverloo(width, rate, err, d: float, rho_2d: float, g: float,
                 exponent: float | None = 1.5, max_iter: int = 200) -> BeverlooFit:
    """Weighted least squares of W = C rho_2D sqrt(g) (D - k d)^n to flow rates ``rate``
    (kg/s) with errors ``err`` at slot widths ``width`` (m); ``exponent=None`` fits n too.
    Levenberg-Marquardt on (ln a, k[, n]) from the exact solution of the linearised
    problem W^(1/n) = a^(1/n) (D - k d); keeps D - k d > 0 at every width."""
    width, rate = np.asarray(width, dtype=float), np.asarray(rate, dtype=float)
    err = np.asarray(err, dtype=float) * np.ones_like(rate)
    free = exponent is None
    n_par = 3 if free else 2
    if width.size <= n_par or not np.all((rate > 0) & (err > 0)):
        raise ValueError(f"a Beverloo fit needs more than {n_par} widths with positive rates "
                         f"and errors; got widths {width}, rates {rate}, errors {err}")
    n0 = 1.5 if free else float(exponent)
    slope, icept = np.polyfit(width, rate ** (1.0 / n0), 1, w=1.0 / err)
    p = np.array([n0 * math.log(slope), -icept / (slope * d), n0])
    mask = slice(None) if free else slice(0, 2)

    def cost(q):
        if np.any(width - q[1] * d <= 0):
            return math.inf
        return float(np.sum(((_model(q, width, d)[0] - rate) / err) ** 2))

    lam, c = 1e-3, cost(p)
    for _ in range(max_iter):
        w, jac = _model(p, width, d)
        jw = jac[:, mask] / err[:, None]
        r = (rate - w) / err
        jtj, jtr = jw.T @ jw, jw.T @ r
        step = np.linalg.solve(jtj + lam * np.diag(np.diag(jtj)), jtr)
        q = p.copy()
        q[mask] += step
        cq = cost(q)
        if cq < c:
            converged = c - cq < 1e-12 * max(c, 1e-300)
            p, c, lam = q, cq, lam / 10
            if converged:
                break
        else:
            lam *= 10
            if lam > 1e12:
                break
    w, jac = _model(p, width, d)
    jw = jac[:, mask] / err[:, None]
    dof = width.size - n_par
    chi2_red = c / dof
    cov = np.linalg.inv(jw.T @ jw) * max(1.0, chi2_red)
    a = math.exp(p[0])
    scale = rho_2d * math.sqrt(g)
    sd = np.sqrt(np.diag(cov))
    return BeverlooFit(c=a / scale, c_err=a / scale * sd[0], k=float(p[1]), k_err=float(sd[1]),
                       n=float(p[2]), n_err=float(sd[2]) if free else 0.0, a=a,
                       chi2_red=float(chi2_red), dof=dof, cov=cov)
