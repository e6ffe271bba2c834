"""Regression against a stored golden state (tests/golden.py: a short seeded f64 deposition on
the CPU). Every optimisation of the engine must keep it, in every mode, within the tolerance:
about 20 times the round-off growth measured between the modes (other summation orders) and
1e4 times below the effect of a 1 % change in the contact law (checked here too, so the test
can fail)."""

import numpy as np
import pytest

from . import golden

TOLERANCE = {"pos": 1e-7, "vel": 1e-4, "omega": 1e-2}  # m, m/s, rad/s


def _largest_differences(state, ref):
    return {k: float(np.max(np.abs(state[k] - ref[k]))) for k in TOLERANCE}


@pytest.fixture(scope="module")
def ref():
    return dict(np.load(golden.GOLDEN_SUITE))  # the suite's compile (tests/golden.py)


@pytest.mark.parametrize("mode", ["serial", "team", "parallel"])
def test_the_engine_reproduces_the_golden_deposition(ref, mode):
    state = golden.run(mode)
    diff = _largest_differences(state, ref)
    assert all(diff[k] <= TOLERANCE[k] for k in TOLERANCE), diff


def test_a_one_percent_stiffer_contact_fails_the_golden_comparison(ref):
    diff = _largest_differences(golden.run("serial", k_n=1.01e7), ref)
    assert all(diff[k] > 100 * TOLERANCE[k] for k in TOLERANCE), diff
