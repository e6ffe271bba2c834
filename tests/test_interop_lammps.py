"""LAMMPS export and import (taichi_dem.interop), the CLI modules, and stages chained through
``final.npz`` / ``checkpoint.npz`` as ``packing.particle_file``.

The cross-check exports the ``small`` scene in the modern form, runs it with this Python
environment's LAMMPS (the PyPI wheel of the test extra) on 2 MPI ranks, imports it back and
holds its statistics to taichi_dem's runs of the same scene over four seeds (one LAMMPS run
and the four per module, shared by the assertions). The 2021 form runs on the system's LAMMPS
29 Sep 2021 (Debian's, which CI installs). Each is skipped, saying why, where its LAMMPS is
missing (and fails instead in CI). The other tests read and write small synthetic files.
"""

import argparse
import json
import os
import re
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from taichi_dem import config
from taichi_dem.cli import export as export_cli
from taichi_dem.cli import import_run as import_cli
from taichi_dem.core.errors import ConfigError
from taichi_dem.files import io
from taichi_dem.interop import lammps_deck as bench
from taichi_dem.interop import lammps_export, lammps_import
from taichi_dem.interop import lammps_layout as layout
from taichi_dem.interop.lammps_dump import read_frame
from taichi_dem.setup.scene import initial_disks, read_particle_file

from .helpers import production_compile

ROOT = Path(__file__).resolve().parents[1]
LMP_MISSING = bench.skip_reason()
needs_lmp = pytest.mark.skipif(LMP_MISSING is not None, reason=str(LMP_MISSING))
STEPS = 120_000  # the small preset's own run: settled but for a disk or two on the surface


def cli(module, argv) -> int:
    """The subcommand module as taichi_dem.cli.main drives it: configure, parse, main, its
    exceptions mapped to exit codes and its messages logged (errors on stderr)."""
    from taichi_dem.cli import main, runlog

    parser = argparse.ArgumentParser()
    module.configure(parser)
    session = runlog.start()
    try:
        return main.run(module, parser.parse_args(argv), session.log)
    finally:
        runlog.stop()


# -- the cross-check: one LAMMPS run against taichi_dem's runs over seeds -------------------

SEEDS = range(4)  # taichi_dem's realisations of the small scene the LAMMPS run is held to


@pytest.fixture(scope="module")
def lammps_run(tmp_path_factory):
    """The small scene exported in the modern form (one pair_coeff, damping
    coeff_restitution, fix viscous/sphere) and run by this environment's LAMMPS (the PyPI
    wheel that the test extra installs) on 2 MPI ranks, then imported."""
    if LMP_MISSING:
        pytest.skip(LMP_MISSING)
    if bench.probe_form() != "modern":
        pytest.skip(f"LAMMPS not found with the modern form: {bench.lmp_path()} refuses "
                    "damping coeff_restitution (a build before 2023); pip install -e "
                    "'.[test]' brings the PyPI wheel's LAMMPS 22 Jul 2025")
    base = tmp_path_factory.mktemp("lammps")
    folder, out = base / "export", base / "imported"
    assert cli(export_cli, ["small", str(folder), "--steps", str(STEPS), "--dump-every",
                            str(STEPS // 2), "--ranks", "2", "--run",
                            "--lammps-form", "modern"]) == 0
    assert cli(import_cli, [str(folder), "--out", str(out)]) == 0
    return folder, out, io.load_state(out / "final.npz")


@pytest.fixture(scope="module")
def ours():
    """taichi_dem's runs of the same scene at each of SEEDS (serial, compiled as production
    runs are), as docs_numbers' deposition makes them: summary dicts with floor_share.
    Each in a runtime of its own: a second Simulation in one runtime compiles its kernels
    anew (its fields' ids are part of their cache key), a new runtime loads them."""
    import taichi as ti

    from taichi_dem.engine.backend import runtime
    from taichi_dem.study.docs_numbers import deposition

    runs = []
    for seed in SEEDS:
        with production_compile():
            rt = runtime.init("cpu", "f64", threads=2)
        try:
            runs.append(deposition("small", rt, STEPS, seed=seed))
        finally:
            ti.reset()
    return runs


def floor_share(s) -> float:
    return s["bottom_wall_force_y"] / s["total_weight"]


def cross_check_rows(theirs: dict, ours: list[dict]) -> tuple[str, str]:
    """The README's two rows of the cross-check table: taichi_dem's mean (and sample
    standard deviation) over SEEDS, and the LAMMPS run with its distance from that mean."""
    keys = ("n_contacts", "packing_fraction", "floor_share")
    v = {k: np.array([r[k] for r in ours], float) for k in keys}
    m = {k: v[k].mean() for k in keys}
    sd = {k: v[k].std(ddof=1) for k in keys}
    mine = (f"| taichi_dem, seeds 0-{len(ours) - 1}: mean (sd) | {m['n_contacts']:.1f} "
            f"({sd['n_contacts']:.1f}) | {m['packing_fraction']:.4f} "
            f"({sd['packing_fraction']:.4f}) | {m['floor_share']:.4f} "
            f"({sd['floor_share']:.4f}) |")
    f_l = floor_share(theirs)
    c_l, p_l = theirs["n_contacts"], theirs["packing_fraction"]
    lammps = (f"| LAMMPS 22 Jul 2025 (PyPI wheel), modern form, seed 0 | "
              f"{c_l} ({100 * (c_l / m['n_contacts'] - 1):+.1f} %) | "
              f"{p_l:.4f} ({100 * (p_l / m['packing_fraction'] - 1):+.2f} %) | "
              f"{f_l:.4f} ({f_l - m['floor_share']:+.4f}) |")
    return mine, lammps


@needs_lmp
def test_lammps_run_matches_taichi_dem_statistics(lammps_run, ours):
    """LAMMPS's run is one more realisation of a chaotic pile: its statistics are held to
    the mean of taichi_dem's runs over SEEDS, within the bands (contacts 3 %, packing 1 %,
    floor share 0.02 of the weight). Against one realisation alone the bands cover chaos
    no better than a coin: on this build the modern form's run is +4.1 % in contacts and
    -1.2 % in packing from seed 0's, while seeds 0-7 of taichi_dem span 633 - 660 contacts
    and 0.798 - 0.814 (measured 2026-12-24). The README's table is this test's output."""
    folder, out, state = lammps_run
    theirs = json.loads((out / "summary.json").read_text())
    assert theirs["n_particles"] == 400 and theirs["steps"] == STEPS
    assert theirs["total_weight"] == pytest.approx(ours[0]["total_weight"], rel=1e-12)
    mean = {k: np.mean([r[k] for r in ours]) for k in ("n_contacts", "packing_fraction",
                                                       "floor_share")}
    rows = cross_check_rows(theirs, ours)
    assert theirs["n_contacts"] == pytest.approx(mean["n_contacts"], rel=0.03), rows
    assert theirs["packing_fraction"] == pytest.approx(mean["packing_fraction"], rel=0.01), rows
    assert floor_share(theirs) == pytest.approx(mean["floor_share"], abs=0.02), rows
    readme = (ROOT / "README.md").read_text()
    for row in rows:  # the README quotes this run: stale text fails here
        assert row in readme, f"README.md's cross-check table lacks the row {row!r}"
    # Contacts the import kept are those LAMMPS counted (compute contact/atom, in its log).
    last = [ln.split() for ln in (folder / layout.LOG).read_text().splitlines()
            if ln.split()[:1] == [str(STEPS)]]
    assert float(last[-1][3]) == 2 * len(state["contact_i"])


@needs_lmp
def test_imported_forces_balance_the_weight(lammps_run):
    folder, out, s = lammps_run
    weight = s["mass"].sum() * np.linalg.norm(s["gravity"])
    wy = s["wall_force"][:, 1]
    assert wy.sum() / weight == pytest.approx(1.0, abs=1e-3)  # floor + side walls
    # Disk by disk, contacts + walls + gravity + drag is the net force LAMMPS dumped (fx fy),
    # at rest or not (a disk or two still rolls on the surface at seed 0): the import's signs
    # and ids are right, as a swapped pair or a lost wall contact leaves a whole force. Not
    # exact for a disk in a moving contact: pair/local's dashpot sees v(t), the step's
    # v(t - dt/2) (measured: 1.6e-3 of a disk's weight there, 1e-5 elsewhere).
    total = np.zeros_like(s["pos"])
    np.add.at(total, s["contact_i"], s["contact_force"])
    np.add.at(total, s["contact_j"], -s["contact_force"])
    np.add.at(total, s["wall_contact_i"], s["wall_force"])
    gamma_t = io.config_of(s).material.gamma_t  # fix viscous
    total += s["mass"][:, None] * (s["gravity"] - gamma_t * s["vel"])
    frame = read_frame(folder / layout.PARTICLES, STEPS)
    order = np.argsort(frame.columns["id"])
    net = np.column_stack([frame.columns["fx"][order], frame.columns["fy"][order]])
    assert np.abs(total - net).max() < 1e-2 * s["mass"].min() * 9.81
    assert np.all(s["contact_i"] < s["contact_j"])
    assert set(np.unique(s["wall_id"])) == {0, 1, 2}


@needs_lmp
def test_imported_run_works_with_figures_summary_and_compare(lammps_run, tmp_path):
    _, out, s = lammps_run
    for name in ("force_chains.png", "force_pdf.png", "bottom_forces.png"):
        assert (out / name).stat().st_size > 10_000, name
    assert io.config_of(s).name == "small"
    summary = json.loads((out / "summary.json").read_text())
    for key in ("force_tail_beta", "fractal_dimension", "bottom_cv", "mean_coordination"):
        assert summary[key] is not None and np.isfinite(summary[key]), key
    sys.path.insert(0, str(ROOT / "apps"))
    try:
        import compare_models
    finally:
        sys.path.pop(0)
    # 20 bootstrap draws for the tail's p-value, as test_compare_app.py: the estimators are
    # tested there; here that compare takes an imported run (200 cost 20 s more)
    assert compare_models.main(["--state", str(out / "final.npz"), "--out",
                                str(tmp_path / "cmp"), "--pixels-per-grain", "4",
                                "--csn-boot", "20"]) == 0
    report = json.loads((tmp_path / "cmp" / "comparison.json").read_text())
    assert report["extra"]["dem"]["n_contacts"] == len(s["contact_i"])


# -- the deck (no LAMMPS needed) --------------------------------------------------------------

def resolved(text: str) -> str:
    """The deck with its ``${name}`` references replaced by the values of its index
    ``variable`` block (as LAMMPS substitutes them: the text verbatim)."""
    values = {}
    for line in text.splitlines():
        f = line.split()
        if f[:1] == ["variable"] and f[2] == "index":
            values[f[1]] = f[3]
    return re.sub(r"\$\{(\w+)\}", lambda m: values.get(m.group(1), m.group(0)), text)


@pytest.mark.parametrize("form", ["modern", "2021"])
def test_export_deck_keeps_the_benchmark_law_and_adds_the_outputs(tmp_path, form):
    cfg = config.preset("small")
    deck = lammps_export.export(cfg, tmp_path, lammps_export.ExportOptions(
        steps=1000, dump_every=500, ranks=8, form=form))
    text = deck.read_text()
    disks = initial_disks(cfg)
    lm = bench.model(cfg, disks, exact_damping=True, form=form)
    law = bench.law_lines(cfg, disks, lm, wall_contacts=True, variables=True)
    assert all(line in text.splitlines() for line in law if line)
    # floor and sides keep their forces: one fix each (modern) or one each per atom type
    assert text.count(" contacts\n") == (2 if form == "modern" else 4)
    for name in (layout.PARTICLES, layout.CONTACTS, layout.WALLS):
        assert f" 500 {name} " in text
    assert "pair/local " + layout.CONTACT_KEYWORDS in text
    assert text.rstrip().endswith(f"write_restart   {layout.FINAL_RESTART}")
    assert "${" not in resolved(text)  # every value the law names is in the variable block
    assert not re.search(r"\d\.\d{9}", "\n".join(ln for ln in law if not
                                                 ln.startswith(("variable", "fix drag",
                                                                "fix             drag"))
                                                 and "viscous" not in ln))
    readme = (tmp_path / layout.README).read_text()
    assert "mpirun -np 8 lmp -in in.deposit" in readme and "in.resume" in readme
    manifest = json.loads((tmp_path / layout.MANIFEST).read_text())
    assert manifest["box"] == list(disks.box) and manifest["steps"] == 1000
    assert manifest["lammps_form"] == form
    assert manifest["wall_fixes"] == ({"floor": ["floor"], "side_walls": ["side_walls"]}
                                      if form == "modern" else
                                      {"floor": ["floor_1", "floor_2"],
                                       "side_walls": ["side_walls_1", "side_walls_2"]})
    assert config.load_toml(tmp_path / layout.SCENE).run.steps == 1000
    with pytest.raises(ConfigError, match="must divide steps"):
        lammps_export.export(cfg, tmp_path, lammps_export.ExportOptions(steps=1000,
                                                                        dump_every=300))


def test_export_deck_damps_every_pair_and_wall_with_taichi_dems_ratio():
    """2021 form: gamma = 2 zeta sqrt(k / m_eff) per type pair and per type on a wall
    (docs/MODEL.md, 3.5-3.6), recomputed here from the masses, against the benchmark's one
    gamma."""
    cfg = config.preset("small")  # 8 mm (type 1, the most common) and 9 mm disks
    disks = initial_disks(cfg)
    m = cfg.material
    text = resolved(lammps_export.deck_text(cfg, disks, lammps_export.ExportOptions(
        steps=100, form="2021")))
    mass = [1180.0 * 4 / 3 * np.pi * r ** 3 for r in (0.008, 0.009)]
    for a, b in ((1, 1), (1, 2), (2, 2)):
        m_eff = mass[a - 1] * mass[b - 1] / (mass[a - 1] + mass[b - 1])
        line = next(ln for ln in text.splitlines() if ln.startswith(f"pair_coeff      {a} {b} "))
        f = line.split()
        assert f[3:4] + f[6:8] == ["hooke", "tangential", "linear_history"]
        assert float(f[5]) == pytest.approx(2 * m.zeta_n * np.sqrt(m.k_n / m_eff), rel=1e-12)
        # the tangential dashpot, x_t times the normal one: 2 zeta_t sqrt(k_t m_eff)
        assert float(f[9]) * float(f[5]) == pytest.approx(
            2 * m.zeta_t * np.sqrt(m.k_t / m_eff), rel=1e-12)
    for t in (1, 2):
        for fix in (f"floor_{t} type_{t}", f"side_walls_{t} type_{t}"):
            f = next(ln for ln in text.splitlines() if f" {fix} wall/gran " in ln).split()
            assert float(f[7]) == pytest.approx(2 * m.zeta_n * np.sqrt(m.k_wall / mass[t - 1]),
                                                rel=1e-12)
    assert "damping ratio" not in text  # no pair or wall is left with another ratio
    assert "spin_drag" not in text and "gamma_r = 2e-05 1/s left out" in text
    bench_deck = bench.deck_text(cfg, disks, 100)  # the benchmark keeps its one gamma
    assert "pair_style      gran/hooke/history" in bench_deck
    assert "pair_coeff      * *" in bench_deck


def coeff_restitution_damp(e: float) -> float:
    """LAMMPS's coeff_restitution prefactor for the hooke normal model (src/GRANULAR/
    gran_sub_mod_damping.cpp, GranSubModDampingCoeffRestitution::init): its dashpot is this
    times sqrt(m_eff F_n / delta) = sqrt(m_eff k) (the Tsuji kernel, F_n = k delta)."""
    return -2.0 * np.log(e) / np.sqrt(np.pi ** 2 + np.log(e) ** 2)


def test_modern_deck_is_taichi_dems_law_for_every_pair_wall_and_spin():
    """Modern form: one pair_coeff and one wall fix of each kind. LAMMPS's dashpot,
    coeff_restitution(e) sqrt(m_eff k), is taichi_dem's 2 zeta sqrt(k m_eff) for every m_eff
    (docs/MODEL.md 3.5-3.6); the tangential one x_t times it is 2 zeta_t sqrt(k_t m_eff); the
    spin drag -gamma I w per type is taichi_dem's -gamma_r I w (forces.py)."""
    cfg = config.preset("small")
    disks = initial_disks(cfg)
    m = cfg.material
    text = resolved(lammps_export.deck_text(cfg, disks, lammps_export.ExportOptions(steps=100)))
    pairs = [ln.split() for ln in text.splitlines() if ln.startswith("pair_coeff")]
    assert len(pairs) == 1 and pairs[0][1:3] == ["*", "*"]
    f = pairs[0]
    assert f[3] == "hooke" and f[-3:] == ["damping", "coeff_restitution", "limit_damping"]
    k_n, e, k_t, x_t = float(f[4]), float(f[5]), float(f[8]), float(f[9])
    assert coeff_restitution_damp(e) == pytest.approx(2 * m.zeta_n, rel=1e-14)
    for m_eff in (1e-4, 2.5e-3, 0.1):  # any pair: the ratio does not depend on m_eff
        gamma_n = coeff_restitution_damp(e) * np.sqrt(m_eff * k_n)
        assert gamma_n == pytest.approx(2 * m.zeta_n * np.sqrt(m.k_n * m_eff), rel=1e-14)
        assert x_t * gamma_n == pytest.approx(2 * m.zeta_t * np.sqrt(k_t * m_eff), rel=1e-14)
    walls = [ln.split() for ln in text.splitlines() if " wall/gran " in ln]
    assert len(walls) == 2 and {w[2] for w in walls} == {"all"}
    for w in walls:
        k_w, e_w, x_w = float(w[6]), float(w[7]), float(w[13])
        assert w[8:10] == ["damping", "coeff_restitution"]
        gamma = coeff_restitution_damp(e_w) * np.sqrt(0.0025 * k_w)  # m_eff = m_i
        assert gamma == pytest.approx(2 * m.zeta_n * np.sqrt(m.k_wall * 0.0025), rel=1e-14)
        assert x_w * gamma == pytest.approx(2 * m.zeta_t * np.sqrt(m.k_t * 0.0025), rel=1e-14)
    spin = next(ln for ln in text.splitlines() if " viscous/sphere " in ln).split()
    inertia = [0.4 * 1180.0 * 4 / 3 * np.pi * r ** 5 for r in (0.008, 0.009)]  # 2/5 m R^2
    for t in (1, 2):
        scale = float(spin[spin.index("scale", 5 + 3 * (t - 1)) + 2])
        assert float(spin[4]) * scale == pytest.approx(m.gamma_r * inertia[t - 1], rel=1e-12)
    assert "left out" not in text and "damping ratio" not in text


def test_polydisperse_export_needs_one_pair_coeff_in_the_modern_form():
    """examples/polydisperse.toml: 576 lognormal disks binned into 16 atom types. The 2021
    form needs 16 * 17 / 2 = 136 pair_coeff lines and 2 * 16 wall fixes; the modern one 1
    and 2, its dashpots exact for each disk's own mass."""
    cfg = config.load_scene(str(ROOT / "examples" / "polydisperse.toml"))
    disks = initial_disks(cfg)
    counts = {}
    for form in ("modern", "2021"):
        text = lammps_export.deck_text(cfg, disks, lammps_export.ExportOptions(
            steps=1000, form=form))
        lines = text.splitlines()
        counts[form] = (sum(ln.startswith("pair_coeff") for ln in lines),
                        sum(" wall/gran " in ln for ln in lines))
    assert counts == {"modern": (1, 2), "2021": (136, 32)}


# -- tiny LAMMPS runs: in.resume, gzipped dumps, a cut-short last frame ----------------------

TINY, MORE = 20_000, 100  # steps of the first part (0.1 s: the disks have landed), then more


@pytest.fixture(scope="module")
def tiny_runs(tmp_path_factory):
    """24 disks of the small scene, in the form this LAMMPS accepts, 2 ranks: ``whole`` runs
    TINY + MORE steps in one LAMMPS process (text dumps); ``split`` runs TINY steps (gzipped
    dumps), then in.resume from its restart file on to TINY + MORE."""
    if LMP_MISSING:
        pytest.skip(LMP_MISSING)
    base = tmp_path_factory.mktemp("tiny")
    cfg = config.preset("small").replace(packing={"n_columns": 6, "n_rows": 4})
    form = lammps_export.resolve_form("auto")
    whole, split = base / "whole", base / "split"
    lammps_export.export(cfg, whole, lammps_export.ExportOptions(
        steps=TINY + MORE, dump_every=MORE, form=form))
    # Two run commands: the second one's setup computes the forces from v(t), as a run
    # resumed from a restart file does (the running one's last forces saw v(t - dt/2)).
    deck = whole / layout.DECK
    one_run = f"run             {TINY + MORE}\n"
    assert one_run in deck.read_text()
    deck.write_text(deck.read_text().replace(one_run, f"run             {TINY}\n"
                                                      f"run             {MORE}\n"))
    lammps_export.run_here(whole, 2)
    lammps_export.export(cfg, split, lammps_export.ExportOptions(
        steps=TINY, dump_every=MORE, restart_every=TINY, form=form, gzip=True))
    lammps_export.run_here(split, 2)
    lammps_export.run_here(split, 2, deck_name=layout.RESUME, run_to=TINY + MORE)
    return form, whole, split


@needs_lmp
def test_resumed_run_continues_the_run_with_gzipped_dumps(tiny_runs):
    form, whole, split = tiny_runs
    assert (split / "particles.dump.gz").is_file()
    assert (split / layout.resumed_name("particles.dump.gz", TINY)).is_file()
    a, _ = lammps_import.read_run(whole)
    b, _ = lammps_import.read_run(split)  # the last frame: in the resumed part
    assert int(a["step"]) == int(b["step"]) == TINY + MORE
    # contacts with tangential history to carry over (measured here: 2 pair, 1 wall)
    assert len(a["contact_i"]) >= 1 and len(a["wall_id"]) >= 1
    # The same law, walls, drag and contact history after read_restart: the two part by
    # round-off at most (measured: not at all, 0.0 in every column). A lost fix or history
    # shows: in.resume without its fix viscous was 1.4e-8 m and 5.5e-5 m/s off here; a
    # single run command instead of two, 4.4e-9 m, 7.5e-6 m/s and 2e-3 rad/s.
    np.testing.assert_allclose(b["pos"], a["pos"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(b["vel"], a["vel"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(b["omega"], a["omega"], rtol=0, atol=1e-7)
    np.testing.assert_array_equal(b["contact_i"], a["contact_i"])
    np.testing.assert_array_equal(b["wall_id"], a["wall_id"])
    np.testing.assert_allclose(b["contact_force"], a["contact_force"], rtol=0, atol=1e-9)
    mid, _ = lammps_import.read_run(split, step=TINY // 2)  # from the first, gzipped part
    np.testing.assert_array_equal(mid["pos"], lammps_import.read_run(whole, TINY // 2)[0]["pos"])


def cut_last_frame(path: Path, keep: float = 0.5) -> None:
    """Cut the file inside its last frame (``keep``: the share of that frame kept)."""
    text = path.read_bytes()
    start = text.rindex(b"ITEM: TIMESTEP")
    path.write_bytes(text[:start + int(keep * (len(text) - start))])


@needs_lmp
def test_import_reads_frames_before_a_cut_short_last_one(tiny_runs, tmp_path, capsys):
    _, whole, split = tiny_runs
    run = tmp_path / "run"
    shutil.copytree(whole, run)
    cut_last_frame(run / layout.PARTICLES)
    s, _ = lammps_import.read_run(run, step=TINY)  # a whole frame: read as before
    np.testing.assert_array_equal(s["pos"], lammps_import.read_run(whole, TINY)[0]["pos"])
    for argv in ([], ["--step", str(TINY + MORE)]):  # the cut frame: one line, exit 2
        assert cli(import_cli, [str(run), "--out", str(tmp_path / "o"), *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and layout.PARTICLES in err[0] and "cut short" in err[0]
        assert f"--step {TINY}" in err[0]
    assert not (tmp_path / "o" / "final.npz").exists()
    # A gzipped part cut short (a run killed while gzip wrote): its earlier frame still reads.
    gz = tmp_path / "gz"
    shutil.copytree(split, gz)
    part = gz / layout.resumed_name("particles.dump.gz", TINY)  # frames TINY, TINY + MORE
    part.write_bytes(part.read_bytes()[:int(0.9 * part.stat().st_size)])
    s, _ = lammps_import.read_run(gz, step=TINY)
    np.testing.assert_array_equal(s["pos"], lammps_import.read_run(split, TINY)[0]["pos"])
    with pytest.raises(ConfigError, match="cut short"):
        lammps_import.read_run(gz)


@needs_lmp
def test_the_probed_form_is_what_this_lammps_runs(tiny_runs, tmp_path):
    """--lammps-form auto asked this environment's lmp (a one-disk deck): the modern form,
    which runs."""
    assert tiny_runs[0] == "modern"
    cfg = config.preset("small").replace(packing={"n_columns": 3, "n_rows": 2})
    lammps_export.export(cfg, tmp_path / "m", lammps_export.ExportOptions(steps=10))
    lammps_export.run_here(tmp_path / "m", 1)


def system_lmp() -> str | None:
    """``lmp`` on the PATH outside this Python's environment (Debian's, in CI), or None."""
    path = os.pathsep.join(d for d in os.environ.get("PATH", "").split(os.pathsep)
                           if d and Path(d) != Path(bench.environment_bin()))
    return shutil.which("lmp", path=path)


def test_the_2021_form_runs_on_the_systems_lammps_2021(tmp_path, monkeypatch):
    """The 2021 form is for LAMMPS 29 Sep 2021 (Debian's, which CI installs): there it is
    probed, the modern deck is refused with the hint, and the 2021 deck of 24 disks runs on
    2 ranks (with its own MPI, Open MPI) to the state the same deck reaches on this
    environment's 2025 build: the two read it alike (measured: the same positions bit for
    bit at step 5,000, 5e-15 m apart at 10,000; then the falling disks' collisions grow it,
    to 1 mm at 20,000)."""
    exe = system_lmp()
    if exe is None:
        pytest.skip("LAMMPS not found on the PATH outside this environment (Debian's "
                    "`lammps` package, LAMMPS 29 Sep 2021)")
    cfg = config.preset("small").replace(packing={"n_columns": 6, "n_rows": 4})
    steps = TINY // 4
    states = {}
    for name, lmp in (("environment", bench.lmp_path()), ("system", exe)):
        monkeypatch.setenv("LMP", lmp)
        monkeypatch.delenv("MPIRUN", raising=False)  # the mpirun beside it
        folder = tmp_path / name
        lammps_export.export(cfg, folder, lammps_export.ExportOptions(
            steps=steps, dump_every=steps, form="2021"))
        lammps_export.run_here(folder, 2)
        states[name] = lammps_import.read_run(folder, step=steps)[0]
    assert bench.probe_form() == "2021"  # the system's, LMP still naming it
    lammps_export.export(cfg, tmp_path / "m", lammps_export.ExportOptions(steps=10))
    with pytest.raises(RuntimeError, match="--lammps-form 2021"):
        lammps_export.run_here(tmp_path / "m", 1)
    a, b = states["environment"], states["system"]
    np.testing.assert_allclose(b["pos"], a["pos"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(b["vel"], a["vel"], rtol=0, atol=1e-10)


# -- import of synthetic dumps ----------------------------------------------------------------

def write_dump(path: Path, step: int, columns: dict, local: bool = False) -> None:
    what = "ENTRIES" if local else "ATOMS"
    rows = np.column_stack(list(columns.values())) if columns else np.zeros((0, 0))
    head = (f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF {what}\n{len(rows)}\n"
            f"ITEM: BOX BOUNDS ff fm pp\n0 0.1\n0 0.2\n-0.01 0.01\n"
            f"ITEM: {what} {' '.join(columns)}\n")
    with path.open("a") as fh:
        fh.write(head)
        np.savetxt(fh, rows, fmt="%.17g")


def synthetic_run(folder: Path, drop: str | None = None, per_type: bool = False) -> None:
    """Three disks (ids 7, 3, 5 in file order) in a 0.1 m box: 3 on the floor against the
    left wall, 5 beside it, 7 on top of both; two frames (steps 0 and 10). ``per_type``: the
    walls as the export writes them, one floor and one side fix per atom type (5 is type 2)."""
    cfg = config.preset("small").replace(packing={"box_width": 0.1})
    folder.mkdir()
    (folder / layout.SCENE).write_text(config.to_toml(cfg))
    manifest = {"format": layout.MANIFEST_FORMAT, "format_version": layout.MANIFEST_VERSION,
                "scene": "synthetic", "n_particles": 3, "box": [0.1, 0.2], "dt": 1e-5}
    fixes = {"floor": ["floor_1", "floor_2"], "side_walls": ["side_walls_1", "side_walls_2"]}
    if per_type:
        manifest["wall_fixes"] = fixes
    (folder / layout.MANIFEST).write_text(json.dumps(manifest))
    r = 0.008
    particles = {"id": [7, 3, 5], "type": [1, 1, 1], "x": [0.016, 0.008, 0.024],
                 "y": [0.0218, 0.008, 0.008], "z": [0, 0, 0], "radius": [r] * 3,
                 "mass": [0.0025] * 3, "vx": [0, 0, 0], "vy": [0, 0, 0],
                 "omegaz": [0, 0, 0], "fx": [0, 0, 0], "fy": [0, 0, 0]}
    names = list(layout.CONTACT_COLUMNS)
    # Pairs (7, 3) and (3, 5) touch; (5, 7) is listed twice (two ranks); (3, 7) does not
    # touch in its row's distance and is dropped.
    contacts = {names[0]: [7, 3, 5, 7], names[1]: [3, 5, 7, 5],
                names[2]: [0.0159, 0.0159, 0.0159, 0.0159],
                names[3]: [1.0, -2.0, 3.0, -3.0], names[4]: [4.0, 0.0, 5.0, -5.0],
                names[5]: [0.5, 0.0, 0.25, -0.25], names[6]: [0.0, 0.1, 0.0, 0.0]}
    wnames = list(layout.WALL_COLUMNS)
    walls = {"id": [7, 3, 5], wnames[1]: [0, 1, 1], wnames[2]: [0, 0.1, 0.2],
             wnames[3]: [0, 2.0, 3.0], wnames[4]: [0, 1, 0], wnames[5]: [0, 0.5, 0],
             wnames[6]: [0, -0.1, 0]}
    if per_type:  # disk 5 (row 3) moves to the type-2 fixes, the others stay on type 1
        cols = list(layout.wall_columns(fixes))
        old = [walls[c] for c in wnames[1:]]
        walls = {"id": walls["id"]}
        for name in cols[1:]:
            fix, col = name.split("[")[0][2:], int(name[-2]) - 1
            src = old[(3 if "side" in fix else 0) + col]
            type2 = fix.endswith("_2")
            walls[name] = [v if (row == 2) == type2 else 0 for row, v in enumerate(src)]
    if drop in contacts:
        del contacts[drop]
    for step in (0, 10):
        write_dump(folder / layout.PARTICLES, step, particles)
        write_dump(folder / layout.CONTACTS, step, contacts, local=True)
        write_dump(folder / layout.WALLS, step, walls)


def test_import_orders_pairs_and_names_walls(tmp_path):
    synthetic_run(tmp_path / "run")
    s, cfg = lammps_import.read_run(tmp_path / "run")
    assert int(s["step"]) == 10 and s["time"] == pytest.approx(1e-4)
    # Disk indices follow the ids: 3 -> 0, 5 -> 1, 7 -> 2.
    np.testing.assert_array_equal(s["radius"], [0.008] * 3)
    np.testing.assert_allclose(s["pos"][:, 0], [0.008, 0.024, 0.016])
    np.testing.assert_array_equal(s["contact_i"], [0, 0, 1])
    np.testing.assert_array_equal(s["contact_j"], [2, 1, 2])
    # (7, 3): the force on 7 from 3 was (1.5, 4), so on 3 from 7 it is (-1.5, -4).
    np.testing.assert_allclose(s["contact_force"], [[-1.5, -4.0], [-2.0, 0.1],
                                                    [3.25, 5.0]])
    np.testing.assert_array_equal(s["wall_contact_i"], [0, 0, 1])
    np.testing.assert_array_equal(s["wall_id"], [0, 2, 2])  # left wall, floor, floor
    np.testing.assert_allclose(s["wall_force"], [[0.5, -0.1], [0.1, 2.0], [0.2, 3.0]])
    assert cfg.packing.box_width == 0.1
    with pytest.raises(ConfigError, match="no frame at step 5"):
        lammps_import.read_run(tmp_path / "run", step=5)
    # The export's walls, one pair of fixes per atom type: the same contacts back.
    synthetic_run(tmp_path / "typed", per_type=True)
    t, _ = lammps_import.read_run(tmp_path / "typed")
    for key in ("wall_contact_i", "wall_id", "wall_force"):
        np.testing.assert_array_equal(t[key], s[key])


def test_import_refuses_a_dump_with_a_missing_column(tmp_path, capsys):
    missing = list(layout.CONTACT_COLUMNS)[5]  # the tangential force, p1
    synthetic_run(tmp_path / "run", drop=missing)
    with pytest.raises(ConfigError) as err:
        lammps_import.read_run(tmp_path / "run")
    assert layout.CONTACTS in str(err.value) and repr(missing) in str(err.value)
    assert cli(import_cli, [str(tmp_path / "run"), "--out", str(tmp_path / "o")]) == 2
    assert missing in capsys.readouterr().err
    assert not (tmp_path / "o" / "final.npz").exists()
    synthetic_run(tmp_path / "run2")
    (tmp_path / "run2" / layout.WALLS).unlink()  # a file missing: bad input, exit 2, named
    assert cli(import_cli, [str(tmp_path / "run2"), "--out", str(tmp_path / "o")]) == 2
    assert layout.WALLS in capsys.readouterr().err


def test_imported_state_is_a_final_npz(tmp_path):
    synthetic_run(tmp_path / "run")
    assert cli(import_cli, [str(tmp_path / "run"), "--out", str(tmp_path / "o"),
                            "--no-figures"]) == 0
    s = io.load_state(tmp_path / "o" / "final.npz")
    assert io.config_of(s).packing.box_width == 0.1
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["n_contacts"] == 3 and summary["source"] == "lammps"


# -- stages: final.npz and checkpoint.npz as the next stage's particle file -------------------

def small_state(n=5):
    x = 0.01 + 0.02 * np.arange(n)
    return {"pos": np.column_stack([x, np.full(n, 0.008)]), "vel": np.full((n, 2), 0.1),
            "omega": np.arange(n, dtype=float), "radius": np.full(n, 0.008),
            "mass": np.full(n, 0.0025), "box": np.array([0.12, 0.3]),
            "gravity": np.array([0.0, -9.81]), "step": np.int64(10), "time": np.float64(1e-4)}


def test_a_final_npz_seeds_the_next_stage(tmp_path):
    path = io.save_state(tmp_path / "final.npz", small_state(), config.preset("small"))
    cols = read_particle_file(path)
    np.testing.assert_array_equal(cols["omega"], np.arange(5.0))
    # The next stage: the same disks with gravity tilted, the box width from the file.
    cfg = config.preset("small").replace(packing={"particle_file": str(path)},
                                         run={"gravity_angle": 10.0})
    d = initial_disks(cfg)
    assert d.box == (0.12, 0.3)
    np.testing.assert_array_equal(d.pos, small_state()["pos"])
    np.testing.assert_array_equal(d.vel, small_state()["vel"])


def test_a_checkpoint_seeds_the_next_stage(tmp_path):
    s = small_state()
    arrays = {k: s[k] for k in ("pos", "vel", "omega", "radius", "box", "step", "time",
                                "gravity")}
    cfg = config.preset("small")
    arrays.update({
        "material_toml": np.asarray(config.to_toml(cfg)), "precision": np.asarray("f64"),
        "mode": np.asarray("serial"), "table_kind": np.asarray("half"),
        "field.state.pos": s["pos"], "format": np.asarray(io.CHECKPOINT_FORMAT),
        "format_version": np.int64(io.CHECKPOINT_VERSION),
        "taichi_dem_version": np.asarray("test"), "config_toml": np.asarray(config.to_toml(cfg))})
    path = io.atomic_savez(tmp_path / "checkpoint.npz", arrays)
    d = initial_disks(cfg.replace(packing={"particle_file": str(path), "box_width": 0.2}))
    assert d.box[0] == 0.2  # the scene's width wins over the file's
    np.testing.assert_array_equal(d.omega, s["omega"])


def test_an_npz_of_another_format_is_refused(tmp_path):
    cols = {k: np.ones(2) for k in ("x", "y", "vx", "vy", "omega", "radius")}
    np.savez(tmp_path / "other.npz", **cols, format=np.asarray("lammps.dump"))
    with pytest.raises(ConfigError, match="neither 'taichi_dem.state'.*no 'format' key"):
        read_particle_file(tmp_path / "other.npz")


def test_switched_off_physics_is_switched_off_in_the_deck():
    cfg = config.preset("frictionless").replace(packing={"n_columns": 6, "n_rows": 6},
                                                model={"global_damping": False})
    disks = initial_disks(cfg)
    text = "\n".join(bench.law_lines(cfg, disks, bench.model(cfg, disks)))
    pair = next(ln for ln in text.splitlines() if ln.startswith("pair_style")).split()
    assert pair[5:7] == ["0.0", "0.0"]  # gamma_t, mu
    assert "fix             integrate all nve\n" in text + "\n"
    assert "viscous" not in text
    assert text.count("linear_history 6600000.0 0.0 0.0") == 2  # walls: no damping, mu 0
