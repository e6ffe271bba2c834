"""Stability map: the time step at which each integrator fails, measured and predicted.

Time steps are fractions of the engine's critical step dt_crit = 2 / w_max
(:func:`taichi_dem.setup.stability.critical_step`: w_max of the stiffest contact, normal or
tangential, disk or wall; for the paper's material the stiff one is the stuck tangential
spring of two small disks, w_max = sqrt(7 k_t / m), while their normal mode has
w_n = w_max / 1.52).

A method *fails* at a time step when, for some contact of the ensemble
(:mod:`taichi_dem.study.ensemble`):

- the energy of an oscillating contact (normal, tangential or wall, preloaded so that it never
  opens, linear law) grows without bound: non-finite, or more than ``GROWTH`` times its
  initial value within ``OSC_STEPS`` steps (velocity Verlet's energy, started at rest, never
  exceeds its initial value while it is stable); or
- the restitution of a head-on binary collision departs from the exact restitution of the same
  contact law (clamped linear dashpot, :func:`clamped_collision`) by more than
  ``RESTITUTION_TOL`` (relative), for the worst of four impact phases within the first step.

``dt_fail`` is the smallest such step, found on a grid of dt / dt_crit and refined between
the last passing and first failing point. The prediction :func:`theory_limit` is the linear
stability limit of each scheme for the damped oscillator u'' = -w^2 u - 2 zeta w u' with the
velocity each method feeds to the dashpot: the spectral radius of its one-step matrix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import INTEGRATORS, Material
from ..setup.scene import mass_and_inertia
from ..setup.stability import critical_step
from .ensemble import (
    COLLISION,
    DELTA_EQ,
    KIND_NAMES,
    NORMAL,
    RADIUS,
    TANGENTIAL,
    WALL,
    Ensemble,
    Systems,
)
from .ensemble import modes as ensemble_modes

GROWTH = 100.0  # energy growth over E0 in a run that counts as unbounded (amplitude x 10)
RESTITUTION_TOL = 0.05  # relative restitution error that counts as a failure
OSC_STEPS = 4000  # steps of an oscillator run: >= 6 periods at dt / dt_crit = 0.01
COLLISION_SPEED = 0.5  # m/s of each disk: a 1 m/s impact, the paper's fastest initial speeds
PHASES = (0.125, 0.375, 0.625, 0.875)  # first contact at this fraction of the first step
OSC_AMPLITUDE = DELTA_EQ / 20.0  # m: the contact opens only once the amplitude grew 20x
ZETAS = (0.0, 0.05, 0.175, 0.3, 0.5)
OSC_KINDS = (NORMAL, TANGENTIAL, WALL)


def dt_crit(material: Material) -> float:
    """The engine's critical step for the ensemble's disks (the paper's small ones), s."""
    mass, _ = mass_and_inertia(np.array([RADIUS]), material)
    return critical_step(material, mass).dt_crit


def clamped_collision(zeta: float) -> tuple[float, float]:
    """(duration * w0, restitution) of a head-on collision under f_n = max(k delta - b delta',
    0): the force ends when k delta + b delta' = 0, then the disks drift apart force-free."""
    wd = math.sqrt(1.0 - zeta**2)
    t = (math.pi - math.atan2(2.0 * zeta * wd, 1.0 - 2.0 * zeta**2)) / wd
    delta = math.exp(-zeta * t) * math.sin(wd * t) / wd
    ddot = math.exp(-zeta * t) * (wd * math.cos(wd * t) - zeta * math.sin(wd * t)) / wd
    return t + delta / -ddot, -ddot


# -- theory: one step of each scheme on u'' = -w^2 u - 2 zeta w u' (w = 1, step h) -----------

def _step(method: str, y: np.ndarray, h: float, zeta: float) -> np.ndarray:
    """One step of ``method`` as the engine runs it. y = (u, v, a, a', a''): a is the
    acceleration of the last force evaluation (what verlet's first half kick uses); a', a''
    only for gear5."""
    from ..engine.physics.integrate import GEAR5

    def acc(u, v):
        return -u - 2.0 * zeta * v

    u, v, a, b, c = y
    if method == "verlet":
        v += 0.5 * h * a
        u += h * v
        a = acc(u, v)
        v += 0.5 * h * a
    elif method == "euler":
        u += h * v
        a = acc(u, v)
        v += h * a
    elif method == "pverlet":
        u += 0.5 * h * v
        a = acc(u, v)
        v += h * a
        u += 0.5 * h * v
    elif method == "gear5":
        c0, c1, _, c3, c4 = GEAR5
        u += h * (v + h * (a / 2 + h * (b / 6 + h * c / 24)))
        v += h * (a + h * (b / 2 + h * c / 6))
        a += h * (b + h * c / 2)
        b += h * c
        da = acc(u, v) - a
        u += c0 * h * h / 2 * da
        v += c1 * h / 2 * da
        a += da
        b += 3 * c3 / h * da
        c += 12 * c4 / h**2 * da
    else:
        raise ValueError(f"unknown integrator {method!r}; known: {', '.join(INTEGRATORS)}")
    return np.array([u, v, a, b, c])


def spectral_radius(method: str, h: float, zeta: float) -> float:
    """Largest |eigenvalue| of the scheme's one-step matrix at w dt = h."""
    m = np.stack([_step(method, e, h, zeta) for e in np.eye(5)], axis=1)
    return float(np.max(np.abs(np.linalg.eigvals(m))))


def theory_limit(method: str, zeta: float, h_max: float = 4.0, steps: int = OSC_STEPS,
                 growth: float = GROWTH) -> float:
    """The largest w dt at which the scheme's energy grows by less than ``growth`` in
    ``steps`` steps (spectral radius rho with rho^(2 steps) < growth), to 1e-6: the
    criterion of the measurement. Velocity Verlet: 2 at zeta = 0 (rho = 1 exactly below).
    gear5 at zeta = 0 has rho - 1 ~ 0.06 (w dt)^6 > 0 at every step size: its undamped
    energy always grows, slowly, so its limit depends on the run length."""
    tol = growth ** (1.0 / (2.0 * steps)) - 1.0
    grid = np.arange(0.01, h_max + 1e-12, 0.01)
    bad = [h for h in grid if spectral_radius(method, h, zeta) > 1.0 + tol]
    if not bad:
        return math.inf
    hi = bad[0]
    lo = hi - 0.01
    while hi - lo > 1e-6:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if spectral_radius(method, mid, zeta) <= 1.0 + tol else (lo, mid)
    return lo


# -- measurement ----------------------------------------------------------------------------

@dataclass(frozen=True)
class Scan:
    """Per-system results of one ensemble run: the ``systems`` and the arrays of
    :class:`~taichi_dem.study.ensemble.Ensemble` plus ``ratio`` (dt / dt_crit), ``failed``,
    ``restitution`` and ``restitution_err`` (COLLISION; NaN elsewhere), ``energy_err``
    (largest |E - E0| / E0) and ``growth`` (largest E / E0)."""

    method: str
    precision: str
    systems: Systems
    data: dict

    def select(self, kind: int, zeta: float) -> np.ndarray:
        s = self.systems
        return np.flatnonzero((s.kind == kind) & np.isclose(s.zeta, zeta))


def _collision_steps(material: Material, dt) -> np.ndarray:
    """Enough steps for a head-on collision to end (three contact durations)."""
    w_n = ensemble_modes(material).normal
    return np.ceil(3.0 * math.pi / (w_n * np.asarray(dt))).astype(np.int64) + 10


def _systems(material: Material, pairs, ratios) -> Systems:
    """Systems for each (kind, zeta) of ``pairs`` at each dt / dt_crit of ``ratios`` (one
    array of ratios shared by all pairs, or one array per pair); four impact phases per
    collision."""
    crit = dt_crit(material)
    kind, dt, zeta, amp, phase = [], [], [], [], []
    for p, (k, z) in enumerate(pairs):
        r = np.asarray(ratios[p] if np.ndim(ratios) == 2 else ratios, dtype=float)
        phases = PHASES if k == COLLISION else (0.5,)
        for ph in phases:
            kind.append(np.full(r.size, k))
            dt.append(r * crit)
            zeta.append(np.full(r.size, z))
            amp.append(np.full(r.size, COLLISION_SPEED if k == COLLISION else OSC_AMPLITUDE))
            phase.append(np.full(r.size, ph))
    kind, dt = np.concatenate(kind), np.concatenate(dt)
    steps = np.where(kind == COLLISION, _collision_steps(material, dt), OSC_STEPS)
    return Systems.build(kind, dt, np.concatenate(zeta), np.concatenate(amp), steps,
                         np.concatenate(phase))


def _scan(ens: Ensemble, method: str, material: Material) -> Scan:
    systems = ens.systems
    out = ens.run()
    e0 = np.maximum(out["e0"], np.finfo(float).tiny)
    growth = np.maximum(out["e_max_first"], out["e_max_second"]) / e0
    osc = systems.kind != COLLISION
    e_ref = np.array([clamped_collision(z)[1] for z in systems.zeta])
    rest = np.where(~osc, out["v_rel_n"] / (2.0 * COLLISION_SPEED), np.nan)
    rest_err = np.abs(rest - e_ref) / e_ref
    failed = ~out["finite"] | np.where(osc, ~(growth <= GROWTH),
                                       ~(rest_err <= RESTITUTION_TOL) | out["touching"])
    data = dict(out, ratio=systems.dt / dt_crit(material), failed=failed, restitution=rest,
                restitution_err=rest_err, energy_err=out["e_dev"] / e0, growth=growth)
    return Scan(method, ens.rt.precision, systems, data)


def _failures(scan: Scan, kind: int, zeta: float) -> tuple[np.ndarray, np.ndarray]:
    """(ratios, failed) of a kind and zeta, sorted; a collision fails when any phase fails."""
    idx = scan.select(kind, zeta)
    ratio = scan.data["ratio"][idx]
    grid = np.unique(ratio)
    bad = np.array([scan.data["failed"][idx][np.isclose(ratio, r, rtol=1e-12)].any()
                    for r in grid], dtype=bool)
    return grid, bad


def _narrow(grid: np.ndarray, bad: np.ndarray, lo: float, hi: float) -> tuple[float, float]:
    """The bracket [last pass, first failure] of points ``grid`` strictly inside (lo, hi],
    where hi is known to fail."""
    pts, fails = np.append(grid, hi), np.append(bad, True)
    k = int(np.argmax(fails))
    return (float(pts[k - 1]) if k > 0 else lo), float(pts[k])


def boundaries(rt, method: str, material: Material, zetas=ZETAS, coarse=0.02, r_max=2.5,
               rounds=2) -> tuple[dict, dict]:
    """{(kind name, zeta): dt_fail / dt_crit} and the coarse scans {"oscillators",
    "collisions"} (for the charts).

    A grid of dt / dt_crit from ``coarse`` to ``r_max``, ``coarse`` apart, then ``rounds``
    of as many points between the last passing and the first failing ratio of every
    (kind, zeta), on the same compiled ensemble: each round narrows the bracket by the grid's
    size (to 2e-6 of dt_crit after two rounds at ``coarse`` = 0.02). A kind that fails at
    every step tried reports the smallest, ``coarse`` / 4 (it fails at or below it); one
    that never fails, inf. Oscillators run with the clamp off (a linear law), collisions with
    the material's clamp."""
    ratios = np.round(np.arange(coarse, r_max + 1e-9, coarse), 9)
    floor = coarse / 4.0
    result, scans = {}, {}
    for group, kinds, clamp in (("oscillators", OSC_KINDS, False),
                                ("collisions", (COLLISION,), material.clamp_normal)):
        pairs = [(k, z) for k in kinds for z in zetas]
        systems = _systems(material, pairs, ratios)
        longest = int(_collision_steps(material, floor * dt_crit(material)))
        ens = Ensemble(rt, method, systems, material, clamp=clamp,
                       n_max=longest if COLLISION in kinds else 0)
        scan = scans[group] = _scan(ens, method, material)
        brackets = []
        for k, z in pairs:
            grid, bad = _failures(scan, k, z)
            brackets.append(_narrow(grid, bad, floor, math.inf) if bad.any()
                            else (math.inf, math.inf))
        for _ in range(rounds):
            grids = [np.linspace(lo, hi, ratios.size + 2)[1:-1] if math.isfinite(hi)
                     else np.full(ratios.size, r_max) for lo, hi in brackets]
            ens.reload(_systems(material, pairs, np.array(grids)))
            sub = _scan(ens, method, material)
            brackets = [_narrow(*_failures(sub, k, z), lo, hi) if math.isfinite(hi)
                        else (lo, hi) for (k, z), (lo, hi) in zip(pairs, brackets, strict=True)]
        for (k, z), (_, hi) in zip(pairs, brackets, strict=True):
            result[(KIND_NAMES[k], z)] = hi
    return result, scans


def table_rows(method: str, precision: str, material: Material, result: dict,
               zetas=ZETAS) -> list[dict]:
    """stability.csv rows: one per zeta, with ``dt_fail_over_dt_crit`` the smallest failure
    over the kinds, the kind that failed first, ``unstable_over_dt_crit`` (the smallest
    energy blow-up over the oscillators), ``restitution_over_dt_crit`` (the restitution
    error passes RESTITUTION_TOL), each kind's boundary, and the linear theory of the normal,
    tangential and wall modes (in dt / dt_crit) for comparison."""
    md = ensemble_modes(material)
    w_max = 2.0 / dt_crit(material)
    rows = []
    for zeta in zetas:
        per = {k: result.get((k, zeta), math.inf) for k in KIND_NAMES}
        first = min(per, key=per.get)
        h_theory = theory_limit(method, zeta)
        # The stuck spring's mode is lighter than the m_eff of its dashpot (ensemble.py), and
        # gear5 integrates it with the law's own first-order increment: no theory there.
        zeta_t = zeta * math.sqrt(md.m_eff * md.tangential**2 / material.k_t)
        h_tangential = math.nan if method == "gear5" else theory_limit(method, zeta_t)
        duration = clamped_collision(zeta)[0] / md.normal
        fail = per[first]
        unstable = min(per[KIND_NAMES[k]] for k in OSC_KINDS)
        rows.append({
            "method": method, "precision": precision, "zeta": zeta,
            "dt_fail_over_dt_crit": fail, "fails_by": first,
            "unstable_over_dt_crit": unstable,
            "restitution_over_dt_crit": per[KIND_NAMES[COLLISION]],
            **{f"{k}_over_dt_crit": per[k] for k in KIND_NAMES},
            "theory_normal_over_dt_crit": h_theory * w_max / (2.0 * md.normal),
            "theory_tangential_over_dt_crit": h_tangential * w_max / (2.0 * md.tangential),
            "theory_wall_over_dt_crit": h_theory * w_max / (2.0 * md.wall),
            "steps_per_contact_at_fail": duration / (fail * dt_crit(material))
            if math.isfinite(fail) else 0.0,
        })
    return rows


def steps_per_contact(material: Material, kind: int, zeta: float, ratio: float) -> float:
    """Steps in one contact at dt = ratio * dt_crit: a clamped head-on collision's duration
    for COLLISION, half a period pi / w of the mode for the oscillators."""
    md = ensemble_modes(material)
    dt = ratio * dt_crit(material)
    if kind == COLLISION:
        return clamped_collision(zeta)[0] / md.normal / dt
    return math.pi / (md.of(kind) * dt)


def measure_kind(rt, method: str, material: Material, kind: int, zeta: float,
                 ratios) -> Scan:
    """One kind at one damping ratio over the given dt / dt_crit (the oscillators with the
    clamp off, as :func:`boundaries` runs them)."""
    systems = _systems(material, [(kind, zeta)], np.asarray(ratios, dtype=float))
    clamp = material.clamp_normal if kind == COLLISION else False
    return _scan(Ensemble(rt, method, systems, material, clamp=clamp), method, material)


def curve_rows(scan: Scan, material: Material, zetas) -> list[dict]:
    """stability_curves.csv rows of a scan: per kind, zeta and dt / dt_crit, the worst over
    the impact phases of the restitution error, the energy error and growth, and failed."""
    d, s = scan.data, scan.systems
    rows = []
    for kind in np.unique(s.kind):
        for zeta in zetas:
            idx = scan.select(kind, zeta)
            for r in np.unique(d["ratio"][idx]):
                at = idx[np.isclose(d["ratio"][idx], r, rtol=1e-12)]
                rows.append({
                    "method": scan.method, "precision": scan.precision,
                    "kind": KIND_NAMES[kind], "zeta": zeta, "ratio": float(r),
                    "steps_per_contact": steps_per_contact(material, kind, zeta, float(r)),
                    **{key: float(np.max(d[key][at])) for key in (
                        "restitution_err", "energy_err", "growth")},
                    "failed": bool(d["failed"][at].any())})
    return rows
