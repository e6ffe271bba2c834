"""GGUI drawing: the offscreen frame renderer of ``apps/deposit.py --renderer ggui`` (disks
to scale, right way up, colours), and the geometry of the force-chain quads.

The renderer tests need a Vulkan driver (a software one will do: mesa-vulkan-drivers), not a
display; they run with the simulation's arch, the CPU (the `rt` fixture).
"""

import glob
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from taichi_dem.core.errors import ConfigError
from taichi_dem.render.ggui import (
    GGUIFrameRenderer,
    View,
    box_view,
    chain_widths,
    colour_map,
    quad_vertices,
    segment_widths,
)

ROOT = Path(__file__).resolve().parents[1]
ICD_DIRS = ("/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d")
needs_vulkan = pytest.mark.skipif(
    not (os.environ.get("VK_ICD_FILENAMES") or any(glob.glob(os.path.join(d, "*.json"))
                                                   for d in ICD_DIRS)),
    reason="no Vulkan driver found (Debian: apt-get install mesa-vulkan-drivers)")


def run_length(row: np.ndarray, start: int) -> int:
    """Length of the run of non-white pixels through ``start`` in a row of RGB pixels."""
    ink = np.any(row < 200, axis=1)
    lo = hi = start
    while lo > 0 and ink[lo - 1]:
        lo -= 1
    while hi < len(ink) - 1 and ink[hi + 1]:
        hi += 1
    return hi - lo + 1


@needs_vulkan
def test_frames_show_the_disks_to_scale_and_upright(rt, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # ImGui writes imgui.ini into the working folder
    box = (0.2, 0.1)
    pos = np.array([[0.05, 0.02], [0.15, 0.05], [0.10, 0.08]])
    radius = np.array([0.01, 0.02, 0.01])
    r = GGUIFrameRenderer(box, radius, frame_size=(401, 240), colour_by="size")
    try:
        image = r.render(pos, np.zeros((3, 2)), 0.125)
        again = r(pos, np.zeros((3, 2)), 0.125)  # deposition.py calls it
    finally:
        r.close()
    assert image.shape == (240, 402, 3) and image.dtype == np.uint8  # even width for mp4
    np.testing.assert_array_equal(image[40:], again[40:])  # (ImGui's label may shade)
    assert np.any(image[:30, :80] < 100)  # the time label, from the first frame on
    view = box_view((402, 240), box)
    px = view.to_px(pos)
    cols, rows = np.round(px[:, 0]).astype(int), np.round(240 - px[:, 1]).astype(int)
    assert rows[0] > rows[1] > rows[2]  # y up in the world, down in the image
    for k in range(3):
        assert run_length(image[rows[k]], cols[k]) == pytest.approx(
            2 * radius[k] * view.scale, abs=2.5)
    small, large = image[rows[0], cols[0]].astype(int), image[rows[1], cols[1]].astype(int)
    want = (colour_map([0.0, 1.0], 0.0, 1.0) * 255).astype(int)  # viridis ends
    assert np.abs(small - want[0]).max() <= 3 and np.abs(large - want[1]).max() <= 3
    assert np.all(image[5, -5] == 255)  # white background (the time label is top left)
    assert np.all(image[-5, 5] == 255)


@needs_vulkan
def test_speed_colours_and_bad_mode(rt, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError, match="colour_by"):
        GGUIFrameRenderer((0.2, 0.1), np.array([0.01]), colour_by="pressure")
    r = GGUIFrameRenderer((0.2, 0.1), np.array([0.01, 0.01]), (200, 120), "speed")
    try:
        image = r(np.array([[0.05, 0.05], [0.15, 0.05]]), np.array([[0.0, 0.0], [1.0, 0.0]]), 0)
    finally:
        r.close()
    view = box_view((200, 120), (0.2, 0.1))
    (c0, y0), (c1, _) = np.round(view.to_px([[0.05, 0.05], [0.15, 0.05]])).astype(int)
    want = (colour_map([0.0, 1.0], 0.0, 1.0) * 255).astype(int)  # 0 and 1 m/s
    assert np.abs(image[120 - y0, c0].astype(int) - want[0]).max() <= 3
    assert np.abs(image[120 - y0, c1].astype(int) - want[1]).max() <= 3


def test_chain_quads_have_the_width_of_their_force():
    res = (200, 100)
    a, b = np.array([[10.0, 20.0], [50.0, 50.0]]), np.array([[110.0, 20.0], [50.0, 90.0]])
    widths = segment_widths([1.0, 2.0], max_width=8.0)
    np.testing.assert_allclose(widths, [4.0, 8.0])  # draw_force_network's rule
    v = quad_vertices(a, b, widths, res).reshape(2, 6, 2) * res
    np.testing.assert_allclose(np.ptp(v[0, :, 1]), 4.0, atol=1e-4)  # horizontal, 4 px high
    np.testing.assert_allclose(np.ptp(v[0, :, 0]), 100.0, atol=1e-4)
    np.testing.assert_allclose(np.ptp(v[1, :, 0]), 8.0, atol=1e-4)  # vertical, 8 px wide
    assert segment_widths([0.0, -1.0], 5.0).tolist() == [0.0, 0.0]  # nothing drawn
    f = np.linspace(0.0, 1.0, 101)
    w = chain_widths(f, 10.0)
    assert w.max() == pytest.approx(10.0) and np.all(np.diff(w) >= 0)  # clipped at the 98 %
    np.testing.assert_allclose(w[:98], 10.0 * f[:98] / np.quantile(f, 0.98))


def test_view_maps_world_canvas_and_back():
    view = View.fit((300, 200), (0.0, 0.0), (0.4, 0.2), viewport=(100, 0, 200, 200),
                    margin_px=10)
    assert view.scale == pytest.approx(450.0)  # (200 - 20) px / 0.4 m
    pts = np.array([[0.0, 0.0], [0.4, 0.2], [0.1, 0.05]])
    np.testing.assert_allclose(view.to_world(view.to_canvas(pts)), pts, atol=1e-12)
    px = view.to_px(pts)
    assert px[0, 0] == pytest.approx(110.0) and px[1, 0] == pytest.approx(290.0)
    assert view.radius_to_canvas(0.02) == pytest.approx(0.02 * 450 / 200)


@needs_vulkan
def test_deposit_app_with_the_ggui_renderer(tmp_path):
    import imageio.v2 as imageio

    out = tmp_path / "run"
    (tmp_path / "tiny.toml").write_text(
        'preset = "small"\n[packing]\nn_columns = 6\nn_rows = 5\n[run]\nsteps = 2000\n')
    cmd = [sys.executable, str(ROOT / "apps" / "deposit.py"), "--scene",
           str(tmp_path / "tiny.toml"), "--frames", "2", "--renderer", "ggui", "--out",
           str(out), "--quiet"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    frames = imageio.mimread(out / "movie.mp4", memtest=False)
    assert len(frames) >= 2
    last = np.asarray(frames[-1])[..., :3]
    ink = np.any(last < 200, axis=2).mean()
    assert 0.01 < ink < 0.5  # 30 disks and the walls on white
