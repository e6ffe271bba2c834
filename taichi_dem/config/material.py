"""``[material]``: the contact law and the disks' material (docs/MODEL.md, sections 2-4)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..core.contact_math import tsuji_factor, zeta_of_restitution
from ..parts import LAW_FAMILIES, LAW_PRESETS, MODEL_KEY, NONE, PARTS, TABLE_FAMILIES
from .checks import _check_number, _choice, _fail, _in_range, _positive

LAWS = tuple(LAW_PRESETS)
MASS_MODELS = ("sphere", "disc")
# Friction coefficients above this are no material's: a typo (1e300) or a unit slip. Ten
# times the roughest grains' mu keeps every sticking experiment (mu -> large) possible.
MU_MAX = 10.0


def _check_param(p, value) -> None:
    """A law part's material key against its declared range (the messages of
    :mod:`~taichi_dem.config.checks`: "must be > 0 N/m", "must lie in [0.0, 1.0)")."""
    key = f"material.{p.name}"
    what = (f"{p.unit} " if p.unit else "") + f"({p.doc})"
    if p.lo == 0.0 and p.lo_open and p.hi == math.inf:
        _positive(key, value, what)
    else:
        _in_range(key, value, p.lo, p.hi, lo_open=p.lo_open, hi_open=p.hi_open, unit=what)


def damping_ratio_from_restitution(e: float) -> float:
    """zeta = |ln e| / sqrt(pi^2 + ln^2 e) (docs/MODEL.md, 3.6; Yi, Mu & Miao 2009, eq. 6)."""
    _in_range("restitution", e, 0.0, 1.0, lo_open=True,
              unit="(1: elastic; the paper's e ~ 0.57 gives zeta = 0.176)")
    return zeta_of_restitution(e)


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
    # The contact law, composed of parts (taichi_dem.parts; docs/MODEL.md, section 3):
    # ``law`` names a preset of the normal, damping and tangential parts (LAW_PRESETS:
    # "linear" = linear + viscoelastic + linear_history, "hertz_mindlin" = hertz + tsuji +
    # mindlin); ``normal``, ``damping``, ``tangential``, when given, choose another part than
    # the preset's. Each part reads the material keys it declares: the linear spring k_n,
    # k_wall; the viscoelastic dashpot zeta_n; linear_history k_t, zeta_t; hertz
    # youngs_modulus, poisson_ratio (walls of the bodies' material); tsuji and
    # coeff_restitution the restitution. A key with no default (0: not given) is refused
    # unless a chosen part reads it.
    law: str = "linear"
    normal: str = ""  # "": the preset's; "linear", "hertz"
    damping: str = ""  # "": the preset's; "viscoelastic", "tsuji", "coeff_restitution"
    tangential: str = ""  # "": the preset's; "linear_history", "mindlin"
    youngs_modulus: float = 0.0  # E, Pa (normal = "hertz")
    poisson_ratio: float = 0.0  # nu (normal = "hertz"), in [0, 0.5)
    restitution: float = 0.0  # normal restitution e (tsuji, coeff_restitution), in (0, 1]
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
        for key in ("density", "thickness"):
            _positive(f"material.{key}", getattr(self, key))
        for key in ("mu", "mu_wall"):
            _in_range(f"material.{key}", getattr(self, key), 0.0, MU_MAX,
                      unit="(a friction coefficient: measured ones lie below 2)")
        for key in ("gamma_t", "gamma_r"):
            _check_number(f"material.{key}", getattr(self, key))
            if getattr(self, key) < 0:
                _fail(f"material.{key}", getattr(self, key), "must be >= 0")
        _choice("material.mass_model", self.mass_model, MASS_MODELS)
        if not isinstance(self.clamp_normal, bool):
            _fail("material.clamp_normal", self.clamp_normal, "must be true or false")
        _choice("material.law", self.law, tuple(LAW_PRESETS))
        self._check_law_parts()
        for family in TABLE_FAMILIES:
            object.__setattr__(self, family, PARTS.choose(family, getattr(self, family)))

    def model_of(self, family: str) -> str:
        """The name of the part this material chose in a law family (``normal``...)."""
        name = getattr(self, family)
        if isinstance(name, str) and name == "" and family in LAW_PRESETS[self.law]:
            return LAW_PRESETS[self.law][family]
        return name

    @property
    def hertz(self) -> bool:
        """Whether the normal spring is Hertz's (the stable step is then taken at a
        reference overlap)."""
        return self.model_of("normal") == "hertz"

    def _check_law_parts(self) -> None:
        """Each law family's part known, the parts it needs chosen with it, and every
        material key a law part reads checked by its declaration: in range, given where the
        chosen part needs it, refused where no chosen part reads it and it has no default
        (a typo's value would be silently ignored)."""
        for family in LAW_FAMILIES:
            PARTS.check_name(family, self.model_of(family))
        chosen = [part for part, _ in PARTS.chosen(self, LAW_FAMILIES)]
        for part in chosen:
            for family, allowed, why in part.needs:
                if self.model_of(family) not in allowed:
                    _fail(f"material.{part.family}", part.name,
                          f"needs {family} = {' or '.join(map(repr, allowed))}, not "
                          f"{self.model_of(family)!r}: {why}")
        read = {p.name: p for part in chosen for p in part.params}
        seen = set()
        for family in LAW_FAMILIES:
            for name in PARTS.names(family):
                part = PARTS.get(family, name)
                for p in part.params if part else ():
                    if p.name in seen:
                        continue
                    seen.add(p.name)
                    value = getattr(self, p.name)
                    _check_number(f"material.{p.name}", value)
                    if p.name in read or p.default is not None:
                        _check_param(p, value)
                    elif value != 0.0:
                        readers = PARTS.readers(p.name)
                        choices = " or ".join(f'{r.family} = "{r.name}"' for r in readers)
                        presets = [law for law, parts in LAW_PRESETS.items()
                                   if any(parts.get(r.family) == r.name for r in readers)]
                        _fail(f"material.{p.name}", value, f"is read only with material."
                              f"{choices}" + "".join(f' (law = "{law}" chooses it)'
                                                     for law in presets),
                              f"remove {p.name}, or choose {choices}")

    def dashpot_restitution(self) -> float:
        """The restitution the normal dashpot is set for, as if the force were not clamped:
        ``restitution`` where the damping part reads it (tsuji, coeff_restitution), else
        that of the viscoelastic zeta_n: on the linear spring e(zeta_n), on Hertz's the e
        whose Tsuji factor 2 sqrt(5/6) |beta| is 2 zeta_n (0 where zeta_n is past it: no
        rebound). Exact without the clamp."""
        if self.model_of("damping") != "viscoelastic":
            return self.restitution
        if not self.hertz:
            return restitution_from_damping_ratio(self.zeta_n)
        beta = self.zeta_n * math.sqrt(6.0 / 5.0)
        return math.exp(-math.pi * beta / math.sqrt(1.0 - beta**2)) if beta < 1.0 else 0.0

    def dashpot_for(self, e: float) -> dict[str, float]:
        """The key change that sets the normal dashpot for restitution ``e`` (the inverse
        of :meth:`dashpot_restitution`), for ``Simulation.set_material``."""
        if self.model_of("damping") != "viscoelastic":
            return {"restitution": float(e)}
        if not self.hertz:
            return {"zeta_n": damping_ratio_from_restitution(e)}
        return {"zeta_n": tsuji_factor(e) / 2.0}

    def normal_restitution(self) -> float:
        """The normal restitution a head-on contact delivers: :meth:`dashpot_restitution`, or
        with ``clamp_normal`` (the default) the higher one of the clamped force, which lets go
        before the overlap closes (0.550 for e = 0.5; 0.609 for the paper's zeta_n = 0.175).
        Independent of the impact speed under both laws."""
        e = self.dashpot_restitution()
        return clamped_restitution(e) if self.clamp_normal and e < 1.0 else e


