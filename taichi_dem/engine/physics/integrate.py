"""Time integrators for translation and rotation, split around the force evaluation.

A step is ``before_forces`` for every disk, the force evaluation, then ``after_forces``; the
integrator is a static string, so only the chosen one is compiled in:

- ``verlet`` (velocity Verlet, kick-drift-kick, as LAMMPS's fix nve): half kick with the old
  forces, drift, forces at the new positions (and half-step velocities), half kick.
  Second order; stable for dt w < 2.
- ``euler`` (symplectic Euler, drift first): drift with the current velocity, forces at the
  new positions, full kick. Its positions are those of velocity Verlet (it is kick-drift
  leapfrog with the velocity a half step late), but the velocity it reports and feeds to the
  dashpots lags by half a step: first order in the velocities, hence in restitution.
- ``pverlet`` (position Verlet, drift-kick-drift): half drift, forces at the midpoint with the
  full-step velocity, full kick, half drift. Second order; stable for dt w < 2; dashpots see
  the velocity at the start of the step.
- ``gear5`` (Gear predictor-corrector with five values, Allen & Tildesley, "Computer
  Simulation of Liquids", appendix E): Taylor predictor of position, velocity, acceleration
  and its two next derivatives; one force evaluation at the predicted state (predicted
  velocities in the dashpots); corrector with the coefficients ``GEAR5`` for second-order
  equations with velocity-dependent forces. Not symplectic. Measured (tests,
  docs/SPEED_ACCURACY.md): fourth order on an undamped spring but second order with a
  dashpot; its undamped energy grows slowly at every dt (spectral radius above 1); with the
  paper's damping it blows up above dt w = 0.59 (normal) and, for the stuck tangential
  spring, above 0.18 dt_crit, below the paper's dt (0.34 dt_crit).

The Verlets and Euler feed the dashpots a velocity half a step old: with damping they are
first order (velocity Verlet's damped limit is dt w < 2 (sqrt(1 + zeta^2) - zeta)). For a
collision that starts from free flight, verlet, euler and pverlet are the same map (the
positions of euler are those of verlet, pverlet is verlet shifted by half a step).

Rotation: the spin has no angle to go with it (nothing reads the disks' orientation), so each
method applies its velocity update to omega with torque / I as the acceleration (Gear with an
unused angle). The same lines serve a disk's scalar spin and a sphere's 3-vector: a sphere's
inertia is isotropic (2/5 m R^2), so its spin needs no gyroscopic term. The tangential spring
xi is integrated by the contact law itself, xi += v_t dt with the velocity the forces see:
second order with ``verlet``, ``pverlet`` and ``euler`` (it is their drift), first order with
``gear5`` (not its fourth-order predictor).

Gear's derivatives live in a :class:`~taichi_dem.engine.state.GearState` (``acc, jerk, snap``,
``ang_acc, ang_jerk, ang_snap``), allocated only when gear5 runs, unscaled (m/s^2, m/s^3,
m/s^4), so a change of dt between calls needs no rescaling. ``gear.ready`` is 0 after ``load``:
the first predictor then takes the acceleration from the primed forces (jerk and snap start at
zero) instead of starting from rest.

Every function takes the disk's ``state`` (what moves), ``props`` (mass and inertia) and
``gear`` (Gear's derivatives, or :class:`~taichi_dem.engine.state.NoGear`).
"""

import taichi as ti

from .geometry import spin_zero

# Updates are written x[i] = x[i] + ..., never x[i] += ...: in a parallel loop Taichi makes a
# += on a field atomic, and the team mode's loops (team.py) sit inside one (an atomic f64 add
# is a compare-and-swap loop: the team step ran 3 times slower).

# Allen & Tildesley table E.2, five values, second-order equation, with c0 = 19/90 (instead
# of 19/120), their value for forces that depend on the velocity (the dashpots). Measured
# here: with a dashpot both give the same second-order error; undamped, 19/120 is fifth and
# 19/90 fourth order, and 19/120 stays stable to a slightly larger dt w (0.61 against 0.55).
GEAR5 = (19.0 / 90.0, 3.0 / 4.0, 1.0, 1.0 / 2.0, 1.0 / 12.0)

# The second-order-in-time integrators that need no state beyond position and velocity.
_VELOCITY_ONLY = ("verlet", "euler", "pverlet")


@ti.func
def _drift(i, state, h):
    real = state.pos.dtype  # the step in position precision
    state.pos[i] = state.pos[i] + ti.cast(h, real) * ti.cast(state.vel[i], real)


@ti.func
def _kick(i, state, props, h, rotation: ti.template()):
    state.vel[i] = state.vel[i] + h * state.force[i] * props.inv_mass[i]
    if ti.static(rotation):
        state.omega[i] = state.omega[i] + h * state.torque[i] * props.inv_inertia[i]


@ti.func
def _gear_predict(i, state, props, gear, dt, rotation: ti.template()):
    """Taylor predictor: x, v, a, a', a'' at t + dt from their values at t."""
    if gear.ready[i] == 0:  # first step after load: a = F/m of the primed forces
        gear.acc[i] = state.force[i] * props.inv_mass[i]
        gear.jerk[i] = ti.Vector.zero(gear.jerk.dtype, state.dim)
        gear.snap[i] = ti.Vector.zero(gear.snap.dtype, state.dim)
        if ti.static(rotation):
            gear.ang_acc[i] = state.torque[i] * props.inv_inertia[i]
            gear.ang_jerk[i] = spin_zero(gear.jerk.dtype, state.dim)
            gear.ang_snap[i] = spin_zero(gear.snap.dtype, state.dim)
        gear.ready[i] = 1
    a, b, c = gear.acc[i], gear.jerk[i], gear.snap[i]
    step = dt * (state.vel[i] + dt * (a / 2.0 + dt * (b / 6.0 + dt * c / 24.0)))
    state.pos[i] = state.pos[i] + ti.cast(step, state.pos.dtype)
    state.vel[i] = state.vel[i] + dt * (a + dt * (b / 2.0 + dt * c / 6.0))
    gear.acc[i] = a + dt * (b + dt * c / 2.0)
    gear.jerk[i] = b + dt * c
    if ti.static(rotation):
        al, bl, cl = gear.ang_acc[i], gear.ang_jerk[i], gear.ang_snap[i]
        state.omega[i] = state.omega[i] + dt * (al + dt * (bl / 2.0 + dt * cl / 6.0))
        gear.ang_acc[i] = al + dt * (bl + dt * cl / 2.0)
        gear.ang_jerk[i] = bl + dt * cl


@ti.func
def _gear_correct(i, state, props, gear, dt, rotation: ti.template()):
    """Corrector: the error of the predicted acceleration, da = F/m - a_p, corrects every
    scaled derivative r_k = dt^k x^(k) / k! by c_k dt^2 da / 2."""
    c0, c1, _, c3, c4 = ti.static(GEAR5)
    da = state.force[i] * props.inv_mass[i] - gear.acc[i]
    state.pos[i] = state.pos[i] + ti.cast(c0 * dt * dt / 2.0 * da, state.pos.dtype)
    state.vel[i] = state.vel[i] + c1 * dt / 2.0 * da
    gear.acc[i] = gear.acc[i] + da  # c2 = 1: the acceleration of the forces just computed
    gear.jerk[i] = gear.jerk[i] + (3.0 * c3 / dt) * da
    gear.snap[i] = gear.snap[i] + (12.0 * c4 / (dt * dt)) * da
    if ti.static(rotation):
        dal = state.torque[i] * props.inv_inertia[i] - gear.ang_acc[i]
        state.omega[i] = state.omega[i] + c1 * dt / 2.0 * dal
        gear.ang_acc[i] = gear.ang_acc[i] + dal
        gear.ang_jerk[i] = gear.ang_jerk[i] + (3.0 * c3 / dt) * dal
        gear.ang_snap[i] = gear.ang_snap[i] + (12.0 * c4 / (dt * dt)) * dal


@ti.func
def before_forces(i, state, props, gear, p, integrator: ti.template(), rotation: ti.template()):
    """Move disk i to where the forces are evaluated (reads force/torque of the last
    evaluation; writes pos, vel, omega and, for gear5, the derivatives)."""
    ti.static_assert(integrator in _VELOCITY_ONLY or integrator == "gear5",
                     "unknown integrator")
    if ti.static(integrator == "verlet"):
        _kick(i, state, props, 0.5 * p.dt, rotation)
        _drift(i, state, p.dt)
    elif ti.static(integrator == "euler"):
        _drift(i, state, p.dt)
    elif ti.static(integrator == "pverlet"):
        _drift(i, state, 0.5 * p.dt)
    else:
        _gear_predict(i, state, props, gear, p.dt, rotation)


@ti.func
def after_forces(i, state, props, gear, p, integrator: ti.template(), rotation: ti.template()):
    """Finish the step of disk i with the forces just evaluated."""
    if ti.static(integrator == "verlet"):
        _kick(i, state, props, 0.5 * p.dt, rotation)
    elif ti.static(integrator == "euler"):
        _kick(i, state, props, p.dt, rotation)
    elif ti.static(integrator == "pverlet"):
        _kick(i, state, props, p.dt, rotation)
        _drift(i, state, 0.5 * p.dt)
    else:
        _gear_correct(i, state, props, gear, p.dt, rotation)
