"""Refactor guard: the serial mode's end states are bit-identical to the stored ones
(tests/exact.py), compared with ``==``. A regression file: it validates nothing (the physics
tests do), it proves that a reorganisation of the engine changed no arithmetic. Every variant
is checked as the suite compiles (``assets/exact_serial_suite.npz``), and the
``exact.PRODUCTION_CHECKED`` one also as production runs compile (``assets/exact_serial.npz``:
that compile costs 13 - 30 s a variant from an empty kernel cache; ``python -m tests.exact``
checks all nine under both). A deliberate change of the arithmetic regenerates both
(``python -m tests.exact --write``) and says so in its commit message."""

import numpy as np
import pytest

from . import exact


@pytest.fixture(scope="module")
def stored():
    return {"suite": dict(np.load(exact.EXACT_SUITE)), "production": dict(np.load(exact.EXACT))}


def _assert_identical(state, stored, name):
    assert len(state["pos"]) > 0
    for key, value in state.items():
        assert np.array_equal(value, stored[f"{name}.{key}"]), key


@pytest.mark.parametrize("name", list(exact.variants()))
def test_serial_mode_is_bit_identical_to_the_stored_state(stored, name):
    _assert_identical(exact.run(name, production=False), stored["suite"], name)


@pytest.mark.parametrize("name", exact.PRODUCTION_CHECKED)
def test_the_production_compile_is_bit_identical_to_its_stored_state(stored, name):
    _assert_identical(exact.run(name, production=True), stored["production"], name)


def test_the_stored_states_exercise_what_they_guard(stored):
    """The variants reach the paths they are there for: collisions and rebuilds in the paper
    lattice, disks that left through the orifice; the two compiles' states differ (so the
    production check is not the suite's check again)."""
    for states in stored.values():
        assert len(states["paper_20k.contact_force"]) > 100
        assert np.abs(states["paper_20k.vel"]).max() > 0.1
        assert len(states["orifice.pos"]) < 60 and len(states["orifice.wall_force"]) > 0
    assert set(stored["suite"]) == set(stored["production"])
    assert not np.array_equal(stored["suite"]["paper_20k.pos"],
                              stored["production"]["paper_20k.pos"])
