"""Tangential ``linear_history``: the Cundall-Strack spring k_t with a dashpot b_t = 2 zeta_t
sqrt(k_t m*) and the Coulomb limit mu |f_n| (Yi, Mu & Miao 2009, eq. 7; docs/MODEL.md, 3.3),
LAMMPS's ``tangential linear_history``. The spring is the contact's history: a vector in the
tangent line (2D) or plane (3D), projected onto the current one at every step."""

from .kit import History, Param, Part


def spring(dim: int) -> tuple[History, ...]:
    """The tangential spring xi (m), a vector of the scene's dimension; the contact table's
    first history (every tangential part declares it)."""
    return (History("xi", width=dim, signed=True),)


def _kernels(dim: int):
    import taichi as ti  # the engine makes the kernels after ti.init; a scene's checks never

    @ti.data_oriented
    class LinearHistory:
        @ti.func
        def stiffness(self, a, s_m, p):
            """(k_t, b_t): the constant k_t and b_t = c_t sqrt(m*), c_t = 2 zeta_t
            sqrt(k_t)."""
            return p.k_t, p.c_t * s_m

    return LinearHistory()


PART = Part(
    family="tangential",
    name="linear_history",
    doc="docs/MODEL.md, 3.3",
    params=(Param("k_t", "N/m", "the tangential stiffness (pairs and walls)", default=6.6e6),
            Param("zeta_t", "", "a damping ratio; restitution e gives zeta = "
                  "|ln e|/sqrt(pi^2+ln^2 e)", hi=1.0, lo_open=False, hi_open=True,
                  default=0.175)),
    kernels=_kernels,
    history=spring,
    dims=(2, 3),
    linearise=lambda material, reference: {},
    lammps=lambda values: "tangential linear_history",
)
