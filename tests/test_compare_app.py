"""apps/compare_models.py on a tiny synthetic DEM state (no DEM run): outputs and bad input."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from taichi_dem.cli import EXIT_INPUT
from taichi_dem.models import run_alpha_model
from taichi_dem.models.alpha_model import BOND, FLOOR_GRAIN, LATERAL

ROOT = Path(__file__).resolve().parents[1]
APP = ROOT / "apps" / "compare_models.py"


def synthetic_state(n_cols=8, n_rows=6, radius=0.008, seed=0, density=1180.0, g=9.81):
    """A final.npz-style dict: disks on a hexagonal lattice in a walled box, resting on the
    floor, with contact forces that balance every disk's weight exactly (they come from one
    alpha-model realisation on the same lattice, scaled to the disks' weight)."""
    d = 2.0 * radius
    res = run_alpha_model(n_cols, n_rows, mu=0.3, sides="walls", seed=seed)
    lat = res.lattice
    mask = lat.mask.ravel()
    index = np.cumsum(mask) - 1  # flat site id -> disk index
    pos = lat.positions(d).reshape(-1, 2)[mask]
    n = len(pos)
    mass = np.full(n, density * 4.0 / 3.0 * np.pi * radius**3)
    t = res.contacts(d)
    force = t.force * mass[0] * g
    pair = ((t.kind == BOND) | (t.kind == LATERAL)) & (np.linalg.norm(t.force, axis=1) > 0)
    a, b = index[t.a[pair]], index[t.b[pair]]
    fa = force[pair]
    swap = a > b
    ci, cj = np.where(swap, b, a), np.where(swap, a, b)
    fij = np.where(swap[:, None], -fa, fa)  # force on ci from cj
    fixed = ~pair & (np.linalg.norm(force, axis=1) > 0)
    disk = index[t.a[fixed]]
    wall = np.where(t.kind[fixed] == FLOOR_GRAIN, 2, np.where(pos[disk, 0] < n_cols * d / 2, 0, 1))
    key = disk * 3 + wall  # one wall contact per (disk, wall): the supports' forces summed
    keys, inv = np.unique(key, return_inverse=True)
    wf = np.zeros((len(keys), 2))
    np.add.at(wf, inv, force[fixed])
    return {
        "pos": pos, "vel": np.zeros((n, 2)), "omega": np.zeros(n), "radius": np.full(n, radius),
        "mass": mass, "contact_i": ci.astype(np.int64), "contact_j": cj.astype(np.int64),
        "contact_force": fij, "wall_contact_i": (keys // 3).astype(np.int64),
        "wall_id": (keys % 3).astype(np.int64), "wall_force": wf,
        "box": np.array([n_cols * d, (n_rows + 2) * d]), "gravity": np.array([0.0, -g]),
        "step": np.int64(0), "time": np.float64(0.0), "config_toml": np.asarray(""),
        "format": np.asarray("taichi_dem.state"), "format_version": np.int64(1),
    }


def test_synthetic_state_is_balanced():
    """The fixture itself: contact and wall forces balance each disk's weight (1e-12)."""
    s = synthetic_state()
    total = np.zeros_like(s["pos"])
    np.add.at(total, s["contact_i"], s["contact_force"])
    np.add.at(total, s["contact_j"], -s["contact_force"])
    np.add.at(total, s["wall_contact_i"], s["wall_force"])
    total += s["mass"][:, None] * s["gravity"]
    assert np.abs(total).max() < 1e-12 * s["mass"].sum() * 9.81


def test_app_writes_all_outputs(tmp_path):
    np.savez(tmp_path / "final.npz", **synthetic_state())
    sys.path.insert(0, str(ROOT / "apps"))
    try:
        import compare_models
    finally:
        sys.path.pop(0)
    out = tmp_path / "cmp"
    rc = compare_models.main(["--state", str(tmp_path / "final.npz"), "--out", str(out),
                              "--seed", "3", "--model-seeds", "2", "--null-seeds", "1",
                              "--csn-boot", "20"])
    assert rc == 0
    for name in ("networks.png", "pdfs.png", "bottom.png", "photoelastic.png",
                 "comparison.json", "fractal.png", "fractal.json", "tails.png", "tables.md"):
        assert (out / name).stat().st_size > 1000, name
    report = json.loads((out / "comparison.json").read_text())
    for model in ("dem", "q_model", "alpha_model"):
        assert set(report[model]) == {"beta", "weak_fraction", "fractal_dimension", "bottom_cv"}
        for value in report[model].values():
            assert value is None or np.isfinite(value)
        assert 0.0 <= report[model]["weak_fraction"] <= 1.0
        assert report[model]["bottom_cv"] >= 0.0
    assert report["meta"]["lattice_width"] == 8 and report["meta"]["lattice_depth"] == 6
    assert report["extra"]["dem"]["n_contacts"] == 70
    # one DEM state: no spread; two lattice seeds: mean and sample std of the realisations
    assert report["uncertainty"]["dem"]["beta"]["n"] == 1
    assert report["uncertainty"]["dem"]["beta"]["std"] is None
    assert report["meta"]["model_seeds"] == [3, 4]
    for model in ("q_model", "alpha_model"):
        per = [r["weak_fraction"] for r in report["per_realisation"][model]]
        u = report["uncertainty"][model]["weak_fraction"]
        assert len(per) == 2 and u["n"] == 2
        assert u["mean"] == pytest.approx(np.mean(per)) and report[model]["weak_fraction"] == u[
            "mean"]
        assert u["std"] == pytest.approx(np.std(per, ddof=1))
    fractal = json.loads((out / "fractal.json").read_text())
    for model in ("dem", "q_model", "alpha_model"):
        assert (len(fractal[model]["shuffled"]) == len(fractal[model]["random"])
                == len(fractal[model]["layered"]) == 1)
        assert fractal[model]["real"]["box_dimension"] == pytest.approx(
            report["per_realisation"][model][0]["fractal_dimension"], rel=1e-12)
    check_report_content(report, synthetic_state(), seed=3, state_path=tmp_path / "final.npz")


def test_report_content_on_a_larger_pile(tmp_path):
    """A 20 x 14 pile, whose DEM forces include weak ones (5 % below 0.1 <f>; the 8 x 6 pile
    has none), so the weak-force threshold and normalisation are really exercised."""
    state = synthetic_state(n_cols=20, n_rows=14)
    np.savez(tmp_path / "final.npz", **state)
    sys.path.insert(0, str(ROOT / "apps"))
    try:
        import compare_models
    finally:
        sys.path.pop(0)
    out = tmp_path / "cmp"
    assert compare_models.main(["--state", str(tmp_path / "final.npz"), "--out", str(out),
                                "--model-seeds", "2", "--null-seeds", "1",
                                "--csn-boot", "20"]) == 0
    report = json.loads((out / "comparison.json").read_text())
    assert report["meta"]["lattice_width"] == 20 and report["meta"]["lattice_depth"] == 14
    assert 0.02 < report["dem"]["weak_fraction"] < 0.1
    check_report_content(report, state, seed=0, state_path=tmp_path / "final.npz")


def check_report_content(report, state, seed, state_path):
    """What the numbers must be, beyond "finite": the DEM row recomputed here from the state
    it was given (any mix-up of pair and wall forces, of normalisations or of the floor's
    contacts changes it), ranges every model's statistics must lie in, and the metadata."""
    from taichi_dem.analysis import fit_exponential_tail, normalise_global
    from taichi_dem.analysis.forces import normalise_by_bands
    from taichi_dem.analysis.tails import fit_exponential_mle

    f_pair = np.linalg.norm(state["contact_force"], axis=1)
    f_wall = np.linalg.norm(state["wall_force"], axis=1)
    floor_fy = state["wall_force"][state["wall_id"] == 2, 1]
    assert f_pair.size > 0 and np.all(floor_fy > 0)  # the fixture: a loaded floor
    dem, extra = report["dem"], report["extra"]["dem"]
    d = 2.0 * state["radius"].mean()
    y_pair = 0.5 * (state["pos"][state["contact_i"], 1] + state["pos"][state["contact_j"], 1])
    # pair contacts only (walls excluded); primary: normalised by the mean of their 4-d
    # depth band; secondary: by the global mean
    by_band = normalise_by_bands(f_pair, y_pair, 4.0 * d)
    assert extra["n_contacts"] == f_pair.size
    assert dem["weak_fraction"] == pytest.approx(np.mean(by_band < 0.1), abs=1e-12)
    assert extra["weak_fraction_global"] == pytest.approx(
        np.mean(f_pair / f_pair.mean() < 0.1), abs=1e-12)
    assert dem["beta"] == pytest.approx(fit_exponential_mle(by_band, n_boot=0).beta, rel=1e-9)
    mle = fit_exponential_mle(f_pair / f_pair.mean(), n_boot=0)
    assert extra["beta_global"] == pytest.approx(mle.beta, rel=1e-9)
    assert extra["beta_least_squares_global"] == pytest.approx(
        fit_exponential_tail(normalise_global(f_pair)).beta, rel=1e-9)
    assert extra["beta_band2"] == pytest.approx(
        fit_exponential_mle(normalise_by_bands(f_pair, y_pair, 2.0 * d), n_boot=0).beta,
        rel=1e-9)
    # the CSN p-value is a fraction of the 20 synthetic sets the tests ask for
    for key in ("csn_p", "csn_p_global"):
        p = extra[key]
        assert p is None or (0.0 <= p <= 1.0 and abs(20 * p - round(20 * p)) < 1e-9), key
    # the strong network of pairs and walls: segments above the mean force of both
    f_all = np.concatenate([f_pair, f_wall])
    assert extra["n_strong"] == int(np.sum(f_all > f_all.mean()))
    # the floor profile: vertical floor forces on the floor's disks
    assert dem["bottom_cv"] == pytest.approx(floor_fy.std() / floor_fy.mean(), rel=1e-9)
    for model in ("dem", "q_model", "alpha_model"):
        r, x = report[model], report["extra"][model]
        # a force network spread over a 2D pile: between a line and the plane
        assert 1.2 < r["fractal_dimension"] < 2.0, model
        # exponential tails that decay, not a fit to noise or a growing tail
        assert 0.1 < r["beta"] < 5.0 and 0.1 < x["beta_global"] < 5.0, model
        assert 0.0 <= r["weak_fraction"] < 0.5, model  # the weak forces are a minority
        assert 0.05 < r["bottom_cv"] < 1.5, model  # a floor profile that varies, not flat
        assert 0 < x["n_strong"] < x["n_contacts"], model
    # the q-model on this 8 x 6 lattice: its bond forces per depth follow exp(-f) in mean
    # field (beta = 1), approached on larger lattices (docs/MODELS.md)
    q = report["q_model"]
    assert 0.2 < q["beta"] < 2.5
    assert 0.2 < report["extra"]["q_model"]["beta_global"] < 2.5
    assert report["extra"]["q_model"]["n_contacts"] > 40  # every bond of the lattice loaded
    meta = report["meta"]
    assert meta["grain_diameter_m"] == pytest.approx(2.0 * state["radius"].mean(), rel=1e-12)
    # no configuration in the state: the paper's friction
    assert meta["mu"] == 0.3 and meta["mu_wall"] == 0.3
    assert meta["seed"] == seed and meta["state"] == str(state_path)
    assert meta["q_distribution"] == "uniform" and meta["sides"] == "walls"


@pytest.mark.parametrize("content", [None, b"not an npz file", "wrong-format"])
def test_bad_input_is_one_clear_message(tmp_path, content):
    path = tmp_path / "final.npz"
    if content == "wrong-format":
        np.savez(path, pos=np.zeros((3, 2)), format=np.asarray("something.else"))
    elif content is not None:
        path.write_bytes(content)
    proc = subprocess.run([sys.executable, str(APP), "--state", str(path), "--out",
                           str(tmp_path / "o")], capture_output=True, text=True, cwd=ROOT)
    # bad input (a missing, unreadable or foreign state file) is exit code 2, EXIT_INPUT: not
    # 1 (an internal error), 4 (the system refused) or any other failure
    assert proc.returncode == EXIT_INPUT == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.startswith("error:") and len(proc.stderr.strip().splitlines()) == 1
