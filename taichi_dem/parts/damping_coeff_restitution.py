"""Damping ``coeff_restitution``: the dashpot set from the restitution e a head-on contact must
deliver (without the force clamp), as LAMMPS's ``damping coeff_restitution``: with the linear
spring b_n = 2 zeta(e) sqrt(k_n m*), zeta(e) = |ln e| / sqrt(pi^2 + ln^2 e) (docs/MODEL.md,
3.6); with Hertz's, Tsuji's factor 2 sqrt(5/6) |beta| (3.7). Either restitutes e exactly."""

from ..core.contact_math import tsuji_factor, zeta_of_restitution
from .damping_tsuji import RESTITUTION
from .kit import Part


def _factor(material) -> float:
    if material.model_of("normal") == "linear":
        return 2.0 * zeta_of_restitution(material.restitution)
    return tsuji_factor(material.restitution)


PART = Part(
    family="damping",
    name="coeff_restitution",
    doc="docs/MODEL.md, 3.6",
    params=(RESTITUTION,),
    kernels=None,
    dims=(2, 3),
    dashpot_factor=_factor,
    linearise=lambda material, reference: {"zeta_n": _factor(material) / 2.0},
    lammps=lambda values: "damping coeff_restitution",
)
