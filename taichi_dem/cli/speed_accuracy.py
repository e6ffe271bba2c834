#!/usr/bin/env python3
"""The speed-accuracy study (docs/SPEED_ACCURACY.md): stability map, speed against accuracy
on the deposition, and what each physics switch costs and changes.

    taichi-dem speed-accuracy --quick --out out/speed_accuracy_quick   # minutes, small
    taichi-dem speed-accuracy --out out/speed_accuracy                 # the paper scene

Writes into --out: ``stability.csv`` (one row per integrator, precision and damping ratio:
method, precision, zeta, dt_fail_over_dt_crit, and each contact mode's limit beside the linear
theory), ``stability_curves.csv`` (every ensemble point), ``stability_curves.png``
(restitution and energy error against steps per contact, failures marked),
``stability_map.png``, ``points.csv`` (every deposition: setting, cost, outcomes, errors),
``speed_accuracy.png`` (cost against error per outcome, Pareto front, the paper's choice),
``features.csv`` / ``features.png`` (the switches), ``stability.md`` and ``features.md`` (the
two tables in Markdown), ``timing.json`` (the switches timed on the settled pile),
``runs.npz`` (every run's results, for ``--reanalyse``), ``summary.json`` (the key numbers)
and ``run.log``. Timings:
process CPU time of one thread in serial mode (and wall time beside it), compile time
excluded. ``--jobs 2`` runs two depositions at once (CPU times stay comparable; wall times do
not). ``--replot`` redraws the charts and tables from the CSV files of an earlier run.

Exit status: 0 done; 2 bad input (a non-empty --out without --overwrite, or --replot with
no CSV file in --out to draw from); 4 a file could not be read or written.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

from ..core.errors import ConfigError
from . import EXIT_OK, runlog

HELP = "the speed-accuracy study: stability map, cost against error, physics switches"


def configure(p) -> None:
    """The study's own options (it takes no --scene or --arch: the plan chooses them)."""
    p.add_argument("--quick", action="store_true", help="the small scene and a coarse map")
    p.add_argument("--smoke", action="store_true",
                   help="a tiny pile and a one-point map: seconds, to test the app itself")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--jobs", type=int, default=1, help="depositions run at once (default 1)")
    p.add_argument("--only", choices=("stability", "tradeoff", "timing", "models"),
                   help="run one part only (into --out, keeping the other parts' files); "
                        "timing needs the runs.npz of an earlier tradeoff run")
    p.add_argument("--reanalyse", action="store_true",
                   help="recompute errors, tables and charts from runs.npz, running nothing")
    p.add_argument("--overwrite", action="store_true", help="write into a non-empty --out")
    p.add_argument("--replot", action="store_true",
                   help="redraw the charts from the CSV files in --out, running nothing")


def _write_csv(path: Path, rows: list[dict]) -> None:
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def stability_part(plan, log) -> tuple[list[dict], list[dict]]:
    """Every (integrator, precision) ensemble; rows of stability.csv and the curves."""
    import taichi as ti

    from taichi_dem.config import INTEGRATORS, Material
    from taichi_dem.engine.backend import runtime
    from taichi_dem.study import stability as st

    material = Material()
    table, curves = [], []
    for precision in plan.stability_precisions:
        for method in INTEGRATORS:
            t0 = time.process_time()
            rt = runtime.init("cpu", precision, threads=1)
            try:
                result, scans = st.boundaries(rt, method, material, plan.stability_zetas,
                                              coarse=plan.stability_coarse)
            finally:
                ti.reset()
            rows = st.table_rows(method, precision, material, result, plan.stability_zetas)
            table += rows
            for scan in scans.values():
                curves += st.curve_rows(scan, material, plan.stability_zetas)
            fails = ", ".join(f"zeta {r['zeta']}: {r['dt_fail_over_dt_crit']:.3g} "
                              f"({r['fails_by']})" for r in rows)
            log(f"stability {method:8s} {precision:5s} dt_fail/dt_crit {fails} "
                f"[{time.process_time() - t0:.0f} s CPU]")
    return table, curves


def _run(args):
    from taichi_dem.study.tradeoff import run_setting

    base, setting, sim_time = args
    return run_setting(base, setting, sim_time)


def tradeoff_part(plan, jobs, log):
    """Every deposition of the plan (``jobs`` at once, each in a fresh process)."""
    results = []
    order = sorted(plan.settings, key=lambda s: (s.group != "reference", s.dt))
    todo = [(plan.base, s, plan.sim_time) for s in order]
    if jobs <= 1:
        ctx = get_context("spawn")
        with ProcessPoolExecutor(1, mp_context=ctx) as pool:  # a fresh Taichi per run
            futures = [pool.submit(_run, t) for t in todo]
            for f in futures:
                results.append(_report(f.result(), log, len(results) + 1, len(todo)))
    else:
        with ProcessPoolExecutor(jobs, mp_context=get_context("spawn")) as pool:
            futures = [pool.submit(_run, t) for t in todo]
            for f in as_completed(futures):
                results.append(_report(f.result(), log, len(results) + 1, len(todo)))
    return results


def models_part(plan, smoke: bool, out: Path, log) -> None:
    """The models beyond the paper's law, each on the paper's pile (models.csv, models.md)."""
    from taichi_dem.study import models
    from taichi_dem.study.tradeoff import time_settled

    todo = [(plan.base, s, plan.sim_time) for s in models.settings(smoke)]
    results = []
    with ProcessPoolExecutor(1, mp_context=get_context("spawn")) as pool:  # one Taichi each
        for f in [pool.submit(_run, t) for t in todo]:
            results.append(_report(f.result(), log, len(results) + 1, len(todo)))
    rows = models.table(results)
    settled = {}
    paper = results[0]
    if paper.status == "ok":
        timed = [r.setting for r in results[:-1] if r.status == "ok"]
        with ProcessPoolExecutor(1, mp_context=get_context("spawn")) as pool:
            settled = pool.submit(time_settled, plan.base, timed, paper.final,
                                  plan.timing_steps, plan.timing_repeats).result()
        log(f"settled-pile timing (CPU s per simulated s, {plan.timing_repeats} rounds): "
            + "; ".join(f"{k}: {', '.join(f'{v:.1f}' for v in vs)}"
                        for k, vs in settled.items()))
    _write_csv(out / "models.csv", rows)
    (out / "models.md").write_text(models.markdown(rows, settled))
    (out / "models_timing.json").write_text(json.dumps(settled, indent=1))
    log("models:\n" + models.markdown(rows, settled))


def save_runs(path: Path, results) -> None:
    """Every Result (its forces and, for the paper's setting with seed 0, its final state) in
    one npz, so that the analysis can be redone without rerunning (--reanalyse)."""
    import dataclasses

    import numpy as np

    meta, arrays = [], {}
    for i, r in enumerate(results):
        d = {k: v for k, v in dataclasses.asdict(r).items() if k not in ("f_norm", "final")}
        meta.append(_clean(d))
        arrays[f"f_norm_{i}"] = r.f_norm
        if r.final is not None and r.setting.group == "paper" and r.setting.seed == 0:
            arrays.update({f"final_{k}": np.asarray(v) for k, v in r.final.items()})
    np.savez_compressed(path, meta=np.asarray(json.dumps(meta)), **arrays)


def load_runs(path: Path):
    import numpy as np

    from taichi_dem.study.tradeoff import Result, Setting

    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        final = {k[len("final_"):]: z[k] for k in z.files if k.startswith("final_")} or None
        results = []
        for i, d in enumerate(meta):
            st = d.pop("setting")
            st["model"] = tuple(tuple(x) for x in st["model"])
            st["material"] = tuple(tuple(x) for x in st["material"])
            st["packing"] = tuple(tuple(x) for x in st.get("packing", ()))
            d = {k: (math.nan if v is None else v) for k, v in d.items()}
            d["outcomes"] = {k: (math.nan if v is None else v)
                             for k, v in d["outcomes"].items()}
            r = Result(Setting(**st), **d)
            r.f_norm = z[f"f_norm_{i}"]
            if r.setting.group == "paper" and r.setting.seed == 0:
                r.final = final
            results.append(r)
    return results


def timing_part(plan, results, log) -> dict:
    from taichi_dem.study.tradeoff import time_settled

    start = next((r.final for r in results if r.setting.group == "paper" and
                  r.setting.seed == 0 and r.final is not None), None)
    if start is None:
        log("timing: no settled pile of the paper's setting (seed 0) to time on; skipped")
        return {}
    return time_settled(plan.base, plan.timed, start, plan.timing_steps,
                        plan.timing_repeats, log=log)


def analyse(out: Path, plan, results, timing: dict, summary: dict, log) -> None:
    """points.csv, speed_accuracy.png, features.csv/.md/.png and the summary's numbers."""
    from taichi_dem.study import charts
    from taichi_dem.study.tradeoff import feature_table, key_numbers, reference, row

    ref = reference([r for r in results if r.setting.group == "reference"])
    rows = [row(r, ref) for r in results]
    rows.sort(key=lambda r: (r["group"], r["label"]))
    _write_csv(out / "points.csv", rows)
    charts.speed_accuracy(rows, ref.noise, out / "speed_accuracy.png")
    feats = feature_table(rows, ref, timing)
    _write_csv(out / "features.csv", feats)
    charts.features([f for f in feats if f["status"] == "ok"], out / "features.png")
    (out / "features.md").write_text(features_markdown(feats))
    summary["tradeoff"] = key_numbers(rows, ref)
    summary["features"] = feats
    summary["timing"] = {k: {"min": min(v), "all": v} for k, v in timing.items() if v}
    k = summary["tradeoff"]
    log(f"reference noise {_clean(ref.noise)}; paper setting worst error "
        f"{_fmt((k['paper'] or {}).get('err_worst'))}; within 2 % or noise: "
        f"{k['within_2pct_or_noise'][:3]}")


def _report(res, log, k, n):
    s = res.setting
    what = (f"{res.cpu_per_sim_s:7.1f} CPU s/sim s ({res.wall_per_sim_s:6.1f} wall)"
            if res.status == "ok" else res.message[:110])
    log(f"[{k:2d}/{n}] {s.group:9s} {s.label:28s} {res.status:6s} {what}")
    return res


def main(args) -> int:
    """Errors raise (ConfigError, OSError): cli.main maps them to codes."""
    from ..study import charts
    from ..study.plan import plan as make_plan

    out = Path(args.out)
    if args.replot:
        return replot(out)
    if out.exists() and any(out.iterdir()) and not (args.overwrite or args.only or
                                                    args.reanalyse):
        raise ConfigError(f"--out {out}: not empty (use --overwrite)")
    out.mkdir(parents=True, exist_ok=True)
    plan = make_plan("smoke" if args.smoke else "quick" if args.quick else "full")
    log = runlog.log_function()  # the console, and run.log in --out (timestamped there)

    log(f"mode {plan.mode}: scene {plan.base.name}, {plan.sim_time} s simulated, "
        f"{len(plan.settings)} depositions, jobs {args.jobs}, load average "
        f"{os.getloadavg()[0]:.2f}")
    start = time.perf_counter()
    summary_path = out / "summary.json"
    keep = (args.only or args.reanalyse) and summary_path.exists()
    summary = json.loads(summary_path.read_text()) if keep else {}  # the other parts' numbers
    summary.update(mode=plan.mode, scene=plan.base.name, sim_time=plan.sim_time)
    if args.only == "models":
        models_part(plan, args.smoke, out, log)
        summary["wall_s_models"] = time.perf_counter() - start
        summary_path.write_text(json.dumps(_clean(summary), indent=1))
        return EXIT_OK
    if args.only in (None, "stability") and not args.reanalyse:
        table, curves = stability_part(plan, log)
        _write_csv(out / "stability.csv", table)
        _write_csv(out / "stability_curves.csv", curves)
        charts.stability_curves(curves, table, out / "stability_curves.png")
        charts.stability_map(table, out / "stability_map.png")
        summary["stability"] = [{k: r[k] for k in ("method", "precision", "zeta",
                                                   "dt_fail_over_dt_crit", "fails_by")}
                                for r in table]
        (out / "stability.md").write_text(stability_markdown(table))
    if args.reanalyse:
        results = load_runs(out / "runs.npz")
        timing = json.loads((out / "timing.json").read_text()) \
            if (out / "timing.json").exists() else {}
        analyse(out, plan, results, timing, summary, log)
    elif args.only != "stability":
        if args.only == "timing":
            results = load_runs(out / "runs.npz")
        else:
            results = tradeoff_part(plan, args.jobs, log)
            save_runs(out / "runs.npz", results)
        timing = timing_part(plan, results, log)
        (out / "timing.json").write_text(json.dumps(timing, indent=1))
        analyse(out, plan, results, timing, summary, log)
    summary[f"wall_s_{args.only or 'all'}"] = time.perf_counter() - start
    summary_path.write_text(json.dumps(_clean(summary), indent=1))
    log(f"done in {time.perf_counter() - start:.0f} s wall; outputs in {out}")
    return EXIT_OK


def _fmt(v, digits=3) -> str:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    return "inf" if f == math.inf else f"{f:.{digits}g}"


def stability_markdown(table: list[dict]) -> str:
    """stability.csv as a Markdown table: dt_fail / dt_crit per method, precision and zeta,
    with the mode that failed first and each limit beside the linear theory."""
    lines = ["| method | precision | zeta | dt_fail / dt_crit | fails by | unstable above "
             "(theory) | restitution off > 5 % above |", "|---|---|---|---|---|---|---|"]
    for r in table:
        theory = min(float(r["theory_tangential_over_dt_crit"]) if r["method"] != "gear5"
                     else math.inf, float(r["theory_normal_over_dt_crit"]))
        lines.append(f"| {r['method']} | {r['precision']} | {_fmt(r['zeta'])} | "
                     f"{_fmt(r['dt_fail_over_dt_crit'])} | {r['fails_by']} | "
                     f"{_fmt(r['unstable_over_dt_crit'])} ({_fmt(theory)}) | "
                     f"{_fmt(r['restitution_over_dt_crit'])} |")
    return "\n".join(lines) + "\n"


def features_markdown(feats: list[dict]) -> str:
    from taichi_dem.study.tradeoff import SCALARS

    head = " | ".join(SCALARS)
    lines = [f"| switched off | {head} | force-PDF KS | CPU time vs full model: settled pile "
             f"(whole deposition) | verdict |", "|---" * (len(SCALARS) + 4) + "|"]
    for f in feats:
        if f["status"] != "ok":
            lines.append(f"| {f['feature']} | failed |")
            continue
        cells = " | ".join(f"{100 * float(f['change_' + k]):+.1f} %" for k in SCALARS)
        lines.append(f"| {f['feature']} | {cells} | {_fmt(f['pdf_ks'], 2)} | "
                     f"{_fmt(f['cost_ratio'], 3)} ({_fmt(f['run_cost_ratio'], 3)}) | "
                     f"{f['verdict']}"
                     + (f" ({f['changes']})" if f["changes"] else "") + " |")
    return "\n".join(lines) + "\n"


def _read_csv(path: Path) -> list[dict]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def replot(out: Path) -> int:
    """Every chart whose CSV files are in ``out``."""
    from taichi_dem.study import charts

    drawn = []
    if (out / "stability.csv").exists() and (out / "stability_curves.csv").exists():
        table = _read_csv(out / "stability.csv")
        drawn.append(charts.stability_curves(_read_csv(out / "stability_curves.csv"), table,
                                             out / "stability_curves.png"))
        drawn.append(charts.stability_map(table, out / "stability_map.png"))
        (out / "stability.md").write_text(stability_markdown(table))
    if (out / "points.csv").exists() and (out / "summary.json").exists():
        noise = json.loads((out / "summary.json").read_text())["tradeoff"]["reference_noise"]
        drawn.append(charts.speed_accuracy(_read_csv(out / "points.csv"), noise,
                                           out / "speed_accuracy.png"))
    if (out / "features.csv").exists():
        feats = _read_csv(out / "features.csv")
        drawn.append(charts.features([f for f in feats if f["status"] == "ok"],
                                     out / "features.png"))
        (out / "features.md").write_text(features_markdown(feats))
    if not drawn:
        raise ConfigError(f"--replot: no CSV files in {out} to draw from")
    runlog.log_function()("\n".join(str(p) for p in drawn))
    return EXIT_OK


def _clean(v):
    """JSON-ready: NumPy scalars to Python, NaN and infinities to None."""
    if isinstance(v, dict):
        return {str(k): _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, (bool, int, str)) or v is None:
        return v
    try:
        f = float(v)
    except (TypeError, ValueError):
        return str(v)
    return f if math.isfinite(f) else None

