"""The force passes: body forces, wall contacts and pair contacts of one disk, one law for all.

Every function here works on one disk i and calls :func:`~taichi_dem.engine.physics.contact_law.
contact_force` with geometry from :mod:`taichi_dem.engine.physics.geometry` and
:mod:`taichi_dem.core.walls` (docs/MODEL.md, sections 3-4). Two pair loops over the contact table
(:mod:`taichi_dem.engine.neighbours.contacts`):

- half (serial and team modes): each pair once, from the slot of i = min(i, j); the force
  is added to i and its opposite handed to an *accumulator* for j. Half the arithmetic, and
  Newton's third law holds exactly. :class:`DirectSums` adds j's share to j's totals (one
  thread); the team mode's :class:`~taichi_dem.engine.schedules.team.Team` sends the shares of disks
  another thread owns through its cross buffers instead. This module knows neither schedule.
- gather (parallel mode): each disk sums the forces on itself from all its slots and writes
  only its own entries: no atomics, a result independent of thread order.
"""

import taichi as ti

from ...parts import LAW_FAMILIES, PARTS, TABLE_FAMILIES
from .contact_law import Law, contact_force
from .geometry import lever_cross, pair_contact, relative_velocity, spin_zero


@ti.data_oriented
class ModelSwitches:
    """The physics a scene compiles in (config ``[model]``, ``material.clamp_normal`` and the
    contact parts the material chose, :mod:`taichi_dem.parts`): ``pair_law`` and ``wall_law``
    (:class:`~taichi_dem.engine.physics.contact_law.Law`: the normal and tangential parts'
    kernels, the friction switch differing), ``rotation`` (spins and torques),
    ``global_damping``; ``rolling`` and ``twisting``: the Taichi side of those parts, or None
    (none chosen, or no rotation); ``cohesion``: of each cohesion part, added to the normal
    force of pairs and walls alike, after the law. ``histories``: the per-contact histories
    the parts declare, the tangential spring first (the contact table's)."""

    def __init__(self, normal, tangential, rotation=True, friction=True,
                 tangential_damping=True, global_damping=True, wall_friction=True, clamp=True,
                 rolling=None, twisting=None, cohesion=(), histories=()):
        self.rotation = bool(rotation)
        self.cohesion = tuple(cohesion)
        self.global_damping = bool(global_damping)
        self.rolling = rolling  # model_switches leaves out a part that needs rotation
        self.twisting = twisting
        # plain booleans for ti.static (Taichi's frontend takes no "is not")
        self.has_rolling = self.rolling is not None
        self.has_twisting = self.twisting is not None
        self.pair_law = Law(normal, tangential, clamp, friction, tangential_damping)
        self.wall_law = Law(normal, tangential, clamp, friction and wall_friction,
                            tangential_damping)
        self.histories = tuple(histories)


def model_switches(cfg) -> ModelSwitches:
    """The compiled-in physics of a scene: its ``[model]`` table, ``material.clamp_normal``,
    and its contact parts (their kernels made here, after ``ti.init``)."""
    m, dim = cfg.model, cfg.packing.dim
    laws = [part for part, _ in PARTS.chosen(cfg.material, LAW_FAMILIES)
            if m.rotation or not part.needs_rotation]
    tables = [part for part, _ in PARTS.chosen(cfg.material, TABLE_FAMILIES)]
    kernels = {part.family: part.kernels(dim) for part in laws if part.kernels}
    return ModelSwitches(kernels["normal"], kernels["tangential"], rotation=m.rotation,
                         friction=m.friction, tangential_damping=m.tangential_damping,
                         global_damping=m.global_damping, wall_friction=m.wall_friction,
                         clamp=cfg.material.clamp_normal, rolling=kernels.get("rolling"),
                         twisting=kernels.get("twisting"),
                         cohesion=[part.kernels(dim) for part in tables
                                   if part.family == "cohesion"],
                         histories=[h for part in laws + tables for h in part.histories(dim)])


@ti.func
def gravity(p, dim: ti.template()):
    """The acceleration of gravity, m/s^2: (gx, gy) in 2D, (gx, gy, gz) in 3D."""
    if ti.static(dim == 2):
        return ti.Vector([p.gx, p.gy])
    else:
        return ti.Vector([p.gx, p.gy, p.gz])


@ti.data_oriented
class DirectSums:
    """The half loop's accumulator on one thread: j's share goes straight to j's totals."""

    @ti.func
    def share(self, state, t, own_end, j, f, tau_j, rotation: ti.template()):
        """Add the reaction -f and the torque tau_j of a pair to disk j."""
        state.force[j] = state.force[j] - f
        if ti.static(rotation):
            state.torque[j] = state.torque[j] + tau_j


DIRECT = DirectSums()


@ti.func
def _wall_touch(i, w: ti.template(), n_p, delta_p, v_i, w_i, r_i, m_i, props, table, walls, p,
                model: ti.template(), real: ti.template(), force, torque, worst):
    """Disk i touching wall w (its plane, or the corner of its gap) with normal ``n_p`` and
    overlap ``delta_p``: the totals ``force``, ``torque`` and the largest delta / R ``worst``
    with this contact added (in the order of the one-piece loop this was: the same
    rounding); updates i's history with the wall."""
    n = ti.cast(n_p, real)
    delta = ti.cast(delta_p, real)
    # A wall is body j of infinite mass and no radius: m_eff = m_i.
    v_rel = relative_velocity(v_i, walls.wall_velocity(w, real), w_i, 0.0, r_i, 0.0, n)
    xi_old = ti.Vector.zero(real, ti.static(walls.dim))
    if ti.static(model.wall_law.friction):
        if table.wall_on[i, w]:
            xi_old = table.wall_xi[i, w]
    s_m = props.sqrt_mass[i]
    k_n, b_n, k_t, b_t = model.wall_law.constants(delta, r_i, s_m, p, True)  # R* = R_i
    f, f_t, xi = contact_force(n, delta, v_rel, k_n, b_n, k_t, b_t, p.mu_wall, xi_old,
                               p.dt, model.wall_law)
    if ti.static(model.rotation):
        torque += r_i * lever_cross(n, f_t)
    if ti.static(model.has_rolling):
        m_old = spin_zero(real, walls.dim)
        if table.wall_on[i, w]:
            m_old = table.wall_roll[i, w]
        f_n = -(f - f_t).dot(n)
        # the wall's rolling inertia is infinite: I_r = I_i + m_i R_i^2
        i_r = props.inertia[i] + m_i * r_i * r_i
        tau, m_new = model.rolling.torque(m_old, w_i, n, f_n, k_n, r_i, i_r, p)
        torque += tau
        table.wall_roll[i, w] = m_new
    if ti.static(model.has_twisting):  # the wall does not spin: w_rel = w_i
        t_old = ti.cast(0.0, real)
        if table.wall_on[i, w]:
            t_old = table.wall_twist[i, w]
        b = b_t if ti.static(model.wall_law.tangential_damping) else 0.0
        tau, t_new = model.twisting.torque(t_old, w_i, n, -(f - f_t).dot(n), delta, r_i, k_t,
                                           b, p.mu_wall, p.dt)
        torque += tau
        table.wall_twist[i, w] = t_new
    for part in ti.static(model.cohesion):  # after the law: friction and rolling see the push
        f += part.wall(delta, r_i, p) * n
    force += f
    if ti.static(model.wall_law.friction):
        table.wall_xi[i, w] = xi
    table.wall_f[i, w] = f
    table.wall_on[i, w] = 1
    return force, torque, ti.max(worst, delta / r_i)


@ti.func
def body_and_wall_forces(i, state, props, table, walls, p, model: ti.template()):
    """Gravity, global damping, the external force, and the walls' contacts on disk i.

    Returns (force, torque, largest delta/R); updates the wall history of i."""
    real = state.force.dtype
    x_i, v_i, w_i = state.pos[i], ti.cast(state.vel[i], real), ti.cast(state.omega[i], real)
    r_i = ti.cast(props.radius[i], real)
    m_i = props.mass[i]
    force = m_i * gravity(p, state.dim) + state.ext_force[i]
    torque = spin_zero(real, state.dim)
    if ti.static(model.global_damping):
        force -= p.gamma_t * m_i * v_i
        if ti.static(model.rotation):
            torque -= p.gamma_r * props.inertia[i] * w_i
    worst = ti.cast(0.0, real)
    for w in ti.static(range(walls.n)):
        if ti.static(walls.present[w]):
            n_p, delta_p = walls.contact(w, x_i, props.radius[i])
            touching = 0
            if delta_p > 0:
                force, torque, worst = _wall_touch(i, w, n_p, delta_p, v_i, w_i, r_i, m_i, props,
                                                   table, walls, p, model, real, force, torque,
                                                   worst)
                touching = 1
            elif ti.static(walls.edges):  # over a gap: its nearer edge (docs/MODEL.md 3.5)
                n_e, delta_e = walls.edge_contact(w, x_i, props.radius[i])
                if delta_e > 0 and p.any_gap:
                    force, torque, worst = _wall_touch(i, w, n_e, delta_e, v_i, w_i, r_i, m_i,
                                                       props, table, walls, p, model, real,
                                                       force, torque, worst)
                    touching = 1
            if not touching and table.wall_on[i, w]:  # the contact just opened (no writes
                table.open_wall(i, w)  # for disks far away)
    return force, torque, worst


@ti.func
def pair_force(i, k, x_i, v_i, w_i, r_i, state, props, table, p, model: ti.template()):
    """The contact of slot k of disk i (i's position, velocity, spin and radius passed in):
    (j, force on i, n, F_t on i, delta, rolling and twisting torque on i), updating the
    slot's springs, force and touching flag. All zero, and the springs reset, if the pair is
    not touching. The rolling and twisting torque (zero unless compiled in) acts on j
    reversed."""
    real = state.force.dtype
    j = table.partner[i, k]
    d = table.separation(x_i, state.pos[j])
    r_j = props.radius[j]
    r_sum = r_i + r_j
    dim = ti.static(state.dim)
    f = ti.Vector.zero(real, dim)
    f_t = ti.Vector.zero(real, dim)
    n = ti.Vector.zero(real, dim)
    delta = ti.cast(0.0, real)
    xi = ti.Vector.zero(real, dim)
    tau_roll = spin_zero(real, dim)
    m_roll = spin_zero(real, dim)
    m_twist = ti.cast(0.0, real)
    touching = 0
    if d.dot(d) < r_sum * r_sum:
        n_p, delta_p = pair_contact(d, r_sum)
        n = ti.cast(n_p, real)
        delta = ti.cast(delta_p, real)
        v_rel = ti.cast(state.vel[j], real) - v_i
        if ti.static(model.rotation):
            v_rel = relative_velocity(v_i, ti.cast(state.vel[j], real), w_i,
                                      ti.cast(state.omega[j], real), ti.cast(r_i, real),
                                      ti.cast(r_j, real), n)
        s_m = table.sqrt_m_eff[i, k]  # sqrt(m_i m_j / (m_i + m_j)), set at the build
        xi_old = ti.Vector.zero(real, dim)
        if ti.static(model.pair_law.friction):
            xi_old = table.xi[i, k]
        r_star = ti.cast(r_i * r_j / r_sum, real)  # R*: unused (compiled out) by linear parts
        k_n, b_n, k_t, b_t = model.pair_law.constants(delta, r_star, s_m, p, False)
        f, f_t, xi = contact_force(n, delta, v_rel, k_n, b_n, k_t, b_t, p.mu, xi_old, p.dt,
                                   model.pair_law)
        if ti.static(model.has_rolling):
            ri, rj = ti.cast(r_i, real), ti.cast(r_j, real)
            i_r = 1.0 / (1.0 / (props.inertia[i] + props.mass[i] * ri * ri)
                         + 1.0 / (props.inertia[j] + props.mass[j] * rj * rj))
            w_rel = w_i - ti.cast(state.omega[j], real)
            tau_roll, m_roll = model.rolling.torque(table.roll[i, k], w_rel, n,
                                                    -(f - f_t).dot(n), k_n, r_star, i_r, p)
        if ti.static(model.has_twisting):
            b = b_t if ti.static(model.pair_law.tangential_damping) else 0.0
            tau_twist, m_twist = model.twisting.torque(
                table.twist[i, k], w_i - ti.cast(state.omega[j], real), n, -(f - f_t).dot(n),
                delta, r_star, k_t, b, p.mu, p.dt)
            tau_roll += tau_twist
        for part in ti.static(model.cohesion):  # after the law, as at a wall
            f += part.pair(delta, ti.cast(r_i, real), ti.cast(r_j, real), p) * n
        touching = 1
    # A slot that was and stays apart already holds zeros: no stores (most listed pairs in
    # a settled pile are never touching).
    if touching or table.touching[i, k]:
        if ti.static(model.pair_law.friction):
            table.xi[i, k] = xi
        if ti.static(model.has_rolling):
            table.roll[i, k] = m_roll
        if ti.static(model.has_twisting):
            table.twist[i, k] = m_twist
        table.f_pair[i, k] = f
        table.touching[i, k] = touching
    return j, f, n, f_t, delta, tau_roll


@ti.func
def gather_forces(i, state, props, table, walls, p, model: ti.template()):
    """All forces on disk i from its own slots of a full table (parallel-safe: writes only
    i's entries)."""
    real = state.force.dtype
    if state.active[i]:
        force, torque, worst = body_and_wall_forces(i, state, props, table, walls, p, model)
        x_i, r_p = state.pos[i], props.radius[i]
        v_i, w_i = ti.cast(state.vel[i], real), ti.cast(state.omega[i], real)
        r_i = ti.cast(r_p, real)
        for k in range(table.count[i]):
            _j, f, n, f_t, _delta, tau_roll = pair_force(i, k, x_i, v_i, w_i, r_p, state,
                                                         props, table, p, model)
            force += f
            if ti.static(model.rotation):
                torque += r_i * lever_cross(n, f_t)
            if ti.static(model.has_rolling or model.has_twisting):
                torque += tau_roll
        own_totals(i, state, table, force, torque, worst)
    else:
        park_forces(i, state, table)


@ti.func
def half_body_forces(i, state, props, table, walls, p, model: ti.template()):
    """First pass of the half loop: body and wall forces of disk i, overwriting its totals."""
    if state.active[i]:
        force, torque, worst = body_and_wall_forces(i, state, props, table, walls, p, model)
        own_totals(i, state, table, force, torque, worst)
    else:
        park_forces(i, state, table)


@ti.func
def half_pair_forces(i, state, props, table, p, model: ti.template(), acc: ti.template(), t,
                     own_end):
    """Second pass of the half loop: the pairs (i, j > i) of a half table, added to i; j's
    share goes to ``acc.share`` (thread t, which owns the disks below ``own_end``)."""
    real = state.force.dtype
    if state.active[i]:
        x_i, r_p = state.pos[i], props.radius[i]
        v_i, w_i = ti.cast(state.vel[i], real), ti.cast(state.omega[i], real)
        r_i = ti.cast(r_p, real)
        # i's totals accumulate in registers; j's go straight to memory (j != i, j > i).
        force = ti.Vector.zero(real, state.dim)
        torque = spin_zero(real, state.dim)
        for k in range(table.count[i]):  # a half table: every slot has j > i
            j, f, n, f_t, delta, tau_roll = pair_force(i, k, x_i, v_i, w_i, r_p, state,
                                                       props, table, p, model)
            if delta > 0:
                force += f
                tau_j = spin_zero(real, state.dim)
                if ti.static(model.rotation):
                    tau = lever_cross(n, f_t)
                    torque += r_i * tau
                    tau_j = ti.cast(props.radius[j], real) * tau
                if ti.static(model.has_rolling or model.has_twisting):
                    torque += tau_roll
                    tau_j -= tau_roll
                acc.share(state, t, own_end, j, f, tau_j, model.rotation)
        state.force[i] = state.force[i] + force
        state.torque[i] = state.torque[i] + torque


@ti.func
def own_totals(i, state, table, force, torque, worst):
    """Overwrite disk i's force and torque totals and its largest wall overlap (delta / R)."""
    state.force[i] = force
    state.torque[i] = torque
    table.max_overlap[i] = worst


@ti.func
def park_forces(i, state, table):
    """A parked disk: no force, no overlap, no wall contact."""
    state.force[i] = ti.Vector.zero(state.force.dtype, state.dim)
    state.torque[i] = spin_zero(state.force.dtype, state.dim)
    table.max_overlap[i] = 0.0
    for w in ti.static(range(table.n_walls)):
        table.wall_on[i, w] = 0
