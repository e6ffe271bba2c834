"""The cost and the effect of each model beyond the paper's law on the paper pile
(docs/SPEED_ACCURACY.md, "Models beyond the paper"): rolling resistance, Hertz-Mindlin and
periodic sides, each switched on alone, against the paper's own setting run before and
after them (the two bracket the machine's drift). One deposition each, in a fresh process,
timed as the tradeoff study times its runs (process CPU time of one thread, serial mode,
compile excluded). NumPy in, NumPy out, but for the runs themselves.
"""

from __future__ import annotations

import math

from .tradeoff import SCALARS, Setting

# E chosen so that the paper's dt (5e-6 s) stays below the Hertz contact's stability limit
# at the largest expected overlap (a fall through the lattice's height), with e the paper's
# restitution (docs/MODEL.md, 3.7): a glassy polymer's modulus.
HERTZ = (("law", "hertz_mindlin"), ("youngs_modulus", 1.0e9), ("poisson_ratio", 0.3),
         ("restitution", 0.57))
ROLLING = (("rolling", "epsd"), ("mu_roll", 0.05))


def settings(smoke: bool = False) -> list[Setting]:
    """The paper's setting, each model on, and the paper's setting again."""
    s = [Setting("paper's law (before)", "models"),
         Setting("rolling resistance (epsd, mu_roll 0.05)", "models", material=ROLLING),
         Setting("Hertz-Mindlin (E 1 GPa, nu 0.3, e 0.57)", "models", material=HERTZ),
         Setting("periodic sides", "models", packing=(("periodic_x", True),)),
         Setting("paper's law (after)", "models")]
    return s[:2] + s[-1:] if smoke else s


def table(results) -> list[dict]:
    """One row per model: each outcome's change against the mean of the two paper runs, and
    the CPU time against theirs (their spread is the timing's noise)."""
    base = [r for r in results if r.setting.label.startswith("paper's law")
            and r.status == "ok"]
    if not base:
        return []
    cpu0 = sum(r.cpu_s for r in base) / len(base)
    rows = []
    for r in results:
        row = {"model": r.setting.label, "status": r.status, "cpu_s": r.cpu_s,
               "cpu_vs_paper": r.cpu_s / cpu0 if r.status == "ok" else math.nan,
               "steps_per_contact": r.steps_per_contact, "dt_over_dt_crit": r.dt_over_dt_crit}
        for k in SCALARS:
            if k not in r.outcomes:
                continue
            ref = sum(b.outcomes[k] for b in base) / len(base)
            row[k] = r.outcomes[k]
            row[f"{k}_change"] = (r.outcomes[k] - ref) / ref if ref else math.nan
        rows.append(row)
    return rows


def markdown(rows: list[dict], settled: dict | None = None) -> str:
    """The table of docs/SPEED_ACCURACY.md; ``settled``: {label: [CPU s per simulated s]} of
    :func:`~taichi_dem.study.tradeoff.time_settled`, its best of the repeats against the
    paper's, in brackets."""
    keys = [k for k in ("packing_fraction", "mean_coordination", "force_tail_beta", "floor_share")
            if rows and k in rows[0]]
    head = ("| model | " + " | ".join(keys) + " | CPU time vs paper: deposition (settled "
            "pile) |")
    lines = [head, "|" + "---|" * (len(keys) + 2)]
    best = {k: min(v) for k, v in (settled or {}).items() if v}
    paper = best.get("paper's law (before)")
    for r in rows:
        cells = [f"{r[k]:.4g} ({100 * r[k + '_change']:+.1f} %)" if k in r else "-"
                 for k in keys]
        pile = (f" ({best[r['model']] / paper:.2f})" if paper and r["model"] in best
                else "")
        lines.append(f"| {r['model']} | " + " | ".join(cells)
                     + f" | {r['cpu_vs_paper']:.2f}{pile} |")
    return "\n".join(lines) + "\n"
