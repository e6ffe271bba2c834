"""The contact law, written once for disk-disk and disk-wall contacts (docs/MODEL.md,
section 3; Yi, Mu & Miao, Acta Physica Sinica 2009, eqs. 5-7).

Pure ``ti.func``s of explicit arguments. Conventions (:mod:`taichi_dem.engine.physics.geometry`):
``n`` is the unit normal from disk i towards the other body; ``v_rel`` is the velocity of the other
body relative to i at the contact point; every force returned is the force *on i*. A wall is "body
j" with infinite mass and zero radius, so it enters with ``m_eff = m_i`` and ``R_j = 0``.

The springs and dashpots come from the scene's contact parts (:class:`Law`; their equations
in :mod:`taichi_dem.parts`); this module is the skeleton they plug into.
"""

import taichi as ti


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


@ti.data_oriented
class LawSwitches:
    """Which terms of the law are compiled in (``ti.static``: a switched-off term costs
    nothing at run time; config ``[model]`` and ``material.clamp_normal``). ``clamp``:
    f_n >= 0; ``friction``: the tangential spring and Coulomb limit; ``tangential_damping``:
    the b_t v_t term."""

    def __init__(self, clamp=True, friction=True, tangential_damping=True):
        self.clamp = bool(clamp)
        self.friction = bool(friction)
        self.tangential_damping = bool(tangential_damping)


@ti.data_oriented
class Law(LawSwitches):
    """A contact law composed of parts (:mod:`taichi_dem.parts`): the Taichi side of its
    ``normal`` part (the spring and, with the damping part's factor in the parameters, the
    dashpot) and of its ``tangential`` part, with the switches of :class:`LawSwitches`."""

    def __init__(self, normal, tangential, clamp=True, friction=True, tangential_damping=True):
        super().__init__(clamp, friction, tangential_damping)
        self.normal = normal
        self.tangential = tangential

    @ti.func
    def constants(self, delta, r_star, s_m, p, wall: ti.template()):
        """(k_n, b_n, k_t, b_t) of a contact at overlap ``delta``, to go through
        :func:`contact_force`: the normal part's spring and dashpot, the tangential part's
        spring and dashpot at the normal part's contact radius a. ``s_m`` = sqrt(m*);
        ``wall``: a body on a wall (R* = R_i, m* = m_i)."""
        k_n, a = self.normal.stiffness(delta, r_star, p, wall)
        b_n = self.normal.dashpot(k_n, s_m, p, wall)
        k_t, b_t = self.tangential.stiffness(a, s_m, p)
        return k_n, b_n, k_t, b_t


@ti.func
def contact_force(n, delta, v_rel, k_n, b_n, k_t, b_t, mu, xi_old, dt, law: ti.template()):
    """Total force on i from one contact, its tangential part, and the new spring.

    ``k_n``, ``b_n``, ``k_t``, ``b_t``: the springs and dashpots of this contact
    (:meth:`Law.constants`; the linear law's b = 2 zeta sqrt(k m_eff), Yi, Mu & Miao
    2009, eq. 6, docs/MODEL.md 3.6); ``law``: a :class:`LawSwitches`. Returns (force on i,
    F_t on i, xi). The torque on i is R_i cross2(n, F_t); on j (a disk) it is
    R_j cross2(n, F_t) as well: friction turns both disks the same way.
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
