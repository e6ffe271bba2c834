"""The contact law, written once for disk-disk and disk-wall contacts (docs/MODEL.md,
section 3; Yi, Mu & Miao, Acta Physica Sinica 2009, eqs. 5-7).

Pure ``ti.func``s of explicit arguments. Conventions (:mod:`taichi_dem.engine.physics.geometry`):
``n`` is the unit normal from disk i towards the other body; ``v_rel`` is the velocity of the other
body relative to i at the contact point; every force returned is the force *on i*. A wall is "body
j" with infinite mass and zero radius, so it enters with ``m_eff = m_i`` and ``R_j = 0``.
"""

import taichi as ti

from ...parts import History

# The law's own per-contact histories, until its tangential and rolling models are parts
# (taichi_dem.parts): the tangential spring (m), in every contact table, a vector in the
# contact's tangent line (2D) or plane (3D), and the rolling spring's torque (N m), with
# rolling resistance (2D only).
TANGENTIAL = History("xi", width=2, signed=True)
ROLLING = History("roll", width=1, signed=True)


def tangential_history(dim: int) -> History:
    """The tangential spring of a ``dim``-dimensional scene: a vector of ``dim`` components."""
    return TANGENTIAL if dim == 2 else History("xi", width=dim, signed=True)


# The twisting spring's torque about the normal (N m), with twisting resistance (3D): the
# same seen from either sphere (w_i - w_j along n_ij is w_j - w_i along n_ji).
TWISTING = History("twist", width=1, signed=False)


def rolling_history(dim: int) -> History:
    """The rolling spring's torque: a scalar (about z) in 2D, a 3-vector in 3D."""
    return ROLLING if dim == 2 else History("roll", width=3, signed=True)


@ti.func
def normal_force(delta, v_n, k_n, b_n, clamp: ti.template()):
    """Spring-dashpot normal force magnitude (Yi, Mu & Miao 2009, eqs. 5-6; docs/MODEL.md,
    section 3.2): f_n = k_n delta - b_n v_n.
    With ``clamp`` it is repulsive only (f_n >= 0)."""
    f_n = k_n * delta - b_n * v_n
    if ti.static(clamp):
        f_n = ti.max(f_n, 0.0)
    return f_n


@ti.func
def tangential_force(xi_old, v_t, n, f_n, k_t, b_t, mu, dt):
    """Cundall-Strack spring with Coulomb limit (Yi, Mu & Miao 2009, eq. 7; docs/MODEL.md,
    section 3.3). Returns (F_t on i, new xi).

    The old spring is first projected onto the current tangent (the contact has rotated;
    projected, not rotated: it loses cos(d theta) a step, second order, as in LAMMPS's
    gran/hooke/history; rotating it cost 28-43 % of the serial step: docs/MODEL.md, 3.3),
    then grows by v_t dt. If |k_t xi + b_t v_t| > mu |f_n| the contact slides: the force is
    scaled to mu |f_n| and xi reset to match it, as in LAMMPS's gran/hooke/history. The
    absolute value matters only for an unclamped normal force (material.clamp_normal =
    false), which the dashpot makes pull late in a contact: friction is then capped by the
    pull as by a push, and never turned against the slip (a negative cap would flip it).
    """
    xi = xi_old - xi_old.dot(n) * n + v_t * dt
    f_t = k_t * xi + b_t * v_t
    f_max = mu * ti.abs(f_n)
    mag2 = f_t.dot(f_t)
    if mag2 > f_max * f_max:  # squares: no square root while the contact sticks
        f_t *= f_max / ti.sqrt(mag2)
        xi = (f_t - b_t * v_t) / k_t
    return f_t, xi


@ti.func
def hertz_mindlin(delta, r_star, sqrt_m_eff, p):
    """(k_n, b_n, k_t, b_t) of a Hertz-Mindlin contact at overlap ``delta`` (docs/MODEL.md,
    section 3.7), to go through :func:`contact_force` as the linear law's constants do.

    With a = sqrt(R* delta): f_n = k_n delta, k_n = (4/3) E* a (Hertz); the tangential
    stiffness k_t = 8 G* a (Mindlin, no slip); Tsuji's dashpots b = hz_c sqrt(S m*) with the
    normal contact stiffness S_n = d f_n / d delta = 2 E* a = 1.5 k_n and S_t = k_t. b grows
    as delta^(1/4), which keeps the restitution independent of the impact speed.
    ``p``: the kernels' parameters (hz_kn = 4/3 E*, hz_kt = 8 G*, hz_c)."""
    a = ti.sqrt(r_star * delta)
    k_n = p.hz_kn * a
    k_t = p.hz_kt * a
    return k_n, p.hz_c * ti.sqrt(1.5 * k_n) * sqrt_m_eff, k_t, p.hz_c * ti.sqrt(k_t) * sqrt_m_eff


@ti.func
def rolling_torque(m_old, w_rel, f_n, k_n, r_star, inertia_roll, p):
    """Elastic-plastic spring-dashpot rolling resistance (docs/MODEL.md, section 3.8; the
    EPSD model of Ai, Chen, Rotter & Ooi, Powder Technol. 2011, with LIGGGHTS epsd2's
    stiffness and LAMMPS rolling sds's cap). Returns (torque on i, new spring torque).

    ``w_rel`` = w_i - w_j (a wall: w_i) is the rolling rate. The spring torque grows by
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
def rolling_torque_3d(m_old, w_rel, n, f_n, k_n, r_star, inertia_roll, p):
    """:func:`rolling_torque` for spheres: the same spring, dashpot and cap, with vectors.
    The rolling rate is the part of ``w_rel`` = w_i - w_j normal to ``n`` (the part along
    ``n`` twists the contact, which rolling resistance does not resist); the old spring is
    first projected onto the current tangent plane (as the tangential spring is), and the cap
    limits the length of spring plus dashpot. Returns (torque on i, new spring torque)."""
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


@ti.func
def twisting_torque(m_old, w_rel, n, f_n, delta, r_star, k_t, b_t, mu, dt):
    """Twisting resistance about the contact normal (Marshall, J. Comput. Phys. 2009; LAMMPS's
    ``twisting marshall``; docs/MODEL.md 9): a spring-dashpot-slider on the twist rate
    w_tw = (w_i - w_j) . n with the tangential law's constants scaled by the contact radius
    a = sqrt(R* delta): k_tw = k_t a^2 / 2, b_tw = b_t a^2 / 2, the sum capped at
    2/3 a mu |f_n| (the torque of a sliding Hertzian contact patch). Returns (torque on i, a
    vector along n, and the new spring torque, a scalar)."""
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


@ti.data_oriented
class LawSwitches:
    """Which parts of the law are compiled in (``ti.static``: a switched-off part costs
    nothing at run time). ``clamp``: f_n >= 0; ``friction``: the tangential spring and
    Coulomb limit; ``tangential_damping``: the b_t v_t term; ``hertz``: Hertz-Mindlin's
    stiffnesses and dashpots (:func:`hertz_mindlin`) instead of the linear constants;
    ``rolling``: the rolling resistance (:func:`rolling_torque`); ``twisting``: the twisting
    resistance of spheres (:func:`twisting_torque`)."""

    def __init__(self, clamp=True, friction=True, tangential_damping=True, hertz=False,
                 rolling=False, twisting=False):
        self.clamp = bool(clamp)
        self.friction = bool(friction)
        self.tangential_damping = bool(tangential_damping)
        self.hertz = bool(hertz)
        self.rolling = bool(rolling)
        self.twisting = bool(twisting)


@ti.func
def contact_force(n, delta, v_rel, k_n, b_n, k_t, b_t, mu, xi_old, dt, law: ti.template()):
    """Total force on i from one contact, its tangential part, and the new spring.

    ``b_n``, ``b_t``: the dashpots of this contact, b = 2 zeta sqrt(k m_eff) (Yi, Mu & Miao
    2009, eq. 6; docs/MODEL.md, 3.6: ``params.physical_params`` computes 2 zeta sqrt(k) once,
    the force passes multiply by sqrt(m_eff)); ``law``: a
    :class:`LawSwitches`. Returns (force on i, F_t on i, xi). The torque on i is
    R_i cross2(n, F_t); on j (a disk) it is R_j cross2(n, F_t) as well: friction turns both
    disks the same way.
    """
    v_n = v_rel.dot(n)
    f_n = normal_force(delta, v_n, k_n, b_n, law.clamp)
    f_t = v_rel * 0.0  # zeros of the law's precision
    xi = v_rel * 0.0
    if ti.static(law.friction):
        v_t = v_rel - v_n * n
        b = b_t if ti.static(law.tangential_damping) else 0.0
        f_t, xi = tangential_force(xi_old, v_t, n, f_n, k_t, b, mu, dt)
    return -f_n * n + f_t, f_t, xi
