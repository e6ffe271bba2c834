"""The window-free controller of the interactive app: each control has its physical effect.

Two tiny scenes only (48 disks on a lattice with 20 spare slots; one disk in a box), so that
the kernels compile twice and come from Taichi's offline cache after that. No display needed.
"""

from pathlib import Path

import numpy as np
import pytest

from taichi_dem import config
from taichi_dem.config import damping_ratio_from_restitution
from taichi_dem.core.errors import ConfigError
from taichi_dem.interactive import Controller, contact_pressure
from taichi_dem.interactive.window import KEYMAP, KEYS, Input, apply_action, read_script

from .helpers import disks, scene

ROOT = Path(__file__).resolve().parents[1]


SPARE = 20  # parked slots of the lattice scene (its capacity for pouring)
DISK_BOX = (0.4, 0.2)  # m, the one-disk scene's box


def lattice_cfg():
    """A small pile: the small preset's disks on an 8 x 6 lattice (48 disks)."""
    return config.preset("small").replace(packing={"n_columns": 8, "n_rows": 6})


def lattice(rt, tmp_path, steps_per_frame):
    return Controller(lattice_cfg(), rt, spare=SPARE, steps_per_frame=steps_per_frame,
                      out_dir=tmp_path / "out")


def one_disk(rt, tmp_path, cfg, pos, vel=None, steps_per_frame=200):
    start = disks([pos], vel=None if vel is None else [vel], box=DISK_BOX)
    return Controller(cfg, rt, spare=0, steps_per_frame=steps_per_frame, disks=start,
                      out_dir=tmp_path / "out")


def centre_of_mass_x(ctl):
    v = ctl.view()
    m = v["radius"] ** 3
    return float(np.sum(m * v["pos"][:, 0]) / m.sum())


def test_tilt_moves_the_pile_sideways_and_reset_is_exact(rt, tmp_path):
    """Gravity tilted towards +x piles the disks against the right wall, towards -x against
    the left; reset brings back the initial disks bit for bit (same steps, same state)."""
    ctl = lattice(rt, tmp_path, 500)
    com = {}
    for tilt in (0.0, 30.0, -30.0):
        ctl.reset()
        ctl.set_tilt(tilt)
        for _ in range(60):  # 0.15 s: the lattice has landed
            ctl.frame()
        com[tilt] = centre_of_mass_x(ctl)
    width = ctl.box[0]
    assert com[30.0] > com[0.0] + 0.04 * width
    assert com[-30.0] < com[0.0] - 0.04 * width
    assert ctl.tilt == -30.0 and ctl.sim.gravity[0] < 0  # the setting survived the resets
    runs = []
    for _ in range(2):
        ctl.reset()
        for _ in range(4):
            ctl.frame()
        runs.append(ctl.sim.state.pos.to_numpy())
    np.testing.assert_array_equal(runs[0], runs[1])
    assert ctl.sim.step == 2000


def test_pour_fills_the_capacity_then_refuses_with_a_message(rt, tmp_path):
    ctl = lattice(rt, tmp_path, 200)
    n0 = ctl.status().n
    x, y = 0.5 * ctl.box[0], 0.8 * ctl.box[1]  # empty space above the lattice
    assert ctl.pour(x, y) == 7 and ctl.pour(x, y) == 7
    assert ctl.status().n == n0 + 14
    assert ctl.pour(x, y) == 6  # only 6 slots left
    assert "capacity reached" in ctl.message
    assert ctl.pour(x, y) == 0
    assert ctl.message.startswith("pour refused") and "spare" in ctl.message
    v = ctl.view()
    d = np.linalg.norm(v["pos"][:, None] - v["pos"][None], axis=2) + np.eye(len(v["pos"]))
    assert np.all(d >= v["radius"][:, None] + v["radius"][None] - 1e-12)  # no overlap
    top_before = v["pos"][:, 1].max()
    for _ in range(60):  # 60 ms: 18 mm of free fall
        ctl.frame()
    assert ctl.error is None and ctl.status().n == n0 + SPARE
    assert ctl.view()["pos"][:, 1].max() < top_before - 0.01  # the poured disks fall


def test_pour_draws_the_scenes_size_distribution(rt, tmp_path):
    """A polydisperse scene pours disks of its own distribution, within its drawn radii (the
    contact table is sized for them). Uniform 16 to 18 mm: the lattice scene's kernels."""
    cfg = lattice_cfg().replace(packing={"sizes": "uniform", "d_min": 0.016, "d_max": 0.018})
    ctl = Controller(cfg, rt, spare=SPARE, steps_per_frame=200, out_dir=tmp_path / "out")
    n0 = ctl.status().n
    assert ctl.pour(0.5 * ctl.box[0], 0.8 * ctl.box[1]) == 7
    poured = ctl.view()["radius"][n0:]
    assert len(np.unique(poured)) == 7  # not the bidisperse pair
    assert np.all((poured >= ctl.r_min) & (poured <= ctl.r_max))


def test_drag_pulls_the_grabbed_disk_to_the_cursor(rt, tmp_path):
    ctl = lattice(rt, tmp_path, 500)
    for _ in range(100):  # 0.25 s: landed
        ctl.frame()
    ctl.set_steps_per_frame(200)
    st = ctl.sim.state
    top = int(np.argmax(np.where(st.active.to_numpy() == 1, st.pos.to_numpy()[:, 1], -1.0)))
    x, y = st.pos[top].to_numpy()
    assert ctl.grab(x, y) == top
    target = np.array([x, y + 0.05])  # lift it 5 cm, into empty space
    ctl.drag_to(*target)
    others = np.delete(np.arange(ctl.sim.n), top)
    rest = st.pos.to_numpy()[others]
    for _ in range(60):  # 60 ms: 25 at the servo's top speed, 2 m/s, then it settles
        ctl.frame()
    assert np.linalg.norm(st.pos[top].to_numpy() - target) < 0.05 * 0.1  # within 5 mm
    assert abs(st.vel[top].to_numpy()).max() < 0.05  # held there, not oscillating
    assert np.abs(st.pos.to_numpy()[others] - rest).max() < 0.02  # the pile stays
    ctl.release()
    assert ctl.grabbed is None and np.all(st.ext_force.to_numpy() == 0)
    for _ in range(60):  # 60 ms: 18 mm of free fall
        ctl.frame()
    assert st.pos[top].to_numpy()[1] < target[1] - 0.01  # it falls back


def test_friction_changes_mid_run_without_recompiling(rt, tmp_path):
    """A disk sliding on the floor keeps its speed with mu = 0; set mu = 0.5 on the compiled
    kernels and it ends up rolling at 5/7 of the speed (a solid sphere's inertia)."""
    r, v0 = 0.008, 1.0
    cfg = scene(material={"mu": 0.0, "mu_wall": 0.0}, run={"gravity": 9.81})
    ctl = one_disk(rt, tmp_path, cfg, [0.03, r * (1 - 1e-6)], [v0, 0.0])
    for _ in range(20):
        ctl.frame()
    assert ctl.sim.state.vel[0].to_numpy()[0] == pytest.approx(v0, rel=1e-9)
    ctl.set_friction(0.5)
    assert ctl.sim.material.mu == ctl.sim.material.mu_wall == 0.5
    for _ in range(100):  # 0.1 s; rolling after 2 v0 / (7 mu g) = 0.058 s
        ctl.frame()
    vx = ctl.sim.state.vel[0].to_numpy()[0]
    assert vx == pytest.approx(5 / 7 * v0, rel=0.01)
    assert ctl.sim.state.omega[0] == pytest.approx(-vx / r, rel=0.01)


def test_restitution_slider_sets_the_damping_ratio_and_the_bounce(rt, tmp_path):
    r, h0 = 0.008, 0.02
    ctl = one_disk(rt, tmp_path, scene(run={"gravity": 9.81}), [0.05, r + h0],
                   steps_per_frame=40)
    apex = {}
    for e in (0.8, 0.3):
        ctl.reset()
        ctl.set_restitution(e)
        assert ctl.sim.material.zeta_n == damping_ratio_from_restitution(e)
        heights, landed = [], False
        for _ in range(700):  # 140 ms: the fall (64 ms) and the rise of the first bounce
            ctl.frame()
            # The impact lasts ~10 steps, inside one frame: it shows as vy turning positive.
            landed = landed or ctl.sim.state.vel[0].to_numpy()[1] > 0
            if landed:
                heights.append(ctl.sim.state.pos[0].to_numpy()[1] - r)
        apex[e] = max(heights) / h0
    assert 0.55 < apex[0.8] < 0.8  # ~ e^2 = 0.64 (the force clamp adds a little)
    assert apex[0.3] < 0.2


def test_pause_single_step_speed_and_status(rt, tmp_path):
    ctl = lattice(rt, tmp_path, 100)
    ctl.frame()
    assert ctl.sim.step == 100
    ctl.toggle_pause()
    ctl.frame()
    assert ctl.sim.step == 100
    ctl.single_step()
    assert ctl.paused and ctl.sim.step == 200
    ctl.faster()
    assert ctl.steps_per_frame == 200
    ctl.slower()
    ctl.slower()
    assert ctl.steps_per_frame == 50
    with pytest.raises(ConfigError, match="steps per frame"):
        ctl.set_steps_per_frame(0)
    line = ctl.status().line()
    for word in ("N 48", "t 0.0010 s", "steps/s", "frames/s", "KE", "PAUSED"):
        assert word in line


def test_colour_modes_and_the_overlay(rt, tmp_path):
    """Pressure grows with depth in a settled column; the overlay is contact_segments."""
    from taichi_dem.analysis.network import contact_segments

    ctl = lattice(rt, tmp_path, 1000)
    for _ in range(200):  # 1 s: settled
        ctl.frame()
    assert ctl.colour_mode == "size" and ctl.view()["segments"] is None
    ctl.cycle_colour()
    assert ctl.view()["vmax"] == 1.0  # speed scale, m/s
    ctl.cycle_colour()
    ctl.toggle_overlay()
    v = ctl.view()
    snap = ctl.sim.snapshot()
    np.testing.assert_array_equal(v["values"], contact_pressure(snap))
    low, high = v["pos"][:, 1] < np.median(v["pos"][:, 1]), v["pos"][:, 1] > np.median(
        v["pos"][:, 1])
    assert v["values"][low].mean() > 1.5 * v["values"][high].mean()
    p0, p1, f = contact_segments(snap)
    np.testing.assert_array_equal(v["segments"][2], f)
    assert len(f) == len(snap["contact_i"]) + len(snap["wall_contact_i"]) > 10


def test_colour_values_by_hand_and_an_unknown_mode_refused():
    """Size is the radius on the scene's range, speed |v| on 0 - 1 m/s; a mode the window
    does not offer is an error, not a silent pressure map."""
    from taichi_dem.interactive.view import colour_values

    snap = {"radius": np.array([0.004, 0.0045]), "vel": np.array([[0.3, 0.4], [0.0, -2.0]])}
    values, lo, hi = colour_values(snap, "size", (0.004, 0.0045))
    np.testing.assert_array_equal(values, snap["radius"])
    assert (lo, hi) == (0.004, 0.0045 + 1e-12)
    values, lo, hi = colour_values(snap, "speed", (0.004, 0.0045))
    np.testing.assert_allclose(values, [0.5, 2.0])
    assert (lo, hi) == (0.0, 1.0)
    with pytest.raises(ValueError, match="colour mode 'spin'"):
        colour_values(snap, "spin", (0.004, 0.0045))


def test_lost_disks_are_parked_and_counted(rt, tmp_path):
    """The controller's side of the orifice, with no engine support needed: a disk below the
    floor (as if it had fallen through) is parked, counted and its slot reusable; a disk at
    the domain top is removed with a message instead of stopping the run."""
    ctl = lattice(rt, tmp_path, 100)
    free = ctl.sim.free_slots()[:2]
    r = ctl.r_max
    ctl.sim.activate(free[:1], [[0.05, -3 * r]])
    ctl.sim.activate(free[1:], [[0.05, ctl.box[1] - r]])
    ctl._active[free] = True  # as pour() records its disks
    assert ctl.remove_lost() == 2
    assert ctl.drained == 1 and ctl.escaped == 1 and "top" in ctl.message
    assert set(free) <= set(ctl.sim.free_slots()) and len(ctl.sim.free_slots()) == SPARE
    ctl.frame()
    assert ctl.error is None and ctl.status().n == ctl.n_scene


def test_orifice_lets_disks_leave_cleanly(rt, tmp_path):
    """A silo discharge: with a gap in the floor the disks above it fall out and are removed
    (parked, counted, slots free), the run goes on, closing the gap stops the flow."""
    ctl = lattice(rt, tmp_path, 500)
    for _ in range(100):
        ctl.frame()
    ctl.open_orifice()
    x0, x1 = ctl.orifice
    assert x1 - x0 == pytest.approx(12 * ctl.r_max)
    for _ in range(200):  # 0.5 s
        ctl.frame()
    assert ctl.error is None
    assert ctl.drained > 5
    n = ctl.status().n
    assert n == ctl.n_scene - ctl.drained == len(ctl.sim.snapshot()["pos"])
    assert len(ctl.sim.free_slots()) == SPARE + ctl.drained
    assert ctl.view()["pos"][:, 1].min() > -2 * ctl.r_max
    ctl.close_orifice()  # disks caught in the gap are removed with the others
    n = ctl.status().n
    for _ in range(100):
        ctl.frame()
    assert ctl.status().n == n and ctl.error is None


def test_screenshots_and_movies_are_numbered_files(rt, tmp_path):
    import imageio.v2 as imageio

    ctl = lattice(rt, tmp_path, 100)
    assert ctl.screenshot_path() == tmp_path / "out" / "screenshot_001.png"
    ctl.toggle_recording()
    assert ctl.recording and ctl.status().recording
    for k in range(3):
        ctl.add_movie_frame(np.full((64, 80, 3), 60 * k, np.uint8))
    ctl.toggle_recording()
    assert "3 frames" in ctl.message
    frames = imageio.mimread(tmp_path / "out" / "movie_001.mp4")
    assert len(frames) == 3 and frames[0].shape[:2] == (64, 80)


def test_input_maps_events_and_scripts_onto_the_controller(rt, tmp_path):
    """The window's event mapping, without a window: a press on a disk drags it, a press on
    empty space pours (and keeps pouring while held); keys and sliders; script parsing."""
    ctl = lattice(rt, tmp_path, 100)
    inp = Input(ctl)
    x, y = ctl.sim.state.pos[5].to_numpy()
    inp.press((x, y))
    assert inp.mode == "drag" and ctl.grabbed == 5
    inp.move((x + 0.01, y + 0.02))
    assert ctl.target == pytest.approx((x + 0.01, y + 0.02))
    inp.release()
    assert ctl.grabbed is None
    n = ctl.status().n
    inp.press((0.5 * ctl.box[0], 0.8 * ctl.box[1]))
    assert inp.mode == "pour" and ctl.status().n == n + 7
    for _ in range(6):
        inp.tick()
    assert ctl.status().n == n + 14  # held: a second pour
    inp.release()
    for name, check in (("space", lambda: ctl.paused), ("f", lambda: ctl.overlay),
                        ("c", lambda: ctl.colour_mode == "speed"),
                        ("Right", lambda: ctl.tilt == 5.0), ("h", lambda: not inp.help)):
        assert inp.key(name) and check(), name
    assert not inp.key("F13")
    script = read_script("# demo\n0 key f\n3 set friction 0.7\n3 press 0.05 0.1\n5 release\n")
    assert script == {0: [["key", "f"]], 3: [["set", "friction", "0.7"],
                                              ["press", "0.05", "0.1"]], 5: [["release"]]}
    apply_action(inp, ["set", "friction", "0.7"])
    assert ctl.sim.material.mu == 0.7
    with pytest.raises(ConfigError, match="script line 1"):
        read_script("soon key f")
    with pytest.raises(ConfigError, match="unknown setting"):
        inp.set("gravity", 1.0)
    assert set(KEYMAP.values()) <= {m for m in dir(Input) if not m.startswith("_")}


def test_the_docs_list_every_control():
    text = (ROOT / "docs" / "INTERACTIVE.md").read_text()
    for key, what in KEYS:
        assert f"| `{key}` | {what} |" in text, key
