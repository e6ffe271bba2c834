"""The physical values every kernel receives as one struct argument (so none is frozen at
compile time: a Python value read inside a kernel would be)."""

import math

import taichi as ti


def params_type(real):
    """The struct type, built after ``ti.init`` (its members take the run's precision)."""
    return ti.types.struct(dt=real, k_n=real, k_t=real, k_wall=real, mu=real, mu_wall=real,
                           c_n=real, c_t=real, c_wall=real, gamma_t=real, gamma_r=real,
                           gx=real, gy=real, any_gap=ti.i32)


def physical_params(P, material, gravity, dt: float, any_gap: bool):
    """A ``P`` of the live material, gravity (gx, gy), spring increment ``dt`` and whether a
    wall has an open gap. The dashpots b = 2 zeta sqrt(k m_eff) = c sqrt(m_eff): the c are
    computed once here."""
    m = material
    return P(dt=dt, k_n=m.k_n, k_t=m.k_t, k_wall=m.k_wall, mu=m.mu, mu_wall=m.mu_wall,
             c_n=2.0 * m.zeta_n * math.sqrt(m.k_n), c_t=2.0 * m.zeta_t * math.sqrt(m.k_t),
             c_wall=2.0 * m.zeta_n * math.sqrt(m.k_wall), gamma_t=m.gamma_t,
             gamma_r=m.gamma_r, gx=gravity[0], gy=gravity[1], any_gap=int(any_gap))
