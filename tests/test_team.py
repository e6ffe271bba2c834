"""Team mode (taichi_dem/engine/schedules/team.py): persistent CPU threads met at spin barriers, the
half loop split over them. The physics tests that run in every mode are parametrized with it (grid,
rotation, golden); here what is particular to it."""

import os
import subprocess
import sys
import time
from types import SimpleNamespace

import numpy as np
import pytest
import taichi as ti

from taichi_dem import config
from taichi_dem.core.errors import ConfigError
from taichi_dem.engine.backend import runtime
from taichi_dem.engine.checkpoint import restore_checkpoint, save_checkpoint
from taichi_dem.engine.neighbours.contacts import neighbour_bound
from taichi_dem.engine.schedules.team import Team, handshake
from taichi_dem.engine.simulation import Simulation
from taichi_dem.setup.scene import disks_of_checkpoint, touching_pairs

from .helpers import fresh_runtime


def small():
    return config.preset("small").replace(packing={"n_columns": 12, "n_rows": 12},
                                          numerics={"mode": "team", "steps_per_call": 400})


def test_team_mode_runs_on_all_threads_and_is_reproducible(rt):
    runs = []
    for _ in range(2):
        sim = Simulation(small(), rt)
        assert sim.mode == "team" and sim.team.threads == 2
        sim.advance(3000)
        runs.append(sim.snapshot())
    for key in ("pos", "vel", "omega", "contact_force"):
        np.testing.assert_array_equal(runs[0][key], runs[1][key], err_msg=key)
    lo = sim.team.lo.to_numpy()
    assert lo[0] == 0 and lo[-1] == sim.n and np.all(np.diff(lo) >= 0)
    assert 0 < lo[1] < sim.n  # rebalanced, both threads have disks
    assert int(sim.table.n_builds[None]) > 5


def test_team_mode_matches_the_serial_mode_before_chaos_sets_in(rt):
    snaps = {}
    for mode in ("serial", "team"):
        sim = Simulation(small().replace(numerics={"mode": mode}), rt)
        sim.advance(1500)
        snaps[mode] = sim.snapshot()
    for key, tol in (("pos", 1e-10), ("vel", 1e-7)):
        np.testing.assert_allclose(snaps["team"][key], snaps["serial"][key], rtol=0, atol=tol)
    # forces too: the cross-thread shares arrive in every disk's totals
    np.testing.assert_allclose(snaps["team"]["contact_force"], snaps["serial"]["contact_force"],
                               rtol=1e-6, atol=1e-9)


def test_team_mode_with_one_thread_runs_the_serial_mode():
    rt = runtime.init("cpu", "f64", threads=1)
    try:
        assert Simulation(small(), rt).mode == "serial"
    finally:
        ti.reset()


def test_the_handshake_fails_when_the_pool_has_fewer_threads_than_the_team():
    runtime.init("cpu", "f64", threads=1)
    try:
        assert not handshake(Team(2, 10, ti.f64))  # gives up after ~1 s instead of hanging
    finally:
        ti.reset()


def test_team_mode_is_refused_off_the_cpu(rt):
    from dataclasses import replace

    with pytest.raises(ConfigError, match="CPU only"):
        Simulation(small(), replace(rt, arch="cuda"))


def _most_neighbours(pos, radius, skin) -> int:
    i, j, _ = touching_pairs(pos, radius, skin)
    return int(np.max(np.bincount(np.concatenate([i, j]))))


def test_no_packing_exceeds_the_neighbour_bound():
    """The contact table is sized by a packing bound (conservative: it lets neighbours overlap
    each other by 2 x the guard's limit). Checked on packings built independently of its
    formula: the densest ring the guard allows, hexagonal packing squeezed to that limit, and
    random bidisperse piles by drop and roll."""
    from taichi_dem.bench.piles import drop_and_roll

    r_small, r_large, ratio = 0.008, 0.009, 0.1
    skin = 0.1 * 2 * r_large
    bound = neighbour_bound(r_small, r_large, skin, ratio)
    assert bound == 7  # the paper's radii: 7 slots instead of 16
    # the most small disks a ring at the skin's edge holds with overlaps of ratio x r_small
    ring_r = r_large + r_small + 0.999 * skin
    k = 1
    while 2 * ring_r * np.sin(np.pi / (k + 1)) >= 2 * r_small - ratio * r_small:
        k += 1
    angles = np.arange(k) * 2 * np.pi / k
    ring = np.stack([ring_r * np.cos(angles), ring_r * np.sin(angles)], -1)
    assert 2 * r_small - np.linalg.norm(ring[1] - ring[0]) <= ratio * r_small
    assert _most_neighbours(np.vstack([[0.0, 0.0], ring]),
                            np.r_[r_large, np.full(k, r_small)], skin) == k <= bound
    # hexagonal, the pitch shrunk so that neighbours overlap by the allowed ratio
    pitch = 2 * r_small - ratio * r_small
    a, b = np.meshgrid(np.arange(20), np.arange(20))
    hexagonal = np.stack([(a + 0.5 * (b % 2)) * pitch, b * pitch * np.sqrt(3) / 2], -1)
    assert _most_neighbours(hexagonal.reshape(-1, 2), np.full(400, r_small), skin) <= bound
    rng = np.random.default_rng(0)
    for _ in range(3):
        radius = rng.choice([r_small, r_large], 600, p=[0.75, 0.25])
        pos = drop_and_roll(radius, 0.3, rng)
        assert _most_neighbours(pos, radius, skin) <= bound


def _kinetic_energy(s) -> float:
    return 0.5 * float(np.sum(s["mass"] * np.sum(s["vel"] ** 2, axis=1)))


def test_a_team_checkpoint_resumes_bit_identically_and_in_serial_mode(rt, tmp_path):
    """A team checkpoint (step 1200) resumed in team mode is the straight run to the bit;
    resumed in serial mode it is the same physics, summed in another order:

    - after 1500 steps, the serial continuation matches the team one to the tolerances of
      test_team_mode_matches_the_serial_mode_before_chaos_sets_in (the same horizon):
      1e-10 m, 1e-7 m/s, forces 1e-6 relative. The two differ by the order in which a disk's
      forces are summed, round-off that collisions amplify: measured 0 here (compiled as
      the suite compiles, tests/conftest.py; 1e-16 m/s compiled for production), while a
      1e-15 m nudge of one disk grows to 1.2e-9 m/s in this time;
    - from 10,000 to 20,000 steps after the checkpoint chaos has set in (the runs end
      0.4 m/s apart, checked > 1e-3 m/s): statistics then, averaged over 10 snapshots 1000
      steps apart. Four serial runs whose starts differ by a nudge of one disk (0, +-1e-15,
      3e-15 m) spread by 0.55 % in the kinetic energy and 7.4e-4 in the mean height:
      tolerances 3 % and 3e-3, 4 to 5 times that (the team run, measured: 0.7 % and 3e-4
      from the serial one; compiled for production the nudged runs spread by 1.6 % and
      1.7e-3, the team run 0.16 % and 7e-5 from the serial one)."""
    from taichi_dem.files import io

    cfg = small()
    sim = Simulation(cfg, rt)
    sim.advance(1200)
    path = save_checkpoint(tmp_path / "ck.npz", sim)
    sim.advance(1500)
    straight = sim.snapshot()
    ck = io.load_checkpoint(path)
    rt = fresh_runtime()  # as a later resume is: it loads the team kernels sim compiled
    again = Simulation(cfg, rt, disks_of_checkpoint(ck))
    restore_checkpoint(again, ck)
    again.advance(1500)
    resumed = again.snapshot()
    for key in ("pos", "vel", "omega", "contact_force"):
        np.testing.assert_array_equal(resumed[key], straight[key], err_msg=key)
    # another mode: the team's split is not needed, the physics goes on
    serial = Simulation(cfg.replace(numerics={"mode": "serial"}), rt, disks_of_checkpoint(ck))
    restore_checkpoint(serial, ck)
    assert serial.mode == "serial" and serial.step == 1200
    serial.advance(1500)
    assert serial.step == again.step == 2700
    short = serial.snapshot()
    for key, tol in (("pos", 1e-10), ("vel", 1e-7)):
        np.testing.assert_allclose(short[key], resumed[key], rtol=0, atol=tol, err_msg=key)
    np.testing.assert_allclose(short["contact_force"], resumed["contact_force"], rtol=1e-6,
                               atol=1e-9)
    for s in (serial, again):
        s.advance(8500)  # 10,000 steps after the checkpoint
    stats = {"team": [], "serial": []}
    for _ in range(10):
        for name, s in (("team", again), ("serial", serial)):
            s.advance(1000)
            snap = s.snapshot()
            stats[name].append((_kinetic_energy(snap), snap["pos"][:, 1].mean()))
    apart = np.abs(again.snapshot()["vel"] - serial.snapshot()["vel"]).max()
    (ke_a, y_a), (ke_b, y_b) = (np.mean(stats[k], axis=0) for k in ("team", "serial"))
    print(f"steps 10,000 to 20,000 after the checkpoint: kinetic energy {ke_a:.5f} (team), "
          f"{ke_b:.5f} (serial) J; mean height {y_a:.6f}, {y_b:.6f} m; the runs end "
          f"{apart:.1e} m/s apart")
    assert apart > 1e-3  # the trajectories have parted: this compares statistics
    assert ke_b == pytest.approx(ke_a, rel=0.03)
    assert y_b == pytest.approx(y_a, rel=3e-3)


@pytest.mark.parametrize("limit, verdict", [(float("inf"), "team"), (0.0, "serial")])
def test_auto_probes_the_barriers_and_its_verdict_reproduces_with_that_mode(rt, monkeypatch,
                                                                            limit, verdict):
    """numerics.mode = 'auto' on a team: the barrier probe
    (taichi_dem/engine/schedules/calibrate.py) decides (here forced by its limit), records why,
    and the run is bit for bit the run of the mode it chose: the probe touches no field of the
    simulation."""
    from taichi_dem.engine.schedules import calibrate
    from taichi_dem.engine.schedules import loops as schedules

    monkeypatch.setattr(schedules, "TEAM_MIN_N", 100)  # auto forms a team for 144 disks
    monkeypatch.setattr(calibrate, "BARRIER_LIMIT_S", limit)
    monkeypatch.setattr(calibrate, "others_cores", lambda: 0.0)  # the load look: idle
    sim = Simulation(small().replace(numerics={"mode": "auto"}), rt)
    if sim.mode_probe is None:
        pytest.skip("the team's threads did not meet (a loaded machine): no probe ran")
    assert sim.mode == sim.mode_probe.mode == verdict
    assert sim.mode_probe.threads == 2 and sim.mode_probe.barrier_s >= 0
    assert f"the {verdict} mode runs" in sim.mode_probe.describe()
    fixed = Simulation(small().replace(numerics={"mode": verdict}), rt)
    for s in (sim, fixed):
        s.advance(800)
    a, b = sim.snapshot(), fixed.snapshot()
    for key in ("pos", "vel", "omega", "contact_force"):
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_the_probe_picks_serial_for_slow_barriers():
    from taichi_dem.engine.schedules import calibrate

    assert calibrate.pick(0.5e-6) == "team"
    assert calibrate.pick(2e-3) == calibrate.pick(float("inf")) == "serial"
    p = calibrate.Probe("serial", float("inf"), 2, 1.0, 2)
    assert "give up" in p.describe() and "'serial' reproduces" in p.describe()
    assert "used 1.00 of 2 cores" in p.describe()


def test_the_load_look_sees_a_busy_process_and_the_probe_picks_serial(monkeypatch):
    """The load look for real (its other test mocks it): a subprocess spinning
    ``while True: pass`` holds one core. others_cores must see it, at least 0.5 core (it
    spins all 0.2 s of the window, so ~1.0 core; /proc/stat counts clock ticks of 10 ms,
    +-0.1 core over the window, and our own process sleeps: the 0.5 leaves room for a busy
    loop the OS shares a core with), and no more than the machine has (+1 for the ticks).

    The probe is then asked for a team of as many threads as the machine has cores, so that
    one busy core is more than LOAD_SLACK (0.5) on any machine, and its barrier look is made
    to pass (1e-7 s per barrier: the barrier look alone cannot see load, module docstring):
    only the load look can make the verdict serial. With the load look forced to "not
    loaded" the probe says team."""
    from taichi_dem.engine.schedules import calibrate

    cores = os.cpu_count() or 1
    monkeypatch.setattr(calibrate.team_mode, "barrier_seconds", lambda *args: 1e-7)
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.5)  # the interpreter started and spinning
        others = calibrate.others_cores()
        verdict = calibrate.probe(SimpleNamespace(threads=cores))
    finally:
        busy.kill()
        busy.wait()
    print(f"others' load {others:.2f} cores of {cores}; {verdict.describe()}")
    assert 0.5 <= others <= cores + 1.0
    assert verdict.others_cores >= 0.5
    assert verdict.barrier_s == 1e-7 and verdict.threads == cores
    assert verdict.mode == "serial", verdict.describe()
