"""Normal ``linear``: the spring of Yi, Mu & Miao (2009, eq. 5), f_n = k_n delta, with k_wall
against a wall (docs/MODEL.md, 3.2). Its stiffness does not depend on the overlap, so its
dashpot b = c sqrt(m*) has c = factor sqrt(k) computed once on the host."""

from .kit import Param, Part


def _kernels(dim: int):
    import taichi as ti  # the engine makes the kernels after ti.init; a scene's checks never

    @ti.data_oriented
    class Linear:
        @ti.func
        def stiffness(self, delta, r_star, p, wall: ti.template()):
            """(k_n, a): the constant k_n (a wall's k_wall), and no contact radius (0)."""
            if ti.static(wall):
                return p.k_wall, 0.0 * delta
            else:
                return p.k_n, 0.0 * delta

        @ti.func
        def dashpot(self, k_n, s_m, p, wall: ti.template()):
            """b_n = c sqrt(m*), c = factor sqrt(k_n) (c_n; a wall's c_wall)."""
            if ti.static(wall):
                return p.c_wall * s_m
            else:
                return p.c_n * s_m

    return Linear()


PART = Part(
    family="normal",
    name="linear",
    doc="docs/MODEL.md, 3.2",
    params=(Param("k_n", "N/m", "the normal stiffness of two bodies", default=1.0e7),
            Param("k_wall", "N/m", "the normal stiffness against a wall", default=1.0e7)),
    kernels=_kernels,
    dims=(2, 3),
    linearise=lambda material, reference: {},
    constant_stiffness=True,
    lammps=lambda values: "hooke",
)
