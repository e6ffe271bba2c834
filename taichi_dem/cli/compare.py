#!/usr/bin/env python3
"""Compare a DEM pile with the q-model, the alpha-model and a synthetic photoelastic image.

    taichi-dem compare --state out/paper/final.npz --out out/compare
    taichi-dem compare --out out/compare     # runs the small DEM scene first (or --scene)

The lattices get the DEM pile's boundary conditions: walled sides, a floor, the width of the
box in mean grain diameters and the pile height in rows (docs/MODELS.md). Writes into --out:
networks.png (DEM, q-model, alpha-model force networks and the photoelastic image side by
side), photoelastic.png (the synthetic image at full resolution), pdfs.png (force PDFs,
normalised per depth band (primary) and by the global mean (secondary), linear and
semi-log, with the q-model's mean-field law of bond forces per depth, exp(-f)), tails.png
(beta against the cut-off f_min, the KS-chosen f_min marked), bottom.png (floor profiles),
comparison.json (per model: tail exponent beta and weak-force fraction P(f < 0.1 <f>) per
depth, fractal dimension of the strong network, coefficient of variation of the floor
profile; each as mean +- std over the DEM states given and over --model-seeds lattice seeds;
the global view, the intervals, tests and scans among the extras), tables.md (the tables of
docs/MODELS.md), fractal.json and fractal.png (box counting and correlation dimension of the
strong networks and of their three null models, local slopes) and run.log; the tables are
also printed. Rules: docs/MODELS.md. Without --state,
the DEM runs (--scene, --arch, --precision, --threads) go into --out/dem_<scene>[_seedS], in
this process.

Exit status: 0 done; 2 bad input (a bad or missing --state file, a bad option); 3 the DEM
run was stopped by a run-time guard; 4 a file could not be read or written.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..core.errors import ConfigError
from ..files import io
from ..files.io import atomic_savefig, jsonable
from . import EXIT_OK, runlog
from .stress import STATE_HINT

HELP = "a DEM pile against the q-model, the alpha-model and a photoelastic image"

STATS = ("beta", "weak_fraction", "fractal_dimension", "bottom_cv")
MODELS = ("dem", "q_model", "alpha_model")
LABELS = {"dem": "DEM", "q_model": "q-model", "alpha_model": "alpha-model"}
COLOURS = {"dem": "black", "q_model": "tab:blue", "alpha_model": "tab:red"}
REQUIRED = {"pos": 2, "radius": 1, "box": 1}


def configure(p) -> None:
    """compare's own options (--scene etc., for the DEM runs without --state: cli.main)."""
    p.add_argument("--state", nargs="+",
                   help="DEM final.npz file(s), one per seed (default: run --scene, small)")
    p.add_argument("--dem-seeds", type=int, default=1,
                   help="without --state: DEM runs of --scene, seeds 0 .. N-1 (default 1)")
    p.add_argument("--model-seeds", type=int, default=10,
                   help="lattice-model realisations, seeds --seed .. --seed + N - 1")
    p.add_argument("--null-seeds", type=int, default=5,
                   help="realisations of each fractal null model (default 5)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--seed", type=int, default=0, help="seed of the lattice models")
    p.add_argument("--mu", type=float, help="alpha-model friction (default: the state's mu)")
    p.add_argument("--pixels-per-grain", type=float, default=16.0,
                   help="photoelastic image resolution, pixels per mean diameter")
    p.add_argument("--fringes", type=float, default=0.3,
                   help="fringe orders at the centre of a disk under the mean force")
    p.add_argument("--csn-boot", type=int, default=200,
                   help="synthetic sets of the CSN goodness-of-fit p-value (default 200)")


def load_dem_state(path: Path) -> dict:
    """The state dict of a final.npz, validated; ConfigError with one clear line if bad."""
    from taichi_dem.files.io import load_state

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


def run_dem_scene(out: Path, args, seed: int = 0) -> Path:
    """A deposition of ``--scene`` (small by default) at ``seed`` into out/dem_<name> (seed 0)
    or out/dem_<name>_seedS, in this process (as ``taichi-dem deposit`` runs it); returns its
    final.npz. A folder that already holds one is refused: pass it as --state instead."""
    from ..config import load_scene
    from ..runs.deposition import Options, deposit

    cfg = load_scene(args.scene or "small")
    cfg = cfg.replace(run={"seed": seed, "frames": 0})
    target = out / (f"dem_{cfg.name}" if seed == 0 else f"dem_{cfg.name}_seed{seed}")
    if (target / "final.npz").exists():
        raise ConfigError(f"{target} already holds a DEM run: compare it with --state "
                          f"{target / 'final.npz'}, or remove the folder to run it again")
    log = runlog.log_function()
    log(f"no --state: running the {cfg.name} DEM scene (seed {seed}) into {target}")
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
        from taichi_dem.files.io import config_of

        m = config_of(state).material
        return float(m.mu), float(m.mu_wall)
    except (ConfigError, KeyError, ValueError):  # a hand-made state without a usable config
        return 0.3, 0.3


def statistics(data, d, csn_boot: int = 200) -> tuple[dict, dict]:
    """The four compared numbers, and the extras (taichi_dem.study.comparison), of one
    (f, x, y, segments, floor profile) tuple."""
    from taichi_dem.study.comparison import realisation_statistics

    f, x, y, segments, (_, fy) = data
    return realisation_statistics(f, x, y, segments, fy, d, csn_boot=csn_boot)


def dem_data(state):
    """(f, x, y, segments, floor profile) of a DEM state, as gather puts them: grain-grain
    |F| at the contact points (x, y). A periodic state's contacts across the seam are their
    two pieces inside the box (each with the contact's force), so the network panel tiles
    and box counting stays in the box."""
    from taichi_dem.analysis import bottom_profile, contact_segments, force_magnitudes
    from taichi_dem.analysis.forces import contact_midpoints
    from taichi_dem.analysis.periodic import period_x, split_at_seam

    f_dem, y_dem = force_magnitudes(state, include_walls=False)
    x_dem = contact_midpoints(state)[:, 0]
    p0, p1, f = contact_segments(state, include_walls=True)
    q0, q1, owner = split_at_seam(p0, p1, period_x(state))
    return f_dem, x_dem, y_dem, (q0, q1, f[owner]), bottom_profile(state)


def gather(state, args, seed=None):
    """Force sets, segments and floor profiles of the DEM state and of both models."""
    from taichi_dem.models import run_alpha_model, run_qmodel

    width, depth, d = lattice_size(state)
    mu, mu_wall = friction(state, args.mu)
    rng = np.random.default_rng(args.seed if seed is None else seed)
    q = run_qmodel(width, depth, q="uniform", sides="walls", rng=rng)
    alpha = run_alpha_model(width, depth, mu=mu, mu_wall=mu_wall, sides="walls", rng=rng)
    qp0, qp1, qf = q.segments(d, include_supports=False)
    qmid = 0.5 * (qp0 + qp1)
    t = alpha.contacts(d)  # the grain-grain contacts carrying force, as alpha.forces()
    af = np.linalg.norm(t.force, axis=1)
    keep = (af > 0) & (t.b >= 0)
    data = {
        "dem": dem_data(state),
        "q_model": (qf, qmid[:, 0], qmid[:, 1], q.segments(d), q.bottom_profile(d)),
        "alpha_model": (af[keep], t.point[keep, 0], t.point[keep, 1], alpha.segments(d),
                        alpha.bottom_profile(d)),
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
        f = data[key][3][2]
        scaled[key] = f / f.mean() if f.size and f.mean() > 0 else f
    f_ref = max([np.quantile(f, 0.999) for f in scaled.values() if f.size] + [1e-12])
    for ax, key in zip(axes[:3], MODELS, strict=True):
        p0, p1, _ = data[key][3]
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
    atomic_savefig(fig, path, dpi=110)


def figure_pdfs(path, data, q, d):
    """Force PDFs, linear and semi-log: top row per depth band (the primary view) with the
    q-model's mean-field law of bond forces at one depth, exp(-f) (the bond force is a
    uniform fraction q of a site load distributed as 4 v exp(-2 v): P(f) = 2 exp(-2 f) of
    mean 1/2, exp(-f) once normalised), and the q-model's site loads of the lower half
    against their own law 4 v exp(-2 v); bottom row normalised by the global mean, the
    secondary view, which mixes depth scales (no model law applies to it)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from taichi_dem.analysis import force_pdf, normalise_global
    from taichi_dem.analysis.forces import normalise_by_bands
    from taichi_dem.models import mean_field_pdf
    from taichi_dem.study.referee import BAND

    fig = Figure(figsize=(11, 8.5), constrained_layout=True)
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2)
    v = np.linspace(0.0, 6.0, 200)
    deep = q.loads[q.lattice.depth // 2:]  # site loads of the lower half, per row
    loads = deep / np.nanmean(deep, axis=1, keepdims=True)
    views = (f"mean of its {BAND:g}-diameter depth band (primary)",
             "global mean (secondary: mixes depths)")
    for row, how in enumerate(views):
        for col, scale in enumerate(("linear", "log")):
            ax = axes[row, col]
            for key in MODELS:
                f, y = data[key][0], data[key][2]
                fn = normalise_by_bands(f, y, BAND * d) if row == 0 else normalise_global(f)
                if fn.size:
                    c, p = force_pdf(fn, bins=30, f_max=6.0)
                    ax.plot(c, np.where(p > 0, p, np.nan), "o-", ms=3, color=COLOURS[key],
                            label=LABELS[key])
            if row == 0:
                ax.plot(v, np.exp(-v), "--", color="tab:green",
                        label="q-model mean field, bond forces: exp(-f)")
                c, p = force_pdf(loads[np.isfinite(loads)], bins=30, f_max=6.0)
                ax.plot(c, np.where(p > 0, p, np.nan), ":", color=COLOURS["q_model"],
                        label="q-model site loads (lower half, per row)")
                ax.plot(v, mean_field_pdf(v), "-.", color="tab:olive", lw=1,
                        label="their law 4v exp(-2v)")
            ax.set_yscale(scale)
            ax.set_xlim(0.0, 6.0)
            if scale == "log":
                ax.set_ylim(1e-4, 3.0)
            ax.set_xlabel(f"f / <f>  (<f>: {how})")
            ax.set_ylabel("P(f)")
            ax.legend(fontsize=8)
    atomic_savefig(fig, path, dpi=110)


def figure_tails(path, rows):
    """beta(f_min) of the exponential above f_min (CSN scan) against f_min, per depth
    (solid) and global (dashed), the first realisation of each model; the KS-chosen f_min
    marked (circle), with the ensemble's spread of the chosen beta as an error bar."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4.5), constrained_layout=True)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2)
    for ax, (suffix, title) in zip(axes, (("", "per depth band (primary)"),
                                          ("_global", "global mean (secondary)")), strict=True):
        for key in MODELS:
            first = rows[key][0]
            curve = first.get("csn_curve" + suffix)
            if not curve:
                continue
            ax.plot(curve["f_min"], curve["beta"], "-", color=COLOURS[key], label=LABELS[key])
            chosen = [r["csn_beta" + suffix] for r in rows[key]
                      if np.isfinite(r["csn_beta" + suffix])]
            sd = float(np.std(chosen, ddof=1)) if len(chosen) > 1 else 0.0
            ax.errorbar([first["csn_f_min" + suffix]], [first["csn_beta" + suffix]], yerr=[sd],
                        fmt="o", color=COLOURS[key], ms=6, capsize=3)
        ax.axhline(1.0, color="grey", lw=0.6)
        ax.set_xlabel("f_min (f / <f>)")
        ax.set_ylabel("beta of exp(-beta (f - f_min)), f >= f_min")
        ax.set_title(f"{title}; o: KS-chosen f_min, bar: sd over realisations", fontsize=9)
        ax.set_ylim(0.0, 3.0)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    atomic_savefig(fig, path, dpi=110)


def figure_bottom(path, data):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 4), constrained_layout=True)
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    for key in MODELS:
        x, fy = data[key][4]
        if len(fy) and np.mean(fy) > 0:
            ax.plot(x, fy / np.mean(fy), "o-", ms=3, color=COLOURS[key], label=LABELS[key])
    ax.set_xlabel("x, m")
    ax.set_ylabel("floor force / mean")
    ax.legend()
    atomic_savefig(fig, path, dpi=110)



def main(args) -> int:
    """Errors raise (ConfigError, SimulationError, OSError): cli.main maps them to codes."""
    if args.csn_boot < 0:
        raise ConfigError(f"--csn-boot {args.csn_boot}: must be >= 0 (0 skips the p-value)")
    if args.state and args.scene:
        raise ConfigError(f"--scene {args.scene!r} is for the DEM run made without --state; "
                          f"give one of --state and --scene")
    if not args.state:  # the scene is checked before its output folder is made
        from ..config import load_scene

        load_scene(args.scene or "small")
    out = Path(args.out)
    paths = ([io.require_input(p, "--state", fix=STATE_HINT) for p in args.state] if args.state
             else [run_dem_scene(out, args, k) for k in range(max(1, args.dem_seeds))])
    states = [load_dem_state(p) for p in paths]
    out.mkdir(parents=True, exist_ok=True)  # the states accepted: a refusal makes no folder
    path, state = paths[0], states[0]  # the figures show the first realisation
    data, meta, q = gather(state, args)
    import imageio.v3 as iio

    from taichi_dem.render.photoelastic import default_stress_optic, photoelastic_image, to_rgb

    d = meta["grain_diameter_m"]
    from taichi_dem.render.fractal import save_local_slopes
    from taichi_dem.study.comparison import (
        EXTRA_STATS,
        ensemble,
        format_fractal_table,
        fractal_rows,
        significance,
        spread,
    )
    from taichi_dem.study.referee import markdown_tables

    results, extras = {}, {}
    for key in MODELS:
        results[key], extras[key] = statistics(data[key], d, args.csn_boot)
    rows = {key: [{**results[key], **extras[key]}] for key in MODELS}
    for s in states[1:]:
        rows["dem"].append({k: v for part in statistics(dem_data(s), d, args.csn_boot)
                            for k, v in part.items()})
    for seed in range(args.seed + 1, args.seed + max(1, args.model_seeds)):
        more = gather(state, args, seed)[0]
        for key in MODELS[1:]:
            rows[key].append({k: v for part in statistics(more[key], d, args.csn_boot)
                              for k, v in part.items()})
    summary = {key: ensemble(rows[key], STATS + EXTRA_STATS) for key in MODELS}
    fractal = {key: fractal_rows(data[key][3], d, n_null_seeds=args.null_seeds)
               for key in MODELS}
    (out / "fractal.json").write_text(json.dumps(jsonable(fractal), indent=1) + "\n")
    save_local_slopes(out / "fractal.png", fractal, LABELS, COLOURS, d)
    image = photoelastic_image(state, pixel_size=d / args.pixels_per_grain,
                               stress_optic=default_stress_optic(state, args.fringes),
                               outline=0.12)
    extent = (0.0, image.shape[1] * d / args.pixels_per_grain, 0.0,
              image.shape[0] * d / args.pixels_per_grain)
    iio.imwrite(out / "photoelastic.png", to_rgb(image))
    figure_networks(out / "networks.png", state, data, image, extent)
    figure_pdfs(out / "pdfs.png", data, q, d)
    figure_tails(out / "tails.png", rows)
    figure_bottom(out / "bottom.png", data)
    report = {key: {k: jsonable(summary[key][k]["mean"]) for k in STATS} for key in MODELS}
    report["uncertainty"] = summary
    report["dem_vs_model_t"] = significance(summary, STATS + EXTRA_STATS)
    report["per_realisation"] = {key: [{k: jsonable(v) for k, v in r.items()}
                                       for r in rows[key]] for key in MODELS}
    report["extra"] = {key: {k: jsonable(v) for k, v in extras[key].items()}
                       for key in MODELS}
    report["meta"] = {**meta, "state": str(path), "states": [str(p) for p in paths],
                      "model_seeds": list(range(args.seed, args.seed + max(1, args.model_seeds)))}
    (out / "comparison.json").write_text(json.dumps(jsonable(report), indent=2) + "\n")
    log = runlog.log_function()
    log(table(summary))
    log(table(summary, EXTRA_STATS))
    for key, ts in report["dem_vs_model_t"].items():
        log(f"|DEM - {LABELS[key]}| / combined standard error: "
            + ", ".join(f"{k} {t:.1f}" for k, t in ts.items()))
    log(format_fractal_table(fractal, LABELS))
    excess = {key: {k: spread([r[f"fractal_minus_{k}"] for r in rows[key]])
                    for k in ("shuffled", "layered", "random")} for key in MODELS}
    tables = markdown_tables(summary, rows, report["dem_vs_model_t"], LABELS, excess, fractal)
    (out / "tables.md").write_text(tables)
    log(tables)
    return EXIT_OK


def table(summary, keys=STATS) -> str:
    from taichi_dem.study.comparison import format_table

    return format_table(summary, LABELS, keys)

