"""Normal ``hertz``: Hertz's force f_n = (4/3) E* a delta, a = sqrt(R* delta), of bodies of one
material, walls of the same (docs/MODEL.md, 3.7). Its contact stiffness S_n = d f_n / d delta
= 2 E* a = 1.5 k_n sets the dashpot b = factor sqrt(S_n m*), which grows as delta^(1/4) and
keeps the restitution independent of the impact speed."""

from ..core.contact_math import hertz_moduli
from .kit import Param, Part


def _kernels(dim: int):
    import taichi as ti  # the engine makes the kernels after ti.init; a scene's checks never

    @ti.data_oriented
    class Hertz:
        @ti.func
        def stiffness(self, delta, r_star, p, wall: ti.template()):
            """(k_n, a): k_n = (4/3) E* a (p.hz_kn = 4/3 E*) and the contact radius a; a
            wall enters with R* = R_i."""
            a = ti.sqrt(r_star * delta)
            return p.hz_kn * a, a

        @ti.func
        def dashpot(self, k_n, s_m, p, wall: ti.template()):
            """b_n = factor sqrt(1.5 k_n m*) (p.damp_c: the damping part's factor)."""
            return p.damp_c * ti.sqrt(1.5 * k_n) * s_m

    return Hertz()


def _linearise(material, reference):
    """The normal stiffness d f_n / d delta = 2 E* a at the reference contact."""
    e_star, _ = hertz_moduli(material.youngs_modulus, material.poisson_ratio)
    return {"k_n": 2.0 * e_star * reference.a_pair, "k_wall": 2.0 * e_star * reference.a_wall}


PART = Part(
    family="normal",
    name="hertz",
    doc="docs/MODEL.md, 3.7",
    params=(Param("youngs_modulus", "Pa", "Young's modulus E of the bodies and walls"),
            Param("poisson_ratio", "", "Poisson's ratio nu", hi=0.5, lo_open=False,
                  hi_open=True)),
    kernels=_kernels,
    dims=(2, 3),
    linearise=_linearise,
    lammps_refusal="not mapped yet: LAMMPS's hertz/material is this force, but its Tsuji "
                   "dashpot and Mindlin stiffness are other formulas than ours (docs/MODEL.md, "
                   "3.7): a silent near-match would mislead",
)
