"""Cohesion ``sjkr``: the simplified JKR model of LIGGGHTS (``cohesion sjkr``), docs/MODEL.md,
section 3.10.

While two bodies touch, an attraction F = k_c L pulls them together along the normal, L the
size of the contact: in 2D the chord the two circles share (a wall's: the chord the line cuts
from the disk), in 3D the area pi a^2 of the circle the two spheres share (a wall's: the circle
the plane cuts from the sphere), LIGGGHTS's own formula, with the same a. k_c is the cohesion
energy density, N/m in 2D, N/m^2 (J/m^3) in 3D. It adds to the normal force after the law: the
Coulomb limit and the rolling cap see the repulsive force alone, as LIGGGHTS's default
(``tangential_reduce off``). It acts on touching contacts only: a contact that opens lets go.
"""

from .kit import Param, Part


def _kernels(dim: int):
    import taichi as ti  # the engine makes the kernels after ti.init; a scene's checks never

    @ti.func
    def size(a2):
        """The contact's size from a^2: the chord 2 a in 2D, the area pi a^2 in 3D."""
        if ti.static(dim == 2):
            return 2.0 * ti.sqrt(ti.max(a2, 0.0))
        else:
            return ti.math.pi * ti.max(a2, 0.0)

    @ti.data_oriented
    class Sjkr:
        """F = k_c L of a touching contact, >= 0, pulling the bodies together."""

        @ti.func
        def pair(self, delta, r_i, r_j, p):
            """Two bodies ``delta`` into each other, their centres d = r_i + r_j - delta apart:
            a^2 = (d^2 - (r_i - r_j)^2) delta (2 (r_i + r_j) - delta) / (4 d^2), the radius
            of the circle (2D: the half-chord) the two share ((r_i + r_j)^2 - d^2 factored:
            no cancellation)."""
            r_sum = r_i + r_j
            d = r_sum - delta
            a2 = (d * d - (r_i - r_j) ** 2) * delta * (2.0 * r_sum - delta) / (4.0 * d * d)
            return p.cohesion_energy_density * size(a2)

        @ti.func
        def wall(self, delta, r_i, p):
            """A body ``delta`` into a wall: a^2 = delta (2 r_i - delta)."""
            return p.cohesion_energy_density * size(delta * (2.0 * r_i - delta))

    return Sjkr()


PART = Part(
    family="cohesion",
    name="sjkr",
    doc="docs/MODEL.md, 3.10",
    params=(Param("energy_density", "N/m or N/m^2",
                  "k_c, the cohesion energy density: the pull per unit contact length (2D) "
                  "or area (3D)"),),
    kernels=_kernels,
    no_stiffness_because="the pull grows as the contact length, as sqrt(delta): it softens a "
                         "contact (under the linear law a resting cohesive pair's net "
                         "stiffness is k_n / 2), so the stable time step is the law's",
    dims=(2, 3),
    lammps_refusal="LAMMPS's pair granular has no simplified JKR (its cohesion is the jkr and "
                   "dmt normal models, other laws): the deck cannot say it",
)
