"""taichi_dem.api and the Simulation's public face (docs/API.md): bad input through the API
raises the TOML path's ConfigError messages; walls by name (unknown names listed, motion
against the analytic plane, servo targets, place); the state view in id order after the
cell sort renumbered the slots; run's callback cadence and its early stop; frames written
with one call and read back by id; pouring into parked slots; the two apps' wall accesses.

The scenes share the doc scripts' box (0.2 x 0.4 m) and largest radius (9 mm), so they
reuse the kernels tests/test_api_docs.py compiles (with and without a moving lid).
"""

import subprocess
import sys

import numpy as np
import pytest

import taichi_dem.api as dem
from taichi_dem.config import loads_toml
from taichi_dem.study import biaxial, wall_friction

BOX = (0.2, 0.4)
LID = {"wall": "top", "position": 0.39, "motion": "velocity"}


def _lattice(n_columns=10, n_rows=10, pitch=0.02, y0=0.01):
    """The piston script's disks: 100 slots, radii 7 and 9 mm, as every doc script has."""
    col, row = np.meshgrid(np.arange(n_columns), np.arange(n_rows))
    pos = np.stack([(col.ravel() + 0.5) * pitch, y0 + row.ravel() * pitch], axis=1)
    radius = np.where((col + row).ravel() % 2, 0.007, 0.009)
    return pos, radius


def test_importing_the_api_starts_no_taichi():
    code = "import sys, taichi_dem.api; print('taichi' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    assert done.stdout.strip() == "False"


def _message(call) -> str:
    with pytest.raises(dem.ConfigError) as err:
        call()
    text = str(err.value)
    assert "\n" not in text
    return text


def test_bad_input_raises_the_toml_paths_messages():
    pos, radius = _lattice()
    toml = _message(lambda: loads_toml("[material]\nmu_wal = 0.5\n"))
    assert _message(lambda: dem.scene(pos, radius, BOX, material={"mu_wal": 0.5})) == toml
    toml = _message(lambda: loads_toml('[[walls]]\nwall = "lid"\n'))
    assert _message(lambda: dem.scene(pos, radius, BOX, walls=[{"wall": "lid"}])) == toml
    assert "did you mean 'mu_wall'" in _message(
        lambda: dem.scene(pos, radius, BOX, material={"mu_wal": 0.5}))
    bad = radius.copy()
    bad[3] = -1e-3
    assert _message(lambda: dem.scene(pos, bad, BOX)) == (
        "disks from arrays row 3: radius = -0.001 must be > 0 m")
    assert "pos has shape (20, 3)" in _message(lambda: dem.scene(np.zeros((20, 3)), 0.008,
                                                                 BOX))
    assert "vel has shape (2, 2), needs (100, 2)" in _message(
        lambda: dem.scene(pos, radius, BOX, vel=np.zeros((2, 2))))
    close = pos.copy()
    close[1] = close[0] + [0.01, 0.0]
    assert _message(lambda: dem.scene(close, radius, BOX)).startswith(
        "initial disks 0 and 1 overlap")
    assert "lies outside the box" in _message(lambda: dem.scene(pos, radius, (0.05, 0.4)))
    assert "the lid" in _message(lambda: dem.scene(
        pos, radius, BOX, walls=[{**LID, "position": 0.05}]))


def test_walls_by_name_move_servo_and_place(rt):
    """The lid scene of docs/API.md's piston: names, the unknown ones, the biaxial study's
    geometry and targets read by name, a wall moved at v (its plane at v t to round-off),
    servoed (WallSpec's checks and defaults), stopped and placed."""
    pos, radius = _lattice()
    sim = dem.simulation(dem.scene(pos, radius, BOX, walls=[LID]), rt)
    assert sim.wall_names == ("left", "right", "bottom", "top")
    assert _message(lambda: sim.wall("lid")) == (
        "wall = 'lid': not a wall of this scene; its walls are left, right, bottom, top")
    assert "did you mean 'left'" in _message(lambda: sim.wall("lef"))
    b = biaxial.Biaxial(confining=100.0)
    forces, w, h = biaxial._retarget(sim, b, ("left", "right", "top"))
    assert (w, h) == (0.2, 0.39) and set(forces) == set(sim.wall_names)
    assert sim.wall("top").servo_target == pytest.approx(100.0 * 0.2)
    assert sim.wall("left").servo_target == pytest.approx(100.0 * 0.39)
    for name in sim.wall_names:
        sim.wall(name).stop()
    lid = sim.wall("top")
    assert lid.position == 0.39 and lid.force == 0.0 and lid.servo_target is None
    v, dt = -0.05, sim.cfg.run.dt
    lid.move((0.0, v))
    sim.advance(1000)  # the plane moves by v dt every step: 1000 of them
    assert lid.position == pytest.approx(0.39 + 1000 * v * dt, abs=1e-12)
    assert lid.velocity.tolist() == [0.0, v]
    lid.servo(5.0, gain=1e-5)
    assert lid.servo_target == 5.0
    assert sim.servo.control[lid.id].gain == 1e-5
    assert sim.servo.control[lid.id].max_speed == 0.1  # WallSpec's default
    assert "walls.target_force = -1.0: must be > 0" in _message(lambda: lid.servo(-1.0))
    lid.stop()
    assert lid.servo_target is None and lid.velocity.tolist() == [0.0, 0.0]
    floor = sim.wall("bottom")
    floor.place(-1e-4)
    assert floor.position == -1e-4 and floor.origin.tolist() == [0.0, -1e-4]
    assert "must be a finite number" in _message(lambda: floor.place(float("nan")))
    assert "pair [vx, vy]" in _message(lambda: lid.move(1.0))


def test_a_row_at_rest_its_view_by_id_callbacks_pours_and_frames(rt, tmp_path):
    """One plain box (the doc's pile, pour and gravity scenes' kernels) for the rest:

    - a row of disks placed on the floor comes to rest: the floor force is m g (1e-6);
    - the row is given in no cell order, so the cell sort renumbers the slots at once: the
      raw field is in another order, the view in the ids' (the input's rows);
    - a fixed box names the missing lid with the fix and refuses motion;
    - run's callback comes every N steps with that step's view; returning True stops it;
    - pour fills parked slots, and refuses more than there are, naming the spare needed;
    - the dump and VTK frames of one call each, read back by id to the last bit;
    - wall_friction.lower_floor moves the floor by Wall.place."""
    radius = np.where(np.arange(10) % 2, 0.007, 0.009)  # + 90 spare: the pour's 100 slots
    pos = np.stack([(np.arange(10) + 0.5) * 0.02, radius], axis=1)
    mix = np.random.default_rng(0).permutation(10)
    pos, radius = pos[mix], radius[mix]
    scene = dem.scene(pos, radius, BOX, material={"gamma_t": 50.0},
                      numerics={"sort_every": 1})
    sim = dem.simulation(scene, rt, spare=90)
    assert not np.array_equal(sim.props.radius.to_numpy()[:10], radius)  # renumbered ...
    view = sim.state_view()
    assert np.array_equal(view.radius[:10], radius)  # ... the view keeps the ids
    assert view.active.tolist() == [True] * 10 + [False] * 90
    weight = float(view.mass[:10].sum()) * 9.81
    seen = []
    res = dem.run(sim, 2000, every=500, callback=lambda step, v: seen.append(
        (step, v.step, int(v.active.sum()))))
    assert seen == [(500, 500, 10), (1000, 1000, 10), (1500, 1500, 10), (2000, 2000, 10)]
    assert res.steps == 2000 and not res.stopped
    assert sim.wall("bottom").force == pytest.approx(weight, rel=1e-6)
    assert sim.wall_forces()["bottom"] == sim.wall("bottom").force
    assert sim.wall("bottom").force_vector[1] == pytest.approx(weight, rel=1e-6)
    assert np.array_equal(sim.state_view().pos[:10], sim.snapshot()["pos"])
    assert _message(lambda: sim.wall("top")).startswith(
        "wall = 'top': not a wall of this scene; its walls are left, right, bottom (this "
        "scene has no lid")
    assert "compiled no moving walls" in _message(lambda: sim.wall("left").move((0.1, 0)))
    stale = sim.state_view()
    res = dem.run(sim, 2000, every=250, callback=lambda step, v: step >= 2500)
    assert res.stopped and res.steps == 500 and sim.step == 2500
    with pytest.raises(RuntimeError, match="a state view of step 2000 read at step 2500"):
        stale.pos  # noqa: B018
    assert dem.run(sim, 100).steps == 100  # the stop it asked for is gone
    ids = dem.pour(sim, [[0.05, 0.1], [0.15, 0.1]], radius=0.008)
    assert ids.tolist() == [10, 11]
    assert sim.state_view().active.sum() == 12
    assert "89 disks asked, 88 parked slots free; build the simulation with spare >= 91" \
        in _message(lambda: dem.pour(sim, np.zeros((89, 2))))
    paths = dem.write_dump(sim, tmp_path / "frames")
    vtp = dem.write_vtk(sim, tmp_path / "frames")
    assert [p.name for p in paths] == ["dump.particles.0000002600.txt",
                                       "dump.contacts.0000002600.txt"]
    assert vtp.name == "frame.0000002600.vtp"
    assert (tmp_path / "frames" / "trajectory.pvd").exists()
    from taichi_dem.interop.lammps_dump import read_frame

    c = read_frame(paths[0]).columns
    view = sim.state_view()
    on = np.flatnonzero(view.active)
    assert c["id"].tolist() == (on + 1).tolist()  # LAMMPS's ids: our ids + 1
    assert np.array_equal(np.stack([c["x"], c["y"]], axis=1), view.pos[on])  # 17 digits
    assert np.array_equal(c["radius"], view.radius[on])
    seen = []
    dem.run(sim, 300, every=200, callback=lambda step, v: seen.append((step, v.step)))
    assert seen == [(2800, 2800), (2900, 2900)]  # the cadence from step 0, then the end
    dem.run(sim, 50, callback=lambda step, v: seen.append((step, v.step)))
    assert seen[-1] == (2950, 2950)  # every = 0: the end only
    wall_friction.lower_floor(sim, depth=2e-5, steps=40, pieces=4, max_settle_steps=0,
                              log=lambda m: None)
    assert sim.wall("bottom").position == pytest.approx(-2e-5, abs=1e-18)


def test_an_external_force_by_id_takes_its_disks_weight_off_the_floor(rt):
    """sim.set_external_force (the window's mouse spring): the resting row of the test above
    (renumbered by the cell sort), disk 3 given an upward force of its own weight by id
    leaves the floor, which then carries the other nine, m g to 1e-6; bad ids and forces
    are refused; clear_external_forces removes it."""
    radius = np.where(np.arange(10) % 2, 0.007, 0.009)
    pos = np.stack([(np.arange(10) + 0.5) * 0.02, radius], axis=1)
    mix = np.random.default_rng(0).permutation(10)
    scene = dem.scene(pos[mix], radius[mix], BOX, material={"gamma_t": 50.0},
                      numerics={"sort_every": 1})
    sim = dem.simulation(scene, rt, spare=90)
    dem.run(sim, 2000)
    view = sim.state_view()
    mass, g = view.mass[:10], 9.81
    assert sim.slots_of([3])[0] != 3  # the slot is not the id: the force must go by id
    sim.set_external_force(3, (0.0, mass[3] * g))
    dem.run(sim, 2000)
    assert sim.state_view().pos[3, 1] > radius[mix][3]  # off the floor
    assert sim.wall("bottom").force == pytest.approx((mass.sum() - mass[3]) * g, rel=1e-6)
    with pytest.raises(ValueError, match=r"ids must lie in \[0, 100\), got 100..100"):
        sim.set_external_force(100, (0.0, 1.0))
    with pytest.raises(ValueError, match="must be finite"):
        sim.set_external_force([1, 2], [(0.0, 1.0), (np.nan, 0.0)])
    sim.clear_external_forces()
    assert not sim.state.ext_force.to_numpy().any()


# The engine's parts whose fields are in memory order (or hold the walls' raw planes).
ENGINE_PARTS = {"state", "props", "gear", "table", "grid", "walls", "servo", "order"}
APPS = ("runs", "study", "cli", "trajectory", "api", "interactive", "bench")


def test_the_apps_and_the_deposit_path_use_only_the_public_methods():
    """No module of the apps, the run layer (the CLI's deposit path), the window, the
    benchmarks, the trajectory writers or the API reads or writes a simulation's raw parts
    (``sim.walls.origin``, ``sim.state.pos``...): they go through wall(name), wall_forces(),
    state_view(), snapshot(), set_external_force(), n_builds. Read from the source with ast
    (``sim``, ``s``, ``self.sim``, ``self._sim``)."""
    import ast
    from pathlib import Path

    package = Path(dem.__file__).resolve().parents[1]
    found = []
    for folder in APPS:
        for path in sorted((package / folder).glob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if not (isinstance(node, ast.Attribute) and node.attr in ENGINE_PARTS):
                    continue
                base = node.value
                if (isinstance(base, ast.Name) and base.id in ("sim", "s")) or (
                        isinstance(base, ast.Attribute) and base.attr in ("sim", "_sim")):
                    found.append(f"{folder}/{path.name}:{node.lineno} .{node.attr}")
    assert found == []
