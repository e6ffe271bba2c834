"""A 3D sphere pile settles under gravity in a walled box: the floor and the walls carry its
weight, and its packing fraction and coordination are reported.

The scene is ``examples/spheres.toml`` shrunk to 6 x 6 x 6 spheres (the bidisperse sizes of
the paper, the linear law, friction 0.3 on spheres and walls), run until its trimmed kinetic
energy per sphere is below the scene's settle_ke. At rest the z components of the walls'
forces on the spheres (the floor's push and the side walls' friction) add up to the weight,
sum m g, within 1e-3, averaged over 0.05 s after the settle test (at an instant a rattler's
bounce moves the sum; what the mean leaves is the spheres' mean d p_z / dt: measured at rest,
1e-12 between bounces). The packing fraction lies below random close packing, 0.64, and
above 0.45: a poured frictional pile settles near random loose packing (Onoda & Liniger 1990:
0.555 at the limit of zero gravity), and a box six spheres wide loses some of it to the
walls' looser layers. The mean number of sphere-sphere contacts of the non-rattlers lies
between 3 and 6: a frictional sphere is held by at least 4 contacts (isostatic, Silbert et
al. 2002), some of them the floor's and the walls' (not counted here); a frictionless
packing needs 6.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import taichi as ti

from taichi_dem import config
from taichi_dem.analysis.slab_stress import slab_stress
from taichi_dem.analysis.structure import floor_map
from taichi_dem.analysis.summary import summarise
from taichi_dem.engine.simulation import Simulation
from taichi_dem.trajectory.write import write_dump, write_vtk

from .helpers import ovito_pipeline, tool_part_missing

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

N_SIDE = 6
SAMPLES, SAMPLE_EVERY = 50, 200  # the walls' load averaged over 50 x 200 steps (0.05 s)


def pile_scene():
    cfg = config.load_toml(EXAMPLES / "spheres.toml")
    return cfg.replace(packing={"n_columns": N_SIDE, "n_depth": N_SIDE, "n_rows": N_SIDE})


def test_pile_settles_and_walls_carry_its_weight(tmp_path):
    """... and a checkpoint of the settled pile, restored into a fresh simulation, goes on as
    the pile does, bit for bit (serial CPU), its 3D springs included; the checkpoint is read
    back through the same checks as a 2D one (io.load_checkpoint: shapes (N, 3), box (3,))."""
    from taichi_dem.engine.backend import runtime
    from taichi_dem.engine.checkpoint import restore_checkpoint, save_checkpoint
    from taichi_dem.files import io
    from taichi_dem.setup.scene import disks_of_checkpoint

    cfg = pile_scene().replace(numerics={"mode": "serial"})
    rt = runtime.init("cpu", "f64", threads=2)
    try:
        sim = Simulation(cfg, rt)
        result = sim.run()
        snap = sim.snapshot()
        dumps = write_dump(sim, tmp_path / "frames")
        vtp = write_vtk(sim, tmp_path / "frames")
        # the walls' vertical push, N, averaged over 0.05 s of rest: a rattler's bounce
        # moves the sum at an instant (the mean is the weight less the spheres' d p_z / dt)
        carried = 0.0
        for _ in range(SAMPLES):
            sim.advance(SAMPLE_EVERY)
            carried += float(sim.servo.force_vectors(sim.table)[:, 2].sum()) / SAMPLES
        names = sim.wall_names
        floor = sim.wall("bottom")
        floor_force, floor_height = floor.force, floor.position
        path = save_checkpoint(tmp_path / "ck.npz", sim)
        sim.advance(2_000)
        ahead = sim.snapshot()
    finally:
        ti.reset()
    # resumed in a runtime of its own, as a run resumed later is (and a second Simulation
    # in one runtime would compile every kernel again: a new one loads the first's)
    ck = io.load_checkpoint(path)
    # --resume takes it as a 3D run's checkpoint: N_SIDE**3 spheres, not N_SIDE**2 disks
    from taichi_dem.runs.deposition import _resume_checkpoint

    (tmp_path / "run").mkdir()
    shutil.copy(path, tmp_path / "run" / "checkpoint.npz")
    assert int(_resume_checkpoint(tmp_path / "run")["step"]) == int(ck["step"])
    rt = runtime.init("cpu", "f64", threads=2)
    try:
        again = Simulation(cfg, rt, disks_of_checkpoint(ck))
        restore_checkpoint(again, ck)
        again.advance(2_000)
        resumed = again.snapshot()
    finally:
        ti.reset()
    stats = summarise(snap)
    weight = stats["total_weight"]
    print(f"{sim.n} spheres settled={result.settled} after {sim.step} steps "
          f"({sim.time:.3f} s): walls carry {carried:.6g} N of {weight:.6g} N "
          f"({carried / weight - 1:+.2e}); floor {stats['bottom_wall_force_z']:.4g} N, "
          f"sides {stats['side_wall_force_z']:.4g} N; packing {stats['packing_fraction']:.4f}, "
          f"coordination {stats['mean_coordination']:.3f} "
          f"({stats['mean_coordination_no_rattlers']:.3f} without {stats['n_rattlers']} "
          f"rattlers)")
    assert result.settled
    assert carried == pytest.approx(weight, rel=1e-3)
    assert stats["bottom_wall_force_z"] + stats["side_wall_force_z"] == pytest.approx(
        weight, rel=0.05)  # the snapshot's, at one instant
    assert stats["floor_share"] == stats["bottom_wall_force_z"] / weight
    assert stats["side_wall_share"] == stats["side_wall_force_z"] / weight
    assert 0.45 < stats["packing_fraction"] < 0.64
    # Newton on every plane: each slab's sigma_zz is the weight above less the side walls'
    # support, over the floor (to the spheres' m a_z, as the walls' sum above at an instant)
    d = 2.0 * float(np.mean(snap["radius"]))
    slabs = slab_stress(snap, np.arange(0.0, float(snap["pos"][:, 2].max()), d))
    worst = np.max(np.abs(slabs.sigma[:, 2, 2] - slabs.static)) / slabs.static[0]
    print(f"slab sigma_zz against the static balance: worst {worst:.2e} of the floor's "
          f"{slabs.static[0]:.4g} Pa")
    assert worst < 0.05
    xy, fz = floor_map(snap)  # the floor map's contacts: summary.json's floor force, in the box
    assert fz.sum() == pytest.approx(stats["bottom_wall_force_z"], rel=1e-12)
    assert np.all((xy >= 0.0) & (xy <= np.asarray(snap["box"])[:2]))
    assert 3.0 < stats["mean_coordination_no_rattlers"] < 6.0
    assert np.all(snap["pos"][:, 2] > 0)
    # the walls by name: the floor (z = 0) pushes up with most of the weight
    assert names == ("left", "right", "bottom", "front", "back")
    assert floor_height == 0.0 and 0.9 * weight < floor_force < 1.01 * weight
    assert ck["pos"].shape == (len(snap["pos"]), 3) and ck["omega"].shape[1] == 3
    assert np.count_nonzero(np.linalg.norm(ahead["contact_force"], axis=1)) > 100
    for key in ("pos", "vel", "omega", "contact_force", "wall_force"):
        np.testing.assert_array_equal(ahead[key], resumed[key], err_msg=key)
    check_frames_against(snap, dumps, vtp)


def check_frames_against(snap, dumps, vtp):
    """The settled pile's LAMMPS dumps, read by OVITO, and its VTK frame, read by vtk, are
    its snapshot: the spheres' positions, spins and radii and the contacts as bonds with
    their 3D forces (OVITO's text parser to an ulp, vtk exactly)."""
    import importlib.util

    n = len(snap["radius"])
    if importlib.util.find_spec("ovito") is None:
        tool_part_missing("OVITO part: the ovito package is not installed")
    else:
        data = ovito_pipeline(dumps[0], dumps[1], dim=3).compute()
        p = data.particles
        ulp = dict(rtol=2 * np.finfo(float).eps, atol=0)
        np.testing.assert_allclose(p["Position"][...], snap["pos"], **ulp)
        np.testing.assert_allclose(p["Angular Velocity"][...], snap["omega"], **ulp)
        np.testing.assert_allclose(p["Radius"][...], snap["radius"], rtol=1e-7)  # float32
        np.testing.assert_array_equal(p.bonds.topology[...],
                                      np.column_stack([snap["contact_i"], snap["contact_j"]]))
        force = np.column_stack([p.bonds[c][...] for c in ("fx", "fy", "fz")])
        np.testing.assert_allclose(force, snap["contact_force"], **ulp)
    if importlib.util.find_spec("vtk") is None:
        tool_part_missing("VTK part: the vtk package is not installed")
        return
    import vtk
    from vtk.util.numpy_support import vtk_to_numpy

    reader = vtk.vtkXMLPolyDataReader()
    reader.SetFileName(str(vtp))
    reader.Update()
    poly = reader.GetOutput()
    assert poly.GetNumberOfPoints() == n and poly.GetNumberOfLines() == len(snap["contact_i"])
    np.testing.assert_array_equal(vtk_to_numpy(poly.GetPoints().GetData()), snap["pos"])
    np.testing.assert_array_equal(vtk_to_numpy(poly.GetPointData().GetArray("omega")),
                                  snap["omega"])

