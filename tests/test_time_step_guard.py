"""The time-step guard refuses a dt above the chosen integrator's stability limit with this
damping, and warns within 20 % of it (docs/MODEL.md, section 5.3).

Before this guard the refusal was at the undamped critical step 2 / w_max alone, so velocity
Verlet was accepted up to 1.0 dt_crit although the paper's damping makes it unstable from
0.725 dt_crit, and gear5 was accepted at the paper's dt (0.34 dt_crit) where it blows up
above 0.18 dt_crit (docs/SPEED_ACCURACY.md)."""

import math
import warnings

import numpy as np
import pytest

from taichi_dem import config
from taichi_dem.core.errors import ConfigError
from taichi_dem.setup.scene import inertia_factor, initial_disks, mass_and_inertia
from taichi_dem.setup.stability import (
    StabilityWarning,
    check_time_step,
    critical_step,
    gear5_fraction,
    stable_step,
)
from taichi_dem.study.stability import theory_limit

PAPER = config.preset("paper")
MASS = mass_and_inertia(initial_disks(PAPER).radius, PAPER.material)[0]
DT_CRIT = critical_step(PAPER.material, MASS).dt_crit


def _check(integrator, fraction, **run):
    cfg = PAPER.replace(run={"integrator": integrator, "dt": fraction * DT_CRIT, **run})
    return check_time_step(cfg, MASS)


@pytest.mark.parametrize("zeta", [0.0, 0.175, 0.5])
def test_verlet_limit_is_the_spectral_radius_limit_of_the_stiffest_damped_mode(zeta):
    """Independent reference: the linear theory of the study (the spectral radius of velocity
    Verlet's one-step matrix with a dashpot, found numerically) for the stuck tangential mode,
    whose damping ratio is zeta sqrt(1 + m R^2 / I). The study's limit is where the energy
    grows 100-fold in 4000 steps, a hair past rho = 1: hence 3e-4, not round-off."""
    mat = PAPER.replace(material={"zeta_n": zeta, "zeta_t": zeta}).material
    z_mode = zeta * math.sqrt(1.0 + 1.0 / inertia_factor(mat))
    want = theory_limit("verlet", z_mode) / 2.0  # w dt limit over w dt_crit = 2
    assert stable_step(mat, MASS, "verlet").fraction == pytest.approx(want, rel=3e-4)


def test_paper_dt_passes_quietly_and_the_measured_limits_apply():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _check("verlet", 0.338)
    assert stable_step(PAPER.material, MASS, "verlet").fraction == pytest.approx(0.725, abs=1e-3)
    assert stable_step(PAPER.material, MASS, "gear5").fraction == pytest.approx(0.180)
    assert gear5_fraction(0.4) == pytest.approx(np.interp(0.4, [0.3, 0.5], [0.121, 0.077]))
    assert gear5_fraction(1.0) == pytest.approx(0.077 * 0.5)


def test_verlet_above_its_damped_limit_is_refused_although_below_dt_crit():
    with pytest.raises(ConfigError, match=r"exceeds the stability limit of verlet.*0\.725 "
                       r"dt_crit.*disk-disk tangential.*allow_unstable_dt"):
        _check("verlet", 0.75)
    with pytest.warns(StabilityWarning, match="of the stability limit"):
        _check("verlet", 0.65)
    _check("verlet", 0.75, allow_unstable_dt=True)  # forced: the run's description says so


def test_gear5_at_the_papers_dt_is_refused_and_named():
    with pytest.raises(ConfigError, match=r"gear5.*0\.180 dt_crit.*gear5 measured at zeta"):
        _check("gear5", 0.338)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _check("gear5", 0.1)


def test_the_deposition_preflight_uses_the_same_guard():
    from taichi_dem.runs.deposition import Options, preflight

    cfg = PAPER.replace(run={"integrator": "gear5"})
    with pytest.raises(ConfigError, match="stability limit of gear5"):
        preflight(cfg, Options())
