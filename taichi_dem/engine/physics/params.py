"""The physical values every kernel receives as one struct argument (so none is frozen at
compile time: a Python value read inside a kernel would be)."""

import math

import taichi as ti

from ...core.contact_math import hertz_moduli
from ...parts import PARTS, TABLE_FAMILIES


def params_type(real, material=None, dim: int = 2):
    """The struct type, built after ``ti.init`` (its members take the run's precision), with
    a member ``<family>_<param>`` for each parameter of the table parts (cohesion) ``material``
    chose (none without it: the struct of a scene with no such part is the same as before
    parts), and gravity's ``gz`` in 3D. The law parts read the fixed members."""
    members = dict(dt=real, k_n=real, k_t=real, k_wall=real, mu=real, mu_wall=real,
                   c_n=real, c_t=real, c_wall=real, gamma_t=real, gamma_r=real,
                   gx=real, gy=real, any_gap=ti.i32, hz_kn=real, hz_kt=real,
                   damp_c=real, roll_k=real, mu_roll=real, zeta_roll=real)
    if dim == 3:
        members["gz"] = real
    for part, _values in (PARTS.chosen(material, TABLE_FAMILIES) if material is not None
                          else ()):
        members.update({part.member(p.name): real for p in part.params})
    return ti.types.struct(**members)


def physical_params(P, material, gravity, dt: float, any_gap: bool):
    """A ``P`` of the live material, gravity (gx, gy) or (gx, gy, gz), spring increment ``dt``
    and whether a
    wall has an open gap. The dashpots b = c sqrt(S m*) of the damping part's factor c
    (``damp_c``; 2 zeta_n for the viscoelastic one): for the linear spring's constant S the
    products c sqrt(k) are computed once here (c_n, c_wall; the tangential c_t = 2 zeta_t
    sqrt(k_t)). Hertz's and Mindlin's members (hz_kn = 4/3 E*, hz_kt = 8 G*) are zero under
    the linear spring, the rolling ones (roll_k = 2.25 mu_roll^2) with rolling off: the
    kernels that do not compile those parts in never read them. The table parts' members
    come from the material's tables (their values may change mid-run, their parts not: those
    are compiled in)."""
    m = material
    factor = PARTS.get("damping", m.model_of("damping")).dashpot_factor(m)
    hz_kn = hz_kt = 0.0
    if m.hertz:
        e_star, g_star = hertz_moduli(m.youngs_modulus, m.poisson_ratio)
        hz_kn, hz_kt = 4.0 / 3.0 * e_star, 8.0 * g_star
    return P(dt=dt, k_n=m.k_n, k_t=m.k_t, k_wall=m.k_wall, mu=m.mu, mu_wall=m.mu_wall,
             c_n=factor * math.sqrt(m.k_n), c_t=2.0 * m.zeta_t * math.sqrt(m.k_t),
             c_wall=factor * math.sqrt(m.k_wall), gamma_t=m.gamma_t,
             gamma_r=m.gamma_r, gx=gravity[0], gy=gravity[1], any_gap=int(any_gap),
             hz_kn=hz_kn, hz_kt=hz_kt, damp_c=factor, roll_k=2.25 * m.mu_roll**2,
             mu_roll=m.mu_roll, zeta_roll=m.zeta_roll,
             **({"gz": gravity[2]} if len(gravity) == 3 else {}),
             **{part.member(p.name): values[p.name]
                for part, values in PARTS.chosen(m, TABLE_FAMILIES) for p in part.params})
