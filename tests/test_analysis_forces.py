"""Force statistics against hand-computed values and seeded samples of known distributions."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from taichi_dem.analysis import (
    fit_exponential_tail,
    force_magnitudes,
    force_pdf,
    normalise_by_depth,
    normalise_global,
    wall_contact_points,
)
from taichi_dem.analysis.forces import wall_pulls
from taichi_dem.analysis.structure import floor_map


def tiny_state():
    """Three disks in a 1 m wide box: one pair contact, one contact with each wall."""
    return {
        "pos": np.array([[0.1, 0.1], [0.3, 0.5], [0.9, 0.2]]),
        "radius": np.array([0.1, 0.1, 0.1]),
        "contact_i": np.array([0]),
        "contact_j": np.array([1]),
        "contact_force": np.array([[3.0, 4.0]]),  # |F| = 5 exactly
        "wall_contact_i": np.array([0, 2, 0]),
        "wall_id": np.array([0, 1, 2]),
        "wall_force": np.array([[1.0, 0.0], [-2.0, 0.0], [0.0, 12.0]]),
        "box": np.array([1.0, 2.0]),
    }


def test_force_magnitudes_hand_made():
    f, y = force_magnitudes(tiny_state(), include_walls=True)
    np.testing.assert_allclose(f, [5.0, 1.0, 2.0, 12.0], rtol=0, atol=1e-15)
    # pair: midpoint of centres; side walls: centre height; floor: y = 0
    np.testing.assert_allclose(y, [0.3, 0.1, 0.2, 0.0], rtol=0, atol=1e-15)
    f_pairs, y_pairs = force_magnitudes(tiny_state(), include_walls=False)
    np.testing.assert_allclose(f_pairs, [5.0], atol=1e-15)
    np.testing.assert_allclose(y_pairs, [0.3], atol=1e-15)


def test_wall_contact_points_lie_on_the_walls():
    points = wall_contact_points(tiny_state())
    np.testing.assert_allclose(points, [[0.0, 0.1], [1.0, 0.2], [0.1, 0.0]], atol=1e-15)


def tiny_spheres():
    """Three spheres in a 1 x 0.5 x 2 m box (z up): 0 rests on the floor and carries 1 above
    it; 2 leans on the right wall and on the back wall, which pulls it (a cohesive wall)."""
    return {
        "pos": np.array([[0.1, 0.2, 0.1], [0.1, 0.2, 0.3], [0.9, 0.4, 0.6]]),
        "radius": np.array([0.1, 0.1, 0.1]),
        "contact_i": np.array([0]),
        "contact_j": np.array([1]),
        "contact_force": np.array([[0.0, 0.0, -12.0]]),  # on 0 from 1: pushes 0 down
        "wall_contact_i": np.array([0, 2, 2]),
        "wall_id": np.array([2, 1, 5]),  # floor, right, back
        "wall_force": np.array([[2.0, 3.0, 6.0], [-4.0, 0.0, 0.0], [0.0, 1.5, 0.0]]),
        "box": np.array([1.0, 0.5, 2.0]),
    }


def test_force_magnitudes_and_wall_points_of_spheres_hand_made():
    """The 3D forms: |F| of 3-vectors, heights in z, and each wall contact at the sphere
    centre's foot on its plane (the floor at z = 0, the right wall at x = 1, the back at
    y = 0.5); the back wall's force points towards the wall: a pull."""
    state = tiny_spheres()
    f, z = force_magnitudes(state, include_walls=True)
    np.testing.assert_allclose(f, [12.0, 7.0, 4.0, 1.5], rtol=0, atol=1e-15)
    np.testing.assert_allclose(z, [0.2, 0.0, 0.6, 0.6], rtol=0, atol=1e-15)
    np.testing.assert_allclose(wall_contact_points(state),
                               [[0.1, 0.2, 0.0], [1.0, 0.4, 0.6], [0.9, 0.5, 0.6]], atol=1e-15)
    np.testing.assert_array_equal(wall_pulls(state), [False, False, True])
    f, z = force_magnitudes(state, include_walls=True, pushing_only=True)
    np.testing.assert_allclose(f, [12.0, 7.0, 4.0], atol=1e-15)
    xy, fz = floor_map(state)
    np.testing.assert_allclose(xy, [[0.1, 0.2]], atol=1e-15)
    np.testing.assert_allclose(fz, [6.0], atol=1e-15)
    state["wall_id"] = np.array([2, 1, 9])
    with pytest.raises(ValueError, match="back"):  # the 3D walls named
        wall_contact_points(state)


def test_unknown_wall_id_is_an_error():
    state = tiny_state()
    state["wall_id"] = np.array([0, 1, 7])
    with pytest.raises(ValueError, match="wall_id"):
        wall_contact_points(state)


def test_state_without_contact_keys_gives_empty_arrays():
    state = {"pos": np.zeros((2, 2)), "box": np.array([1.0, 1.0])}
    f, y = force_magnitudes(state)
    assert f.shape == (0,) and y.shape == (0,)


def test_normalise_global_has_unit_mean():
    f = np.random.default_rng(0).gamma(2.0, 3.0, size=1000)
    np.testing.assert_allclose(normalise_global(f).mean(), 1.0, rtol=1e-12)
    assert normalise_global(np.zeros(0)).shape == (0,)


def test_normalise_by_depth_is_exact_on_layered_constants():
    # 4 layers of equal height, a constant force per layer: every normalised force is 1.
    y = np.repeat([0.05, 0.3, 0.55, 0.95, 1.0], 10)
    f = np.repeat([7.0, 5.0, 3.0, 1.0, 1.0], 10)
    np.testing.assert_allclose(normalise_by_depth(f, y, n_layers=4), 1.0, rtol=1e-12)


def test_force_pdf_matches_exponential_density():
    # Unit exponential: density exp(-f); 200k samples give ~1% noise per bin on [0, 3].
    f = np.random.default_rng(1).exponential(1.0, size=200_000)
    centres, density = force_pdf(f, bins=30, f_max=3.0)
    width = centres[1] - centres[0]
    # the exact bin average of exp(-f) over [c - w/2, c + w/2]
    exact = np.exp(-centres) * np.sinh(width / 2) / (width / 2)
    np.testing.assert_allclose(density, exact, rtol=0.05)
    # normalised by all samples: integrates to P(f < 3) = 1 - e^-3
    np.testing.assert_allclose(np.sum(density) * width, 1 - np.exp(-3.0), rtol=5e-3)


def test_tail_fit_recovers_beta():
    f = np.random.default_rng(2).exponential(1.0 / 1.5, size=200_000)
    fit = fit_exponential_tail(f, lo=1.0, hi=4.0, bins=24)
    assert fit.beta == pytest.approx(1.5, rel=0.03)
    assert fit.r2 > 0.99
    # amplitude of a normalised exponential density: beta (bin averaging shifts it < 1 %)
    assert fit.amplitude == pytest.approx(1.5, rel=0.05)
    assert fit.n_samples == np.count_nonzero((f >= 1.0) & (f <= 4.0))
    assert fit_exponential_tail(f, weighted=True).beta == pytest.approx(1.5, rel=0.03)


def test_tail_fit_needs_three_bins():
    with pytest.raises(ValueError, match="3 non-empty bins"):
        fit_exponential_tail(np.array([0.2, 1.5, 1.6]))


def test_depth_normalisation_removes_a_linear_trend():
    # Unit exponential forces times (1 + 9 depth): the mean grows tenfold from top to bottom,
    # as in a settled pile. Normalising per layer gives back the unit exponential (beta = 1);
    # the global mean mixes scales and fattens the tail (beta ~0.86 here).
    rng = np.random.default_rng(3)
    y = rng.uniform(0.0, 1.0, size=200_000)
    f = rng.exponential(1.0, size=y.size) * (1.0 + 9.0 * (1.0 - y))
    beta_local = fit_exponential_tail(normalise_by_depth(f, y, n_layers=8)).beta
    beta_global = fit_exponential_tail(normalise_global(f)).beta
    assert beta_local == pytest.approx(1.0, rel=0.03)
    assert beta_global < 0.92


def test_analysis_imports_neither_matplotlib_nor_taichi():
    # A fresh interpreter (conftest has already imported both here).
    code = (
        "import sys, taichi_dem.analysis; "
        "print(sorted({'matplotlib', 'taichi'} & set(sys.modules)))"
    )
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=root,
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "PYTHONPATH": str(root)},
    )
    assert out.stdout.strip() == "[]"
