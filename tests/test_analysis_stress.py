"""Stress, fabric and Janssen analysis on synthetic states in exact static balance (NumPy)."""

import math

import numpy as np
import pytest

from taichi_dem.analysis import fabric, janssen, stress

G = 10.0


def stacked_columns(n_cols=8, n_rows=12, r=0.01, m=1.0, k0=0.5):
    """Square-lattice stacks of touching disks in exact static balance: each disk rests on
    the one below (vertical force = weight above), each row is squeezed horizontally by
    P_k = k0 m g (n_rows - k - 1/2) held by the side walls, the floor carries the columns."""
    k, i = np.meshgrid(np.arange(n_rows), np.arange(n_cols), indexing="ij")
    idx = k * n_cols + i
    pos = np.column_stack([(r + 2 * r * i).ravel(), (r + 2 * r * k).ravel()])
    n = pos.shape[0]
    ci, cj, f = [], [], []
    for row in range(n_rows):
        p = k0 * m * G * (n_rows - row - 0.5)
        for col in range(n_cols):
            a = idx[row, col]
            if row + 1 < n_rows:  # force on the lower disk from the upper
                ci.append(a), cj.append(idx[row + 1, col])
                f.append((0.0, -m * G * (n_rows - 1 - row)))
            if col + 1 < n_cols:  # force on the left disk from its right neighbour
                ci.append(a), cj.append(idx[row, col + 1]), f.append((-p, 0.0))
    wi, wid, wf = [], [], []
    for row in range(n_rows):
        p = k0 * m * G * (n_rows - row - 0.5)
        wi += [idx[row, 0], idx[row, -1]]
        wid += [0, 1]
        wf += [(p, 0.0), (-p, 0.0)]
    for col in range(n_cols):
        wi.append(idx[0, col]), wid.append(2), wf.append((0.0, m * G * n_rows))
    return {
        "pos": pos, "vel": np.zeros((n, 2)), "omega": np.zeros(n),
        "radius": np.full(n, r), "mass": np.full(n, m),
        "contact_i": np.array(ci), "contact_j": np.array(cj),
        "contact_force": np.array(f), "wall_contact_i": np.array(wi),
        "wall_id": np.array(wid), "wall_force": np.array(wf),
        "box": np.array([2 * r * n_cols, 4 * r * n_rows]), "gravity": np.array([0.0, -G]),
    }


def net_force(s):
    total = s["mass"][:, None] * s["gravity"][None, :]
    np.add.at(total, s["contact_i"], s["contact_force"])
    np.add.at(total, s["contact_j"], -s["contact_force"])
    np.add.at(total, s["wall_contact_i"], s["wall_force"])
    return total


@pytest.fixture(scope="module")
def stack():
    s = stacked_columns()
    np.testing.assert_allclose(net_force(s), 0.0, atol=1e-12)  # the fixture is balanced
    return s


def test_love_weber_of_a_stack_is_the_hand_result(stack):
    r, m, n_rows = 0.01, 1.0, 12
    sig = stress.love_weber(stack, area="disk")
    row = np.rint((stack["pos"][:, 1] - r) / (2 * r))
    # sigma_yy = r (F_below + F_above) / (pi r^2), compression positive
    expected = r * m * G * (2 * n_rows - 2 * row - 1) / (math.pi * r * r)
    np.testing.assert_allclose(sig[:, 1, 1], expected, rtol=1e-13)
    np.testing.assert_allclose(sig[:, 0, 1], 0.0, atol=1e-9)
    assert np.all(sig[:, 0, 0] > 0)


def test_per_disk_stress_sums_to_the_branch_force_sum(stack):
    for area in ("disk", "cell"):
        a = stress.disk_areas(stack, area, phi=0.7)
        total = np.einsum("k,kab->ab", a, stress.love_weber(stack, area, phi=0.7))
        np.testing.assert_allclose(total, stress.love_weber_total(stack), rtol=1e-13, atol=1e-12)


def test_field_integral_is_the_love_weber_total(stack):
    d, w = 0.02, 1.0
    x0, x1, y0, y1 = -6 * w * d, stack["box"][0] + 6 * w * d, -6 * w * d, 0.24 + 6 * w * d
    f = stress.coarse_grained_stress(stack, w, 0.5, extent=(x0, x1, y0, y1))
    integral = f.sigma.sum(axis=(0, 1)) * f.cell_area
    total = stress.love_weber_total(stack)
    np.testing.assert_allclose(integral, total, rtol=1e-8, atol=1e-8 * np.abs(total).max())
    assert f.rho.sum() * f.cell_area == pytest.approx(stack["mass"].sum(), rel=1e-8)


def test_field_divergence_balances_weight_in_the_bulk(stack):
    # kernel sd d/2: the walls' ends of the wall branches (phi at the wall) fade by 3 d
    f = stress.coarse_grained_stress(stack, 0.5, 0.25)
    xx, yy = np.meshgrid(f.x, f.y)
    d = 0.02
    bulk = (xx > 3 * d) & (xx < stack["box"][0] - 3 * d) & (yy > 3 * d) & (yy < 0.24 - 3 * d)
    rho_g = f.rho[bulk] * G
    assert np.max(np.abs(f.div[bulk, 1] + rho_g)) < 1e-6 * rho_g.max()  # d_a sigma_ay = rho g_y
    assert np.max(np.abs(f.div[bulk, 0])) < 1e-6 * rho_g.max()


def test_profile_is_the_weight_above_and_k_is_the_imposed_ratio(stack):
    y = np.linspace(0.0, 0.19, 20)
    prof = stress.stress_profile(stack, y, width=1.0)
    w = prof.width
    erf = np.vectorize(math.erf)
    # Smeared weight above y per width: sum_i m g Phi((y_i - y) / w) / W
    above = G * (0.5 * (1 + erf((stack["pos"][None, :, 1] - y[:, None]) / (w * math.sqrt(2)))))
    # minus the floor's reaction smeared about y = 0 (the far end of the floor branches)
    floor = G * stack["mass"].sum() * 0.5 * (1 + erf(-y / (w * math.sqrt(2))))
    expected = (above.sum(axis=1) - floor) / stack["box"][0]
    np.testing.assert_allclose(prof.sigma[:, 1, 1], expected, rtol=1e-9)
    # sigma_xx / sigma_yy: rows squeezed by P_k = k0 m g (n - k - 1/2), each row's weight
    # over its height 2r in sigma_yy: K -> k0 away from the ends.
    assert prof.k_ratio[5:10] == pytest.approx(0.5, rel=0.05)


def test_fabric_of_known_normals():
    n60 = np.array([[math.cos(a), math.sin(a)] for a in np.radians([0.0, 60.0, 120.0] * 5)])
    iso = fabric.fabric_of_normals(n60)
    np.testing.assert_allclose(iso.tensor, 0.5 * np.eye(2), atol=1e-15)
    assert iso.anisotropy == pytest.approx(0.0, abs=1e-14)
    up = fabric.fabric_of_normals(np.array([[0.0, 1.0], [0.0, -1.0]]))
    assert up.anisotropy == pytest.approx(2.0) and up.direction_deg == pytest.approx(90.0)
    tilted = fabric.fabric_of_normals(np.array([[1.0, 1.0], [1.0, 1.0], [1.0, -1.0]]) / 2**0.5)
    assert tilted.direction_deg == pytest.approx(45.0)
    assert tilted.anisotropy == pytest.approx(2.0 / 3.0)


def test_fabric_of_the_stack_counts_its_contacts(stack):
    fab = fabric.fabric(stack)
    n_h, n_v = 7 * 12, 8 * 11
    assert fab.tensor[0, 0] == pytest.approx(n_h / (n_h + n_v))
    assert fab.anisotropy == pytest.approx(2 * (n_v - n_h) / (n_h + n_v))
    assert fab.direction_deg == pytest.approx(90.0)
    layers = fabric.fabric_by_depth(stack, np.array([0.0, 0.12, 0.24]))
    assert sum(f.n_contacts for f in layers) == n_h + n_v


def test_janssen_fit_recovers_k():
    z = np.linspace(0.0, 2.5, 200)
    rho_g, width, mu = 103.6, 0.36, 0.3
    for k in (0.4, 0.8, 1.3):
        clean = janssen.janssen_sigma(z, k, rho_g, width, mu)
        assert janssen.fit_janssen(z, clean, rho_g, width, mu).k == pytest.approx(k, rel=1e-6)
        noisy = clean * (1 + 0.03 * np.random.default_rng(1).standard_normal(z.size))
        assert janssen.fit_janssen(z, noisy, rho_g, width, mu).k == pytest.approx(k, rel=0.01)
    # Hydrostatic near the top, saturating at rho g W / (2 mu K) deep down
    s = janssen.janssen_sigma(np.array([1e-6, 100.0]), 0.5, rho_g, width, mu)
    assert s[0] == pytest.approx(rho_g * 1e-6, rel=1e-5)
    assert s[1] == pytest.approx(rho_g * width / (2 * mu * 0.5), rel=1e-12)


def test_janssen_fit_refuses_bad_input():
    with pytest.raises(ValueError, match="mu_w"):
        janssen.fit_janssen(np.arange(5.0), np.arange(5.0), 1.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="3 finite"):
        janssen.fit_janssen(np.arange(2.0), np.arange(2.0), 1.0, 1.0, 0.3)


def test_wall_share_of_the_stack(stack):
    share = janssen.wall_share(stack)
    assert share.floor == pytest.approx(share.weight) and share.sides == 0.0


def test_column_preset_is_a_tall_narrow_silo():
    from taichi_dem import config
    from taichi_dem.runs.deposition import Options, preflight

    cfg = config.preset("column")
    disks = preflight(cfg, Options())  # box, overlaps, dt against the critical step
    width = disks.box[0]
    assert width / cfg.packing.d_large == pytest.approx(19.8)
    assert disks.n == 3420 and cfg.run.settle_ke > 0 and cfg.material.mu_wall > 0
    # At the paper's packing fraction the disks fill about 150 mean diameters of height
    d_mean = 2 * disks.radius.mean()
    assert 140 < np.pi * np.sum(disks.radius**2) / (0.81 * width) / d_mean < 160


def test_column_measurement_of_the_stack(stack):
    m = janssen.measure_column(stack, mu_w=0.0, floor_margin=2.0, top_margin=2.0)
    assert m.k_direct == pytest.approx(0.5, rel=0.05)  # the imposed lateral squeeze
    assert m.mobilised == 0.0 and math.isnan(m.fit.k)  # frictionless walls: no Janssen K
    assert m.share.side_share == 0.0
    d = stress.mean_diameter(stack)  # the heights the wall sums span: the margins' own
    assert m.heights == pytest.approx((2.0 * d, m.H - 2.0 * d), rel=1e-12)
    assert np.all(m.y[m.fit_mask] > m.heights[0]) and np.all(m.y[m.fit_mask] < m.heights[1])


def test_stress_report_writes_its_figures(stack, tmp_path):
    import json

    from taichi_dem.render.stress import write_stress_report

    report = write_stress_report(stack, tmp_path, log=lambda *a: None)
    for name in ("stress_maps.png", "stress_depth.png"):
        assert (tmp_path / name).stat().st_size > 5_000, name
    assert json.loads((tmp_path / "stress.json").read_text())["k_bulk"] == report["k_bulk"]
    assert report["fabric_direction_deg"] == pytest.approx(90.0)
    # every anisotropy comes with the isotropic null's 95th percentile of its contact count
    from taichi_dem.analysis.fabric import isotropic_quantile

    for b in report["fabric_by_depth"]:
        if b["n"]:
            assert b["isotropic_95"] == pytest.approx(isotropic_quantile(b["n"]), rel=1e-12)
    assert report["fabric_isotropic_95"] == pytest.approx(
        math.sqrt(-4.0 * math.log(0.05) / fabric.fabric(stack).n_contacts), rel=1e-12)


def test_kinetic_stress_is_the_velocity_fluctuation(stack):
    """A uniform drift carries no kinetic stress; opposite velocities at one place give
    sum m v v phi (compression positive)."""
    moving = dict(stack, vel=np.tile([0.3, -0.2], (len(stack["mass"]), 1)))
    f = stress.coarse_grained_stress(moving, 1.0, 0.5)
    assert np.abs(f.kinetic).max() < 1e-9 * np.abs(f.sigma).max()
    pair = {"pos": np.array([[0.5, 0.5], [0.5, 0.5]]), "vel": np.array([[1.0, 0.0], [-1.0, 0.0]]),
            "radius": np.full(2, 0.01), "mass": np.full(2, 2.0), "box": np.array([1.0, 1.0]),
            "gravity": np.array([0.0, -G])}
    f = stress.coarse_grained_stress(pair, 1.0, 0.5, include_walls=False)
    np.testing.assert_allclose(f.kinetic[..., 0, 0], 2 * 2.0 * f.rho / 4.0, rtol=1e-12)
    np.testing.assert_allclose(f.kinetic[..., 1, 1], 0.0, atol=1e-12)


def test_wall_sliding_profile_counts_the_contacts_at_the_coulomb_limit_per_bin():
    """Side-wall contacts built by hand at known heights: in the lower bin 3 of 4 at the
    limit (|F_t| = mu F_n, one of them downward, and one just inside the 1e-3 tolerance), in
    the upper bin none; floor contacts and an empty bin are left out. The whole range agrees
    with wall_sliding_fraction."""
    from taichi_dem.core.walls import WALL_BOTTOM, WALL_LEFT, WALL_RIGHT

    mu = 0.3
    y = [0.05, 0.10, 0.15, 0.18, 0.30, 0.35, 0.01]
    wall = [WALL_LEFT, WALL_RIGHT, WALL_LEFT, WALL_RIGHT, WALL_LEFT, WALL_RIGHT, WALL_BOTTOM]
    fn = [2.0, 1.0, 4.0, 3.0, 1.0, 2.0, 5.0]
    ft = [mu * 2.0, -mu * 1.0, mu * 4.0 * (1 - 5e-4), 0.5 * mu * 3.0, 0.9 * mu, 0.0, 5.0]
    state = {"pos": np.column_stack([np.full(7, 0.05), y]),
             "wall_contact_i": np.arange(7), "wall_id": np.array(wall),
             "wall_force": np.column_stack([fn, ft])}
    fraction, count = janssen.wall_sliding_profile(state, mu, np.array([0.0, 0.2, 0.4, 0.6]))
    assert count.tolist() == [4, 2, 0]
    assert fraction[0] == pytest.approx(0.75) and fraction[1] == 0.0 and np.isnan(fraction[2])
    assert janssen.wall_sliding_fraction(state, mu, (0.0, 0.6)) == pytest.approx(3 / 6)
