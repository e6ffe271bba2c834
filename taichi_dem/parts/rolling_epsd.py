"""Rolling ``epsd``: the elastic-plastic spring-dashpot rolling resistance of Ai, Chen, Rotter
& Ooi (Powder Technol. 2011), with LIGGGHTS epsd2's stiffness and LAMMPS rolling sds's cap
(docs/MODEL.md, 3.8), pairs and walls alike."""

from .kit import History, Param, Part


def _history(dim: int) -> tuple[History, ...]:
    """The rolling spring's torque (N m): a scalar (about z) in 2D, a 3-vector in 3D."""
    return (History("roll", width=1 if dim == 2 else 3, signed=True),)


def _kernels(dim: int):
    import taichi as ti  # the engine makes the kernels after ti.init; a scene's checks never

    @ti.func
    def disk_torque(m_old, w_rel, f_n, k_n, r_star, inertia_roll, p):
        """``w_rel`` = w_i - w_j (a wall: w_i) is the rolling rate. The spring torque grows by
        k_r w_rel dt, k_r = 2.25 mu_roll^2 R*^2 k_n, and the dashpot adds
        2 zeta_roll sqrt(I_r k_r) w_rel. Their sum is capped at mu_roll R* |f_n|, as the
        tangential force is at mu |f_n|: beyond it the contact rolls plastically against a
        constant torque, and the spring is reset to match the cap. The torque on i is minus
        the sum, on the other disk plus it."""
        k_r = p.roll_k * r_star * r_star * k_n
        damp = 2.0 * p.zeta_roll * ti.sqrt(inertia_roll * k_r) * w_rel
        m = m_old + k_r * w_rel * p.dt
        total = m + damp
        cap = p.mu_roll * r_star * ti.abs(f_n)
        if ti.abs(total) > cap:
            total = ti.math.sign(total) * cap
            m = total - damp
        return -total, m

    @ti.func
    def sphere_torque(m_old, w_rel, n, f_n, k_n, r_star, inertia_roll, p):
        """:func:`disk_torque` with vectors. The rolling rate is the part of ``w_rel`` =
        w_i - w_j normal to ``n`` (the part along ``n`` twists the contact, which rolling
        resistance does not resist); the old spring is first projected onto the current
        tangent plane (as the tangential spring is), and the cap limits the length of spring
        plus dashpot."""
        w_roll = w_rel - w_rel.dot(n) * n
        k_r = p.roll_k * r_star * r_star * k_n
        damp = 2.0 * p.zeta_roll * ti.sqrt(inertia_roll * k_r) * w_roll
        m = m_old - m_old.dot(n) * n + k_r * w_roll * p.dt
        total = m + damp
        cap = p.mu_roll * r_star * ti.abs(f_n)
        mag2 = total.dot(total)
        if mag2 > cap * cap:
            total *= cap / ti.sqrt(mag2)
            m = total - damp
        return -total, m

    @ti.data_oriented
    class Epsd:
        @ti.func
        def torque(self, m_old, w_rel, n, f_n, k_n, r_star, inertia_roll, p):
            """(the rolling torque on i, the new spring torque)."""
            if ti.static(dim == 2):
                return disk_torque(m_old, w_rel, f_n, k_n, r_star, inertia_roll, p)
            else:
                return sphere_torque(m_old, w_rel, n, f_n, k_n, r_star, inertia_roll, p)

    return Epsd()


PART = Part(
    family="rolling",
    name="epsd",
    doc="docs/MODEL.md, 3.8",
    params=(Param("mu_roll", "", "a rolling friction coefficient, the torque's cap over "
                  "R* |f_n|: measured ones lie below 1", hi=10.0, lo_open=False),
            Param("zeta_roll", "", "a damping ratio, of the rolling spring", hi=1.0,
                  lo_open=False, hi_open=True, default=0.3)),
    kernels=_kernels,
    history=_history,
    dims=(2, 3),
    needs_rotation=True,
    no_stiffness_because="the rolling spring k_r = 2.25 mu_roll^2 R*^2 k_n turns the spins at "
                         "sqrt(k_r / I_r) < mu_roll sqrt(k_n / m*), below the normal spring's "
                         "rate for mu_roll < 1 (docs/MODEL.md, 3.8)",
    lammps_refusal="LAMMPS's rolling sds has another stiffness than epsd's (docs/MODEL.md, "
                   "3.8): the deck cannot say it",
)
