"""Critical time step and precision checks, from the scene alone (NumPy, before any kernel)."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from .config import Material
from .scene import inertia_factor


class PrecisionWarning(UserWarning):
    """The chosen precision cannot resolve the scene's expected contact overlaps."""


@dataclass(frozen=True)
class StepLimit:
    """w_max, rad/s, of the stiffest contact mode, its name, and dt_crit = 2 / w_max, s."""

    omega_max: float
    mode: str
    dt_crit: float


def critical_step(material: Material, mass: np.ndarray) -> StepLimit:
    """dt_crit = 2 / w_max over the stiffest contact: normal and tangential, pair and wall.

    The tangential mode of a contact moves the contact point by sliding *and* rolling, so its
    mass is 1 / (1/m_i + R_i^2/I_i + 1/m_j + R_j^2/I_j): the lightest disks bound it.
    """
    m = float(np.min(mass))
    c = 1.0 + 1.0 / inertia_factor(material)  # m R^2 / I: 2.5 sphere, 2 disc
    modes = {
        "disk-disk normal": material.k_n / (m / 2.0),
        "disk-disk tangential": material.k_t / (m / (2.0 * c)),
        "disk-wall normal": material.k_wall / m,
        "disk-wall tangential": material.k_t / (m / c),
    }
    mode = max(modes, key=modes.get)
    w = math.sqrt(modes[mode])
    return StepLimit(w, mode, 2.0 / w)


def contact_duration(k: float, m_eff: float, zeta: float) -> float:
    """Duration of an unclamped linear spring-dashpot contact: pi / w_d = sqrt(pi^2+ln^2 e)/w0."""
    return math.pi / (math.sqrt(k / m_eff) * math.sqrt(1.0 - zeta**2))


def expected_overlap(material: Material, mass: np.ndarray, radius: np.ndarray,
                     box_width: float, gravity: float) -> float:
    """Typical overlap in a settled pile: half the weight of one column over k_n, m."""
    if gravity <= 0:
        return math.inf
    columns = max(1.0, box_width / (2.0 * float(np.mean(radius))))
    return 0.5 * float(np.sum(mass)) * gravity / columns / material.k_n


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


def check_time_step(cfg, mass: np.ndarray) -> StepLimit:
    """The scene's :class:`StepLimit`; ConfigError if run.dt exceeds it (unless
    run.allow_unstable_dt). Called by the Simulation and, before Taichi starts, by the
    deposition's preflight."""
    from .errors import ConfigError

    limit = critical_step(cfg.material, mass)
    ratio = cfg.run.dt / limit.dt_crit
    if ratio > 1.0 and not cfg.run.allow_unstable_dt:
        raise ConfigError(
            f"run.dt = {cfg.run.dt:g} s: exceeds the critical step 2/w_max = "
            f"{limit.dt_crit:.3g} s of the stiffest contact ({limit.mode}), dt/dt_crit = "
            f"{ratio:.2f}; lower run.dt below {limit.dt_crit:.3g} s (0.3 dt_crit is a safe "
            f"margin) or set run.allow_unstable_dt = true")
    return limit
