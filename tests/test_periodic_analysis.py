"""A periodic state read downstream of the engine (docs/MODEL.md 1.8): NumPy only, no Taichi.

- The analysis takes the minimum image: a state whose contacts straddle the seam gives the
  same branch vectors, Love-Weber stress (total and per disk), fabric, stress profile,
  coarse-grained field (rolled with the shift), trajectory fn / ft and largest overlap as
  the same state shifted along x so that other pairs straddle it; a seam pair as the same
  pair in mid-box read as a walled state.
- The pictures tile: a seam contact is drawn as two pieces inside the box whose lengths add
  up to the branch's; a disk on the seam shows on both sides; no side walls are drawn.
- Saved states carry ``periodic_x``; a file written without it takes its configuration's.
"""

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from taichi_dem import config
from taichi_dem.analysis import fabric as fabric_mod
from taichi_dem.analysis import stress as stress_mod
from taichi_dem.analysis.network import contact_segments
from taichi_dem.analysis.periodic import (
    is_periodic,
    minimum_image,
    pair_separation,
    seam_images,
    split_at_seam,
)
from taichi_dem.core.errors import ConfigError
from taichi_dem.files import io
from taichi_dem.render.figures import chain_pieces, save_force_chains
from taichi_dem.render.frames import draw_box, render_disks
from taichi_dem.render.photoelastic import photoelastic_image
from taichi_dem.trajectory import lammps_dump, vtk_xml
from taichi_dem.trajectory.frame import frame_of
from taichi_dem.trajectory.thermo import max_overlap_ratio

R = 0.01


def periodic_pile(n_cols=12, n_rows=6, seed=3):
    """A triangular packing that tiles a periodic box of width 2 R n_cols (the odd rows,
    shifted by R, wrap), centres jittered by 1e-4 R, contacts by brute force on the
    minimum image (overlap 1e-3 R), random normal and tangential forces, floor contacts."""
    rng = np.random.default_rng(seed)
    width = 2 * R * n_cols
    k, i = np.meshgrid(np.arange(n_rows), np.arange(n_cols), indexing="ij")
    x = np.mod(R + 2 * R * i + R * (k % 2), width).ravel()
    y = (R + np.sqrt(3) * R * k).ravel()
    pos = np.column_stack([x, y]) + rng.normal(0.0, 1e-4 * R, (x.size, 2))
    pos[:, 0] = np.mod(pos[:, 0], width)
    n = len(pos)
    radius = np.full(n, R * (1 + 5e-4))
    d = minimum_image(pos[None, :, :] - pos[:, None, :], width)
    ci, cj = np.nonzero(np.triu(np.linalg.norm(d, axis=2) < 2 * R * 1.01, k=1))
    b = d[ci, cj]
    normal = b / np.linalg.norm(b, axis=1)[:, None]
    tangent = np.stack([-normal[:, 1], normal[:, 0]], axis=1)
    fn, ft = rng.exponential(1.0, ci.size), rng.normal(0.0, 0.2, ci.size)
    floor = np.flatnonzero(pos[:, 1] < 1.5 * R)
    return {
        "pos": pos, "vel": rng.normal(0.0, 0.1, (n, 2)), "omega": np.zeros(n),
        "radius": radius, "mass": np.full(n, 1e-3),
        "contact_i": ci.astype(np.int64), "contact_j": cj.astype(np.int64),
        "contact_force": -fn[:, None] * normal + ft[:, None] * tangent,
        "wall_contact_i": floor.astype(np.int64), "wall_id": np.full(floor.size, 2, np.int64),
        "wall_force": np.column_stack([rng.normal(0, 0.1, floor.size),
                                       rng.exponential(2.0, floor.size)]),
        "box": np.array([width, 0.3]), "gravity": np.array([0.0, -9.81]),
        "step": np.int64(0), "time": np.float64(0.0), "periodic_x": np.bool_(True),
    }


def shifted(state, dx):
    out = dict(state)
    pos = state["pos"].copy()
    pos[:, 0] = np.mod(pos[:, 0] + dx, state["box"][0])
    out["pos"] = pos
    return out


def seam_pairs(state):
    d = state["pos"][state["contact_j"]] - state["pos"][state["contact_i"]]
    return np.abs(d[:, 0]) > 0.5 * state["box"][0]


@pytest.fixture(scope="module")
def pile():
    return periodic_pile()


@pytest.fixture(scope="module")
def moved(pile):
    return shifted(pile, 0.37 * pile["box"][0])


def test_the_piles_have_pairs_across_the_seam_and_different_ones(pile, moved):
    assert seam_pairs(pile).sum() >= 6 and seam_pairs(moved).sum() >= 6
    assert np.any(seam_pairs(pile) != seam_pairs(moved))


def test_branch_vectors_are_the_minimum_image(pile, moved):
    b0 = pair_separation(pile, pile["contact_i"], pile["contact_j"])
    b1 = pair_separation(moved, moved["contact_i"], moved["contact_j"])
    np.testing.assert_allclose(b1, b0, rtol=0, atol=1e-15)
    assert np.linalg.norm(b0, axis=1).max() < 2.01 * R
    walled = dict(pile, periodic_x=np.bool_(False))
    naive = pair_separation(walled, pile["contact_i"], pile["contact_j"])
    assert np.abs(naive[:, 0]).max() > 0.5 * pile["box"][0]  # a walled reading is not


def test_stress_and_fabric_do_not_see_the_seam(pile, moved):
    scale = np.abs(stress_mod.love_weber_total(pile)).max()
    np.testing.assert_allclose(stress_mod.love_weber_total(moved),
                               stress_mod.love_weber_total(pile), rtol=0, atol=1e-12 * scale)
    per_disk = stress_mod.love_weber(pile, area="disk")
    np.testing.assert_allclose(stress_mod.love_weber(moved, area="disk"), per_disk, rtol=0,
                               atol=1e-12 * np.abs(per_disk).max())
    # each disk's stress is its share of the total (the arms run to j's nearest image)
    np.testing.assert_allclose(
        np.einsum("i,iab->ab", np.pi * pile["radius"] ** 2, per_disk),
        stress_mod.love_weber_total(pile), rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(fabric_mod.fabric(moved).tensor, fabric_mod.fabric(pile).tensor,
                               rtol=0, atol=1e-14)
    y = np.linspace(0.0, 0.12, 25)
    p0, p1 = stress_mod.stress_profile(pile, y), stress_mod.stress_profile(moved, y)
    np.testing.assert_allclose(p1.sigma, p0.sigma, rtol=0, atol=1e-12 * np.abs(p0.sigma).max())


def test_the_coarse_grained_field_wraps(pile):
    """Shift by whole grid cells: the field on [0, W] rolls with it, seam and all."""
    width = pile["box"][0]
    d = stress_mod.mean_diameter(pile)
    cells, k = 48, 17
    spacing = width / cells / d  # mean diameters: W / 48 per cell
    extent = (0.0, width, -0.1, 0.25)  # 5 kernel widths below the floor, above the top
    f0 = stress_mod.coarse_grained_stress(pile, 1.0, spacing, extent, kinetic=False)
    f1 = stress_mod.coarse_grained_stress(shifted(pile, k * width / cells), 1.0, spacing,
                                          extent, kinetic=False)
    assert len(f0.x) == cells
    top = np.abs(f0.sigma).max()
    np.testing.assert_allclose(f1.sigma, np.roll(f0.sigma, k, axis=1), rtol=0,
                               atol=1e-9 * top)
    np.testing.assert_allclose(f1.rho, np.roll(f0.rho, k, axis=1), rtol=1e-9,
                               atol=1e-9 * f0.rho.max())
    # over one period in x the field holds every branch whole, seam ones included: its
    # integral is the Love-Weber total (the walled reading smears seam branches across W)
    np.testing.assert_allclose(f0.sigma.sum(axis=(0, 1)) * f0.cell_area,
                               stress_mod.love_weber_total(pile), rtol=1e-6)
    walled_x = stress_mod.coarse_grained_stress(
        dict(pile, periodic_x=np.bool_(False)), 1.0, spacing, extent, kinetic=False)
    near_seam = np.abs(f0.x - 0.0) < 2 * d
    assert np.abs(walled_x.sigma[:, near_seam] - f0.sigma[:, near_seam]).max() > 0.1 * top


def test_a_seam_pair_is_the_mid_box_pair_of_a_walled_state():
    """Two disks across the seam, periodic, against the same two in mid-box, walled."""
    width = 0.2
    mid = np.array([[0.10 - 0.009, 0.05], [0.10 + 0.0095, 0.052]])
    seam = mid - [0.10, 0.0]
    seam[:, 0] %= width
    assert seam[0, 0] > 0.5 * width > seam[1, 0]  # i at the right edge, j at the left

    def state(pos, periodic):
        return {"pos": pos, "radius": np.array([0.01, 0.01]), "mass": np.ones(2),
                "vel": np.zeros((2, 2)), "contact_i": np.array([0]),
                "contact_j": np.array([1]), "contact_force": np.array([[-0.8, -0.3]]),
                "box": np.array([width, 0.2]), "periodic_x": np.bool_(periodic)}

    a, b = state(mid, False), state(seam, True)
    np.testing.assert_allclose(pair_separation(b, [0], [1]), pair_separation(a, [0], [1]),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(stress_mod.love_weber_total(b), stress_mod.love_weber_total(a),
                               rtol=1e-12)
    np.testing.assert_allclose(stress_mod.love_weber(b, area="disk"),
                               stress_mod.love_weber(a, area="disk"), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(fabric_mod.fabric(b).tensor, fabric_mod.fabric(a).tensor,
                               rtol=0, atol=1e-15)


def test_trajectory_frames_and_overlaps_use_the_minimum_image(pile, moved):
    f0, f1 = frame_of(pile), frame_of(moved)
    assert f0.periodic_x and not frame_of(dict(pile, periodic_x=np.bool_(False))).periodic_x
    np.testing.assert_allclose(f1.branch, f0.branch, rtol=0, atol=1e-15)
    np.testing.assert_allclose(f1.fn, f0.fn, rtol=1e-12)
    assert f0.fn.min() > 0  # every synthetic contact is compressive, seam ones included
    np.testing.assert_allclose(max_overlap_ratio(moved), max_overlap_ratio(pile), rtol=1e-9)
    assert max_overlap_ratio(pile) > 0


def test_trajectory_files_say_the_box_wraps(pile):
    walled = frame_of(dict(pile, periodic_x=np.bool_(False)))
    assert "ITEM: BOX BOUNDS pp fm pp\n" in lammps_dump.particles_text(frame_of(pile))
    assert "ITEM: BOX BOUNDS ff fm pp\n" in lammps_dump.contacts_text(walled)
    assert 'Name="PERIODIC_X"' in vtk_xml.polydata_text(frame_of(pile))


def test_split_at_seam_pieces_lie_in_the_box_and_keep_the_length(pile):
    width = pile["box"][0]
    p0, p1, f = contact_segments(pile, include_walls=True)
    q0, q1, owner = split_at_seam(p0, p1, width)
    n_seam = int(seam_pairs(pile).sum())
    assert len(q0) == len(p0) + n_seam
    for q in (q0, q1):
        assert q[:, 0].min() >= 0.0 and q[:, 0].max() <= width
    pieces = np.bincount(owner, np.linalg.norm(q1 - q0, axis=1), len(p0))
    np.testing.assert_allclose(pieces, np.linalg.norm(p1 - p0, axis=1), rtol=1e-12)
    # the drawn network is the same pieces, with each contact's force on both of them
    d0, d1, df, downer = chain_pieces(pile)
    np.testing.assert_array_equal(downer, owner)
    np.testing.assert_array_equal(df, f[owner])
    # a piece that leaves the box ends on its edge, the other piece starts on the other one
    cut = owner[len(p0):]
    ends, starts = q1[cut, 0], q0[len(p0):, 0]
    assert np.all(np.isin(ends, [0.0, width])) and np.all(ends + starts == width)


def test_seam_disks_have_images_and_frames_tile():
    width = 0.2
    pos = np.array([[0.004, 0.05], [0.196, 0.08], [0.1, 0.05]])
    radius = np.full(3, 0.01)
    which, centres = seam_images(pos, radius, width)
    np.testing.assert_array_equal(which, [0, 1])
    np.testing.assert_allclose(centres[:, 0], [0.204, -0.004])
    frames = {p: render_disks(pos, radius, np.array([width, width]), size_px=(200, 200),
                              periodic_x=p).astype(int).sum(axis=2) for p in (False, True)}

    def grey(frame, x, y):
        """Summed RGB at (x, y) m: the square box and its 2 % margins fill axes of 196 px
        square, 2 px in from the frame's edges (render_disks)."""
        span = 1.04 * width
        return frame[2 + int((0.02 * width + width - y) / span * 196),
                     2 + int((x + 0.02 * width) / span * 196)]

    white = 3 * 255
    for x, y in ((0.197, 0.05), (0.003, 0.08)):  # where only the images of disks 0, 1 are
        assert grey(frames[True], x, y) < 0.8 * white
        assert grey(frames[False], x, y) == white
    assert grey(frames[True], 0.1, 0.05) == grey(frames[False], 0.1, 0.05) < 0.8 * white
    # past the seam, in the margin, the images are clipped away
    assert grey(frames[True], width + 4 * 1.04 * width / 196, 0.05) >= 0.98 * white


def test_draw_box_periodic_has_no_side_walls():
    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    draw_box(ax, 1.0, 0.5, periodic_x=True)
    solid = [ln for ln in ax.lines if ln.get_linestyle() == "-"]
    assert len(solid) == 1 and np.all(solid[0].get_ydata() == 0.0)  # the floor only
    assert sorted(ln.get_xdata()[0] for ln in ax.lines if ln.get_linestyle() != "-") == [0, 1]
    ax.cla()
    draw_box(ax, 1.0, 0.5)
    assert len(ax.lines) == 1 and list(ax.lines[0].get_xdata()) == [0, 0, 1, 1]


def test_force_chain_figure_of_a_periodic_pile(pile, tmp_path):
    path = save_force_chains(pile, tmp_path / "chains.png")
    assert path.stat().st_size > 10_000


def test_photoelastic_image_of_a_seam_pair_is_the_mid_box_image_rolled():
    width, px, k = 0.2, 0.0025, 42  # 80 pixels; the pair moved by 42, 0.105 m
    mid = np.array([[0.10 - 0.00995, 0.03], [0.10 + 0.00995, 0.031]])

    n = (mid[1] - mid[0]) / np.linalg.norm(mid[1] - mid[0])

    def state(pos, periodic):
        return {"pos": pos, "radius": np.full(2, 0.01), "contact_i": np.array([0]),
                "contact_j": np.array([1]), "contact_force": -2.0 * n[None, :],
                "box": np.array([width, 0.1]), "periodic_x": np.bool_(periodic)}

    seam = mid + [k * px, 0.0]
    seam[:, 0] %= width
    opts = {"pixel_size": px, "stress_optic": 0.05, "height": 0.06, "oversample": 1,
            "include_walls": False}
    a = photoelastic_image(state(mid, False), **opts)
    b = photoelastic_image(state(seam, True), **opts)
    assert a.shape == (24, 80) and a.max() > 0.1
    assert b[:, :3].max() > 0.1 and b[:, -3:].max() > 0.1  # disk i on both sides
    np.testing.assert_allclose(b, np.roll(a, k, axis=1), rtol=0, atol=1e-9)


def _snapshot(periodic=None):
    s = {k: v for k, v in periodic_pile(4, 2).items() if k != "periodic_x"}
    if periodic is not None:
        s["periodic_x"] = np.bool_(periodic)
    return s


@pytest.mark.parametrize("flag", [True, False])
def test_periodic_flag_round_trips_through_final_npz(tmp_path, flag):
    cfg = config.preset("small")  # walled: the snapshot's own flag wins
    path = io.save_state(tmp_path / "final.npz", _snapshot(flag), cfg)
    back = io.load_state(path)
    assert back["periodic_x"].ndim == 0 and back["periodic_x"].dtype == np.bool_
    assert bool(back["periodic_x"]) is flag and is_periodic(back) is flag
    original = _snapshot(flag)
    assert set(back) == set(original) | {"format", "format_version", "taichi_dem_version",
                                          "config_toml"}
    for key in ("pos", "contact_i", "contact_force", "box"):
        np.testing.assert_array_equal(back[key], original[key])


def test_a_snapshot_without_the_flag_is_saved_with_the_scenes(tmp_path):
    periodic = config.preset("small").replace(packing={"periodic_x": True})
    assert bool(io.load_state(io.save_state(tmp_path / "a.npz", _snapshot(), periodic))
                ["periodic_x"])
    assert not io.load_state(io.save_state(tmp_path / "b.npz", _snapshot(),
                                           config.preset("small")))["periodic_x"]


def _old_file(path, cfg, fmt=io.STATE_FORMAT, version=io.FORMAT_VERSION, extra=None):
    """A file as taichi_dem wrote it before the flag: the same keys, no periodic_x."""
    meta = io.format_meta(fmt, cfg, version)
    return io.atomic_savez(path, {**_snapshot(), **(extra or {}), **meta})


def test_old_files_read_as_walled_unless_their_config_says_periodic(tmp_path):
    walled = config.preset("small")
    assert not io.load_state(_old_file(tmp_path / "old.npz", walled))["periodic_x"]
    assert not is_periodic({"pos": np.zeros((1, 2)), "box": np.ones(2)})  # hand-made state
    periodic = walled.replace(packing={"periodic_x": True})
    assert io.load_state(_old_file(tmp_path / "old_p.npz", periodic))["periodic_x"]


def test_old_checkpoint_without_the_flag(tmp_path):
    cfg = config.preset("small")
    s = _snapshot()
    extra = {"material_toml": np.asarray(config.to_toml(cfg)), "precision": np.asarray("f64"),
             "mode": np.asarray("serial"), "table_kind": np.asarray("half"),
             "field.state.pos": s["pos"]}
    path = _old_file(tmp_path / "checkpoint.npz", cfg, io.CHECKPOINT_FORMAT,
                     io.CHECKPOINT_VERSION, extra)
    assert not io.load_checkpoint(path)["periodic_x"]


def test_a_damaged_flag_is_refused(tmp_path):
    path = _old_file(tmp_path / "bad.npz", config.preset("small"),
                     extra={"periodic_x": np.array([True, False])})
    with pytest.raises(ConfigError, match="periodic_x"):
        io.load_state(path)
