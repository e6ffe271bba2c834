"""Coordination, packing fraction, floor profile and the summary, on hand-built states."""

import math

import numpy as np
import pytest

from taichi_dem.analysis import bottom_profile, coordination, packing_fraction, summarise
from taichi_dem.analysis.structure import _area_below

G = 10.0  # m/s^2, a round number so the hand-computed forces are simple


def pyramid_state():
    """Three unit-mass disks (r = 0.1 m) in static balance: two on the floor touching the side
    walls (W = 0.4 m), one resting on both. Each pair contact carries N = m g / sqrt(3) along
    the 60-degree line of centres; the floor carries 1.5 m g under each bottom disk."""
    r, m = 0.1, 1.0
    pos = np.array([[r, r], [3 * r, r], [2 * r, r + math.sqrt(3) * r]])
    n = m * G / math.sqrt(3)
    s, c = math.sqrt(3) / 2, 0.5
    return {
        "pos": pos,
        "vel": np.zeros((3, 2)),
        "omega": np.zeros(3),
        "radius": np.full(3, r),
        "mass": np.full(3, m),
        "contact_i": np.array([0, 1]),
        "contact_j": np.array([2, 2]),
        # force on i from j: the top disk pushes each bottom disk down and outward
        "contact_force": np.array([[-n * c, -n * s], [n * c, -n * s]]),
        "wall_contact_i": np.array([0, 1, 0, 1]),
        "wall_id": np.array([0, 1, 2, 2]),
        "wall_force": np.array(
            [[n * c, 0.0], [-n * c, 0.0], [0.0, 1.5 * m * G], [0.0, 1.5 * m * G]]
        ),
        "box": np.array([4 * r, 1.0]),
        "gravity": np.array([0.0, -G]),
    }


def net_force(state):
    """Sum of contact, wall and gravity forces on each disk, (N, 2): zero at rest."""
    total = state["mass"][:, None] * state["gravity"][None, :]
    np.add.at(total, state["contact_i"], state["contact_force"])
    np.add.at(total, state["contact_j"], -state["contact_force"])
    np.add.at(total, state["wall_contact_i"], state["wall_force"])
    return total


def hex_lattice(n_cols=40, n_rows=60, r=0.01):
    """Triangular packing of touching disks; odd rows shifted by r. The last disk of an odd
    row is centred on x = W and half outside, so every row holds n_cols disk areas per width
    W = 2 r n_cols: the lattice is periodic in x, its density pi / (2 sqrt 3)."""
    k, i = np.meshgrid(np.arange(n_rows), np.arange(n_cols), indexing="ij")
    x = r + 2 * r * i + r * (k % 2)
    y = r + math.sqrt(3) * r * k
    return np.column_stack([x.ravel(), y.ravel()]), np.full(x.size, r), 2 * r * n_cols


def square_lattice(n_cols=30, n_rows=30, r=0.01):
    k, i = np.meshgrid(np.arange(n_rows), np.arange(n_cols), indexing="ij")
    pos = np.column_stack([(r + 2 * r * i).ravel(), (r + 2 * r * k).ravel()])
    return pos, np.full(pos.shape[0], r), 2 * r * n_cols


def test_pyramid_fixture_is_in_static_balance():
    np.testing.assert_allclose(net_force(pyramid_state()), 0.0, atol=1e-12)


def test_coordination_of_a_chain():
    # 0-1-2-3: z = 2*3/4; the ends have one contact, then their neighbours do: all rattlers.
    c = coordination(4, [0, 1, 2], [1, 2, 3])
    assert c.mean == 1.5
    assert c.n_rattlers == 4
    assert math.isnan(c.mean_no_rattlers)
    assert c.mean_with_walls == 1.5


def test_coordination_of_a_triangle_with_a_dangling_chain():
    # triangle 0-1-2, chain 2-3-4, isolated disk 5. Rattlers: 5 and 4 at once, then 3.
    c = coordination(6, [0, 1, 0, 2, 3], [1, 2, 2, 3, 4])
    assert c.mean == pytest.approx(2 * 5 / 6, abs=1e-15)
    assert c.n_rattlers == 3
    assert c.mean_no_rattlers == pytest.approx(2.0, abs=1e-15)  # the triangle: 3 contacts, 3 disks


def test_coordination_counts_walls_for_rattlers():
    state = pyramid_state()
    c = coordination(3, state["contact_i"], state["contact_j"], state["wall_contact_i"])
    assert c.mean == pytest.approx(4 / 3, abs=1e-15)
    assert c.mean_with_walls == pytest.approx(8 / 3, abs=1e-15)
    assert c.n_rattlers == 0
    assert c.mean_no_rattlers == pytest.approx(4 / 3, abs=1e-15)
    # without the walls the bottom disks have one contact each, and then the top one none
    assert coordination(3, state["contact_i"], state["contact_j"]).n_rattlers == 3


def test_area_below_a_line_matches_a_grid_count():
    # 2000 x 2000 grid over a unit disk: area error ~ perimeter * h / 2 ~ 3e-3 (absolute).
    h = 2.0 / 2000
    gx = np.arange(-1 + h / 2, 1, h)
    xx, yy = np.meshgrid(gx, gx)
    inside = xx**2 + yy**2 < 1.0
    for c in (-1.5, -0.7, 0.0, 0.3, 0.99, 2.0):
        grid_area = np.count_nonzero(inside & (yy < c)) * h * h
        exact = _area_below(np.array([0.0]), np.array([1.0]), c)[0]
        assert exact == pytest.approx(grid_area, abs=3e-3)


def test_packing_fraction_of_a_hexagonal_packing():
    pos, radius, width = hex_lattice()
    assert packing_fraction(pos, radius, width) == pytest.approx(
        math.pi / (2 * math.sqrt(3)), abs=0.02
    )


def test_packing_fraction_of_a_square_lattice():
    pos, radius, width = square_lattice()
    # The region stops 2 diameters below the top: exactly 28 full rows, so pi/4 to round-off.
    assert packing_fraction(pos, radius, width) == pytest.approx(math.pi / 4, abs=1e-9)


def test_packing_fraction_ignores_a_loose_top_layer():
    pos, radius, width = square_lattice()
    rng = np.random.default_rng(4)
    loose = np.column_stack([rng.uniform(0, width, 10), rng.uniform(0.6, 0.7, 10)])
    phi = packing_fraction(np.concatenate([pos, loose]), np.full(len(pos) + 10, 0.01), width)
    assert phi == pytest.approx(math.pi / 4, abs=0.02)


def test_bottom_profile_sorted_by_x():
    state = {
        "pos": np.array([[0.5, 0.1], [0.2, 0.1], [0.8, 0.1], [0.1, 0.4]]),
        "wall_contact_i": np.array([0, 3, 1, 2]),
        "wall_id": np.array([2, 0, 2, 2]),
        "wall_force": np.array([[0.1, 5.0], [1.0, 9.0], [0.0, 3.0], [0.0, 4.0]]),
    }
    x, fy = bottom_profile(state)
    np.testing.assert_array_equal(x, [0.2, 0.5, 0.8])
    np.testing.assert_array_equal(fy, [3.0, 5.0, 4.0])


def test_summarise_static_balance():
    s = summarise(pyramid_state())
    assert s["n_contacts"] == 2
    assert s["total_weight"] == pytest.approx(3 * G, rel=1e-15)
    # the floor carries the whole weight here; side walls push horizontally only
    assert s["bottom_wall_force_y"] == pytest.approx(s["total_weight"], rel=1e-15)
    assert s["side_wall_force_y"] == 0.0
    assert s["bottom_cv"] == pytest.approx(0.0, abs=1e-15)
    assert s["mean_coordination"] == pytest.approx(4 / 3, abs=1e-15)
    assert s["n_rattlers"] == 0
    # 2 contacts and a 2-layer pile: no tail, no fractal range, no bulk below the surface
    for key in (
        "force_tail_beta",
        "force_tail_beta_local",
        "force_tail_beta_mle_depth",
        "fractal_dimension",
        "packing_fraction",
    ):
        assert math.isnan(s[key]), key


def test_summarise_without_contacts():
    pos, radius, width = square_lattice(6, 6)
    empty = {
        "pos": pos,
        "vel": np.zeros_like(pos),
        "radius": radius,
        "mass": np.ones(len(pos)),
        "contact_i": np.zeros(0, np.int64),
        "contact_j": np.zeros(0, np.int64),
        "contact_force": np.zeros((0, 2)),
        "wall_contact_i": np.zeros(0, np.int64),
        "wall_id": np.zeros(0, np.int64),
        "wall_force": np.zeros(0),  # some writers flatten an empty (0, 2) array
        "box": np.array([width, 1.0]),
        "gravity": np.array([0.0, -9.81]),
    }
    s = summarise(empty)
    assert s["n_contacts"] == 0 and s["mean_coordination"] == 0.0
    assert s["n_rattlers"] == len(pos)
    assert s["bottom_wall_force_y"] == 0.0 and s["side_wall_force_y"] == 0.0
    assert s["total_weight"] == pytest.approx(len(pos) * 9.81)
    for key in (
        "mean_coordination_no_rattlers",
        "force_tail_beta",
        "force_tail_beta_r2",
        "force_tail_beta_local",
        "force_tail_beta_mle_depth",
        "force_tail_beta_mle",
        "weak_fraction_depth",
        "weak_fraction",
        "fractal_dimension",
        "fractal_r2",
        "bottom_cv",
    ):
        assert math.isnan(s[key]), key
    assert s["packing_fraction"] == pytest.approx(math.pi / 4, abs=1e-9)
    assert all(isinstance(v, (int, float)) for v in s.values())


def test_pulling_contacts_are_counted_and_left_out_of_the_force_statistics():
    """A cohesive pile's pulls are tensions: summarise counts them (n_pulling) and its tail
    exponents and weak fractions are those of the compressive contacts alone, the same as
    the state with the pulling contacts removed."""
    pos, radius, width = square_lattice(20, 20)
    n_cols = 20
    right = [(k, k + 1) for k in range(len(pos)) if (k + 1) % n_cols]
    up = [(k, k + n_cols) for k in range(len(pos) - n_cols)]
    ci, cj = np.array(right + up).T
    rng = np.random.default_rng(7)
    branch = pos[cj] - pos[ci]
    unit = branch / np.linalg.norm(branch, axis=1)[:, None]
    magnitude = rng.exponential(1.0, len(ci))
    pulls = rng.random(len(ci)) < 0.1
    force = np.where(pulls, 1.0, -1.0)[:, None] * magnitude[:, None] * unit  # on i from j
    state = {"pos": pos, "vel": np.zeros_like(pos), "radius": radius,
             "mass": np.ones(len(pos)), "contact_i": ci, "contact_j": cj,
             "contact_force": force, "wall_contact_i": np.zeros(0, np.int64),
             "wall_id": np.zeros(0, np.int64), "wall_force": np.zeros((0, 2)),
             "box": np.array([width, 1.0]), "gravity": np.array([0.0, -9.81])}
    dry = dict(state, contact_i=ci[~pulls], contact_j=cj[~pulls], contact_force=force[~pulls])
    got, want = summarise(state), summarise(dry)
    assert got["n_pulling"] == pulls.sum() > 50 and want["n_pulling"] == 0
    assert got["n_contacts"] == len(ci)
    for key in ("force_tail_beta", "force_tail_beta_local", "force_tail_beta_mle_depth",
                "force_tail_beta_mle", "weak_fraction_depth", "weak_fraction"):
        assert got[key] == want[key], key


def test_a_3d_pile_normalises_its_forces_by_height_bands():
    """summarise_spheres' primary tail is per 4-diameter band in z: forces exponential at
    every height with a mean growing linearly with depth give beta ~ 1 per band (the MLE's
    sampling error at ~9,000 contacts in [1, 4] is 0.012: tolerance 0.05, as the 2D bands'
    test), while the global normalisation mixes the heights' scales (beta well below 1;
    measured 1.001 per band, 0.891 global)."""
    from taichi_dem.analysis.summary import summarise_spheres

    rng = np.random.default_rng(5)
    n, m = 1000, 40_000
    r = 0.005
    pos = np.column_stack([rng.uniform(0, 0.1, n), rng.uniform(0, 0.1, n),
                           np.sort(rng.uniform(0, 0.6, n))])  # pairs (k, k + 1): neighbours in z
    ci = rng.integers(0, n - 1, m)
    cj = ci + 1
    z = 0.5 * (pos[ci, 2] + pos[cj, 2])
    branch = pos[cj] - pos[ci]
    unit = branch / np.linalg.norm(branch, axis=1)[:, None]
    magnitude = (0.1 + 0.6 - z) * rng.exponential(1.0, m)
    state = {"pos": pos, "vel": np.zeros((n, 3)), "omega": np.zeros((n, 3)),
             "radius": np.full(n, r), "mass": np.ones(n), "contact_i": ci, "contact_j": cj,
             "contact_force": -magnitude[:, None] * unit,  # pushing: on i away from j
             "wall_contact_i": np.zeros(0, np.int64), "wall_id": np.zeros(0, np.int64),
             "wall_force": np.zeros((0, 3)), "box": np.array([0.1, 0.1, 0.6]),
             "gravity": np.array([0.0, 0.0, -9.81])}
    s = summarise_spheres(state)
    assert s["n_pulling"] == 0
    assert s["force_tail_beta_mle_depth"] == pytest.approx(1.0, abs=0.05)
    assert s["force_tail_beta_mle"] < 0.9


def _cubic_lattice_state(n: int, a: float, lid: float):
    """A simple cubic lattice of touching spheres (diameter a, n per side, centres at (i +
    1/2) a) with its 3 n^2 (n - 1) contacts, in a box n a wide closed by a lid at ``lid``."""
    idx = np.arange(n ** 3)
    i, j, k = np.unravel_index(idx, (n, n, n))
    pos = (np.stack([i, j, k], axis=1) + 0.5) * a
    ci, cj = [], []
    for di, dj, dk in ((1, 0, 0), (0, 1, 0), (0, 0, 1)):
        ok = (i + di < n) & (j + dj < n) & (k + dk < n)
        ci.append(idx[ok])
        cj.append(np.ravel_multi_index((i[ok] + di, j[ok] + dj, k[ok] + dk), (n, n, n)))
    origins = np.zeros((6, 3))
    origins[1, 0], origins[5, 1], origins[3, 2] = n * a, n * a, lid
    return {"pos": pos, "radius": np.full(n ** 3, a / 2), "box": np.array([n * a, n * a, 2.0]),
            "contact_i": np.concatenate(ci), "contact_j": np.concatenate(cj),
            "wall_contact_i": np.zeros(0, np.int64), "wall_origin": origins}


def test_the_bulk_core_of_a_cubic_lattice_fills_pi_over_6_with_6_contacts():
    """Exact volumes: a core whose faces cut spheres through their centres (each cut sphere
    counts half, by the cap formula) or pass between them holds pi / 6 of its volume; every
    core sphere of a touching cubic lattice has 6 contacts and none is a rattler."""
    from taichi_dem.analysis.structure import bulk_core

    a, n = 0.01, 10
    for margin in (2.5 * a, 3.0 * a):  # faces through centres, then between spheres
        core = bulk_core(_cubic_lattice_state(n, a, n * a), margin, min_contacts=3)
        assert core.fraction == pytest.approx(math.pi / 6, abs=1e-12)
        assert core.contacts == 6.0 and core.rattlers == 0.0
        assert core.histogram == (0,) * 6 + (core.n,)
    with pytest.raises(ValueError, match="leaves no core"):
        bulk_core(_cubic_lattice_state(n, a, n * a), 5 * a, min_contacts=4)


def test_the_backbone_drops_spheres_with_too_few_contacts_iteratively():
    """A cubic lattice's corners have 3 contacts, its edges 4, faces 5, inside 6. With at
    least 3 needed every sphere stays; with 4 (d + 1, a frictionless sphere's least) the
    corners go, then the edges one by one, then the faces from their corners in, and at last
    the inside: a cubic lattice has no rigid backbone, and only repeating the removal finds
    that (one pass removes the 8 corners alone)."""
    from taichi_dem.analysis.structure import backbone

    n = 5
    s = _cubic_lattice_state(n, 0.01, 0.05)
    args = (n ** 3, s["contact_i"], s["contact_j"], s["wall_contact_i"])
    alive, live = backbone(*args, 3)
    assert alive.all() and live.all()
    alive, live = backbone(*args, 4)
    assert not alive.any() and not live.any()
    walls = np.arange(n ** 3)  # one wall contact each: now nobody has fewer than 4
    alive, _ = backbone(n ** 3, s["contact_i"], s["contact_j"], walls, 4)
    assert alive.all()
