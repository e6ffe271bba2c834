"""Cohesion ``sjkr``: the simplified JKR model of LIGGGHTS (``cohesion sjkr``), docs/MODEL.md,
section 3.10.

While two bodies touch, an attraction F = k_c L pulls them together along the normal, L the
length of the contact (in 2D: the chord the two circles share; a wall's: the chord the line
cuts from the disk; in 3D it will be the area pi a^2, LIGGGHTS's own formula). k_c is the
cohesion energy density, N/m in 2D. It adds to the normal force after the law: the Coulomb
limit and the rolling cap see the repulsive force alone, as LIGGGHTS's default
(``tangential_reduce off``). It acts on touching contacts only: a contact that opens lets go.
"""

from .kit import Param, Part


def _kernels():
    import taichi as ti  # the engine makes the kernels after ti.init; a scene's checks never

    @ti.data_oriented
    class Sjkr:
        """F = k_c L of a touching contact, >= 0, pulling the bodies together."""

        @ti.func
        def pair(self, delta, r_i, r_j, p):
            """Two disks ``delta`` into each other, their centres d = r_i + r_j - delta apart:
            L = 2 a, a^2 = (d^2 - (r_i - r_j)^2) delta (2 (r_i + r_j) - delta) / (4 d^2), the
            half-chord of the two circles ((r_i + r_j)^2 - d^2 factored: no cancellation)."""
            r_sum = r_i + r_j
            d = r_sum - delta
            a2 = (d * d - (r_i - r_j) ** 2) * delta * (2.0 * r_sum - delta) / (4.0 * d * d)
            return p.cohesion_energy_density * 2.0 * ti.sqrt(ti.max(a2, 0.0))

        @ti.func
        def wall(self, delta, r_i, p):
            """A disk ``delta`` into a wall: L = 2 a, a^2 = delta (2 r_i - delta)."""
            return p.cohesion_energy_density * 2.0 * ti.sqrt(ti.max(delta * (2.0 * r_i - delta),
                                                                    0.0))

    return Sjkr()


PART = Part(
    family="cohesion",
    name="sjkr",
    doc="docs/MODEL.md, 3.10",
    params=(Param("energy_density", "N/m",
                  "k_c, the cohesion energy density: the pull per unit contact length in 2D"),),
    kernels=_kernels,
    no_stiffness_because="the pull grows as the contact length, as sqrt(delta): it softens a "
                         "contact (under the linear law a resting cohesive pair's net "
                         "stiffness is k_n / 2), so the stable time step is the law's",
    lammps_refusal="LAMMPS's pair granular has no simplified JKR (its cohesion is the jkr and "
                   "dmt normal models, other laws): the deck cannot say it",
)
