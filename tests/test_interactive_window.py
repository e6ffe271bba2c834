"""The interactive app end to end: a real GGUI window under Xvfb with a software Vulkan,
driven by a script; offscreen with no display; the ti.GUI fallback without Vulkan; the
message with no display at all. Each run is a subprocess on a tiny scene."""

import glob
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
APP = ROOT / "apps" / "interactive.py"
SIZE = (960, 640)
PANEL_PX, STATUS_PX = 360, 22  # taichi_dem.interactive.window's layout
ICD_DIRS = ("/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d")

# Columns of equal disks touching from the start (pitch = diameter, at rest): the weight
# loads them from the first step, so chains and a pressure gradient show within frames.
SCENE = """preset = "small"
name = "window_test"
[packing]
n_columns = 12
n_rows = 10
d_small = 0.018
pitch_factor = 1.0
max_initial_speed = 0.0
[run]
steps = 1000
"""
BOX = (0.216, 0.27)  # m: 12 columns of 18 mm; the domain top at 1.5 x the lattice height
# FRAME ACTION ARGS (world coordinates in m).
SCRIPT = """
0 key f             # force chains on
0 key c             # colour by speed
1 key c             # ... by contact pressure
4 press 0.117 0.171 # a disk in the top row: drag it up
5 move 0.13 0.22
12 release
14 press 0.05 0.22  # empty space: pour
16 release
18 set tilt 10
20 set friction 0.6
22 key o           # the orifice: a message until the engine has it, never a crash
24 key space       # pause
25 key n          # single step
26 key space       # resume
28 key p           # screenshot into --out
"""


def software_vulkan() -> bool:
    return bool(os.environ.get("VK_ICD_FILENAMES")) or any(
        glob.glob(os.path.join(d, "*.json")) for d in ICD_DIRS)


@pytest.fixture(scope="module")
def xvfb():
    """A virtual X display for this module's tests (skipped where Xvfb is missing)."""
    exe = shutil.which("Xvfb")
    if exe is None:
        pytest.skip("Xvfb not found (Debian: apt-get install xvfb)")
    read, write = os.pipe()
    proc = subprocess.Popen([exe, "-displayfd", str(write), "-screen", "0", "1280x1024x24",
                             "-nolisten", "tcp"], pass_fds=(write,),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write)
    with os.fdopen(read) as fh:
        number = fh.readline().strip()
    if not number:
        proc.kill()
        pytest.skip("Xvfb did not start")
    yield f":{number}"
    proc.terminate()
    proc.wait(timeout=10)


def run_app(tmp_path, *args, display=None, env_extra=None, frames=32):
    (tmp_path / "scene.toml").write_text(SCENE)
    (tmp_path / "script.txt").write_text(SCRIPT)
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    if display:
        env["DISPLAY"] = display
    env.update(env_extra or {})
    cmd = [sys.executable, str(APP), "--scene", str(tmp_path / "scene.toml"), "--frames",
           str(frames), "--size", f"{SIZE[0]}x{SIZE[1]}", "--steps-per-frame", "300",
           "--spare", "40", "--out", str(tmp_path / "out"), *args]
    # cwd: GGUI's ImGui writes imgui.ini into the working folder.
    return subprocess.run(cmd, capture_output=True, text=True, timeout=240, cwd=tmp_path,
                          env=env)


def box_pixels(image):
    """The inside of the box (walls excluded) as drawn by the window's view."""
    from taichi_dem.render.ggui import box_view

    view = box_view(SIZE, BOX, (PANEL_PX, STATUS_PX, SIZE[0] - PANEL_PX, SIZE[1] - STATUS_PX))
    (x0, y0), (x1, y1) = view.to_px([[0.0, 0.0], BOX])
    rows = slice(SIZE[1] - int(y1) + 6, SIZE[1] - int(y0) - 6)  # image rows count downwards
    return image[rows, int(x0) + 6: int(x1) - 6]


def check_frame(path, chains=True, panel=True, gradient=False):
    """Pixel statistics of a window image: disks cover a good part of the box; force chains
    (near-black pixels inside the box, walls excluded); with ``gradient`` (colour by
    pressure) the bottom of the pile has another colour than its top; the ImGui help panel
    (dark) on the left."""
    import imageio.v2 as imageio

    image = imageio.imread(path)[..., :3]
    assert image.shape == (SIZE[1], SIZE[0], 3)
    inside = box_pixels(image).astype(int)
    box = inside.reshape(-1, 3)
    white = np.all(box > 245, axis=1)
    dark = np.all(box < 40, axis=1)
    coloured = ~white & ~dark
    # 120 disks (+7 poured) of 18 mm cover ~55 % of the 0.216 m x 0.27 m box.
    assert 0.3 < coloured.mean() < 0.8, coloured.mean()
    if chains:
        assert dark.mean() > 0.005, dark.mean()
    if gradient:  # the lattice fills the lowest 2/3 of the box: compare its bottom and top
        h = inside.shape[0]
        bottom, top = inside[int(0.85 * h):], inside[int(0.4 * h): int(0.5 * h)]
        assert np.abs(bottom.mean(axis=(0, 1)) - top.mean(axis=(0, 1))).max() > 20
    if panel:
        left = image[40: SIZE[1] // 2, : PANEL_PX - 10].reshape(-1, 3)
        assert np.mean(np.all(left < 60, axis=1)) > 0.5  # the ImGui panel's dark background
    return image


def test_window_under_xvfb_with_software_vulkan(xvfb, tmp_path):
    if not software_vulkan():
        pytest.skip("no Vulkan driver found (Debian: apt-get install mesa-vulkan-drivers)")
    shot = tmp_path / "shot.png"
    done = run_app(tmp_path, "--script", str(tmp_path / "script.txt"), "--screenshot",
                   str(shot), display=xvfb)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "window: GGUIFront\n" in done.stdout  # the real window, not the fallback
    assert "frames=32 " in done.stdout and "n=127" in done.stdout  # 120 + 7 poured
    check_frame(shot, gradient=True)
    check_frame(tmp_path / "out" / "screenshot_001.png")  # the 'p' key at frame 28


def test_offscreen_needs_no_display(tmp_path):
    if not software_vulkan():
        pytest.skip("no Vulkan driver found (Debian: apt-get install mesa-vulkan-drivers)")
    script = tmp_path / "rec.txt"
    script.write_text("0 key m\n0 key f\n9 key m\n")
    shot = tmp_path / "off.png"
    done = run_app(tmp_path, "--offscreen", "--script", str(script), "--screenshot", str(shot),
                   frames=12)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "(offscreen)" in done.stdout
    check_frame(shot)
    import imageio.v2 as imageio

    movie = imageio.mimread(tmp_path / "out" / "movie_001.mp4", memtest=False)
    assert len(movie) == 9 and movie[0].shape[:2] == (SIZE[1], SIZE[0])


def test_legacy_window_where_vulkan_is_missing(xvfb, tmp_path):
    shot = tmp_path / "legacy.png"
    done = run_app(tmp_path, "--overlay", "--colour", "pressure", "--screenshot", str(shot),
                   display=xvfb, env_extra={"VK_ICD_FILENAMES": str(tmp_path / "none.json")},
                   frames=16)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "mesa-vulkan-drivers" in done.stdout and "window: LegacyFront" in done.stdout
    check_frame(shot, panel=False, gradient=True)


def test_no_display_says_so_and_points_to_deposit(tmp_path):
    done = run_app(tmp_path, frames=1)
    assert done.returncode == 4
    assert done.stderr.startswith("error: no display") and "taichi-dem deposit" in done.stderr
    assert "--offscreen" in done.stderr
