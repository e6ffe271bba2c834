"""Rendering: figures are not blank, frames are to scale and even, movies read back."""

import time

import imageio.v2 as imageio
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure

from taichi_dem.render.figures import (
    save_bottom_forces,
    save_disks,
    save_force_chains,
    save_force_pdf,
)
from taichi_dem.render.frames import DEFAULT_FACE, disk_colour_values, render_disks
from taichi_dem.render.movie import MovieWriter
from taichi_dem.render.network import draw_force_network


def synthetic_pile(n_cols=30, n_rows=24, r=0.01, hole_fraction=0.08, seed=0):
    """A seeded pile-like state: a triangular packing with random holes (voids), contacts
    between touching disks, exponential force magnitudes growing tenfold with depth along
    the line of centres, and floor / side-wall contacts for the disks that touch them."""
    rng = np.random.default_rng(seed)
    k, i = np.meshgrid(np.arange(n_rows), np.arange(n_cols), indexing="ij")
    keep = (k % 2 == 0) | (i < n_cols - 1)  # odd rows, shifted by r, hold one disk less
    x = (r + 2 * r * i + r * (k % 2))[keep]
    y = (r + np.sqrt(3) * r * k)[keep]
    row = k[keep]
    alive = (row == 0) | (rng.random(x.size) > hole_fraction)
    pos = np.column_stack([x, y])[alive]
    n, width = len(pos), 2 * r * n_cols
    # 25 % large (r) and 75 % small (16/18 r) disks, as in the paper; contacts are the
    # lattice neighbours (pitch 2 r), whatever the drawn size.
    radius = np.where(rng.random(n) < 0.25, r, r * 16 / 18)
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    ci, cj = np.nonzero(np.triu(d < 2 * r * (1 + 1e-9), k=1))
    depth = 1.0 - pos[:, 1] / pos[:, 1].max()
    mag = rng.exponential(1.0, ci.size) * (1 + 9 * 0.5 * (depth[ci] + depth[cj]))
    normal = (pos[cj] - pos[ci]) / np.linalg.norm(pos[cj] - pos[ci], axis=1)[:, None]
    floor = np.nonzero(pos[:, 1] < 1.5 * r)[0]
    left = np.nonzero(pos[:, 0] < 1.5 * r)[0]
    right = np.nonzero(pos[:, 0] > width - 1.5 * r)[0]
    wall_i = np.concatenate([left, right, floor])
    wall_id = np.repeat([0, 1, 2], [left.size, right.size, floor.size])
    wall_mag = rng.exponential(1.0, wall_i.size) * (1 + 9 * depth[wall_i])
    wall_dir = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]])[wall_id]
    return {
        "pos": pos,
        "vel": rng.normal(0.0, 0.3, (n, 2)),
        "omega": np.zeros(n),
        "radius": radius,
        "mass": np.full(n, 1180 * 4 / 3 * np.pi * r**3),
        "contact_i": ci.astype(np.int64),
        "contact_j": cj.astype(np.int64),
        "contact_force": -mag[:, None] * normal,  # on i from j: pushes i away from j
        "wall_contact_i": wall_i.astype(np.int64),
        "wall_id": wall_id.astype(np.int64),
        "wall_force": wall_mag[:, None] * wall_dir,
        "box": np.array([width, 1.2 * pos[:, 1].max()]),
        "gravity": np.array([0.0, -9.81]),
    }


def no_contacts(state):
    out = dict(state)
    for key in ("contact_i", "contact_j", "wall_contact_i", "wall_id"):
        out[key] = np.zeros(0, np.int64)
    out["contact_force"] = np.zeros((0, 2))
    out["wall_force"] = np.zeros((0, 2))
    return out


def pixel_stats(path):
    """(std of grey levels, fraction of dark pixels < 80, fraction of non-white pixels)."""
    img = imageio.imread(path)[..., :3].astype(float)
    grey = img.mean(axis=2)
    return grey.std(), np.mean(grey < 80), np.mean(grey < 250)


def read_movie(path):
    """All frames of an mp4 (iterate: the ffmpeg reader's len() is inf, list() would fail)."""
    reader = imageio.get_reader(path, format="FFMPEG")
    try:
        return [frame for frame in reader]
    finally:
        reader.close()


@pytest.fixture(scope="module")
def pile():
    return synthetic_pile()


@pytest.mark.parametrize("colour_by", ["size", "speed"])
def test_save_disks_not_blank(pile, tmp_path, colour_by):
    path = save_disks(pile, tmp_path / "settled.png", "settled", colour_by=colour_by)
    std, dark, coloured = pixel_stats(path)
    # dark edges around every disk, light fills over a large part of the image
    assert std > 20 and dark > 0.02 and coloured > 0.3


def test_save_force_chains_not_blank(pile, tmp_path):
    std, dark, coloured = pixel_stats(save_force_chains(pile, tmp_path / "chains.png"))
    assert std > 20 and dark > 0.02 and coloured > 0.3


def test_force_chains_title_counts_disk_and_wall_contacts_apart(pile, tmp_path, monkeypatch):
    """summary.json's n_contacts counts disk-disk contacts; the figure draws the wall
    contacts too: its title says which is which, the disk-disk count matching the summary."""
    from taichi_dem.analysis import summarise
    from taichi_dem.render import figures

    shown = []
    monkeypatch.setattr(figures, "_save", lambda fig, path: shown.append(fig) or path)
    save_force_chains(pile, tmp_path / "chains.png")
    title = shown[0].axes[0].get_title()
    n_pairs, n_walls = len(pile["contact_i"]), len(pile["wall_contact_i"])
    assert n_pairs == summarise(pile)["n_contacts"] and n_walls > 0
    assert f"{n_pairs} disk-disk contacts + {n_walls} wall contacts" in title, title
    save_force_chains(no_contacts(pile), tmp_path / "none.png")
    assert "0 disk-disk contacts + 0 wall contacts" in shown[1].axes[0].get_title()


def test_save_force_pdf_and_bottom_not_blank(pile, tmp_path):
    for save in (save_force_pdf, save_bottom_forces):
        std, dark, coloured = pixel_stats(save(pile, tmp_path / f"{save.__name__}.png"))
        assert std > 10 and coloured > 0.01, save.__name__


def test_figures_survive_a_state_without_contacts(pile, tmp_path):
    empty = no_contacts(pile)
    for save in (save_force_chains, save_force_pdf, save_bottom_forces):
        assert save(empty, tmp_path / f"{save.__name__}.png").exists()


def test_disk_colour_values(pile):
    np.testing.assert_array_equal(disk_colour_values(pile, "size"), pile["radius"])
    np.testing.assert_allclose(
        disk_colour_values(pile, "speed"), np.hypot(pile["vel"][:, 0], pile["vel"][:, 1])
    )
    with pytest.raises(ValueError, match="colour_by"):
        disk_colour_values(pile, "mass")


def test_render_disks_shape_and_even_size(pile):
    frame = render_disks(pile["pos"], pile["radius"], pile["box"], values=pile["radius"])
    assert frame.shape == (600, 800, 3) and frame.dtype == np.uint8
    odd = render_disks(
        pile["pos"], pile["radius"], pile["box"], size_px=(321, 201), title="t = 0 s"
    )
    assert odd.shape == (202, 322, 3)


def test_render_disks_draws_to_scale():
    # One disk of radius 0.2 m in a 1 m x 1 m box: across the centre row its pixel width over
    # the pixel distance between the walls must be 2 R / W = 0.4 (to 2 px of ~580).
    frame = render_disks(
        np.array([[0.5, 0.5]]), np.array([0.2]), np.array([1.0, 1.0]), size_px=(600, 600)
    )
    face = np.array(to_rgb(DEFAULT_FACE)) * 255
    mid = frame[300].astype(float)
    disk_px = np.count_nonzero(np.abs(mid - face).max(axis=1) < 12)
    wall_cols = np.nonzero(mid.mean(axis=1) < 100)[0]
    walls_px = wall_cols.max() - wall_cols.min()
    assert disk_px == pytest.approx(0.4 * walls_px, abs=3)
    assert (frame[5, 5] == 255).all()  # white background outside the box


def test_movie_round_trip(pile, tmp_path):
    frames = [
        render_disks(
            pile["pos"] + [0.0, -0.01 * t], pile["radius"], pile["box"], size_px=(160, 120)
        )
        for t in range(5)
    ]
    path = tmp_path / "run.mp4"
    with MovieWriter(path, fps=10) as movie:
        for frame in frames:
            movie.append(frame)
    assert movie.n_frames == 5
    movie.close()  # idempotent
    back = read_movie(path)
    assert len(back) == 5 and back[0].shape == frames[0].shape
    # lossy but close: mean absolute error of a few grey levels
    assert np.abs(back[2].astype(float) - frames[2]).mean() < 8


def test_movie_interrupted_is_playable(tmp_path):
    path = tmp_path / "interrupted.mp4"
    frame = np.full((48, 64, 3), 200, np.uint8)
    with pytest.raises(KeyboardInterrupt):
        with MovieWriter(path) as movie:
            for _ in range(3):
                movie.append(frame)
            raise KeyboardInterrupt
    assert len(read_movie(path)) == 3


def test_movie_without_frames_writes_nothing(tmp_path):
    path = tmp_path / "empty.mp4"
    with MovieWriter(path):
        pass
    assert not path.exists()
    with pytest.raises(ValueError, match="even"):
        MovieWriter(tmp_path / "odd.mp4").append(np.zeros((47, 64, 3), np.uint8))
    assert not (tmp_path / "odd.mp4").exists()


def test_draw_force_network_widths_proportional_to_f():
    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    p0 = np.zeros((4, 2))
    p1 = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [0.5, 0.2]])
    f = np.array([1.0, 2.0, 4.0, 0.5])
    lines = draw_force_network(ax, p0, p1, f, max_width=5.0)
    np.testing.assert_allclose(lines.get_linewidths(), 5.0 * f / 4.0, rtol=1e-12)
    lines = draw_force_network(ax, p0, p1, f, max_width=5.0, f_ref=8.0)
    np.testing.assert_allclose(lines.get_linewidths(), 5.0 * f / 8.0, rtol=1e-12)
    assert len(lines.get_segments()) == 4 and lines in ax.collections


@pytest.mark.benchmark
def test_render_disks_speed_3600_disks():
    rng = np.random.default_rng(5)
    pos = rng.uniform(0.01, 1.18, (3600, 2)) * [1.0, 0.8]
    radius = rng.choice([0.008, 0.009], 3600)
    render_disks(pos, radius, np.array([1.188, 1.2]), values=radius)  # warm-up (font cache)
    t0 = time.perf_counter()
    for _ in range(5):
        render_disks(pos, radius, np.array([1.188, 1.2]), values=radius)
    assert (time.perf_counter() - t0) / 5 < 0.3


def test_force_chains_draw_the_contacts_that_pull_apart(pile, tmp_path, monkeypatch):
    """A contact whose force pulls its disks together (cohesion, docs/MODEL.md 3.10) is drawn
    in the pull colour on the compressive contacts' scale, and counted in the title; a dry
    pile has none, and its picture is drawn in black alone."""
    from matplotlib.collections import LineCollection

    from taichi_dem.analysis.network import contact_pulls
    from taichi_dem.render import figures

    shown = []
    monkeypatch.setattr(figures, "_save", lambda fig, path: shown.append(fig) or path)
    assert not contact_pulls(pile).any()
    save_force_chains(pile, tmp_path / "dry.png")
    dry = [c for c in shown[0].axes[0].collections if isinstance(c, LineCollection)]
    assert len(dry) == 1 and "pull" not in shown[0].axes[0].get_title()
    wet = dict(pile)
    wet["contact_force"] = pile["contact_force"].copy()
    wet["contact_force"][:5] *= -1.0  # five pairs now pull
    wet["wall_force"] = pile["wall_force"].copy()
    wet["wall_force"][:2] *= -1.0  # and two wall contacts
    assert contact_pulls(wet).sum() == 7
    save_force_chains(wet, tmp_path / "wet.png")
    ax = shown[1].axes[0]
    push, pull = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert "7 pull (red)" in ax.get_title()
    assert np.allclose(pull.get_colors()[0][:3], to_rgb(figures.PULL_COLOUR))
    drawn = np.asarray(pull.get_linewidths()) > 0
    assert drawn.sum() == 7 and not (np.asarray(push.get_linewidths())[drawn] > 0).any()
    # one scale for both: the widths add up to the dry picture's
    both = np.asarray(push.get_linewidths()) + np.asarray(pull.get_linewidths())
    assert np.allclose(both, dry[0].get_linewidths())
