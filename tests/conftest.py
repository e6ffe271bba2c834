"""Taichi on the CPU backend, initialised and reset around every test (fields made before a
ti.reset fail after it, so each test builds its own state)."""

import matplotlib
import pytest
import taichi as ti

matplotlib.use("Agg")


@pytest.fixture
def rt():
    from taichi_dem import runtime

    r = runtime.init("cpu", "f64", threads=2)
    yield r
    ti.reset()


@pytest.fixture
def make_rt():
    """Initialise with a chosen precision: ``make_rt("mixed")``."""
    from taichi_dem import runtime

    def make(precision="f64", **kwargs):
        return runtime.init("cpu", precision, threads=2, **kwargs)

    yield make
    ti.reset()
