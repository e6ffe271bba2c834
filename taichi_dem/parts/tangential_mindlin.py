"""Tangential ``mindlin``: Mindlin's no-slip stiffness k_t = 8 G* a of a Hertzian contact of
radius a = sqrt(R* delta), with the damping part's dashpot b_t = factor sqrt(k_t m*) and the
Coulomb limit mu |f_n| (docs/MODEL.md, 3.7). The same spring and history as
``linear_history``; G* comes from the hertz normal part's E and nu."""

from ..core.contact_math import hertz_moduli
from .kit import Part
from .tangential_linear_history import spring


def _kernels(dim: int):
    import taichi as ti  # the engine makes the kernels after ti.init; a scene's checks never

    @ti.data_oriented
    class Mindlin:
        @ti.func
        def stiffness(self, a, s_m, p):
            """(k_t, b_t): k_t = 8 G* a (p.hz_kt = 8 G*), b_t = factor sqrt(k_t m*)."""
            k_t = p.hz_kt * a
            return k_t, p.damp_c * ti.sqrt(k_t) * s_m

    return Mindlin()


def _linearise(material, reference):
    """k_t = 8 G* a at the larger reference contact, damped as the normal spring is."""
    _, g_star = hertz_moduli(material.youngs_modulus, material.poisson_ratio)
    return {"k_t": 8.0 * g_star * max(reference.a_pair, reference.a_wall),
            "zeta_t": reference.damping_factor / 2.0}


PART = Part(
    family="tangential",
    name="mindlin",
    doc="docs/MODEL.md, 3.7",
    params=(),
    kernels=_kernels,
    history=spring,
    dims=(2, 3),
    linearise=_linearise,
    needs=(("normal", ("hertz",), "Mindlin's stiffness takes Hertz's contact radius and "
            'moduli; with the linear spring choose tangential = "linear_history"'),),
    lammps_refusal="not mapped yet: LAMMPS's tangential mindlin damps with another formula "
                   "than ours (docs/MODEL.md, 3.7)",
)
