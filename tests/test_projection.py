"""3D states drawn in 2D (taichi_dem.render.projection): the front view and the slab a 3D
pile's force chains are drawn from; a 3D pile's force PDF and its floor seen from above.
NumPy and matplotlib only."""

import numpy as np
import pytest

from taichi_dem.analysis.network import contact_pulls, contact_segments
from taichi_dem.core.walls import planes_of_box
from taichi_dem.render.figures import save_floor_map, save_force_chains, save_force_pdf
from taichi_dem.render.projection import side_view, slab_half_width, slice_view


def spheres_state(seed=3, n=60) -> dict:
    """Spheres of radius 8 mm in a 0.2 x 0.1 x 0.15 m box (x wide, y deep, z up) with a lid,
    random pairs with random 3D forces (some pulling), wall contacts on all six walls."""
    rng = np.random.default_rng(seed)
    pos = np.column_stack([rng.uniform(0.01, 0.19, n), rng.uniform(0.01, 0.09, n),
                           rng.uniform(0.01, 0.14, n)])
    ci = rng.integers(0, n, 80)
    cj = (ci + rng.integers(1, n, 80)) % n
    ci, cj = np.minimum(ci, cj), np.maximum(ci, cj)
    wall_i = rng.integers(0, n, 30)
    return dict(pos=pos, vel=rng.normal(size=(n, 3)), omega=rng.normal(size=(n, 3)),
                radius=np.full(n, 0.008), mass=np.full(n, 2.5e-3), contact_i=ci,
                contact_j=cj, contact_force=rng.normal(size=(80, 3)), wall_contact_i=wall_i,
                wall_id=np.arange(30) % 6, wall_force=rng.normal(size=(30, 3)),
                box=np.array([0.2, 0.1, 0.15]), wall_origin=planes_of_box((0.2, 0.1, 0.15),
                                                                          top=0.15)[0],
                periodic_x=np.bool_(False),
                periodic_y=np.bool_(False), gravity=np.array([0.0, 0.0, -9.81]))


def test_the_slab_keeps_its_spheres_their_pairs_and_the_walls_seen_edge_on():
    s = spheres_state()
    h = slab_half_width(s)
    assert h == pytest.approx(0.016)
    view = slice_view(s)
    inside = np.flatnonzero(np.abs(s["pos"][:, 1] - 0.05) < h)
    assert int(view["slab_count"]) == len(inside) and 0 < len(inside) < len(s["pos"])
    np.testing.assert_array_equal(view["pos"], s["pos"][inside][:, [0, 2]])
    both = np.isin(s["contact_i"], inside) & np.isin(s["contact_j"], inside)
    assert 0 < both.sum() < len(both)
    pairs = {(int(i), int(j)) for i, j in zip(s["contact_i"][both], s["contact_j"][both],
                                              strict=True)}
    got = {(int(inside[i]), int(inside[j])) for i, j in zip(view["contact_i"],
                                                            view["contact_j"], strict=True)}
    assert got == pairs
    seen = np.isin(s["wall_contact_i"], inside) & (s["wall_id"] < 4)  # not front, back
    assert len(view["wall_id"]) == seen.sum() and set(view["wall_id"]) <= {0, 1, 2, 3}


def test_the_slab_keeps_each_force_magnitude_and_whether_it_pulls():
    s = spheres_state()
    view = slice_view(s)
    _, _, f = contact_segments(view)
    both = (np.abs(s["pos"][s["contact_i"], 1] - 0.05) < 0.016) & (
        np.abs(s["pos"][s["contact_j"], 1] - 0.05) < 0.016)
    inside = np.abs(s["pos"][s["wall_contact_i"], 1] - 0.05) < 0.016
    seen = inside & (s["wall_id"] < 4)
    want = np.concatenate([np.linalg.norm(s["contact_force"][both], axis=1),
                           np.linalg.norm(s["wall_force"][seen], axis=1)])
    np.testing.assert_allclose(f, want, rtol=1e-12)
    # pulls: F . (x_j - x_i) > 0 in 3D; towards the wall for a wall contact
    b = s["pos"][s["contact_j"][both]] - s["pos"][s["contact_i"][both]]
    towards = np.array([[-1, 0, 0], [1, 0, 0], [0, 0, -1], [0, 0, 1]], float)
    pulls = np.concatenate([np.einsum("ij,ij->i", s["contact_force"][both], b) > 0,
                            np.einsum("ij,ij->i", s["wall_force"][seen],
                                      towards[s["wall_id"][seen]]) > 0])
    assert 0 < pulls.sum() < len(pulls)
    np.testing.assert_array_equal(contact_pulls(view), pulls)


def test_a_slice_draws_and_a_2d_state_is_refused(tmp_path):
    s = spheres_state()
    path = save_force_chains(slice_view(s), tmp_path / "chains.png", bodies="sphere",
                             where=" in the slab")
    assert path.stat().st_size > 10_000
    with pytest.raises(ValueError, match="3D state"):
        slice_view({"box": np.array([0.2, 0.1]), "pos": np.zeros((1, 2))})
    assert side_view(s)["pos"].shape == (60, 2)


def test_a_3d_force_pdf_and_floor_map_draw(tmp_path):
    """Both read the state's 3D forces (the PDF of |F| by 4-diameter bands in z and by the
    global mean; the floor's F_z at each contact's (x, y)); a state without contacts draws
    the empty axes."""
    import imageio.v2 as imageio

    s = spheres_state()
    for save, name in ((save_force_pdf, "pdf.png"), (save_floor_map, "floor.png")):
        path = save(s, tmp_path / name)
        image = imageio.imread(path)[..., :3]
        assert (image < 250).any(axis=2).mean() > 0.02, name  # drawn on, not blank
    empty = {k: v for k, v in s.items() if not k.startswith(("contact_", "wall_"))}
    assert save_floor_map(empty, tmp_path / "empty.png").stat().st_size > 5_000
    assert save_force_pdf(empty, tmp_path / "empty_pdf.png").stat().st_size > 5_000

