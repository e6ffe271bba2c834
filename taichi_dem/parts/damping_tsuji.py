"""Damping ``tsuji``: Tsuji, Tanaka & Ishida's (1992) dashpot for Hertz's spring, b_n =
2 sqrt(5/6) |beta| sqrt(S_n m*), beta = ln e / sqrt(ln^2 e + pi^2), which restitutes e at every
impact speed (docs/MODEL.md, 3.7). Its factor is derived for Hertz's delta^(3/2) force: with
the linear spring it would restitute another e, so it takes the hertz normal part only."""

from ..core.contact_math import tsuji_factor
from .kit import Param, Part

RESTITUTION = Param("restitution", "", "the normal restitution e; 1: elastic", hi=1.0)

PART = Part(
    family="damping",
    name="tsuji",
    doc="docs/MODEL.md, 3.7",
    params=(RESTITUTION,),
    kernels=None,
    dims=(2, 3),
    dashpot_factor=lambda material: tsuji_factor(material.restitution),
    # the damping ratio of Tsuji's dashpot on the linearised spring: sqrt(5/6) |beta|
    linearise=lambda material, reference: {"zeta_n": tsuji_factor(material.restitution) / 2.0},
    needs=(("normal", ("hertz",), "Tsuji's factor is derived for Hertz's force; with the "
            'linear spring choose damping = "coeff_restitution"'),),
    lammps_refusal="not mapped yet: LAMMPS's damping tsuji is another formula than ours "
                   "(docs/MODEL.md, 3.7)",
)
