"""Beverloo's law in a 2D silo: fill and settle once, then discharge the same settled pile
through slots of several widths, measure each steady mass flow rate and fit the law
(docs/ANALYSIS.md, section 7; docs/GALLERY.md, "Silo discharge").

The scene's first stage fills the silo; its first stage with an orifice gives the
discharge's step budget (the widths replace its orifice). One Taichi runtime and one
:class:`~taichi_dem.engine.simulation.Simulation` serve every width: the settled state is saved
(``settled.npz``, a checkpoint) and loaded back before each discharge (``restore_checkpoint``), so
each discharge starts from the same disks and no kernel compiles twice. Each discharge
runs until :data:`~taichi_dem.analysis.discharge.WINDOW`\\[1] of the disks have left (the end
of the steady window), until an arch clogs the slot (no disk out for ``clog_s``), or until
the stage's steps are spent. The numbers come from :mod:`taichi_dem.analysis.discharge`,
the figure from :mod:`taichi_dem.render.beverloo`. With several ``seeds`` the fill is repeated
from other initial lattices and each width's rates are combined over the fills.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..analysis import discharge
from ..analysis.structure import packing_fraction
from ..config import SceneConfig, Stage
from ..core.errors import ConfigError
from ..files import io
from ..runs.stages import StageRunner, mean_diameter

WIDTHS = (4.0, 5.0, 6.0, 7.0, 8.0, 10.0, 12.0, 15.0)  # slot widths, mean diameters
CLOG_S = 0.3  # s without a disk out: the slot is clogged
FIGURE = "beverloo.png"


@dataclass
class Discharge:
    """One width's discharge: D in mean diameters and m, its flow rate (analysis), whether
    it clogged, disks out, simulated and wall time."""

    width_d: float
    width_m: float
    rate: discharge.FlowRate
    clogged: bool
    disks_out: int
    sim_time_s: float
    wall_time_s: float


def stages_of(cfg: SceneConfig) -> tuple[Stage, Stage]:
    """(fill stage, discharge stage) of a silo scene: its first stage, and its first stage
    with an orifice (ConfigError when there is none)."""
    if len(cfg.stages) < 2:
        raise ConfigError(f"scene {cfg.name!r}: the Beverloo study needs [[stages]]: a fill "
                          "stage, then a discharge stage with an orifice (examples/silo.toml)")
    for s in cfg.stages[1:]:
        if s.orifice or s.orifice_diameters:
            return cfg.stages[0], s
    raise ConfigError(f"scene {cfg.name!r}: no stage after the first opens an orifice "
                      "(orifice = [x0, x1] or orifice_diameters = D)")


def _with_stage(cfg: SceneConfig, stage: Stage) -> SceneConfig:
    return dataclasses.replace(cfg, stages=(stage,))


def run(cfg: SceneConfig, rt, out: Path, widths=WIDTHS, clog_s: float = CLOG_S,
        progress: bool = False, log=print, seeds=None) -> dict:
    """The whole study into ``out`` (settled*.npz, discharge_D*.csv, flow_rates.csv,
    beverloo.json, the figures); returns what beverloo.json holds. ``seeds``: one fill per
    seed (``run.seed``: another initial lattice; default the scene's own); the rates of the
    fills are combined per width (:func:`combine`) before the fits."""
    from ..render import beverloo as figure

    stages_of(cfg)
    widths = tuple(float(w) for w in widths)
    if len(widths) < 2 or min(widths) <= 0:
        raise ConfigError(f"--widths {list(widths)}: give at least two widths > 0 (mean "
                          "diameters); the fits need 3 (exponent fixed) and 4 (free)")
    seeds = (cfg.run.seed,) if seeds is None else tuple(int(x) for x in seeds)
    if not seeds or len(set(seeds)) != len(seeds):
        raise ConfigError(f"--seeds {list(seeds)}: give one or more different seeds")
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    fills = []
    for seed in seeds:
        tag = "" if len(seeds) == 1 else f"_seed{seed}"
        fills.append(_one_fill(cfg.replace(run={"seed": seed}), rt, out, widths, clog_s,
                               progress, log, tag))
    runs = [combine([f["runs"][i] for f in fills]) for i in range(len(widths))]
    first = fills[0]
    rho_2d = float(np.mean([f["rho_2d"] for f in fills]))
    phi = float(np.mean([f["phi"] for f in fills]))
    result = _fit_and_report(runs, first["d"], rho_2d, phi, cfg, log)
    result.update(seeds=list(seeds), per_seed=[{
        "seed": seed, "packing_fraction": f["phi"], "rho_2d_kg_m2": f["rho_2d"],
        "fill_wall_time_s": f["fill_wall"], "fill_sim_time_s": f["fill_time"],
        "discharges": [_row(r) for r in f["runs"]]}
        for seed, f in zip(seeds, fills, strict=True)],
        fill_wall_time_s=sum(f["fill_wall"] for f in fills),
        total_wall_time_s=time.perf_counter() - started, fill_sim_time_s=first["fill_time"],
        n_disks=first["n"], box_width_m=first["box_w"], dt=cfg.run.dt,
        precision=rt.precision, mode=first["mode"])
    (out / "beverloo.json").write_text(json.dumps(io.jsonable(result), indent=2) + "\n")
    _write_table(out / "flow_rates.csv", runs, fills, seeds)
    show = widths[len(widths) // 2]
    figure.save_beverloo(first["snaps"][show], show * first["d"], result, out / FIGURE)
    log(f"study done in {result['total_wall_time_s']:.0f} s: {out}")
    return result


def _one_fill(cfg, rt, out, widths, clog_s, progress, log, tag) -> dict:
    """Fill and settle once (``settled<tag>.npz``), then one discharge per width from it."""
    from ..engine.checkpoint import restore_checkpoint, save_checkpoint
    from ..engine.simulation import Simulation
    from ..render.figures import save_disks

    fill, template = stages_of(cfg)
    t_start = time.perf_counter()
    sim = Simulation(cfg, rt, log=log)
    d = mean_diameter(sim.disks.radius[:sim.n_scene])
    box_w = float(sim.disks.box[0])
    for w in widths:  # every slot on the floor, before the fill is paid for
        if w * d >= box_w:
            raise ConfigError(f"--widths: {w:g} mean diameters = {w * d:.3g} m is wider than "
                              f"the silo ({box_w:.3g} m)")
    every = cfg.numerics.check_every
    log(f"fill with run.seed = {cfg.run.seed}")
    StageRunner(sim, _with_stage(cfg, fill), log).run(callback_every=every, progress=progress)
    save_checkpoint(out / f"settled{tag}.npz", sim)
    settled = sim.snapshot()
    save_disks(settled, out / f"settled{tag}.png", f"{cfg.name}: settled, {sim.n} disks "
               f"(t = {sim.time:.3f} s, seed {cfg.run.seed})")
    phi = packing_fraction(settled["pos"], settled["radius"], box_w)
    rho_2d = discharge.areal_density(phi, settled["mass"], settled["radius"])
    fill_wall = time.perf_counter() - t_start
    log(f"filled in {fill_wall:.0f} s: packing fraction {phi:.4f}, rho_2D = {rho_2d:.4g} "
        f"kg/m^2 (material.mass_model = {cfg.material.mass_model!r}), d = {d * 1e3:.4g} mm")
    ck = io.load_checkpoint(out / f"settled{tag}.npz")

    runs, snaps = [], {}
    for w in widths:
        restore_checkpoint(sim, ck)
        stage = dataclasses.replace(template, name=f"D={w:g}d", orifice=(),
                                    orifice_diameters=w,
                                    stop_fraction_out=discharge.WINDOW[1])

        def stop_when(runner):
            rows = runner.table(runner.index)
            return discharge.clogged(rows[:, 2], rows[:, 3], clog_s)

        t0 = time.perf_counter()
        runner = StageRunner(sim, _with_stage(cfg, stage), log)
        runner.run(callback_every=every, progress=progress, stop_when=stop_when)
        rows = runner.table(0)
        res = runner.results[0]
        rate = discharge.flow_rate(rows[:, 2], rows[:, 4], rows[:, 3], res["disks_at_start"])
        runs.append(Discharge(w, w * d, rate, res["ended_by"] == "stop_when",
                              res["disks_out"], res["end_time"] - res["start_time"],
                              time.perf_counter() - t0))
        np.savetxt(out / f"discharge_D{w:g}{tag}.csv", rows[:, 1:], delimiter=",",
                   header="step,time_s,disks_out,mass_out_kg", comments="")
        snaps[w] = sim.snapshot()
        log(f"D = {w:g} d: W = {rate.rate:.4g} +- {rate.err:.2g} kg/s over t = "
            f"[{rate.t0:.3f}, {rate.t1:.3f}] s ({rate.disks} disks)"
            + (", CLOGGED" if runs[-1].clogged else "")
            + ("" if rate.complete else ", window not complete"))
    return {"runs": runs, "snaps": snaps, "d": d, "box_w": box_w, "phi": phi,
            "rho_2d": rho_2d, "fill_wall": fill_wall, "fill_time": float(ck["time"]),
            "n": sim.n, "mode": sim.mode}


def combine(runs: list[Discharge]) -> Discharge:
    """One width's discharges from several fills as one: the inverse-variance mean of the
    usable rates, its error widened by sqrt(chi2/dof) of their scatter where that exceeds 1
    (the fits' convention). Clogged if no fill gave a usable rate and one clogged."""
    if len(runs) == 1:
        return runs[0]
    good = [r for r in runs if _usable(r)]
    r0 = runs[0]
    total = sum(r.disks_out for r in runs), sum(r.sim_time_s for r in runs), \
        sum(r.wall_time_s for r in runs)
    if not good:
        nan = float("nan")
        rate = discharge.FlowRate(nan, nan, nan, nan, False, sum(r.rate.disks for r in runs))
        return Discharge(r0.width_d, r0.width_m, rate, any(r.clogged for r in runs), *total)
    w = np.array([1.0 / r.rate.err**2 for r in good])
    x = np.array([r.rate.rate for r in good])
    mean = float(np.sum(w * x) / w.sum())
    err = 1.0 / math.sqrt(w.sum())
    if len(good) > 1:
        err *= math.sqrt(max(1.0, float(np.sum(w * (x - mean) ** 2)) / (len(good) - 1)))
    rate = discharge.FlowRate(mean, err, min(r.rate.t0 for r in good),
                              max(r.rate.t1 for r in good), True,
                              sum(r.rate.disks for r in good))
    return Discharge(r0.width_d, r0.width_m, rate, False, *total)


def _usable(r: Discharge) -> bool:
    return (r.rate.complete and not r.clogged and np.isfinite(r.rate.rate)
            and np.isfinite(r.rate.err) and r.rate.err > 0)


def _row(r: Discharge) -> dict:
    return {"width_d": r.width_d, "width_m": r.width_m, "rate_kg_s": r.rate.rate,
            "rate_err_kg_s": r.rate.err, "window_s": [r.rate.t0, r.rate.t1],
            "window_disks": r.rate.disks, "window_complete": r.rate.complete,
            "clogged": r.clogged, "disks_out": r.disks_out, "sim_time_s": r.sim_time_s,
            "wall_time_s": r.wall_time_s, "used_in_fit": _usable(r)}


def _fit_and_report(runs, d, rho_2d, phi, cfg, log) -> dict:
    g = cfg.run.gravity
    good = [r for r in runs if _usable(r)]
    table = [_row(r) for r in runs]
    out = {"d_mean_m": d, "packing_fraction": phi, "rho_2d_kg_m2": rho_2d, "g": g,
           "mass_model": cfg.material.mass_model, "window_fraction": list(discharge.WINDOW),
           "clog_s": CLOG_S, "discharges": table}
    width = np.array([r.width_m for r in good])
    rate = np.array([r.rate.rate for r in good])
    err = np.array([r.rate.err for r in good])
    for key, exponent, need in (("fit_fixed", 1.5, 3), ("fit_free", None, 4)):
        if len(good) < need:
            log(f"warning: {key}: only {len(good)} usable widths, {need} needed")
            out[key] = None
            continue
        f = discharge.fit_beverloo(width, rate, err, d, rho_2d, g, exponent=exponent)
        out[key] = {"C": f.c, "C_err": f.c_err, "k": f.k, "k_err": f.k_err, "n": f.n,
                    "n_err": f.n_err, "a": f.a, "chi2_red": f.chi2_red, "dof": f.dof}
        log(f"{key}: C = {f.c:.4g} +- {f.c_err:.2g}, k = {f.k:.4g} +- {f.k_err:.2g}"
            + (f", exponent = {f.n:.4g} +- {f.n_err:.2g}" if exponent is None else "")
            + f" (chi2/dof = {f.chi2_red:.3g}, {f.dof} dof)")
    return out


def _write_table(path: Path, runs, fills, seeds) -> None:
    """One row per width and fill, then (with several fills) the combined rows, seed "all"."""
    lines = ["seed,width_d,width_m,rate_kg_s,rate_err_kg_s,t0_s,t1_s,window_disks,complete,"
             "clogged,disks_out,sim_time_s,wall_time_s"]
    groups = [(str(seed), f["runs"]) for seed, f in zip(seeds, fills, strict=True)]
    if len(seeds) > 1:
        groups.append(("all", runs))
    for seed, rows in groups:
        for r in rows:
            lines.append(f"{seed},{r.width_d:g},{r.width_m:.6g},{r.rate.rate:.6g},"
                         f"{r.rate.err:.3g},{r.rate.t0:.4f},{r.rate.t1:.4f},{r.rate.disks},"
                         f"{int(r.rate.complete)},{int(r.clogged)},{r.disks_out},"
                         f"{r.sim_time_s:.4f},{r.wall_time_s:.1f}")
    path.write_text("\n".join(lines) + "\n")
