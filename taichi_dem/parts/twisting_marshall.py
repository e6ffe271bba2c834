"""Twisting ``marshall``: resistance to turning about the contact normal (Marshall, J. Comput.
Phys. 2009; LAMMPS's ``twisting marshall``; docs/MODEL.md, 9), spheres only: a disk's spin is
along z, normal to every contact."""

from .kit import History, Part


def _kernels(dim: int):
    import taichi as ti  # the engine makes the kernels after ti.init; a scene's checks never

    @ti.data_oriented
    class Marshall:
        @ti.func
        def torque(self, m_old, w_rel, n, f_n, delta, r_star, k_t, b_t, mu, dt):
            """A spring-dashpot-slider on the twist rate w_tw = (w_i - w_j) . n with the
            tangential law's constants scaled by the contact radius a = sqrt(R* delta):
            k_tw = k_t a^2 / 2, b_tw = b_t a^2 / 2, the sum capped at 2/3 a mu |f_n| (the
            torque of a sliding Hertzian contact patch). Returns (torque on i, a vector along
            n, and the new spring torque, a scalar)."""
            a2 = r_star * delta
            w_tw = w_rel.dot(n)
            damp = 0.5 * b_t * a2 * w_tw
            m = m_old + 0.5 * k_t * a2 * w_tw * dt
            total = m + damp
            cap = 2.0 / 3.0 * ti.sqrt(a2) * mu * ti.abs(f_n)
            if ti.abs(total) > cap:
                total = ti.math.sign(total) * cap
                m = total - damp
            return -total * n, m

    return Marshall()


PART = Part(
    family="twisting",
    name="marshall",
    doc="docs/MODEL.md, 9",
    params=(),
    kernels=_kernels,
    # the same seen from either sphere (w_i - w_j along n_ij is w_j - w_i along n_ji)
    history=(History("twist", width=1, signed=False),),
    dims=(3,),
    needs_rotation=True,
    no_stiffness_because="k_tw = k_t a^2 / 2 over the twisting inertia ~ m R^2 turns at "
                         "below the tangential spring's rate (a < R)",
    lammps_refusal="LAMMPS's twisting marshall is this model, but the export writes 2D decks "
                   "only, and a disk does not twist",
)
