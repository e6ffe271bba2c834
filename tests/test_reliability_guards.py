"""Run-time guards: NaN or infinite state, overlaps beyond a fraction of the radius, disks
escaping the domain and contact-slot overflow stop the run with a message naming the likely
cause; the app says where the last good checkpoint is and writes no NaN output."""

import re

import numpy as np
import pytest

from taichi_dem.core.errors import SimulationError
from taichi_dem.engine.checkpoint import restore_checkpoint, save_checkpoint
from taichi_dem.engine.simulation import Simulation
from taichi_dem.files import io

from .helpers import disks, scene
from .test_reliability_scenes import run_app, write_scene


def test_unstable_scene_stops_with_the_guard_message_and_names_the_checkpoint(tmp_path):
    """dt = 1.7 dt_crit, forced: the app exits 3 with the guard's message alone, names the
    last good checkpoint (which loads, with finite state), and writes no final.npz."""
    path = write_scene(tmp_path, steps=6000, frames=3, name="unstable.toml",
                       run_extra="allow_unstable_dt = true")
    path.write_text(path.read_text().replace("dt = 5e-5", "dt = 2.5e-4")
                    .replace("check_every = 500", "check_every = 100"))
    out = tmp_path / "run"
    done = run_app("--scene", path, "--out", out, "--checkpoint-every", "100")
    assert done.returncode == 3, done.stderr
    assert "Traceback" not in done.stderr
    assert "ABOVE the critical step: forced by run.allow_unstable_dt" in done.stdout
    err = done.stderr.strip()
    assert err.count("\n") == 0 and err.startswith("error: step ")
    assert "dt/dt_crit = 1.69" in err and "too large for the stiffness" in err
    ck_path = out / "checkpoint.npz"
    assert f"the last good checkpoint is {ck_path} (step " in err
    named = int(err.split(f"{ck_path} (step ")[1].split(")")[0])
    ck = io.load_checkpoint(ck_path)
    assert int(ck["step"]) == named and named < 6000
    assert np.isfinite(ck["pos"]).all() and np.isfinite(ck["vel"]).all()
    assert not (out / "final.npz").exists() and not (out / "summary.json").exists()


def test_nan_escape_and_overlap_guards_name_the_cause(rt, tmp_path):
    """One simulation (one compile), restored from a checkpoint before each fault: the guard
    is one reduction per chunk; a NaN velocity, a disk shot out of the box and a disk pressed
    into the floor each stop the run with their cause."""
    cfg = scene(run={"dt": 1e-6}, numerics={"check_every": 500})
    r = 0.008
    sim = Simulation(cfg, rt, disks([[0.3, 0.3], [0.6, r]]))
    ck = io.load_checkpoint(save_checkpoint(tmp_path / "ck.npz", sim))
    calls = []
    real = sim.guard
    sim.guard = lambda: calls.append(sim.step) or real()
    sim.run(3000)
    assert calls == [500, 1000, 1500, 2000, 2500, 3000]  # never per step

    def fault(field, index, value):
        restore_checkpoint(sim, ck)
        a = getattr(sim.state, field).to_numpy()
        a[sim.slots_of([index])[0]] = value  # the fields are in memory order (sorted by cell)
        getattr(sim.state, field).from_numpy(a)
        with pytest.raises(SimulationError) as err:
            sim.run(3000)
        msg = str(err.value)
        assert msg.startswith("step ") and "dt/dt_crit = " in msg
        return msg

    msg = fault("vel", 0, np.nan)
    assert "NaN or infinite" in msg or "not a number" in msg
    msg = fault("vel", 0, (0.0, 1e4))
    assert "disk 0 left the gridded domain" in msg and "packing.box_height" in msg
    # 4e4 N on a floor of k_wall = 1e7 N/m: an overlap of half the radius at rest.
    msg = fault("ext_force", 1, (0.0, -0.5 * r * 1e7))
    assert re.search(r"overlap reached 0\.\d+ of a radius \(limit numerics\.max_overlap_ratio "
                     r"= 0\.1\); the contacts are too soft", msg), msg


def test_contact_slot_overflow_names_the_setting(rt):
    cfg = scene(numerics={"contact_slots": 1})
    r = 0.008
    # Disk 0 touches four others, whatever the table lists (all partners, or those j > i).
    cross = [[0.3, 0.3], [0.3 - 2 * r, 0.3], [0.3 + 2 * r, 0.3], [0.3, 0.3 - 2 * r],
             [0.3, 0.3 + 2 * r]]
    with pytest.raises(SimulationError, match=r"more .* than numerics\.contact_slots.*"
                                              r"raise numerics\.contact_slots \(now 1\)"):
        sim = Simulation(cfg, rt, disks(cross))
        sim.run(10)
