#!/usr/bin/env python3
"""Compare a DEM pile with the q-model, the alpha-model and a synthetic photoelastic image.

    taichi-dem compare --state out/paper/final.npz --out out/compare
    taichi-dem compare --out out/compare     # runs the small DEM scene first (or --scene)

The lattices get the DEM pile's boundary conditions: walled sides, a floor, the width of the
box in mean grain diameters and the pile height in rows (docs/MODELS.md). Writes into --out:
networks.png (DEM, q-model, alpha-model force networks and the photoelastic image side by
side), photoelastic.png (the synthetic image at full resolution), pdfs.png (force PDFs,
global and per-depth normalisation, linear and semi-log, with the q-model mean-field curve
4 v exp(-2 v)), bottom.png (floor profiles) and comparison.json
(per model: tail exponent beta, weak-force fraction P(f < 0.1 <f>), fractal dimension of the
strong network, coefficient of variation of the floor profile) and run.log; the table is
also printed. Without --state, the DEM run (--scene, --arch, --precision, --threads) goes into
--out/dem_<scene>, in this process.

Exit status: 0 done; 2 bad input (a bad or missing --state file, a bad option); 3 the DEM
run was stopped by a run-time guard; 4 a file could not be read or written.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from . import EXIT_OK, runlog

HELP = "a DEM pile against the q-model, the alpha-model and a photoelastic image"

STATS = ("beta", "weak_fraction", "fractal_dimension", "bottom_cv")
MODELS = ("dem", "q_model", "alpha_model")
LABELS = {"dem": "DEM", "q_model": "q-model", "alpha_model": "alpha-model"}
COLOURS = {"dem": "black", "q_model": "tab:blue", "alpha_model": "tab:red"}
WEAK = 0.1  # weak forces: f < WEAK <f>
N_DEPTH_LAYERS = 8  # per-depth normalisation, as taichi_dem.analysis.summarise
REQUIRED = {"pos": 2, "radius": 1, "box": 1}


def configure(p) -> None:
    """compare's own options (--scene etc., for the DEM run without --state: cli.main)."""
    p.add_argument("--state", help="a DEM final.npz (default: run --scene, small, first)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--seed", type=int, default=0, help="seed of the lattice models")
    p.add_argument("--mu", type=float, help="alpha-model friction (default: the state's mu)")
    p.add_argument("--pixels-per-grain", type=float, default=16.0,
                   help="photoelastic image resolution, pixels per mean diameter")
    p.add_argument("--fringes", type=float, default=0.3,
                   help="fringe orders at the centre of a disk under the mean force")


def load_dem_state(path: Path) -> dict:
    """The state dict of a final.npz, validated; ConfigError with one clear line if bad."""
    from taichi_dem.io import load_state

    try:
        state = load_state(path)  # np.load(allow_pickle=False), format and version checks
    except KeyError as exc:
        raise ConfigError(f"{str(path)!r}: no {exc} array (docs/FORMATS.md)") from None
    for key, ndim in REQUIRED.items():
        if key not in state:
            raise ConfigError(f"{str(path)!r}: no {key!r} array (docs/FORMATS.md)")
        if np.asarray(state[key]).ndim != ndim:
            raise ConfigError(f"{str(path)!r}: {key!r} must have {ndim} dimension(s)")
    n = len(state["pos"])
    if n == 0 or np.asarray(state["pos"]).shape != (n, 2) or len(state["radius"]) != n:
        raise ConfigError(f"{str(path)!r}: pos must be (N, 2) and radius (N,), N > 0")
    ci = np.asarray(state.get("contact_i", np.zeros(0, dtype=np.int64)))
    cj = np.asarray(state.get("contact_j", np.zeros(0, dtype=np.int64)))
    wi = np.asarray(state.get("wall_contact_i", np.zeros(0, dtype=np.int64)))
    for name, idx in (("contact_i", ci), ("contact_j", cj), ("wall_contact_i", wi)):
        if idx.size and (idx.min() < 0 or idx.max() >= n):
            raise ConfigError(f"{str(path)!r}: {name} holds indices outside [0, {n})")
    return state


def run_dem_scene(out: Path, args) -> Path:
    """A deposition of ``--scene`` (small by default) into out/dem_<name>, in this process
    (as ``taichi-dem deposit`` runs it); returns its final.npz. A folder that already holds
    one is refused: pass it as --state instead."""
    from ..config import load_scene
    from ..deposition import Options, deposit

    cfg = load_scene(args.scene or "small")
    target = out / f"dem_{cfg.name}"
    if (target / "final.npz").exists():
        raise ConfigError(f"{target} already holds a DEM run: compare it with --state "
                          f"{target / 'final.npz'}, or remove the folder to run it again")
    log = runlog.log_function()
    log(f"no --state: running the {cfg.name} DEM scene into {target}")
    deposit(cfg, target, Options(arch=args.arch, precision=args.precision,
                                 threads=args.threads, overwrite=True,
                                 progress=not (args.quiet or args.no_progress)), log=log)
    return target / "final.npz"


def lattice_size(state) -> tuple[int, int, float]:
    """(width L, depth D, mean diameter d): L = box width / d, D = pile height in rows."""
    from taichi_dem.models.qmodel import ROW_PITCH

    pos = np.asarray(state["pos"], dtype=float)
    radius = np.asarray(state["radius"], dtype=float)
    d = 2.0 * float(radius.mean())
    width = max(2, int(round(float(np.asarray(state["box"])[0]) / d)))
    top = float(np.quantile(pos[:, 1] + radius, 0.98))  # a few loose grains do not count
    depth = max(1, int(round((top - d) / (ROW_PITCH * d))) + 1)
    return width, depth, d


def friction(state, mu: float | None) -> tuple[float, float]:
    """(mu, mu_wall) from --mu, else from the state's configuration, else the paper's 0.3."""
    if mu is not None:
        return mu, mu
    try:
        from taichi_dem.io import config_of

        m = config_of(state).material
        return float(m.mu), float(m.mu_wall)
    except (ConfigError, KeyError, ValueError):  # a hand-made state without a usable config
        return 0.3, 0.3


def _nan_if_fails(fn):
    try:
        return float(fn())
    except ValueError:  # too few samples for the fit
        return float("nan")


def statistics(f, y, segments, bottom_fy, d) -> tuple[dict, dict]:
    """The four compared numbers, and the extras (per-depth beta, sample sizes)."""
    from taichi_dem.analysis import (
        box_counting_dimension,
        fit_exponential_tail,
        normalise_by_depth,
        normalise_global,
        strong_network,
    )

    f_norm = normalise_global(f)
    p0, p1, fs = strong_network(*segments)
    cv = (float(np.std(bottom_fy) / np.mean(bottom_fy))
          if len(bottom_fy) and np.mean(bottom_fy) > 0 else float("nan"))
    main = {
        "beta": _nan_if_fails(lambda: fit_exponential_tail(f_norm).beta),
        "weak_fraction": float(np.mean(f_norm < WEAK)) if f.size else float("nan"),
        "fractal_dimension": _nan_if_fails(
            lambda: box_counting_dimension(p0, p1, min_box=d).dimension),
        "bottom_cv": cv,
    }
    extra = {
        "beta_depth_normalised": _nan_if_fails(
            lambda: fit_exponential_tail(normalise_by_depth(f, y, N_DEPTH_LAYERS)).beta),
        "n_contacts": int(f.size),
        "n_strong": int(fs.size),
    }
    return main, extra


def gather(state, args):
    """Force sets, segments and floor profiles of the DEM state and of both models."""
    from taichi_dem.analysis import bottom_profile, contact_segments, force_magnitudes
    from taichi_dem.models import run_alpha_model, run_qmodel

    width, depth, d = lattice_size(state)
    mu, mu_wall = friction(state, args.mu)
    rng = np.random.default_rng(args.seed)
    q = run_qmodel(width, depth, q="uniform", sides="walls", rng=rng)
    alpha = run_alpha_model(width, depth, mu=mu, mu_wall=mu_wall, sides="walls", rng=rng)
    f_dem, y_dem = force_magnitudes(state, include_walls=False)
    qp0, qp1, qf = q.segments(d, include_supports=False)
    af, ay = alpha.forces()
    data = {
        "dem": (f_dem, y_dem, contact_segments(state, include_walls=True),
                bottom_profile(state)),
        "q_model": (qf, 0.5 * (qp0[:, 1] + qp1[:, 1]), q.segments(d), q.bottom_profile(d)),
        "alpha_model": (af, ay * d, alpha.segments(d), alpha.bottom_profile(d)),
    }
    meta = {"lattice_width": width, "lattice_depth": depth, "grain_diameter_m": d,
            "mu": mu, "mu_wall": mu_wall, "seed": args.seed,
            "q_distribution": "uniform", "sides": "walls"}
    return data, meta, q


def figure_networks(path, state, data, image, extent):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from taichi_dem.render.network import draw_force_network

    width = float(np.asarray(state["box"])[0])
    height = extent[3]
    panel = 4.6  # inches per panel, width
    fig = Figure(figsize=(4 * panel, panel * height / width + 0.6), constrained_layout=True)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 4)
    scaled = {}
    for key in MODELS:  # widths ~ f / <f>, one scale for all panels
        f = data[key][2][2]
        scaled[key] = f / f.mean() if f.size and f.mean() > 0 else f
    f_ref = max([np.quantile(f, 0.999) for f in scaled.values() if f.size] + [1e-12])
    for ax, key in zip(axes[:3], MODELS, strict=True):
        p0, p1, _ = data[key][2]
        draw_force_network(ax, p0, p1, scaled[key], max_width=3.0, f_ref=f_ref)
        ax.set_title(f"{LABELS[key]} force network")
    axes[3].imshow(image, cmap="gray", vmin=0.0, vmax=1.0, extent=extent,
                   interpolation="antialiased")
    axes[3].set_title("synthetic photoelastic image (DEM)")
    for ax in axes:
        ax.set_xlim(0.0, width)
        ax.set_ylim(0.0, height)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
    fig.savefig(path, dpi=110)


def figure_pdfs(path, data, q):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from taichi_dem.analysis import force_pdf, normalise_by_depth, normalise_global
    from taichi_dem.models import mean_field_pdf

    fig = Figure(figsize=(11, 8.5), constrained_layout=True)
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2)
    v = np.linspace(0.0, 6.0, 200)
    deep = q.loads[q.lattice.depth // 2:]  # site loads of the lower half, per row
    loads = deep / np.nanmean(deep, axis=1, keepdims=True)
    for row, how in enumerate(("global mean", "mean at its depth")):
        for col, scale in enumerate(("linear", "log")):
            ax = axes[row, col]
            for key in MODELS:
                f, y = data[key][0], data[key][1]
                fn = normalise_global(f) if row == 0 else normalise_by_depth(f, y, N_DEPTH_LAYERS)
                if fn.size:
                    c, p = force_pdf(fn, bins=30, f_max=6.0)
                    ax.plot(c, np.where(p > 0, p, np.nan), "o-", ms=3, color=COLOURS[key],
                            label=LABELS[key])
            ax.plot(v, mean_field_pdf(v), "--", color="tab:green",
                    label="q-model mean field 4v exp(-2v)")
            if row == 1:
                c, p = force_pdf(loads[np.isfinite(loads)], bins=30, f_max=6.0)
                ax.plot(c, np.where(p > 0, p, np.nan), ":", color=COLOURS["q_model"],
                        label="q-model site loads (lower half)")
            ax.set_yscale(scale)
            ax.set_xlim(0.0, 6.0)
            if scale == "log":
                ax.set_ylim(1e-4, 3.0)
            ax.set_xlabel(f"f / <f>  (<f>: {how})")
            ax.set_ylabel("P(f)")
            ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)


def figure_bottom(path, data):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4), constrained_layout=True)
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    for key in MODELS:
        x, fy = data[key][3]
        if len(fy) and np.mean(fy) > 0:
            ax.plot(x, fy / np.mean(fy), "o-", ms=3, color=COLOURS[key], label=LABELS[key])
    ax.set_xlabel("x, m")
    ax.set_ylabel("floor force / mean")
    ax.legend()
    fig.savefig(path, dpi=110)


def _json_value(x):
    return None if isinstance(x, float) and not math.isfinite(x) else x


def main(args) -> int:
    """Errors raise (ConfigError, SimulationError, OSError): cli.main maps them to codes."""
    if args.state and args.scene:
        raise ConfigError(f"--scene {args.scene!r} is for the DEM run made without --state; "
                          f"give one of --state and --scene")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = Path(args.state) if args.state else run_dem_scene(out, args)
    state = load_dem_state(path)
    data, meta, q = gather(state, args)
    import imageio.v3 as iio

    from taichi_dem.render.photoelastic import default_stress_optic, photoelastic_image, to_rgb

    d = meta["grain_diameter_m"]
    results, extras = {}, {}
    for key in MODELS:
        f, y, segments, (x, fy) = data[key]
        results[key], extras[key] = statistics(f, y, segments, fy, d)
    image = photoelastic_image(state, pixel_size=d / args.pixels_per_grain,
                               stress_optic=default_stress_optic(state, args.fringes),
                               outline=0.12)
    extent = (0.0, image.shape[1] * d / args.pixels_per_grain, 0.0,
              image.shape[0] * d / args.pixels_per_grain)
    iio.imwrite(out / "photoelastic.png", to_rgb(image))
    figure_networks(out / "networks.png", state, data, image, extent)
    figure_pdfs(out / "pdfs.png", data, q)
    figure_bottom(out / "bottom.png", data)
    report = {key: {k: _json_value(v) for k, v in results[key].items()} for key in MODELS}
    report["extra"] = {key: {k: _json_value(v) for k, v in extras[key].items()}
                       for key in MODELS}
    report["meta"] = {**meta, "state": str(path)}
    (out / "comparison.json").write_text(json.dumps(report, indent=2) + "\n")
    runlog.log_function()(table(results))
    return EXIT_OK


def table(results) -> str:
    head = f"{'model':<12}" + "".join(f"{k:>19}" for k in STATS)
    lines = [head, "-" * len(head)]
    for key in MODELS:
        lines.append(f"{LABELS[key]:<12}" + "".join(f"{results[key][k]:>19.4g}" for k in STATS))
    return "\n".join(lines)

