"""Closed forms of the contact laws that the configuration, the parts and the stability
estimates share (docs/MODEL.md, 3.6-3.7). Plain floats, no checks: the callers check."""

import math


def hertz_moduli(youngs_modulus: float, poisson_ratio: float) -> tuple[float, float]:
    """(E*, G*) of two bodies of one material (docs/MODEL.md, 3.7): 1/E* = 2 (1 - nu^2) / E,
    1/G* = 2 (2 - nu) / G with G = E / (2 (1 + nu)). A wall is of the disks' material."""
    e, nu = youngs_modulus, poisson_ratio
    g = e / (2.0 * (1.0 + nu))
    return e / (2.0 * (1.0 - nu * nu)), g / (2.0 * (2.0 - nu))


def tsuji_factor(restitution: float) -> float:
    """2 sqrt(5/6) |beta|, beta = ln e / sqrt(ln^2 e + pi^2): the dashpot b = factor
    sqrt(S m*) for a contact stiffness S (docs/MODEL.md, 3.7). 0 for e = 1."""
    ln_e = math.log(restitution)
    return 2.0 * math.sqrt(5.0 / 6.0) * abs(ln_e) / math.sqrt(ln_e * ln_e + math.pi**2)


def zeta_of_restitution(e: float) -> float:
    """zeta = |ln e| / sqrt(pi^2 + ln^2 e): the damping ratio of a linear spring-dashpot whose
    (unclamped) contact restitutes e (docs/MODEL.md, 3.6; Yi, Mu & Miao 2009, eq. 6)."""
    ln_e = math.log(e)
    return abs(ln_e) / math.sqrt(math.pi**2 + ln_e**2)
