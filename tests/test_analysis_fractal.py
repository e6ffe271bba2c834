"""Box counting and correlation dimension against sets of known dimension; null models."""

import numpy as np
import pytest

from taichi_dem.analysis.fractal import (
    box_counting,
    correlation_dimension,
    null_networks,
    random_segments,
    shuffled_strong_network,
)
from tests.test_analysis_network import sierpinski_segments

LOG3_LOG2 = np.log(3) / np.log(2)


def chain(n=64):
    """A straight chain of n touching grains of diameter 1/n: centre-to-centre segments."""
    x = np.arange(n + 1) / n
    return np.column_stack([x[:-1], 0 * x[:-1]]), np.column_stack([x[1:], 0 * x[1:]])


def plane(n_lines=256):
    """The unit square filled with horizontal lines 1/n_lines apart."""
    y = (np.arange(n_lines) + 0.5) / n_lines
    return np.column_stack([0 * y, y]), np.column_stack([1 + 0 * y, y])


@pytest.mark.parametrize("name, segments, smallest, expected", [
    ("chain", chain(), 1 / 64, 1.0),            # from one grain diameter up
    ("plane", plane(), 1 / 128, 2.0),
    ("sierpinski", sierpinski_segments(7), 1 / 128, LOG3_LOG2),  # smallest triangle 1/128
])
def test_both_estimators_on_sets_of_known_dimension(name, segments, smallest, expected):
    bc = box_counting(*segments, min_box=smallest)
    assert bc.dimension == pytest.approx(expected, abs=0.05), name
    assert bc.inner == pytest.approx(expected, abs=0.05) and bc.outer == pytest.approx(
        expected, abs=0.05), name
    # flat: self-similar; the largest boxes (a few per side) quantise the local slope
    assert np.all(np.abs(bc.local_slopes[:8] - expected) < 0.25), name
    assert np.median(bc.local_slopes) == pytest.approx(expected, abs=0.05), name
    cd = correlation_dimension(*segments, r_min=smallest, n_centres=300)
    assert cd.dimension == pytest.approx(expected, abs=0.05), name
    assert bc.local_sizes.shape == bc.local_slopes.shape == (11,)


def test_a_crossover_is_seen_in_the_halves():
    """Random unit segments at low density: D rises from ~1 (single segments) to ~2 (filled
    plane at large boxes), so the inner-half slope is well below the outer half's."""
    p0, p1 = random_segments(np.full(1000, 0.0165), [0, 0], [1.188, 0.9],
                             np.random.default_rng(0))
    bc = box_counting(p0, p1, min_box=0.0165)
    assert bc.r2 > 0.99  # a straight-looking fit ...
    assert bc.outer - bc.inner > 0.3  # ... over a range that is not self-similar


def test_random_segments_keep_lengths_and_stay_in_the_box():
    lengths = np.random.default_rng(1).uniform(0.01, 0.05, 500)
    p0, p1 = random_segments(lengths, [0.0, 0.0], [1.0, 0.5], np.random.default_rng(2))
    np.testing.assert_allclose(np.linalg.norm(p1 - p0, axis=1), lengths, rtol=1e-12)
    for p in (p0, p1):
        assert p.min() >= -1e-12 and p[:, 0].max() <= 1 + 1e-12 and p[:, 1].max() <= 0.5 + 1e-12


def test_nulls_are_reproducible_by_seed():
    rng = np.random.default_rng(3)
    p0 = rng.random((300, 2))
    p1 = p0 + 0.02 * rng.standard_normal((300, 2))
    f = rng.exponential(size=300)
    first = list(null_networks(p0, p1, f, n_seeds=2, seed=10))
    again = list(null_networks(p0, p1, f, n_seeds=2, seed=10))
    assert [(k, s) for k, s, _, _ in first] == [("shuffled", 10), ("shuffled", 11),
                                                ("random", 10), ("random", 11)]
    for (_, _, a0, a1), (_, _, b0, b1) in zip(first, again, strict=True):
        np.testing.assert_array_equal(a0, b0)
        np.testing.assert_array_equal(a1, b1)
    assert not np.array_equal(first[0][2], first[1][2])  # other seed, other subset
    # a shuffle keeps the strong set's size and draws it from the real contacts
    q0, _, qf = shuffled_strong_network(p0, p1, f, np.random.default_rng(0))
    assert len(qf) == int(np.sum(f > f.mean()))
    assert set(map(tuple, q0)) <= set(map(tuple, p0))


def test_bad_ranges_are_refused():
    p0, p1 = chain()
    with pytest.raises(ValueError, match="fit range"):
        box_counting(p0, p1, min_box=0.5, max_box=0.1)
    with pytest.raises(ValueError, match="inside its bounding box"):
        correlation_dimension(p0, p1, r_min=0.01, r_max=0.6)
