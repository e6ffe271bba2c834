"""The slab stress of a 3D pile (taichi_dem.analysis.slab_stress) against a stack whose forces
are known by hand: Newton's balance of each sphere gives sigma_zz on every plane."""

import numpy as np
import pytest

from taichi_dem.analysis.slab_stress import slab_stress

R, MG = 0.01, 0.2  # m, N: each sphere's radius and weight


def stack() -> dict:
    """Three spheres stacked on the floor in a 0.1 x 0.05 x 0.2 m box (z up), each of weight
    MG, at rest: the floor carries 3 MG, the lowest contact 2 MG, the upper one MG. A fourth
    sphere rests against the right wall, which carries half its weight by friction (and
    pushes it left, against a horizontal push of the stack's neighbour we leave out: only
    vertical balance enters sigma_zz)."""
    z = R + 2.0 * R * np.arange(3)
    pos = np.array([[0.03, 0.02, z[0]], [0.03, 0.02, z[1]], [0.03, 0.02, z[2]],
                    [0.1 - R, 0.02, R]])
    return {
        "pos": pos, "radius": np.full(4, R), "mass": np.full(4, MG / 9.81),
        "gravity": np.array([0.0, 0.0, -9.81]), "box": np.array([0.1, 0.05, 0.2]),
        "contact_i": np.array([0, 1]), "contact_j": np.array([1, 2]),
        # on i from j: the sphere above pushes i down with the weight it carries
        "contact_force": np.array([[0.0, 0.0, -2.0 * MG], [0.0, 0.0, -MG]]),
        "wall_contact_i": np.array([0, 3, 3]), "wall_id": np.array([2, 2, 1]),  # floor, right
        "wall_force": np.array([[0.0, 0.0, 3.0 * MG], [0.0, 0.0, 0.5 * MG],
                                [-0.3, 0.0, 0.5 * MG]]),
    }


def test_sigma_zz_is_the_push_on_what_lies_above_each_plane():
    """Thin slabs between the centres: A sigma_zz is the weight above less the wall's
    support, by hand (3.5 MG under the lowest centre, 2 MG and MG above it), and equals the
    profile's own static balance to round-off."""
    s = stack()
    area = 0.1 * 0.05
    edges = np.array([0.2, 0.8, 1.2, 1.8, 2.2, 2.8, 3.2, 3.8, 4.2, 4.8]) * R
    p = slab_stress(s, edges)
    by_hand = np.array([3.5, np.nan, 2.0, np.nan, 2.0, np.nan, 1.0, np.nan, 1.0]) * MG
    between = ~np.isnan(by_hand)  # slabs that hold no centre: one value on every plane
    np.testing.assert_allclose(p.sigma[between, 2, 2] * area, by_hand[between], rtol=1e-12)
    np.testing.assert_allclose(p.sigma[:, 2, 2], p.static, rtol=1e-12, atol=1e-12)
    # shear only where a branch has a horizontal part: the wall's level branch (x: +R, in
    # the slab [0.8 R, 1.2 R]) with the wall's friction MG / 2 on it
    shear = np.zeros(len(edges) - 1)
    shear[1] = -R * 0.5 * MG / (area * 0.4 * R)
    np.testing.assert_allclose(p.sigma[:, 0, 2], shear, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(p.sigma[:, 1, 2], 0.0, atol=1e-12)


def test_one_slab_over_everything_is_the_love_weber_sum():
    s = stack()
    p = slab_stress(s, [0.0, 0.2])
    branch = np.array([[0, 0, 2 * R], [0, 0, 2 * R], [0, 0, -R], [0, 0, -R], [R, 0, 0]])
    force = np.concatenate([s["contact_force"], s["wall_force"]])
    total = -np.einsum("ca,cb->ab", branch, force)
    np.testing.assert_allclose(p.sigma[0] * 0.1 * 0.05 * 0.2, total, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("edges", [[0.1], [0.2, 0.1], [[0.0, 0.1]]])
def test_slab_edges_must_increase(edges):
    with pytest.raises(ValueError, match="increase"):
        slab_stress(stack(), edges)


def test_a_2d_state_is_refused():
    with pytest.raises(ValueError, match="3D state"):
        slab_stress({"box": np.array([1.0, 1.0]), "pos": np.zeros((1, 2))}, [0.0, 1.0])
