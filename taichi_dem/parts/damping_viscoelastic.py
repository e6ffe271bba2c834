"""Damping ``viscoelastic``: the dashpot of Yi, Mu & Miao (2009, eq. 6), b_n = 2 zeta_n
sqrt(S m*) for a contact of stiffness S (the linear law's k_n; Hertz's 2 E* a), zeta_n given
as the damping ratio itself (docs/MODEL.md, 3.6)."""

from .kit import Param, Part

PART = Part(
    family="damping",
    name="viscoelastic",
    doc="docs/MODEL.md, 3.6",
    params=(Param("zeta_n", "", "a damping ratio; restitution e gives zeta = "
                  "|ln e|/sqrt(pi^2+ln^2 e)", hi=1.0, lo_open=False, hi_open=True,
                  default=0.175),),
    kernels=None,
    dims=(2, 3),
    dashpot_factor=lambda material: 2.0 * material.zeta_n,
    linearise=lambda material, reference: {},
    lammps=lambda values: "damping mass_velocity",
)
