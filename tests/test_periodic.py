"""Periodic sides (packing.periodic_x): the seam is invisible to the physics.

- A pair straddling the seam moves exactly as the same pair away from it (round-off apart:
  the minimum image subtracts the box width, 1e-12 relative here).
- An elastic, frictionless periodic gas over a floor, under gravity, conserves its energy
  (kinetic, gravitational, and the springs' 0.5 k delta^2) within 1e-3 while disks cross
  the seam (tens of times), and its x momentum to round-off (nothing pushes along x but
  the pairs, whose forces cancel).
- The neighbour table lists every pair within the skin, across the seam too, against brute
  force on the positions it was built from, in every mode.
- Snapshots, final.npz and checkpoints carry ``periodic_x`` (what the analysis reads:
  tests/test_periodic_analysis.py).
"""

import numpy as np
import pytest

from taichi_dem.core.errors import ConfigError
from taichi_dem.engine.checkpoint import save_checkpoint
from taichi_dem.engine.simulation import Simulation
from taichi_dem.files import io
from taichi_dem.setup.scene import mass_and_inertia

from .helpers import disks, scene

R = 0.008
W = 0.3  # 16 cells of 1.1 diameters: the columns wrap


def _min_image(d: np.ndarray, width: float) -> np.ndarray:
    d = d.copy()
    d[..., 0] -= width * np.round(d[..., 0] / width)
    return d


def test_pair_across_the_seam_feels_what_it_feels_away_from_it(rt, tmp_path):
    """Pair A in mid-box, pair B the same pair shifted by W/2 so that it straddles x = 0,
    both approaching with spin (friction, rotation, damping all on)."""
    a = np.array([[0.15 - R - 5e-5, 0.05], [0.15 + R + 5e-5, 0.05 + 0.002]])  # apart
    b = a + [W / 2 - 0.15, 0.1]  # centres at -R..+R around the seam, wrapped below
    b[:, 0] %= W
    vel = np.array([[0.3, 0.05], [-0.2, 0.0]])
    omega = np.array([5.0, -3.0])
    cfg = scene(material={"gamma_t": 0.0}, packing={"periodic_x": True})
    d = disks(np.concatenate([a, b]), np.concatenate([vel, vel]), radius=R,
              omega=np.concatenate([omega, omega]), box=(W, 0.3))
    sim = Simulation(cfg, rt, d)
    f_max = 0.0
    for _ in range(200):  # they meet after ~90 steps, for ~10
        sim.advance(1)
        pos = sim.state.pos.to_numpy()
        v = sim.state.vel.to_numpy()
        w = sim.state.omega.to_numpy()
        f = sim.state.force.to_numpy()
        assert pos[2:, 0].min() >= 0.0 and pos[2:, 0].max() < W  # wrapped into the box
        np.testing.assert_allclose(_min_image(pos[3] - pos[2], W), pos[1] - pos[0],
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(v[2:], v[:2], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(w[2:], w[:2], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(f[2:], f[:2], rtol=1e-9, atol=1e-12)
        f_max = max(f_max, float(np.abs(f).max()))
    assert f_max > 0.1  # they did touch (N)
    # the saved states say the box wraps (the analysis and the pictures read it)
    assert sim.snapshot()["periodic_x"]
    assert io.load_state(io.save_state(tmp_path / "final.npz", sim.snapshot(), cfg))[
        "periodic_x"]
    assert io.load_checkpoint(save_checkpoint(tmp_path / "checkpoint.npz", sim))[
        "periodic_x"]


def _gas(n_side: int = 10, seed: int = 1):
    rng = np.random.default_rng(seed)
    pitch = W / n_side
    col, row = np.meshgrid(np.arange(n_side), np.arange(n_side))
    pos = np.stack([(col.ravel() + 0.5) * pitch, (row.ravel() + 0.5) * pitch + 0.01], axis=1)
    vel = rng.uniform(-1.0, 1.0, (n_side * n_side, 2))
    return disks(pos, vel, radius=R, box=(W, 0.6))


def _energy(sim, cfg) -> tuple[float, np.ndarray]:
    s = sim.snapshot()
    m = s["mass"]
    inertia = mass_and_inertia(s["radius"], cfg.material)[1]
    e = 0.5 * np.sum(m * np.sum(s["vel"] ** 2, axis=1)) + 0.5 * np.sum(inertia * s["omega"] ** 2)
    e += np.sum(m * cfg.run.gravity * s["pos"][:, 1])
    i, j = s["contact_i"], s["contact_j"]
    dist = np.linalg.norm(_min_image(s["pos"][j] - s["pos"][i], W), axis=1)
    overlap = np.clip(s["radius"][i] + s["radius"][j] - dist, 0, None)
    e += 0.5 * cfg.material.k_n * np.sum(overlap**2)
    floor = np.clip(s["radius"] - s["pos"][:, 1], 0, None)
    e += 0.5 * cfg.material.k_wall * np.sum(floor**2)
    return float(e), np.sum(m[:, None] * s["vel"], axis=0)


ELASTIC = {"zeta_n": 0.0, "zeta_t": 0.0, "gamma_t": 0.0, "gamma_r": 0.0, "mu": 0.0,
           "mu_wall": 0.0}


@pytest.mark.parametrize("mode", ["serial", "parallel"])
def test_elastic_periodic_gas_conserves_energy_and_momentum(rt, mode):
    cfg = scene(material=ELASTIC, run={"gravity": 9.81}, packing={"periodic_x": True},
                numerics={"mode": mode})
    d = _gas()
    sim = Simulation(cfg, rt, d)
    e0, p0 = _energy(sim, cfg)
    crossings = 0
    last = sim.state.pos.to_numpy()[:, 0]
    worst = 0.0
    for _ in range(40):
        sim.advance(500)
        x = sim.state.pos.to_numpy()[:, 0]
        crossings += int(np.sum(np.abs(x - last) > W / 2))  # wrapped since the last look
        last = x
        e, p = _energy(sim, cfg)
        worst = max(worst, abs(e - e0) / e0)
        scale = np.sum(sim.snapshot()["mass"]) * 1.0  # |p| of all disks at 1 m/s
        assert abs(p[0] - p0[0]) < 1e-12 * scale, (p, p0)
    print(mode, "energy drift", worst, "seam crossings", crossings)
    assert crossings >= 10
    assert worst < 1e-3


@pytest.mark.parametrize("mode", ["serial", "parallel", "team"])
def test_neighbour_table_misses_no_pair_across_the_seam(rt, mode):
    cfg = scene(material=ELASTIC, run={"gravity": 9.81}, packing={"periodic_x": True},
                numerics={"mode": mode})
    sim = Simulation(cfg, rt, _gas(seed=2))
    if mode == "team" and sim.mode != "team":
        pytest.skip(f"no team on this machine ({sim.mode})")
    t = sim.table
    seam_pairs = 0
    for _ in range(6):
        sim.advance(1500)
        ref = t.ref_pos.to_numpy()
        r = sim.props.radius.to_numpy()
        d = _min_image(ref[None, :, :] - ref[:, None, :], W)
        near = np.linalg.norm(d, axis=2) < r[:, None] + r[None, :] + sim.skin
        np.fill_diagonal(near, False)
        want = {(i, j) for i, j in zip(*np.nonzero(near), strict=True) if i < j}
        count = t.count.to_numpy()
        partner = t.partner.to_numpy()
        got = {(min(i, int(j)), max(i, int(j))) for i in range(sim.n)
               for j in partner[i, :count[i]]}
        assert got == want
        seam_pairs += sum(abs(ref[i, 0] - ref[j, 0]) > W / 2 for i, j in want)
    assert seam_pairs > 0


def test_a_box_too_narrow_to_wrap_is_refused(rt):
    cfg = scene(packing={"periodic_x": True})
    with pytest.raises(ConfigError, match="at least 3"):
        Simulation(cfg, rt, disks([[0.02, 0.01]], radius=R, box=(0.04, 0.3)))
