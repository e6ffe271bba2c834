"""Stress figures of a state: field maps, stress against depth, Janssen's fit (PNG).

The numbers come from :mod:`taichi_dem.analysis.stress`, ``fabric``, ``janssen`` and (3D)
``slab_stress``; this
module only draws, plus :func:`write_stress_report`, which measures and draws everything for
a ``final.npz`` state into a folder (docs/ANALYSIS.md).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from taichi_dem.analysis import fabric as fabric_mod
from taichi_dem.analysis import janssen as janssen_mod
from taichi_dem.analysis import stress as stress_mod
from taichi_dem.analysis.slab_stress import SlabProfile, slab_stress
from taichi_dem.render.figures import _new_figure, _save
from taichi_dem.render.projection import is_3d

_MAP_HEIGHT_IN = 6.0
_COMPONENTS = (("sigma_yy", 1, 1), ("sigma_xx", 0, 0), ("sigma_xy", 0, 1))


def save_stress_maps(field: stress_mod.StressField, path, title: str = "") -> Path:
    """sigma_yy, sigma_xx and sigma_xy (N/m, compression positive) side by side."""
    x0, x1 = field.x[0], field.x[-1]
    y0, y1 = field.y[0], field.y[-1]
    aspect = (x1 - x0) / max(y1 - y0, 1e-12)
    wide = aspect > 1.0  # a wide pile's maps go one above the other, a column's side by side
    if wide:
        fig = _new_figure(_MAP_HEIGHT_IN + 2.0, 3 * _MAP_HEIGHT_IN / aspect + 1.5)
    else:
        fig = _new_figure(3 * max(1.2, _MAP_HEIGHT_IN * aspect) + 2.4, _MAP_HEIGHT_IN + 0.8)
    hi = float(np.nanmax(field.sigma[:, :, 1, 1]))
    for k, (name, a, b) in enumerate(_COMPONENTS):
        ax = fig.add_subplot(3, 1, k + 1) if wide else fig.add_subplot(1, 3, k + 1)
        values = field.sigma[:, :, a, b]
        if a == b:
            im = ax.imshow(values, origin="lower", extent=(x0, x1, y0, y1), cmap="viridis",
                           vmin=0.0, vmax=hi, aspect="equal", interpolation="nearest")
        else:
            lim = float(np.nanmax(np.abs(values))) or 1.0
            im = ax.imshow(values, origin="lower", extent=(x0, x1, y0, y1), cmap="RdBu_r",
                           vmin=-lim, vmax=lim, aspect="equal", interpolation="nearest")
        ax.set_title(f"{name.replace('sigma_', 'σ_')} (N/m)")
        ax.set_xlabel("x (m)")
        ax.locator_params(axis="x", nbins=3 if aspect < 0.5 else 6)
        if k == 0 or wide:
            ax.set_ylabel("y (m)")
        fig.colorbar(im, ax=ax, shrink=0.8)
    if wide:
        fig.subplots_adjust(hspace=0.35)
    fig.suptitle(title or f"coarse-grained stress, Gaussian kernel sd {field.width * 1e3:.1f} mm"
                 ", compression positive")
    return _save(fig, path)


def save_stress_depth(profile: stress_mod.StressProfile, bulk: stress_mod.Bulk, g: float,
                      fabrics: list, fabric_y: np.ndarray, path, title: str = "") -> Path:
    """sigma_yy, sigma_xx against depth with the hydrostatic line rho_b g (H - y); K(z); the
    fabric anisotropy by depth."""
    z = bulk.fill_height - profile.y
    fig = _new_figure(12.0, 5.5)
    ax = fig.add_subplot(1, 3, 1)
    ax.plot(profile.sigma[:, 1, 1], z, label="σ_yy")
    ax.plot(profile.sigma[:, 0, 0], z, label="σ_xx")
    zz = np.linspace(0.0, bulk.fill_height, 50)
    ax.plot(bulk.rho_b * g * zz, zz, "k--",
            label=f"ρ_b g (H - y), ρ_b = {bulk.rho_b:.2f} kg/m²")
    ax.set_xlabel("stress, width average (N/m)")
    ax.set_ylabel("depth H - y (m)")
    ax.invert_yaxis()
    ax.legend(fontsize=8)
    ax = fig.add_subplot(1, 3, 2)
    ax.plot(profile.k_ratio, z)
    ax.set_xlabel("K = σ_xx / σ_yy")
    ax.set_xlim(0.0, 2.0)
    ax.invert_yaxis()
    ax = fig.add_subplot(1, 3, 3)
    fz = bulk.fill_height - np.asarray(fabric_y)
    ax.plot([f.anisotropy for f in fabrics], fz, "o-", label="anisotropy a")
    ax.plot([fabric_mod.isotropic_quantile(f.n_contacts) for f in fabrics], fz, "k:",
            label="isotropic normals, 95th percentile")
    ax.plot([f.direction_deg / 90.0 for f in fabrics], fz, "s--",
            label="major direction / 90°")
    ax.set_xlabel("fabric")
    ax.invert_yaxis()
    ax.legend(fontsize=8)
    fig.suptitle(title or f"stress against depth (kernel sd {profile.width * 1e3:.1f} mm); "
                 f"H = {bulk.fill_height:.3f} m")
    return _save(fig, path)


def save_janssen(m: janssen_mod.ColumnMeasurement, path, title: str = "") -> Path:
    """sigma_v(z) measured, Janssen's fit, the hydrostatic line; the wall stress."""
    fig = _new_figure(7.0, 6.0)
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(m.sigma_v, m.z, color="0.6", lw=1, label="σ_yy (width average)")
    ax.plot(m.sigma_v[m.fit_mask], m.z[m.fit_mask], "k.", ms=3, label="fitted samples")
    ax.plot(m.sigma_h, m.z, color="tab:green", lw=0.8, alpha=0.7, label="σ_xx (width average)")
    zz = np.linspace(0.0, m.H, 200)
    rho_g = m.rho_b * m.g
    ax.plot(rho_g * zz, zz, "k--", label="hydrostatic ρ_b g z")
    if math.isfinite(m.fit.k):
        ax.plot(janssen_mod.janssen_sigma(zz, m.fit.k, rho_g, m.width, m.mu_w), zz, "tab:red",
                lw=2, label=f"Janssen fit: K = {m.fit.k:.3f} (μ_w = {m.mu_w:g})")
        ax.axvline(m.fit.saturation, color="tab:red", ls=":", lw=1,
                   label="saturation ρ_b g W / (2 μ K) of the fit")
    if math.isfinite(m.fit_mobilised.k) and abs(m.mobilised - m.mu_w) > 1e-3 * m.mu_w:
        ax.plot(janssen_mod.janssen_sigma(zz, m.fit_mobilised.k, rho_g, m.width, m.mobilised),
                zz, "tab:blue", lw=1.2, ls="-.",
                label=f"fit with mobilised μ = {m.mobilised:.3f}: K = {m.fit_mobilised.k:.3f}")
    ax.set_xlim(0.0, 1.1 * float(np.nanmax(np.r_[m.sigma_v, m.sigma_h])))
    ax.set_xlabel("stress (N/m)")
    ax.set_ylabel("depth z = H - y (m)")
    ax.invert_yaxis()
    ax.legend(fontsize=8, loc="lower left")
    ax.set_title(title or f"Janssen fit: K = {m.fit.k:.3f} (μ_w), {m.fit_mobilised.k:.3f} "
                 f"(mobilised μ); "
                 f"K = σ_xx/σ_yy {m.k_direct:.3f}; walls carry "
                 f"{100 * m.share.side_share:.1f} % of the weight", fontsize=9)
    return _save(fig, path)


def save_slab_stress(profile: SlabProfile, path, title: str = "") -> Path:
    """A 3D pile's slab stresses against height: sigma_zz, sigma_xx, sigma_yy, and the
    static balance's sigma_zz (the weight above less the side walls' support, over the
    floor's area) as a line; K = sigma_xx / sigma_zz beside them."""
    fig = _new_figure(10.0, 5.0)
    ax, ax_k = fig.subplots(1, 2, gridspec_kw={"width_ratios": [2, 1]})
    z = profile.z
    for (name, a, b), colour in zip((("σ_zz", 2, 2), ("σ_xx", 0, 0), ("σ_yy", 1, 1)),
                                    ("C0", "C1", "C2"), strict=True):
        ax.plot(profile.sigma[:, a, b], z, "o-", ms=3, color=colour, label=name)
    ax.plot(profile.static, z, "k--", lw=1.2,
            label="σ_zz at rest: weight above less the walls' support, over A")
    ax.set_xlabel("stress (Pa), compression positive")
    ax.set_ylabel("z (m)")
    ax.legend(fontsize=8)
    ax.set_title(title or "slab stresses of the pile")
    loaded = profile.sigma[:, 2, 2] > 0
    ax_k.plot(profile.sigma[loaded, 0, 0] / profile.sigma[loaded, 2, 2], z[loaded], "o-",
              ms=3, color="C1", label="σ_xx / σ_zz")
    ax_k.plot(profile.sigma[loaded, 1, 1] / profile.sigma[loaded, 2, 2], z[loaded], "o-",
              ms=3, color="C2", label="σ_yy / σ_zz")
    ax_k.set_xlabel("K")
    ax_k.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, path)


def write_slab_report(state, out, log=print) -> dict:
    """A 3D state's stress (:mod:`taichi_dem.analysis.slab_stress`): slabs one mean diameter
    thick from the floor to the highest sphere, stress_depth.png and stress.json."""
    out = Path(out)
    d = stress_mod.mean_diameter(state)
    top = float(np.max(np.asarray(state["pos"], dtype=float)[:, 2])) + 0.5 * d
    profile = slab_stress(state, np.arange(0.0, top + 1e-12 * d, d))
    save_slab_stress(profile, out / "stress_depth.png",
                     f"slab stresses: {len(profile.z)} slabs one mean diameter "
                     f"({1e3 * d:.3g} mm) thick")
    zz = profile.sigma[:, 2, 2]
    report = {
        "mean_diameter_m": d, "slab_m": d, "floor_area_m2": profile.area,
        "slab_z_m": profile.z.tolist(), "sigma_Pa": profile.sigma.tolist(),
        "sigma_zz_at_rest_Pa": profile.static.tolist(),
        "balance_worst_rel": float(np.max(np.abs(zz - profile.static))
                                   / np.max(np.abs(profile.static)))
        if np.max(np.abs(profile.static)) > 0 else None,
    }
    (out / "stress.json").write_text(json.dumps(report, indent=2) + "\n")
    log(f"wrote {out / 'stress_depth.png'} and {out / 'stress.json'}")
    return report


def write_stress_report(state, out, janssen: bool = False, width: float = 1.0,
                        spacing: float = 0.5, log=print) -> dict:
    """Measure and draw the stress of ``state`` into ``out``: stress_maps.png,
    stress_depth.png, (with ``janssen``) janssen.png, and stress.json; returns the dict. A
    3D state (spheres): :func:`write_slab_report` (no maps, fabric or Janssen yet)."""
    out = Path(out)
    if is_3d(state):
        if janssen:
            raise ValueError("--janssen: a 2D column's; a 3D state has its slab stresses only")
        return write_slab_report(state, out, log)
    d = stress_mod.mean_diameter(state)
    g = float(np.linalg.norm(np.asarray(state["gravity"])))
    bulk = stress_mod.bulk(state)
    field = stress_mod.coarse_grained_stress(state, width, spacing)
    save_stress_maps(field, out / "stress_maps.png")
    y = np.arange(0.25 * d, bulk.fill_height + 2.0 * d, 0.5 * d)
    profile = stress_mod.stress_profile(state, y, width)
    edges = np.linspace(0.0, bulk.y_top, max(2, min(9, int(bulk.y_top / (4 * d)) + 1)))
    fabrics = fabric_mod.fabric_by_depth(state, edges)
    save_stress_depth(profile, bulk, g, fabrics, 0.5 * (edges[1:] + edges[:-1]),
                      out / "stress_depth.png")
    total = stress_mod.love_weber_total(state)
    fab = fabric_mod.fabric(state)
    share = janssen_mod.wall_share(state)
    bulk_rows = (y > 4 * d) & (y < bulk.y_top)
    report = {
        "mean_diameter_m": d, "kernel_sd_diameters": width,
        "packing_fraction": bulk.phi, "bulk_density_kg_m2": bulk.rho_b,
        "fill_height_m": bulk.fill_height,
        "love_weber_total_Nm": total.tolist(),
        "mean_stress_Npm": (total / (float(state["box"][0]) * bulk.fill_height)).tolist(),
        "k_bulk": float(profile.sigma[bulk_rows, 0, 0].sum()
                        / profile.sigma[bulk_rows, 1, 1].sum()) if bulk_rows.any() else None,
        "fabric": fab.tensor.tolist(), "fabric_anisotropy": fab.anisotropy,
        "fabric_direction_deg": fab.direction_deg,
        "fabric_isotropic_95": fabric_mod.isotropic_quantile(fab.n_contacts),
        "fabric_by_depth": [{"y0": float(a), "y1": float(b), "anisotropy": f.anisotropy,
                             "isotropic_95": fabric_mod.isotropic_quantile(f.n_contacts),
                             "direction_deg": f.direction_deg, "n": f.n_contacts}
                            for a, b, f in zip(edges[:-1], edges[1:], fabrics, strict=True)],
        "floor_force_N": share.floor, "side_wall_force_y_N": share.sides,
        "weight_N": share.weight, "side_wall_share": share.side_share,
    }
    if janssen:
        m = janssen_mod.measure_column(state, width=width)
        save_janssen(m, out / "janssen.png")
        report["janssen"] = {
            "mu_wall": m.mu_w, "k_fit": m.fit.k, "fit_rms_rel": m.fit.rms_rel,
            "saturation_Npm": m.fit.saturation, "saturation_length_m": m.fit.length,
            "k_direct": m.k_direct, "k_wall": m.k_wall, "wall_friction_mobilised": m.mobilised,
            "wall_contacts_sliding": m.sliding,
            "k_fit_mobilised": m.fit_mobilised.k, "fit_mobilised_rms_rel": m.fit_mobilised.rms_rel,
            "fit_depth_range_m": [float(m.z[m.fit_mask].min()), float(m.z[m.fit_mask].max())],
        }
    (out / "stress.json").write_text(json.dumps(report, indent=2) + "\n")
    log(f"wrote stress figures and stress.json into {out}")
    return report
