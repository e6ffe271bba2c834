"""``[material]``: the contact law and the disks' material (docs/MODEL.md, sections 2-4)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..parts import FAMILIES, MODEL_KEY, NONE, PARTS
from .checks import _check_number, _choice, _fail, _in_range, _positive

LAWS = ("linear", "hertz_mindlin")
ROLLING_MODELS = ("none", "epsd")
TWISTING_MODELS = ("none", "marshall")
MASS_MODELS = ("sphere", "disc")
# Friction coefficients above this are no material's: a typo (1e300) or a unit slip. Ten
# times the roughest grains' mu keeps every sticking experiment (mu -> large) possible.
MU_MAX = 10.0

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


def damping_ratio_from_restitution(e: float) -> float:
    """zeta = |ln e| / sqrt(pi^2 + ln^2 e) (docs/MODEL.md, 3.6; Yi, Mu & Miao 2009, eq. 6)."""
    _in_range("restitution", e, 0.0, 1.0, lo_open=True,
              unit="(1: elastic; the paper's e ~ 0.57 gives zeta = 0.176)")
    ln_e = math.log(e)
    return abs(ln_e) / math.sqrt(math.pi**2 + ln_e**2)


def restitution_from_damping_ratio(zeta: float) -> float:
    """Inverse of :func:`damping_ratio_from_restitution` (linear dashpot, no force clamp)."""
    _in_range("zeta", zeta, 0.0, 1.0, hi_open=True, unit="(a damping ratio)")
    return math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta**2))


def clamped_restitution(e: float) -> float:
    """The restitution a head-on linear contact delivers with the force clamp f_n >= 0, its
    dashpot set for ``e`` without it: the clamped force reaches zero before the overlap does,
    at tan(w_d t) = -2 zeta sqrt(1 - zeta^2) / (1 - 2 zeta^2), and the disks leave at the
    speed they have then (docs/MODEL.md, 3.6; 0.609 for e = 0.572). Hertz's law with Tsuji's
    dashpot set for the same e delivers the same value (docs/MODEL.md, 3.7: integrated,
    tests/test_hertz_mindlin.py)."""
    zeta = damping_ratio_from_restitution(e)
    wd = math.sqrt(1.0 - zeta * zeta)
    t = (math.pi - math.atan2(2.0 * zeta * wd, 1.0 - 2.0 * zeta * zeta)) / wd  # w0 = 1
    return math.exp(-zeta * t) * (zeta * math.sin(wd * t) - wd * math.cos(wd * t)) / wd


@dataclass(frozen=True)
class Material:
    """The disks and the contact law (docs/MODEL.md, sections 2-4; Yi, Mu & Miao 2009, Table 1)."""

    density: float = 1180.0  # kg/m^3
    k_n: float = 1.0e7  # disk-disk normal stiffness, N/m
    k_t: float = 6.6e6  # tangential stiffness (disk-disk and disk-wall), N/m
    k_wall: float = 1.0e7  # disk-wall normal stiffness, N/m
    mu: float = 0.3  # disk-disk friction coefficient
    mu_wall: float = 0.3  # disk-wall friction coefficient
    zeta_n: float = 0.175  # normal damping ratio (paper's "0.15-0.2"; e ~ 0.57)
    zeta_t: float = 0.175  # tangential damping ratio
    gamma_t: float = 0.2  # translational global damping, 1/s
    gamma_r: float = 2.0e-5  # rotational global damping, 1/s
    mass_model: str = "sphere"  # "sphere": m = 4/3 pi rho R^3, I = 2/5 m R^2; "disc": rho pi R^2 h
    thickness: float = 0.016  # disc thickness h for mass_model = "disc", m
    clamp_normal: bool = True  # f_n >= 0: dry grains do not pull (docs/MODEL.md, 8.6)
    # The normal and tangential law (docs/MODEL.md, section 3.7): "linear" takes k_n, k_t,
    # k_wall, zeta_n, zeta_t; "hertz_mindlin" takes youngs_modulus, poisson_ratio and
    # restitution instead (walls of the disks' material), and ignores those five.
    law: str = "linear"
    youngs_modulus: float = 0.0  # E, Pa (hertz_mindlin only)
    poisson_ratio: float = 0.0  # nu (hertz_mindlin only), in [0, 0.5)
    restitution: float = 0.0  # normal restitution e (hertz_mindlin only), in (0, 1]
    # Rolling resistance (docs/MODEL.md, section 3.8): "epsd", an elastic-plastic spring with
    # a dashpot, torque capped at mu_roll R* f_n, pairs and walls alike.
    rolling: str = "none"
    mu_roll: float = 0.0  # rolling friction coefficient (epsd only), >= 0
    zeta_roll: float = 0.3  # damping ratio of the rolling spring (epsd only), in [0, 1)
    # Twisting resistance (docs/MODEL.md, section 9; spheres only): "marshall", a
    # spring-dashpot-slider about the contact normal with the tangential law's constants
    # scaled by the contact radius a = sqrt(R* delta) (Marshall 2009, LAMMPS's twisting
    # marshall): k = k_t a^2 / 2, b = b_t a^2 / 2, capped at 2/3 a mu |f_n|.
    twisting: str = "none"
    # Cohesion: a [material.cohesion] table, model = "none" or the name of a cohesion part
    # (taichi_dem.parts; its equations in docs/MODEL.md) with that part's parameters,
    # checked and filled in by the part's declaration.
    cohesion: dict = field(default_factory=lambda: {MODEL_KEY: NONE})

    def __post_init__(self):
        for key in ("density", "k_n", "k_t", "k_wall", "thickness"):
            _positive(f"material.{key}", getattr(self, key))
        for key in ("mu", "mu_wall"):
            _in_range(f"material.{key}", getattr(self, key), 0.0, MU_MAX,
                      unit="(a friction coefficient: measured ones lie below 2)")
        for key in ("gamma_t", "gamma_r"):
            _check_number(f"material.{key}", getattr(self, key))
            if getattr(self, key) < 0:
                _fail(f"material.{key}", getattr(self, key), "must be >= 0")
        for key in ("zeta_n", "zeta_t"):
            _in_range(f"material.{key}", getattr(self, key), 0.0, 1.0, hi_open=True,
                      unit="(a damping ratio; restitution e gives zeta = |ln e|/sqrt(pi^2+ln^2 e))")
        _choice("material.mass_model", self.mass_model, MASS_MODELS)
        if not isinstance(self.clamp_normal, bool):
            _fail("material.clamp_normal", self.clamp_normal, "must be true or false")
        self._check_law()
        self._check_rolling()
        _choice("material.twisting", self.twisting, TWISTING_MODELS)
        for family in FAMILIES:
            object.__setattr__(self, family, PARTS.choose(family, getattr(self, family)))

    def _check_law(self) -> None:
        _choice("material.law", self.law, LAWS)
        hertz = ("youngs_modulus", "poisson_ratio", "restitution")
        for key in hertz:
            _check_number(f"material.{key}", getattr(self, key))
        if self.law == "linear":
            for key in hertz:
                if getattr(self, key) != 0.0:
                    _fail(f"material.{key}", getattr(self, key),
                          'is read only with material.law = "hertz_mindlin"',
                          "the linear law takes k_n, k_t, k_wall, zeta_n and zeta_t; remove "
                          f"{key} or set law = \"hertz_mindlin\"")
            return
        _positive("material.youngs_modulus", self.youngs_modulus, "Pa")
        _in_range("material.poisson_ratio", self.poisson_ratio, 0.0, 0.5, hi_open=True)
        _in_range("material.restitution", self.restitution, 0.0, 1.0, lo_open=True,
                  unit="(1: elastic)")

    def _check_rolling(self) -> None:
        _choice("material.rolling", self.rolling, ROLLING_MODELS)
        _in_range("material.mu_roll", self.mu_roll, 0.0, MU_MAX,
                  unit="(a rolling friction coefficient: measured ones lie below 1)")
        _in_range("material.zeta_roll", self.zeta_roll, 0.0, 1.0, hi_open=True,
                  unit="(a damping ratio)")
        if self.rolling == "none" and self.mu_roll != 0.0:
            _fail("material.mu_roll", self.mu_roll, 'is read only with material.rolling = '
                  '"epsd"', 'set rolling = "epsd" to resist rolling, or remove mu_roll')

    @property
    def hertz(self) -> bool:
        return self.law == "hertz_mindlin"

    def dashpot_restitution(self) -> float:
        """The restitution the normal dashpot is set for, as if the force were not clamped:
        ``restitution`` under Hertz-Mindlin, that of zeta_n under the linear law. Exact for
        both laws without the clamp (Tsuji's 2 sqrt(5/6) beta included)."""
        if self.hertz:
            return self.restitution
        return restitution_from_damping_ratio(self.zeta_n)

    def normal_restitution(self) -> float:
        """The normal restitution a head-on contact delivers: :meth:`dashpot_restitution`, or
        with ``clamp_normal`` (the default) the higher one of the clamped force, which lets go
        before the overlap closes (0.550 for e = 0.5; 0.609 for the paper's zeta_n = 0.175).
        Independent of the impact speed under both laws."""
        e = self.dashpot_restitution()
        return clamped_restitution(e) if self.clamp_normal and e < 1.0 else e


