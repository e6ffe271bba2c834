"""The biaxial study's analysis (NumPy, no simulation): the mobilised friction angle of a
known stress ratio, peak and residual read from a synthetic curve, and the scene it builds
(a lid, three servo walls, no gravity)."""

import math

import pytest

from taichi_dem.study import biaxial


def _rows():
    rows = []
    for k in range(1, 101):
        e = 0.0015 * k
        # rises to sin(phi) = 0.5 (30 deg) at 3 %, then softens to 0.4 (23.58 deg)
        s = 0.5 * e / 0.03 if e <= 0.03 else 0.4 + 0.1 * math.exp(-(e - 0.03) / 0.01)
        s1, s3 = (1 + s) / (1 - s), 1.0
        rows.append({"strain_axial": e, "strain_volumetric": 0.01 - 0.2 * e,
                     "sigma_1": s1, "sigma_3": s3,
                     "phi_deg": math.degrees(math.asin((s1 - s3) / (s1 + s3)))})
    return rows


def test_peak_and_residual_angles_of_a_known_curve():
    got = biaxial.friction_angles(_rows())
    assert got["phi_peak_deg"] == pytest.approx(30.0, abs=1e-9)
    assert got["strain_at_peak"] == pytest.approx(0.03, abs=1e-9)
    assert got["phi_residual_deg"] == pytest.approx(math.degrees(math.asin(0.4)), abs=0.01)
    assert got["strain_volumetric_end"] == pytest.approx(0.01 - 0.2 * 0.15)


def test_the_scene_has_a_lid_and_three_servo_walls():
    cfg = biaxial.scene(biaxial.Biaxial(n_columns=8, n_rows=8))
    assert cfg.run.gravity == 0.0 and cfg.material.mu_wall == 0.0
    assert sorted(w.wall for w in cfg.walls) == ["left", "right", "top"]
    assert all(w.motion == "servo" for w in cfg.walls)
    lid = [w for w in cfg.walls if w.wall == "top"][0]
    assert 0 < lid.position < cfg.packing.box_height
