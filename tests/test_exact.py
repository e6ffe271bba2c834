"""Refactor guard: the serial mode's end states are bit-identical to the stored ones
(tests/exact.py, ``assets/exact_serial.npz``), compared with ``==``. A regression file: it
validates nothing (the physics tests do), it proves that a reorganisation of the engine
changed no arithmetic. A deliberate change of the arithmetic regenerates it
(``python -m tests.exact --write``) and says so in its commit message."""

import numpy as np
import pytest

from . import exact


@pytest.fixture(scope="module")
def stored():
    return dict(np.load(exact.EXACT))


@pytest.mark.parametrize("name", list(exact.variants()))
def test_serial_mode_is_bit_identical_to_the_stored_state(stored, name):
    state = exact.run(name)
    assert len(state["pos"]) > 0
    for key, value in state.items():
        assert np.array_equal(value, stored[f"{name}.{key}"]), key


def test_the_stored_states_exercise_what_they_guard(stored):
    """The variants reach the paths they are there for: collisions and rebuilds in the paper
    lattice, disks that left through the orifice."""
    assert len(stored["paper_20k.contact_force"]) > 100
    assert np.abs(stored["paper_20k.vel"]).max() > 0.1
    assert len(stored["orifice.pos"]) < 60 and len(stored["orifice.wall_force"]) > 0
