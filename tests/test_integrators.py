"""Integrators against the exact harmonic oscillation, and the study's ensemble against the
engine.

The oscillators (taichi_dem.study.ensemble): a disk pressed on the floor spring by a preload
(the "disk resting on a wall spring"), two disks pressed together (the "two-disk contact kept
compressed"), both started at rest A = delta_eq / 20 away from equilibrium, so that they never
separate; and the stuck tangential spring of the two disks. Undamped, the exact solution is
A cos(w t). The global error (largest |q - q_exact| over four periods) of each method at
w dt = h and h / 2 gives its order, log2 of the ratio. Expected: velocity and position Verlet
2, symplectic Euler 1 (its velocity lags by half a step: a first-order error in the start from
rest), Gear 4 (five values, Allen & Tildesley's coefficients, the 19/90 variant); Gear's
tangential spring is integrated by the contact law's own increment xi += v_t dt, first order.
With the paper's dashpot (zeta = 0.175) every method but Gear feeds it a velocity half a step
old, which makes them first order; Gear keeps second order (not four: its corrector assumes
forces of the position only).
"""

import math

import numpy as np
import pytest

from taichi_dem import config
from taichi_dem.core.errors import ConfigError
from taichi_dem.engine.simulation import Simulation
from taichi_dem.study.ensemble import (
    DELTA_EQ,
    NORMAL,
    RADIUS,
    TANGENTIAL,
    WALL,
    Ensemble,
    Systems,
    modes,
)

from .helpers import disks, scene

A = DELTA_EQ / 20.0  # m
PERIODS = 4
# (method, kind, zeta): (expected order, tolerance on the measured order, h = w dt)
ORDERS = {
    **{(m, k, 0.0): (2.0, 0.1, 0.1) for m in ("verlet", "pverlet")
       for k in (WALL, NORMAL, TANGENTIAL)},
    ("euler", WALL, 0.0): (1.0, 0.1, 0.1), ("euler", NORMAL, 0.0): (1.0, 0.1, 0.1),
    ("gear5", WALL, 0.0): (4.0, 0.2, 0.1), ("gear5", NORMAL, 0.0): (4.0, 0.2, 0.1),
    ("gear5", TANGENTIAL, 0.0): (1.0, 0.25, 0.1),
    # Damped (the paper's zeta): the dashpot sees a velocity half a step old in the Verlets
    # and Euler (first order); Gear's predicted velocity keeps second order.
    **{(m, NORMAL, 0.175): (1.0, 0.15, 0.1) for m in ("verlet", "pverlet", "euler")},
    ("gear5", NORMAL, 0.175): (2.0, 0.15, 0.1),
}
# Largest relative period and amplitude error at the finer step (w dt = h / 2), undamped.
PERIOD_TOL = {"verlet": 2e-3, "pverlet": 2e-3, "euler": 2e-3, "gear5": 1e-4}
AMPLITUDE_TOL = {"verlet": 2e-3, "pverlet": 2e-3, "euler": 2e-3, "gear5": 1e-4}


def period_and_amplitude(q, dt):
    """Period from the upward zero crossings (linear interpolation) and amplitude as the
    largest |q| of the last period, of a sampled oscillation q[n] = q(n dt)."""
    up = np.flatnonzero((q[:-1] < 0) & (q[1:] >= 0))
    t = (up + q[up] / (q[up] - q[up + 1])) * dt  # a constant offset: differences only
    period = float(np.mean(np.diff(t)))
    last = q[-int(round(period / dt)):]
    return period, float(np.max(np.abs(last)))


def oscillate(rt, method, cases):
    """One ensemble of the (kind, zeta, h) cases, each for PERIODS periods."""
    mat = config.Material()
    md = modes(mat)
    kind, zeta, h = (np.array(c) for c in zip(*cases, strict=True))
    w = np.array([md.of(k) for k in kind])
    dt = h / w
    steps = np.round(PERIODS * 2 * math.pi / h).astype(int)
    ens = Ensemble(rt, method, Systems.build(kind, dt, zeta, A, steps), mat, record=True,
                   clamp=False)
    return ens.run(), w, dt, steps


@pytest.mark.parametrize("method", config.INTEGRATORS)
def test_order_period_and_amplitude(rt, method):
    keys = [k for k in ORDERS if k[0] == method]
    cases = [(kind, zeta, h) for (_, kind, zeta) in keys
             for h in (ORDERS[(method, kind, zeta)][2],) * 2]
    cases = [(k, z, h / (1 + i % 2)) for i, (k, z, h) in enumerate(cases)]  # h, h / 2
    res, w, dt, steps = oscillate(rt, method, cases)
    for n, (_, kind, zeta) in enumerate(keys):
        expected, tol, _ = ORDERS[(method, kind, zeta)]
        coarse, fine = 2 * n, 2 * n + 1
        err = res["err_max"][[coarse, fine]] / A
        order = math.log2(err[0] / err[1])
        assert order == pytest.approx(expected, abs=tol), (method, kind, zeta, err)
        if zeta == 0.0 and not (method == "gear5" and kind == TANGENTIAL):
            period, amplitude = period_and_amplitude(res["q"][fine, :steps[fine]], dt[fine])
            assert period * w[fine] / (2 * math.pi) == pytest.approx(
                1.0, abs=PERIOD_TOL[method])
            assert amplitude / A == pytest.approx(1.0, abs=AMPLITUDE_TOL[method])


def test_integrators_are_selectable_by_name():
    for name in config.INTEGRATORS:
        assert config.Run(integrator=name).integrator == name
    assert {"verlet", "euler", "pverlet", "gear5"} <= set(config.INTEGRATORS)
    with pytest.raises(ConfigError, match="did you mean 'gear5'"):
        config.Run(integrator="gear")


@pytest.mark.parametrize("method", ["verlet", "pverlet", "gear5"])  # euler: test_contact_law
def test_ensemble_reproduces_the_engine(rt, method):
    """A disk on the floor spring under gravity, damped, in the full Simulation, against
    the same system in the ensemble: the same trajectory to round-off."""
    zeta, h, n_steps = 0.175, 0.1, 150
    base = scene(material={"zeta_n": zeta, "zeta_t": zeta})
    mat = base.material
    md = modes(mat)
    dt = h / md.wall
    g = mat.k_wall * DELTA_EQ / md.mass  # gravity that makes delta_eq the static overlap
    cfg = base.replace(run={"dt": dt, "integrator": method, "gravity": g},
                       numerics={"mode": "serial"})
    y0 = RADIUS - DELTA_EQ - A
    sim = Simulation(cfg, rt, disks([[0.5, y0]], radius=RADIUS))
    sim.advance(n_steps)
    ens = Ensemble(rt, method, Systems.build([WALL], [dt], zeta, A, n_steps), mat)
    ens.run()
    y_engine, v_engine = sim.state.pos[0][1], sim.state.vel[0][1]
    y_ens, v_ens = ens.state.pos[0][1], ens.state.vel[0][1]
    assert abs(y_engine - y0) > 0.5 * A  # it moved
    assert y_ens == pytest.approx(y_engine, abs=1e-9 * A)
    assert v_ens == pytest.approx(v_engine, abs=1e-9 * A * md.wall)


def test_load_zeroes_gear_derivatives(rt):
    from taichi_dem.engine import state

    st, props, gear = state.allocate(3, rt, gear=True)
    gear.acc.fill(1.0)
    gear.ready.fill(1)
    z = np.zeros(3)
    state.load(st, props, gear, np.zeros((3, 2)), np.zeros((3, 2)), z, z + 0.01, z + 1.0,
               z + 1.0)
    for f in (gear.acc, gear.jerk, gear.snap, gear.ang_acc, gear.ang_jerk, gear.ang_snap,
              gear.ready):
        assert not np.any(f.to_numpy())


def test_gear_fields_exist_only_when_gear5_runs(rt):
    from taichi_dem.engine.simulation import Simulation
    from taichi_dem.engine.state import GearState, NoGear

    cfg = scene(numerics={"mode": "serial"})
    two = disks([[0.3, 0.5], [0.6, 0.5]])
    assert isinstance(Simulation(cfg, rt, two).gear, NoGear)
    sim = Simulation(cfg.replace(run={"integrator": "gear5", "dt": 1e-6}), rt, two)
    assert isinstance(sim.gear, GearState)
    assert any(k.startswith("gear.") for k in sim.fields())
