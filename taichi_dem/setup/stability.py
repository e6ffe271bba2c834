"""Time-step limits and precision checks, from the scene alone (NumPy, before any kernel).

Two limits (docs/MODEL.md, section 5.3): the critical step dt_crit = 2 / w_max of the stiffest
undamped contact mode, the unit every time step is quoted in, and the *stability limit* of
the chosen integrator with the scene's damping, below it: the dashpots make velocity Verlet
(and Euler, position Verlet) unstable at dt w = 2 (sqrt(1 + zeta^2) - zeta) for a mode of
damping ratio zeta, and Gear-5 far earlier (measured, docs/SPEED_ACCURACY.md). The run is
refused above the stability limit and warned within :data:`WARN_FRACTION` of it.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass

import numpy as np

from ..config import Material
from ..core.contact_math import hertz_moduli
from ..parts import PARTS, TABLE_FAMILIES, Reference
from .scene import inertia_factor


class PrecisionWarning(UserWarning):
    """The chosen precision cannot resolve the scene's expected contact overlaps."""


class StabilityWarning(UserWarning):
    """run.dt is close to (or, forced, above) the integrator's stability limit."""


WARN_FRACTION = 0.8  # warn from this fraction of the stability limit on
# The smallest step a run may take: one so small that the scene's own time (a fall through
# the box, or a thousand critical steps without gravity) would need more than a year of
# computing at the fastest rate measured here (20 ns a disk-step, docs/PERFORMANCE.md).
YEAR_S = 365.25 * 86400.0
FASTEST_DISK_STEP_S = 20e-9
# Gear-5's measured stability limit, dt_fail / dt_crit against the damping ratio zeta_n =
# zeta_t (docs/SPEED_ACCURACY.md, stability table, f64; the paper's material, whose stuck
# tangential spring fails first). Interpolated linearly; beyond zeta = 0.5 it falls as
# 1 / zeta, as the measured points from 0.3 on do.
GEAR5_MEASURED = ((0.0, 0.362), (0.05, 0.305), (0.175, 0.180), (0.3, 0.121), (0.5, 0.077))


@dataclass(frozen=True)
class StepLimit:
    """w_max, rad/s, of the stiffest contact mode, its name, and dt_crit = 2 / w_max, s."""

    omega_max: float
    mode: str
    dt_crit: float


@dataclass(frozen=True)
class StableStep:
    """The integrator's stability limit ``dt`` (s), as ``fraction`` of dt_crit, the mode that
    sets it, and ``basis``: how it is known (for messages)."""

    dt: float
    fraction: float
    mode: str
    basis: str


def _modes(material: Material, mass: np.ndarray) -> dict[str, tuple[float, float]]:
    """{mode: (w^2, zeta of the mode)} of the contact modes of the lightest disks.

    The tangential mode of a contact moves the contact point by sliding *and* rolling, so its
    mass is 1 / (1/m_i + R_i^2/I_i + 1/m_j + R_j^2/I_j), c = 1 + m R^2 / I times lighter than
    the mass its dashpot is sized with (m_eff): its damping ratio is zeta_t sqrt(c)."""
    m = float(np.min(mass))
    c = 1.0 + 1.0 / inertia_factor(material)  # m R^2 / I: 2.5 sphere, 2 disc
    z_n, z_t = material.zeta_n, material.zeta_t * math.sqrt(c)
    k_parts = parts_stiffness(material)
    return {
        "disk-disk normal": ((material.k_n + k_parts) / (m / 2.0), z_n),
        "disk-disk tangential": (material.k_t / (m / (2.0 * c)), z_t),
        "disk-wall normal": ((material.k_wall + k_parts) / m, z_n),
        "disk-wall tangential": (material.k_t / (m / c), z_t),
    }


def parts_stiffness(material: Material) -> float:
    """N/m the material's contact parts add to the normal stiffness (their declarations,
    taichi_dem.parts; 0 for a part that declares it adds none)."""
    return sum(part.extra_stiffness(values)
               for part, values in PARTS.chosen(material, TABLE_FAMILIES))


def critical_step(material: Material, mass: np.ndarray) -> StepLimit:
    """dt_crit = 2 / w_max over the stiffest contact: normal and tangential, pair and wall."""
    modes = _modes(material, mass)
    mode = max(modes, key=lambda k: modes[k][0])
    w = math.sqrt(modes[mode][0])
    return StepLimit(w, mode, 2.0 / w)


def gear5_fraction(zeta: float) -> float:
    """Gear-5's measured stability limit as a fraction of dt_crit (:data:`GEAR5_MEASURED`)."""
    z, f = zip(*GEAR5_MEASURED, strict=True)
    if zeta > z[-1]:
        return f[-1] * z[-1] / zeta
    return float(np.interp(zeta, z, f))


def stable_step(material: Material, mass: np.ndarray, integrator: str) -> StableStep:
    """The largest stable dt of ``integrator`` for this material.

    Velocity Verlet, Euler and position Verlet (the same map for a contact): the smallest
    over the modes of 2 (sqrt(1 + zeta^2) - zeta) / w, the damped limit of their linear
    theory, which the stability study measures to 4 digits. Gear-5: the measured fraction
    of dt_crit at the larger of zeta_n, zeta_t (:func:`gear5_fraction`)."""
    limit = critical_step(material, mass)
    if integrator == "gear5":
        zeta = max(material.zeta_n, material.zeta_t)
        frac = gear5_fraction(zeta)
        return StableStep(frac * limit.dt_crit, frac, limit.mode,
                          f"gear5 measured at zeta = {zeta:g}, docs/SPEED_ACCURACY.md")
    best = None
    for mode, (w2, zeta) in _modes(material, mass).items():
        dt = 2.0 * (math.sqrt(1.0 + zeta * zeta) - zeta) / math.sqrt(w2)
        if best is None or dt < best[0]:
            best = (dt, mode, zeta)
    dt, mode, zeta = best
    return StableStep(dt, dt / limit.dt_crit, mode,
                      f"{integrator}'s damped limit 2 (sqrt(1 + zeta^2) - zeta) / w of the "
                      f"{mode} mode, zeta = {zeta:.3g}")


def contact_duration(k: float, m_eff: float, zeta: float) -> float:
    """Duration of an unclamped linear spring-dashpot contact: pi / w_d = sqrt(pi^2+ln^2 e)/w0."""
    return math.pi / (math.sqrt(k / m_eff) * math.sqrt(1.0 - zeta**2))


def column_width(box, radius) -> float:
    """The width of the 2D box with as many columns of mean bodies as ``box`` holds, m (the
    estimates here share a pile's weight among its columns): the width itself in 2D; in 3D
    width x depth over the mean diameter."""
    if len(box) == 3:
        return float(box[0]) * float(box[1]) / (2.0 * float(np.mean(radius)))
    return float(box[0])


def expected_overlap(material: Material, mass: np.ndarray, radius: np.ndarray,
                     box_width: float, gravity: float) -> float:
    """Typical overlap in a settled pile: half the weight of one column over k_n, m (under
    Hertz-Mindlin, the overlap at which (4/3) E* sqrt(R*) delta^(3/2) carries it, R* of two
    mean disks)."""
    if gravity <= 0:
        return math.inf
    columns = max(1.0, box_width / (2.0 * float(np.mean(radius))))
    load = 0.5 * float(np.sum(mass)) * gravity / columns
    if material.hertz:
        e_star, _ = hertz_moduli(material.youngs_modulus, material.poisson_ratio)
        r_star = float(np.mean(radius)) / 2.0
        return (load / (4.0 / 3.0 * e_star * math.sqrt(r_star))) ** (2.0 / 3.0)
    return load / (material.k_n + parts_stiffness(material))


def warn_precision(precision: str, box: tuple[float, float], overlap: float) -> float | None:
    """Warn when position round-off at the box scale exceeds 10 % of the typical overlap.

    Returns the resolution (m) when it warned, else None.
    """
    if precision == "f64" or precision == "mixed" or not math.isfinite(overlap):
        return None
    resolution = float(np.spacing(np.float32(max(box))))
    if resolution > 0.1 * overlap:
        warnings.warn(
            f"precision {precision!r} resolves positions to {resolution:.2g} m at the box scale, "
            f"but the expected contact overlaps are ~{overlap:.2g} m: the contacts will jitter "
            f"(use --precision f64 or mixed)", PrecisionWarning, stacklevel=3)
        return resolution
    return None


def hertz_reference_overlap(cfg, mass: np.ndarray, radius: np.ndarray,
                            box_width: float) -> float:
    """The largest overlap a Hertz-Mindlin scene is expected to reach, m (docs/MODEL.md,
    3.7): the larger of the lightest pair's impact at the fastest expected speed (the
    initial speed plus a fall through the box height) and the static load of half a column's
    weight. Hertz theory: delta = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5) and
    f = (4/3) E* sqrt(R*) delta^(3/2)."""
    m = cfg.material
    e_star, _ = hertz_moduli(m.youngs_modulus, m.poisson_ratio)
    i = int(np.argmin(mass))
    m_star, r_star = float(mass[i]) / 2.0, float(radius[i]) / 2.0
    p = cfg.packing
    fall = p.box_height or p.n_rows * p.pitch
    v = p.max_initial_speed + math.sqrt(2.0 * cfg.run.gravity * fall)
    impact = (15.0 * m_star * v * v / (16.0 * e_star * math.sqrt(r_star))) ** 0.4
    columns = max(1.0, box_width / (2.0 * float(np.mean(radius))))
    load = 0.5 * float(np.sum(mass)) * cfg.run.gravity / columns
    static = (load / (4.0 / 3.0 * e_star * math.sqrt(r_star))) ** (2.0 / 3.0)
    return max(impact, static)


def linearised(cfg, mass: np.ndarray, radius: np.ndarray | None,
               box_width: float | None) -> Material:
    """The material whose linear law the step limits are taken from: the linear law's keys
    each of the scene's normal, damping and tangential parts stands for (their
    ``linearise`` declarations, taichi_dem.parts), the scene's own material where they
    stand for themselves (linear + viscoelastic + linear_history). A normal spring that
    stiffens with the overlap (Hertz) is taken at :func:`hertz_reference_overlap` (the
    normal stiffness d f_n / d delta = 2 E* a, the tangential 8 G* a, a = sqrt(R* delta),
    of the lightest disks with each other and with a wall); Tsuji's dashpot stands for the
    damping ratio sqrt(5/6) |beta|."""
    m = cfg.material
    factor = PARTS.get("damping", m.model_of("damping")).dashpot_factor(m)
    reference = Reference(0.0, 0.0, factor)
    if not PARTS.get("normal", m.model_of("normal")).constant_stiffness:
        if radius is None or box_width is None:
            raise ValueError("the step limits of a Hertz-Mindlin scene need the disks' radii")
        delta = hertz_reference_overlap(cfg, mass, radius, box_width)
        r = float(radius[int(np.argmin(mass))])
        reference = Reference(math.sqrt(r / 2.0 * delta), math.sqrt(r * delta), factor)
    keys: dict[str, float] = {}
    for family in ("normal", "damping", "tangential"):
        keys.update(PARTS.get(family, m.model_of(family)).linearise(m, reference))
    if not keys:
        return m
    return dataclasses.replace(m, law="linear", normal="", damping="", tangential="",
                               youngs_modulus=0.0, poisson_ratio=0.0, restitution=0.0, **keys)


def hertz_unstable_ratio(cfg, mass: np.ndarray, radius: np.ndarray,
                         box_width: float) -> float:
    """Under Hertz-Mindlin, the overlap (as a fraction of the smallest radius) at which the
    stiffening contact makes run.dt reach the integrator's stability limit: the stiffness
    grows as delta^(1/2), so the limit falls as delta^(-1/4) from its value at the reference
    overlap. The run-time guard stops a run there (inf under the linear law)."""
    if not cfg.material.hertz:
        return math.inf
    delta = hertz_reference_overlap(cfg, mass, radius, box_width)
    stable = stable_step(linearised(cfg, mass, radius, box_width), mass, cfg.run.integrator)
    return delta * (stable.dt / cfg.run.dt) ** 4 / float(np.min(radius))


def _check_not_too_small(cfg, dt: float, n: int, dt_crit: float, box_width) -> None:
    """ConfigError for a step so small that the scene's time would take over a year."""
    from ..core.errors import ConfigError

    g, height = cfg.run.gravity, max(float(box_width or 0.0), cfg.packing.box_height)
    if g > 0 and height > 0:
        scene_time, what = math.sqrt(2.0 * height / g), "a fall through the box"
    else:
        scene_time, what = 1000.0 * dt_crit, "a thousand critical steps"
    steps = scene_time / dt
    years = steps * n * FASTEST_DISK_STEP_S / YEAR_S
    if years > 1.0:
        raise ConfigError(
            f"run.dt = {dt:g} s: so small that {what} ({scene_time:.3g} s) would take "
            f"{steps:.3g} steps, {years:.3g} years for {n} disks at "
            f"{FASTEST_DISK_STEP_S * 1e9:g} ns a disk-step; use a step near the critical "
            f"step {dt_crit:.3g} s (run.dt = {0.1 * dt_crit:.2g} is a tenth of it)")


def check_time_step(cfg, mass: np.ndarray, radius: np.ndarray | None = None,
                    box_width: float | None = None) -> tuple[StepLimit, StableStep]:
    """The scene's :class:`StepLimit` and :class:`StableStep` after checking run.dt against
    the integrator's stability limit (:func:`stable_step`): ConfigError above it (unless
    run.allow_unstable_dt: then the deposition's description of the run says it is forced),
    a :class:`StabilityWarning` from WARN_FRACTION of it up to it. Called by the Simulation
    and, before Taichi starts, by the deposition's preflight."""
    from ..core.errors import ConfigError

    dt, integrator = cfg.run.dt, cfg.run.integrator
    material = linearised(cfg, mass, radius, box_width)
    limit = critical_step(material, mass)
    stable = stable_step(material, mass, integrator)
    ratio = dt / limit.dt_crit
    what = (f"the stability limit of {integrator} with this damping is {stable.fraction:.3f} "
            f"dt_crit = {stable.dt:.3g} s ({stable.basis})")
    if dt > stable.dt and not cfg.run.allow_unstable_dt:
        head = (f"exceeds the critical step 2/w_max = {limit.dt_crit:.3g} s of the stiffest "
                f"contact ({limit.mode})" if ratio > 1.0 else
                f"exceeds the stability limit of {integrator}")
        raise ConfigError(
            f"run.dt = {dt:g} s: {head}, dt/dt_crit = {ratio:.2f}; {what}; lower run.dt "
            f"below {stable.dt:.3g} s or set run.allow_unstable_dt = true")
    _check_not_too_small(cfg, dt, len(mass), limit.dt_crit, box_width)
    if WARN_FRACTION * stable.dt < dt <= stable.dt:  # (forced above it: the run says so)
        warnings.warn(f"run.dt = {dt:g} s is {dt / stable.dt:.2f} of the stability limit: "
                      f"{what}; a stiffer moment of the run may blow up", StabilityWarning,
                      stacklevel=3)
    return limit, stable
