"""Trajectory output (docs/FORMATS.md): LAMMPS dumps read back by OVITO and by LAMMPS's
read_dump, VTK PolyData and its collection read back by the vtk package, the thermo log, the
[output] table, and one short real deposition with dumps on (written, resumed, read back)."""

import importlib.util
import json
import os
import shutil
import signal
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import taichi as ti

from taichi_dem import config
from taichi_dem.core.errors import ConfigError
from taichi_dem.files import io
from taichi_dem.trajectory import lammps_dump, thermo, vtk_xml
from taichi_dem.trajectory.frame import disk_contact_force, frame_of
from taichi_dem.trajectory.recorder import Recorder

from .helpers import ovito_pipeline, tool_part_missing


def _missing(module: str) -> str | None:
    return None if importlib.util.find_spec(module) else f"the {module} package is not installed"


def synthetic(n=30, step=1000, seed=0) -> dict:
    """A snapshot-shaped dict: disks in a 0.3 m box, four pairs, two wall contacts."""
    rng = np.random.default_rng(seed)
    pos = np.column_stack([rng.uniform(0.02, 0.28, n), rng.uniform(0.01, 0.2, n)])
    radius = rng.choice([0.008, 0.009], n)
    pos[3] = (radius[3] - 1e-5, 0.1)  # overlapping the left wall by 1e-5 m
    return dict(pos=pos, vel=rng.normal(size=(n, 2)), omega=rng.normal(size=n), radius=radius,
                mass=4 / 3 * np.pi * 1180 * radius**3, contact_i=np.array([0, 1, 2, 5]),
                contact_j=np.array([1, 4, 7, 9]), contact_force=rng.normal(size=(4, 2)),
                wall_contact_i=np.array([3, 6]), wall_id=np.array([0, 2]),
                wall_force=rng.normal(size=(2, 2)), box=np.array([0.3, 0.25]),
                gravity=np.array([0.0, -9.81]), step=np.int64(step), time=np.float64(step * 5e-6))


# -- what a frame holds -------------------------------------------------------------------

def test_frame_force_sums_and_signs():
    s = synthetic()
    f = disk_contact_force(s)
    # pairs cancel (Newton's third law): the total is the wall forces'
    np.testing.assert_allclose(f.sum(axis=0), s["wall_force"].sum(axis=0), atol=1e-12)
    np.testing.assert_allclose(f[4], -s["contact_force"][1], atol=1e-15)
    # a pair pushed apart (force on i points away from j) is in compression, fn > 0
    s["pos"][0], s["pos"][1] = (0.1, 0.1), (0.11, 0.1)
    s["contact_force"][0] = (-2.0, 0.5)
    fr = frame_of(s)
    assert fr.fn[0] == pytest.approx(2.0) and fr.ft[0] == pytest.approx(0.5)  # t = (0, 1)
    np.testing.assert_allclose(fr.branch[0], (0.01, 0.0), atol=1e-15)


# -- LAMMPS dumps ---------------------------------------------------------------------------

def same(got, want):
    """Equal to the last bit or so: OVITO's text parser is not correctly rounded (values
    written with 17 digits come back up to 1 ulp off; LAMMPS and vtk read them exactly), and
    OVITO holds Radius in float32 (also 1 ulp off)."""
    ulp = np.finfo(np.asarray(got).dtype).eps if np.asarray(got).dtype.kind == "f" else 0
    np.testing.assert_allclose(got, want, rtol=2 * ulp, atol=0)


def test_lammps_dumps_round_trip_through_ovito(tmp_path):
    if _missing("ovito"):
        pytest.skip(_missing("ovito"))
    s = synthetic()
    fr = frame_of(s)
    lammps_dump.write_frame(tmp_path, fr)
    data = ovito_pipeline(tmp_path / "dump.particles.*.txt",
                          tmp_path / "dump.contacts.*.txt").compute()
    p = data.particles
    same(p["Particle Identifier"][...], np.arange(1, 31))
    same(p["Position"][:, :2], s["pos"])
    same(p["Radius"][...], s["radius"])
    same(p["Force"][:, :2], disk_contact_force(s))
    same(p["Velocity"][:, :2], s["vel"])
    same(p["Angular Velocity"][:, 2], s["omega"])
    np.testing.assert_array_equal(data.cell[:2, 3], (0.0, 0.0))  # cell origin at the corner
    np.testing.assert_allclose(np.diag(data.cell[:2, :2]), s["box"])
    b = p.bonds
    np.testing.assert_array_equal(b.topology[...], np.column_stack([s["contact_i"],
                                                                    s["contact_j"]]))
    same(np.column_stack([b["fx"][...], b["fy"][...]]),
                                  s["contact_force"])
    same(b["fn"][...], fr.fn)


@pytest.mark.parametrize("dim", [2, 3])
def test_lammps_particle_dump_is_read_by_lammps_read_dump(tmp_path, dim):
    from taichi_dem.interop.lammps_deck import lmp_path

    lmp = lmp_path()
    if lmp is None:
        pytest.skip("LAMMPS (lmp) is not installed")
    s = synthetic() if dim == 2 else synthetic_3d()
    lammps_dump.write_frame(tmp_path, frame_of(s))
    axes = "xy" if dim == 2 else "xyz"
    columns = " ".join([*axes, *(f"v{a}" for a in axes), *(f"f{a}" for a in axes)])
    box = ("boundary f f p\nregion box block 0 0.3 0 0.25 -0.009 0.009" if dim == 2 else
           "boundary f f f\nregion box block 0 0.3 0 0.2 0 0.25")
    # 30 atoms to replace (read_dump sets the forces of atoms it replaces, not of added ones;
    # in 2D it takes neither z nor radius)
    (tmp_path / "in.read").write_text(
        f"units si\ndimension {dim}\natom_style sphere\n{box}\ncreate_box 2 box\n"
        + "create_atoms 1 single 0.15 0.1 0.0\n" * 30
        + f"read_dump dump.particles.{int(s['step']):010d}.txt {int(s['step'])} {columns} box yes\n"
        f"write_dump all custom back.txt id {columns} modify format float %.17g\n")
    done = subprocess.run([lmp, "-in", "in.read", "-log", "none"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=60,
                          env=dict(os.environ, OMP_NUM_THREADS="1"))
    assert done.returncode == 0, done.stdout[-2000:]
    assert "30 atoms replaced" in done.stdout
    back = np.loadtxt(tmp_path / "back.txt", skiprows=9)
    back = back[np.argsort(back[:, 0])]
    np.testing.assert_array_equal(back[:, 0], np.arange(1, 31))
    np.testing.assert_array_equal(back[:, 1:1 + dim], s["pos"])
    np.testing.assert_array_equal(back[:, 1 + dim:1 + 2 * dim], s["vel"])
    np.testing.assert_array_equal(back[:, 1 + 2 * dim:], disk_contact_force(s))


# -- VTK ------------------------------------------------------------------------------------

def _read_vtp(path):
    import vtk
    from vtk.util.numpy_support import vtk_to_numpy

    reader = vtk.vtkXMLPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    assert not reader.GetErrorCode(), path
    poly = reader.GetOutput()

    def get(data, name):
        return vtk_to_numpy(data.GetArray(name))

    return poly, get


def test_vtk_frame_and_collection_round_trip_through_vtk(tmp_path):
    if _missing("vtk"):
        pytest.skip(_missing("vtk"))
    from vtk.util.numpy_support import vtk_to_numpy

    entries = []
    for step in (0, 1000):
        s = synthetic(step=step, seed=step)
        path = vtk_xml.write_frame(tmp_path, frame_of(s))
        entries.append((float(s["time"]), path.name))
    vtk_xml.write_collection(tmp_path / "t.pvd", entries)
    poly, get = _read_vtp(tmp_path / "frame.0000001000.vtp")
    n, m = 30, 4
    assert (poly.GetNumberOfPoints(), poly.GetNumberOfVerts(), poly.GetNumberOfLines()) == (n, n,
                                                                                            m)
    np.testing.assert_array_equal(vtk_to_numpy(poly.GetPoints().GetData()),
                                  np.column_stack([s["pos"], np.zeros(n)]))
    pd, cd = poly.GetPointData(), poly.GetCellData()
    np.testing.assert_array_equal(get(pd, "radius"), s["radius"])
    np.testing.assert_array_equal(get(pd, "omega"), s["omega"])
    np.testing.assert_array_equal(get(pd, "velocity")[:, :2], s["vel"])
    np.testing.assert_array_equal(get(pd, "force")[:, :2], disk_contact_force(s))
    np.testing.assert_array_equal(vtk_to_numpy(poly.GetLines().GetConnectivityArray()),
                                  np.column_stack([s["contact_i"], s["contact_j"]]).ravel())
    np.testing.assert_array_equal(get(cd, "cell_kind"), [0] * n + [1] * m)
    np.testing.assert_array_equal(get(cd, "contact_force")[n:, :2], s["contact_force"])
    np.testing.assert_array_equal(get(cd, "f_mag")[n:],
                                  np.linalg.norm(s["contact_force"], axis=1))
    assert get(poly.GetFieldData(), "TIME")[0] == s["time"]
    # the collection, parsed independently (the vtk wheel has no vtkPVDReader)
    root = ET.parse(tmp_path / "t.pvd").getroot()
    assert root.get("type") == "Collection"
    sets = root.find("Collection").findall("DataSet")
    assert [(float(d.get("timestep")), d.get("file")) for d in sets] == entries
    for d in sets:
        assert _read_vtp(tmp_path / d.get("file"))[0].GetNumberOfPoints() == n


# -- 3D: spheres -------------------------------------------------------------------------

def synthetic_3d(n=30, step=2000, seed=1) -> dict:
    """A 3D snapshot-shaped dict: spheres in a 0.3 x 0.2 x 0.25 m box (x wide, y deep, z
    up), three pairs, two wall contacts; pair (0, 1) lies along x with a known force."""
    rng = np.random.default_rng(seed)
    pos = np.column_stack([rng.uniform(0.02, 0.28, n), rng.uniform(0.02, 0.18, n),
                           rng.uniform(0.01, 0.2, n)])
    radius = rng.choice([0.008, 0.009], n)
    pos[0], pos[1] = (0.10, 0.10, 0.10), (0.11, 0.10, 0.10)
    force = rng.normal(size=(3, 3))
    force[0] = (-2.0, 0.3, 0.4)  # on 0 from 1: pushed apart by 2 N, 0.5 N tangential
    return dict(pos=pos, vel=rng.normal(size=(n, 3)), omega=rng.normal(size=(n, 3)),
                radius=radius, mass=4 / 3 * np.pi * 1180 * radius**3,
                contact_i=np.array([0, 2, 5]), contact_j=np.array([1, 7, 9]),
                contact_force=force, wall_contact_i=np.array([3, 6]), wall_id=np.array([0, 4]),
                wall_force=rng.normal(size=(2, 3)), box=np.array([0.3, 0.2, 0.25]),
                periodic_x=np.bool_(False), periodic_y=np.bool_(False),
                gravity=np.array([0.0, 0.0, -9.81]), step=np.int64(step),
                time=np.float64(step * 5e-6))


def test_a_3d_frame_has_3_vectors_and_the_tangential_magnitude():
    s = synthetic_3d()
    fr = frame_of(s)
    assert fr.dim == 3 and fr.pos.shape == (30, 3) and fr.omega.shape == (30, 3)
    assert fr.fn[0] == pytest.approx(2.0) and fr.ft[0] == pytest.approx(0.5)
    np.testing.assert_allclose(fr.branch[0], (0.01, 0.0, 0.0), atol=1e-15)
    np.testing.assert_allclose(fr.force.sum(axis=0), s["wall_force"].sum(axis=0), atol=1e-12)
    text = lammps_dump.particles_text(fr)
    assert "ITEM: BOX BOUNDS ff ff fm" in text
    assert "ITEM: ATOMS " + " ".join(lammps_dump.PARTICLE_COLUMNS_3D) in text
    wrapped = frame_of(dict(s, periodic_x=np.bool_(True), periodic_y=np.bool_(True)))
    assert "ITEM: BOX BOUNDS pp pp fm" in lammps_dump.contacts_text(wrapped)


def test_3d_lammps_dumps_round_trip_through_ovito(tmp_path):
    if _missing("ovito"):
        pytest.skip(_missing("ovito"))
    s = synthetic_3d()
    fr = frame_of(s)
    lammps_dump.write_frame(tmp_path, fr)
    data = ovito_pipeline(tmp_path / "dump.particles.*.txt",
                          tmp_path / "dump.contacts.*.txt", dim=3).compute()
    p = data.particles
    same(p["Position"][...], s["pos"])
    same(p["Radius"][...], s["radius"])
    same(p["Velocity"][...], s["vel"])
    same(p["Angular Velocity"][...], s["omega"])
    same(p["Force"][...], disk_contact_force(s))
    np.testing.assert_allclose(np.diag(data.cell[:3, :3]),
                               (0.3, 0.2, max(0.25, (s["pos"][:, 2] + s["radius"]).max())))
    assert tuple(data.cell.pbc) == (False, False, False)
    b = p.bonds
    np.testing.assert_array_equal(b.topology[...], np.column_stack([s["contact_i"],
                                                                    s["contact_j"]]))
    same(np.column_stack([b["fx"][...], b["fy"][...], b["fz"][...]]), s["contact_force"])
    same(b["ft"][...], fr.ft)


def test_3d_vtk_frame_round_trips_through_vtk(tmp_path):
    if _missing("vtk"):
        pytest.skip(_missing("vtk"))
    from vtk.util.numpy_support import vtk_to_numpy

    s = synthetic_3d()
    path = vtk_xml.write_frame(tmp_path, frame_of(s))
    poly, get = _read_vtp(path)
    np.testing.assert_array_equal(vtk_to_numpy(poly.GetPoints().GetData()), s["pos"])
    pd, cd = poly.GetPointData(), poly.GetCellData()
    np.testing.assert_array_equal(get(pd, "omega"), s["omega"])
    np.testing.assert_array_equal(get(pd, "velocity"), s["vel"])
    np.testing.assert_array_equal(get(pd, "force"), disk_contact_force(s))
    np.testing.assert_array_equal(get(cd, "contact_force")[30:], s["contact_force"])
    assert get(poly.GetFieldData(), "PERIODIC_Y")[0] == 0


def test_a_3d_deposition_dumps_its_spheres(tmp_path):
    """``output.dump_every`` in a 3D scene (the example's spheres, 4 x 4 x 4): LAMMPS dumps
    and VTK frames at every dump step, and the last particle dump is final.npz's state."""
    from taichi_dem.interop.lammps_dump import read_frame
    from taichi_dem.runs.deposition import Options, deposit

    examples = Path(__file__).resolve().parents[1] / "examples"
    cfg = config.load_scene(str(examples / "spheres.toml")).replace(
        packing={"n_columns": 4, "n_depth": 4, "n_rows": 4},
        run={"steps": 2000, "frames": 0}, output={"dump_every": 1000, "thermo_every": 1000})
    out = tmp_path / "run"
    try:
        summary = deposit(cfg, out, Options(progress=False, threads=2))
    finally:
        ti.reset()
    folder = out / "trajectory"
    assert summary["trajectory_frames"] == 3
    assert (out / "force_chains.png").stat().st_size > 10_000  # a slab's chains
    for name in ("force_pdf.png", "bottom_forces.png"):  # the PDF, the floor from above
        assert (out / name).stat().st_size > 10_000, name
    # taichi-dem stress on a 3D state: its slab stresses (a pile still falling: no balance)
    from taichi_dem.cli.main import main as cli_main

    assert cli_main(["stress", "--state", str(out / "final.npz"), "--out",
                     str(tmp_path / "stress")]) == 0
    report = json.loads((tmp_path / "stress" / "stress.json").read_text())
    assert len(report["sigma_Pa"]) == len(report["slab_z_m"]) > 0
    assert (tmp_path / "stress" / "stress_depth.png").stat().st_size > 10_000
    assert sorted(p.name for p in folder.glob("frame.*.vtp")) == [
        f"frame.{s:010d}.vtp" for s in (0, 1000, 2000)]
    state = io.load_state(out / "final.npz")
    frame = read_frame(folder / "dump.particles.0000002000.txt")
    assert list(frame.columns)[:5] == ["id", "type", "x", "y", "z"]
    order = np.argsort(frame.columns["id"])
    got = np.column_stack([frame.columns[c][order] for c in ("x", "y", "z")])
    np.testing.assert_array_equal(got, state["pos"])
    spin = np.column_stack([frame.columns[c][order] for c in ("omegax", "omegay", "omegaz")])
    np.testing.assert_array_equal(spin, state["omega"])
    assert thermo.read_thermo(out / "thermo.csv")["step"].tolist() == [0, 1000, 2000]


# -- thermo ---------------------------------------------------------------------------------

def test_thermo_row_of_a_synthetic_snapshot():
    s = synthetic()
    inertia = 0.4 * s["mass"] * s["radius"] ** 2
    row = thermo.thermo_row(s, inertia, trim=0.1)
    ke = 0.5 * s["mass"] * (s["vel"] ** 2).sum(axis=1)
    assert row["ke_trans"] == pytest.approx(ke.sum(), rel=1e-14)
    kt = np.sort(ke + 0.5 * inertia * s["omega"] ** 2)[:27]  # the 3 fastest of 30 left out
    assert row["ke_trimmed_per_disk"] == pytest.approx(kt.mean(), rel=1e-14)
    assert (row["left_fx"], row["left_fy"]) == tuple(s["wall_force"][0])
    assert (row["floor_fx"], row["floor_fy"]) == tuple(s["wall_force"][1])
    assert row["right_fx"] == row["right_fy"] == 0.0
    r, i, j = s["radius"], s["contact_i"], s["contact_j"]
    # every pair 1 mm apart: the left-wall overlap of disk 3 is the largest
    for a, b in zip(i, j, strict=True):
        s["pos"][b] = s["pos"][a] + (r[a] + r[b] + 1e-3, 0.0)
    assert thermo.max_overlap_ratio(s) == pytest.approx(1e-5 / r[3], rel=1e-9)
    s["pos"][j[0]] = s["pos"][i[0]] + (r[i[0]] + r[j[0]] - 3e-5, 0.0)  # overlapping 3e-5 m
    want = 3e-5 / min(r[i[0]], r[j[0]])
    assert thermo.max_overlap_ratio(s) == pytest.approx(want, rel=1e-9)


def test_recorder_on_resume_drops_what_came_after_the_checkpoint(tmp_path):
    cfg = config.preset("small").replace(output={"dump_every": 1000})
    folder = tmp_path / "trajectory"
    folder.mkdir()
    entries = []
    for step in range(0, 5001, 1000):
        s = synthetic(step=step)
        lammps_dump.write_frame(folder, frame_of(s))
        entries.append((float(s["time"]), vtk_xml.write_frame(folder, frame_of(s)).name))
    vtk_xml.write_collection(folder / "trajectory.pvd", entries)
    rows = "".join(thermo.format_row(thermo.thermo_row(synthetic(step=k), np.ones(30), 0.01))
                   for k in range(0, 5001, 1000))
    (tmp_path / "thermo.csv").write_text(thermo.HEADER + "\n" + rows + "5000,0.02,4")  # cut
    rec = Recorder(tmp_path, cfg, 1000, resume_step=3000, log=lambda *_: None)
    assert sorted(p.name for p in folder.glob("dump.particles.*")) == [
        f"dump.particles.{k:010d}.txt" for k in (0, 1000, 2000, 3000)]
    assert len(list(folder.glob("*.vtp"))) == len(list(folder.glob("dump.contacts.*"))) == 4
    assert [e[1] for e in vtk_xml.read_collection(folder / "trajectory.pvd")] == [
        e[1] for e in entries[:4]]
    np.testing.assert_array_equal(thermo.read_thermo(tmp_path / "thermo.csv")["step"],
                                  [0, 1000, 2000, 3000])
    assert (rec.frames, rec.rows, rec.last_dump, rec.last_row) == (4, 4, 3000, 3000)
    Recorder(tmp_path, cfg, 1000, resume_step=None)  # a fresh run clears them all
    assert not list(folder.iterdir())
    assert (tmp_path / "thermo.csv").read_text() == thermo.HEADER + "\n"


# -- the [output] table ---------------------------------------------------------------------

@pytest.mark.parametrize("bad, message", [
    ({"dump_every": -5}, "output.dump_every = -5: must be >= 0 steps (0: no dumps)"),
    ({"thermo_every": 2.5}, "output.thermo_every = 2.5: must be an integer, not float"),
    ({"formats": "vtk"}, "output.formats = 'vtk': must be a list of format names"),
    ({"formats": ["lamps"]}, "output.formats = 'lamps': must be one of lammps, vtk (did you "
                             "mean 'lammps'?)"),
    ({"formats": [], "dump_every": 10}, "output.formats = []: is empty while "
                                        "output.dump_every = 10"),
    ({"dumpevery": 1}, "[output] unknown key 'dumpevery' (did you mean 'dump_every'?)"),
])
def test_output_table_errors_name_key_value_and_range(bad, message):
    with pytest.raises(ConfigError) as err:
        config.preset("small").replace(output=bad)
    assert message in str(err.value)


def test_output_table_round_trips_and_old_scenes_load():
    cfg = config.preset("small").replace(output={"dump_every": 500, "thermo_every": 250,
                                                 "formats": ["vtk"]})
    assert config.loads_toml(config.to_toml(cfg)) == cfg and cfg.output.formats == ("vtk",)
    old = config.loads_toml('preset = "small"\n[run]\nsteps = 100\n')  # no [output]
    assert old.output == config.Output() and old.output.dump_every == 0
    # automatic thermo cadence: ~200 rows in multiples of the callback's, dumps or not
    assert cfg.replace(output={"thermo_every": 0}).output.thermo_cadence(10**5, 1000) == 1000
    assert old.output.thermo_cadence(300_000, 1000) == 2000


def test_dumps_do_not_thin_the_thermo_log():
    """The small scene's 120,000 steps log 121 thermo rows; --dump-every 20000 once cut
    them to 7 (the automatic cadence was the dump's). Rows and dumps keep their own
    cadences, and the callback comes at both."""
    from taichi_dem.runs.cadence import cadence, thermo_every

    plain = config.preset("small")
    dumped = plain.replace(output={"dump_every": 20_000})
    assert thermo_every(plain) == thermo_every(dumped) == 1000  # 121 rows, steps 0 .. 120,000
    assert cadence(dumped)[1] == 1000
    odd = plain.replace(output={"dump_every": 1500})
    assert thermo_every(odd) == 1000 and cadence(odd)[1] == 500  # lands on both
    assert thermo_every(plain.replace(output={"dump_every": 20_000, "thermo_every": 4000})) \
        == 4000  # the user's cadence is kept


def test_callback_cadence_lands_on_every_dump_and_row():
    from taichi_dem.runs.cadence import cadence

    cfg = config.preset("small").replace(run={"steps": 12_000, "frames": 4},
                                         output={"dump_every": 1500, "thermo_every": 750})
    frame_every, every = cadence(cfg)
    assert frame_every == 3000 and every == 250  # gcd(3000, 1000, 1500, 750)
    # no dumps: the automatic thermo rows ride on the callbacks the movie needs anyway
    for frames, want in ((4, (3000, 1000)), (40, (300, 300)), (0, (0, 1000))):
        plain = cfg.replace(run={"frames": frames}, output={"dump_every": 0, "thermo_every": 0})
        assert cadence(plain) == want, frames


# -- one short real deposition ----------------------------------------------------------------

STEPS, DUMP = 24_000, 8000


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The small scene, 24,000 steps, dumps and thermo rows every 8000, stopped by a
    SIGTERM at its step-8000 checkpoint, left with a frame and a row of step 12,000 (as a run
    killed after writing them leaves them), then resumed to the end. Two Taichi runs: kernel
    compiles dominate."""
    from taichi_dem.runs.deposition import Options, deposit

    cfg = config.preset("small").replace(run={"steps": STEPS, "frames": 0},  # a row each dump
                                         output={"dump_every": DUMP, "thermo_every": DUMP})
    out = tmp_path_factory.mktemp("traj") / "run"
    opts = Options(progress=False, threads=2, checkpoint_every=DUMP)

    def log(msg):
        if msg.startswith(f"checkpoint at step {DUMP}"):
            os.kill(os.getpid(), signal.SIGTERM)

    stopped = deposit(cfg, out, opts, log=log)
    folder = out / "trajectory"
    stale = sorted(folder.iterdir())
    for path in stale:  # copies that claim step 12,000
        if f".{DUMP:010d}." in path.name:
            shutil.copy(path, path.with_name(path.name.replace(f"{DUMP:010d}", f"{12_000:010d}")))
    with (out / "thermo.csv").open("a") as fh:
        fh.write(thermo.format_row(thermo.thermo_row(synthetic(step=12_000), np.ones(30), 0.0)))
    lines = []
    resumed = deposit(None, out, opts, resume=True, log=lines.append)
    ti.reset()
    return out, stopped, resumed, lines


def test_real_run_thermo_and_dumps_match_the_final_state(runs):
    out, _, summary, _ = runs
    state = io.load_state(out / "final.npz")
    t = thermo.read_thermo(out / "thermo.csv")
    np.testing.assert_array_equal(t["step"], np.arange(0, STEPS + 1, DUMP))
    last = {k: v[-1] for k, v in t.items()}
    # the kinetic energy of the Taichi guard reduction (summary.json) and of final.npz
    assert last["ke_trans"] + last["ke_rot"] == pytest.approx(summary["kinetic_energy"],
                                                              rel=1e-12)
    ke_t = 0.5 * np.sum(state["mass"] * np.sum(state["vel"] ** 2, axis=1))
    assert last["ke_trans"] == pytest.approx(ke_t, rel=1e-13)
    assert last["ke_trimmed_per_disk"] == pytest.approx(summary["trimmed_ke_per_disk"],
                                                        rel=1e-12)
    assert last["n_contacts"] == len(state["contact_i"]) == summary["n_contacts"] > 20
    assert last["floor_fy"] == pytest.approx(summary["bottom_wall_force_y"], rel=1e-12)
    assert last["max_overlap_ratio"] == pytest.approx(summary["max_overlap_ratio"], rel=1e-9)
    assert (out / "energy.png").stat().st_size > 0
    if _missing("ovito"):
        tool_part_missing(f"OVITO part: {_missing('ovito')}")
        return
    pipe = ovito_pipeline(out / "trajectory" / "dump.particles.*.txt",
                          out / "trajectory" / "dump.contacts.*.txt")
    assert pipe.source.num_frames == 4
    data = pipe.compute(3)
    assert data.attributes["Timestep"] == STEPS
    same(data.particles["Position"][:, :2], state["pos"])
    same(data.particles["Radius"][...], state["radius"])
    same(data.particles["Force"][:, :2], disk_contact_force(state))
    bonds = data.particles.bonds
    np.testing.assert_array_equal(bonds.topology[...],
                                  np.column_stack([state["contact_i"], state["contact_j"]]))
    same(np.column_stack([bonds["fx"][...], bonds["fy"][...]]), state["contact_force"])


def test_real_run_resumed_drops_what_came_after_its_checkpoint_and_appends(runs):
    out, stopped, resumed, lines = runs
    assert stopped["interrupted"] and stopped["steps"] == DUMP
    assert stopped["trajectory_frames"] == stopped["thermo_rows"] == 2  # steps 0 and 8000
    assert resumed["steps"] == STEPS and resumed["resumed_from_step"] == DUMP
    assert resumed["trajectory_frames"] == resumed["thermo_rows"] == 4
    assert "resume: dropped 3 trajectory files past step 8000" in lines
    steps = [0, 8000, 16_000, 24_000]
    folder = out / "trajectory"
    for pattern in ("dump.particles.{:010d}.txt", "dump.contacts.{:010d}.txt",
                    "frame.{:010d}.vtp"):
        assert sorted(folder.glob(pattern.format(0).replace("0" * 10, "*"))) == [
            folder / pattern.format(k) for k in steps]
    sets = ET.parse(folder / "trajectory.pvd").getroot().iter("DataSet")
    assert [(float(d.get("timestep")), d.get("file")) for d in sets] == [
        (pytest.approx(k * 5e-6, rel=1e-12), f"frame.{k:010d}.vtp") for k in steps]
    if _missing("vtk"):
        tool_part_missing(f"VTK part: {_missing('vtk')}")
        return
    state = io.load_state(out / "final.npz")
    poly, get = _read_vtp(folder / f"frame.{STEPS:010d}.vtp")
    np.testing.assert_array_equal(get(poly.GetPointData(), "radius"), state["radius"])
    np.testing.assert_array_equal(get(poly.GetCellData(), "contact_force")[400:, :2],
                                  state["contact_force"])
