"""Verlet neighbour table with contact history, and the force loops (pairs and walls, one law).

The table lists, for each disk i, every disk j whose surface is within ``skin`` of i's
(slots [parity, i, k]). It is rebuilt from the cell grid only when some disk has moved more
than skin / 2 since the last build (as LAMMPS does), so between builds no contact can be
missed. The tangential spring of pair (i, j) lives in the slot of j in i's list; a rebuild
carries it over to the new slot, and a pair that is in the list but not touching holds zero,
so a contact that opens and closes again starts afresh.

Two force loops over the same table:

- ``half``: each pair once, from the slot of i = min(i, j), the force added to i and
  subtracted from j. Half the arithmetic; needs a serial loop (or atomics) to be
  race-free, so it drives the serial mode. Newton's third law holds exactly.
- ``gather``: each disk sums the forces on itself from all its slots and writes only its own
  entries (both slots of a pair carry the spring, exactly opposite up to the last bit of
  fused multiply-adds). No atomics and a result independent of thread order: parallel mode.
"""

import math

import taichi as ti

from .contact_law import LawSwitches, contact_force, cross2, relative_velocity
from .flags import CONTACT_SLOTS


@ti.data_oriented
class ModelSwitches:
    """The physics a scene compiles in (config ``[model]``): ``pair_law`` and ``wall_law``
    (:class:`LawSwitches`), ``rotation`` (spins and torques), ``global_damping``."""

    def __init__(self, rotation=True, friction=True, tangential_damping=True,
                 global_damping=True, wall_friction=True, clamp=True):
        self.rotation = bool(rotation)
        self.global_damping = bool(global_damping)
        self.pair_law = LawSwitches(clamp, friction, tangential_damping)
        self.wall_law = LawSwitches(clamp, friction and wall_friction, tangential_damping)


def neighbour_bound(r_min: float, r_max: float, skin: float, overlap_ratio: float) -> int:
    """The most disks of radius >= r_min whose surfaces can lie within ``skin`` of a disk of
    radius r_max when no two overlap by more than ``overlap_ratio`` of a radius: neighbours sit
    at most D = r_max + r_min + skin from its centre and at least 2 r_min (1 - overlap_ratio)
    from each other, so each needs an angle 2 asin(r_min (1 - overlap_ratio) / D) of the turn.
    (Disks that move apart only get more room; a blown-up pile overflows, with an error.)"""
    d = r_max + r_min + skin
    half_angle = math.asin(min(1.0, r_min * (1.0 - overlap_ratio) / d))
    return max(1, math.floor(math.pi / half_angle + 1e-9))


class _NoTeam:
    split = False  # a Team has split = True (contacts never imports team.py)


NO_TEAM = _NoTeam()  # the half loop's ``team`` argument outside team mode

N_WALLS = 3  # 0: left (x = 0), 1: right (x = W), 2: bottom (y = 0)


@ti.data_oriented
class ContactTable:
    """Neighbour slots (2, n, slots): ``partner``, ``xi`` (spring, m), ``f_pair`` (force on i
    from the partner, N; zero when not touching), ``touching``, ``sqrt_m_eff`` (kg^0.5, for
    the dashpots); ``count`` (2, n); ``parity``
    selects the current buffer. ``ref_pos`` (n): positions at the last build; ``n_builds``.
    Walls (n, 3): ``wall_xi``, ``wall_f``, ``wall_on``. ``max_overlap`` (n): the largest
    delta / R of each disk's wall contacts at the last step (pair overlaps are measured by
    the guard from positions, at check time only: tracking them per contact cost ~5 %)."""

    def __init__(self, n: int, slots: int, real, pos_real):
        self.n = n
        self.slots = slots
        # One array per attribute: measured faster than one record per slot at 36,000 disks
        # (streams from L3), slower at 3,600 with 16 slots; the table's size matters more.
        self.partner = ti.field(ti.i32, shape=(2, n, slots))
        self.xi = ti.Vector.field(2, real, shape=(2, n, slots))
        self.f_pair = ti.Vector.field(2, real, shape=(2, n, slots))
        self.touching = ti.field(ti.i32, shape=(2, n, slots))
        self.sqrt_m_eff = ti.field(real, shape=(2, n, slots))
        self.count = ti.field(ti.i32, shape=(2, n))
        self.parity = ti.field(ti.i32, shape=())
        self.ref_pos = ti.Vector.field(2, pos_real, shape=n)
        self.n_builds = ti.field(ti.i32, shape=())
        self.wall_xi = ti.Vector.field(2, real, shape=(n, N_WALLS))
        self.wall_f = ti.Vector.field(2, real, shape=(n, N_WALLS))
        self.wall_on = ti.field(ti.i32, shape=(n, N_WALLS))
        self.max_overlap = ti.field(real, shape=n)

    @ti.func
    def old_spring(self, old, i, j):
        """The spring of pair (i, j) in buffer ``old``, or zero if it is not listed there."""
        xi = ti.Vector.zero(self.xi.dtype, 2)
        for k in range(ti.min(self.count[old, i], self.slots)):
            if self.partner[old, i, k] == j:
                xi = self.xi[old, i, k]
        return xi

    @ti.func
    def build_disk(self, i, state, grid, flags, skin, half: ti.template()):
        """List i's neighbours within ``skin`` into the other buffer, carrying the springs over;
        with ``half`` only those j > i (each pair once, for the serial half loop: no branch on
        the order in the force loop). Needs the grid binned with cells >= 2 R_max + skin.
        Run for every disk, then flip."""
        old = self.parity[None]
        new = 1 - old
        x_i = state.pos[i]
        reach = state.radius[i] + skin
        count = 0
        lo = 0  # the half table lists only j > i
        if ti.static(half):
            lo = i + 1
        cx, cy = grid.cell_coords(x_i)
        for dx, dy in ti.static(ti.ndrange((-1, 2), (-1, 2))):
            nx, ny = cx + dx, cy + dy
            if 0 <= nx < grid.nx and 0 <= ny < grid.ny:
                c = ny * grid.nx + nx
                for k in range(grid.cell_start[c], grid.cell_start[c + 1]):
                    j = grid.sorted_ids[k]
                    d = state.pos[j] - x_i
                    r = reach + state.radius[j]
                    if j >= lo and j != i and d.dot(d) < r * r:
                        if count < self.slots:
                            m_i, m_j = state.mass[i], state.mass[j]
                            self.partner[new, i, count] = j
                            self.xi[new, i, count] = self.old_spring(old, i, j)
                            # 1 = "stores due": the next force pass writes this slot
                            # (zeros, if the carried spring's pair is apart by then).
                            self.touching[new, i, count] = 1
                            self.sqrt_m_eff[new, i, count] = ti.sqrt(m_i * m_j / (m_i + m_j))
                        else:
                            flags.set(CONTACT_SLOTS, i)
                        count += 1
        self.count[new, i] = ti.min(count, self.slots)
        self.ref_pos[i] = x_i


@ti.func
def wall_geometry(w: ti.template(), x, r, width, dtype: ti.template()):
    """Unit normal from the disk towards wall w, and the overlap."""
    n = ti.Vector([0.0, -1.0], dt=dtype)
    delta = r - x[1]
    if ti.static(w == 0):
        n = ti.Vector([-1.0, 0.0], dt=dtype)
        delta = r - x[0]
    elif ti.static(w == 1):
        n = ti.Vector([1.0, 0.0], dt=dtype)
        delta = r - (width - x[0])
    return n, delta


@ti.func
def body_and_wall_forces(i, state, table, p, model: ti.template()):
    """Gravity, global damping, the external force, and the three walls' contacts on disk i.

    Returns (force, torque, largest delta/R); updates the wall history of i."""
    real = state.vel.dtype
    x_i, v_i, w_i = state.pos[i], state.vel[i], state.omega[i]
    r_i = ti.cast(state.radius[i], real)
    m_i = state.mass[i]
    force = m_i * ti.Vector([p.gx, p.gy]) + state.ext_force[i]
    torque = ti.cast(0.0, real)
    if ti.static(model.global_damping):
        force -= p.gamma_t * m_i * v_i
        if ti.static(model.rotation):
            torque -= p.gamma_r * state.inertia[i] * w_i
    worst = ti.cast(0.0, real)
    for w in ti.static(range(N_WALLS)):
        n_p, delta_p = wall_geometry(w, x_i, state.radius[i], p.width, state.pos.dtype)
        if ti.static(w == 2):  # no floor over the orifice
            if p.hole_x0 < x_i[0] < p.hole_x1:
                delta_p = -1.0
        if delta_p > 0:
            n = ti.cast(n_p, real)
            delta = ti.cast(delta_p, real)
            v_rel = relative_velocity(v_i, ti.Vector.zero(real, 2), w_i, 0.0, r_i, 0.0, n)
            xi_old = ti.Vector.zero(real, 2)
            if ti.static(model.wall_law.friction):
                if table.wall_on[i, w]:
                    xi_old = table.wall_xi[i, w]
            # A wall is body j of infinite mass: m_eff = m_i (sqrt_m[i] holds sqrt(m_i)).
            s_m = state.sqrt_mass[i]
            f, f_t, xi = contact_force(n, delta, v_rel, p.k_wall, p.c_wall * s_m, p.k_t,
                                       p.c_t * s_m, p.mu_wall, xi_old, p.dt, model.wall_law)
            force += f
            if ti.static(model.rotation):
                torque += r_i * cross2(n, f_t)
            worst = ti.max(worst, delta / r_i)
            if ti.static(model.wall_law.friction):
                table.wall_xi[i, w] = xi
            table.wall_f[i, w] = f
            table.wall_on[i, w] = 1
        elif table.wall_on[i, w]:  # the contact just opened (no writes for disks far away)
            table.wall_xi[i, w] = ti.Vector.zero(real, 2)
            table.wall_f[i, w] = ti.Vector.zero(real, 2)
            table.wall_on[i, w] = 0
    return force, torque, worst


@ti.func
def pair_force(i, k, cur, x_i, v_i, w_i, r_i, state, table, p, model: ti.template()):
    """The contact of slot k of disk i (buffer ``cur``; i's position, velocity, spin and
    radius passed in): (force on i, n, F_t on i, delta), updating the slot's spring, force and
    touching flag. All zero, and the spring reset, if the pair is not touching."""
    real = state.vel.dtype
    j = table.partner[cur, i, k]
    d = state.pos[j] - x_i
    r_j = state.radius[j]
    r_sum = r_i + r_j
    dist2 = d.dot(d)
    f = ti.Vector.zero(real, 2)
    f_t = ti.Vector.zero(real, 2)
    n = ti.Vector.zero(real, 2)
    delta = ti.cast(0.0, real)
    xi = ti.Vector.zero(real, 2)
    touching = 0
    if dist2 < r_sum * r_sum:
        dist = ti.sqrt(dist2)
        n = ti.cast(d * (1.0 / dist), real)
        delta = ti.cast(r_sum - dist, real)
        v_rel = state.vel[j] - v_i
        if ti.static(model.rotation):
            v_rel = relative_velocity(v_i, state.vel[j], w_i, state.omega[j],
                                      ti.cast(r_i, real), ti.cast(r_j, real), n)
        s_m = table.sqrt_m_eff[cur, i, k]  # sqrt(m_i m_j / (m_i + m_j)), set at the build
        xi_old = ti.Vector.zero(real, 2)
        if ti.static(model.pair_law.friction):
            xi_old = table.xi[cur, i, k]
        f, f_t, xi = contact_force(n, delta, v_rel, p.k_n, p.c_n * s_m, p.k_t, p.c_t * s_m,
                                   p.mu, xi_old, p.dt, model.pair_law)
        touching = 1
    # A slot that was and stays apart already holds zeros: no stores (most listed pairs in
    # a settled pile are never touching).
    if touching or table.touching[cur, i, k]:
        if ti.static(model.pair_law.friction):
            table.xi[cur, i, k] = xi
        table.f_pair[cur, i, k] = f
        table.touching[cur, i, k] = touching
    return j, f, n, f_t, delta


@ti.func
def gather_forces(i, state, table, p, model: ti.template()):
    """All forces on disk i from its own slots (parallel-safe: writes only i's entries)."""
    real = state.vel.dtype
    if state.active[i]:
        force, torque, worst = body_and_wall_forces(i, state, table, p, model)
        cur = table.parity[None]
        x_i, v_i, w_i, r_p = state.pos[i], state.vel[i], state.omega[i], state.radius[i]
        r_i = ti.cast(r_p, real)
        for k in range(table.count[cur, i]):
            _j, f, n, f_t, _delta = pair_force(i, k, cur, x_i, v_i, w_i, r_p, state, table,
                                               p, model)
            force += f
            if ti.static(model.rotation):
                torque += r_i * cross2(n, f_t)
        state.force[i] = force
        state.torque[i] = torque
        table.max_overlap[i] = worst
    else:
        _park(i, state, table)


@ti.func
def half_body_forces(i, state, table, p, model: ti.template()):
    """First pass of the half loop: body and wall forces of disk i, overwriting its totals."""
    if state.active[i]:
        force, torque, worst = body_and_wall_forces(i, state, table, p, model)
        state.force[i] = force
        state.torque[i] = torque
        table.max_overlap[i] = worst
    else:
        _park(i, state, table)


@ti.func
def half_pair_forces(i, state, table, p, model: ti.template(), team: ti.template(), t,
                     own_end):
    """Second pass of the half loop: the pairs (i, j > i) of a half table, added to i and
    subtracted from j. ``team`` :data:`NO_TEAM`: serial use only (plain += on j's totals). A
    :class:`~taichi_dem.team.Team`: thread t owns the disks below ``own_end`` (and i); j's
    share goes to j if t owns it, else to ``team.cross_*[t, j]`` for j's owner to fold."""
    real = state.vel.dtype
    if state.active[i]:
        cur = table.parity[None]
        x_i, v_i, w_i, r_p = state.pos[i], state.vel[i], state.omega[i], state.radius[i]
        r_i = ti.cast(r_p, real)
        # i's totals accumulate in registers; j's go straight to memory (j != i, j > i).
        force = ti.Vector.zero(real, 2)
        torque = ti.cast(0.0, real)
        for k in range(table.count[cur, i]):  # a half table: every slot has j > i
            j, f, n, f_t, delta = pair_force(i, k, cur, x_i, v_i, w_i, r_p, state, table, p,
                                             model)
            if delta > 0:
                force += f
                tau_j = ti.cast(0.0, real)
                if ti.static(model.rotation):
                    tau = cross2(n, f_t)
                    torque += r_i * tau
                    tau_j = ti.cast(state.radius[j], real) * tau
                if ti.static(not team.split):
                    state.force[j] = state.force[j] - f
                    if ti.static(model.rotation):
                        state.torque[j] = state.torque[j] + tau_j
                else:
                    if j < own_end:
                        state.force[j] = state.force[j] - f
                        if ti.static(model.rotation):
                            state.torque[j] = state.torque[j] + tau_j
                    else:
                        team.cross_force[t, j] = team.cross_force[t, j] - f
                        if ti.static(model.rotation):
                            team.cross_torque[t, j] = team.cross_torque[t, j] + tau_j
        state.force[i] = state.force[i] + force
        state.torque[i] = state.torque[i] + torque


@ti.func
def _park(i, state, table):
    state.force[i] = ti.Vector.zero(state.force.dtype, 2)
    state.torque[i] = 0.0
    table.max_overlap[i] = 0.0
    for w in ti.static(range(N_WALLS)):
        table.wall_on[i, w] = 0
