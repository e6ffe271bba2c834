"""The GPU check's verdicts and its short text report (NumPy-free, from the parts' JSON)."""

from __future__ import annotations

from . import crosscheck

PAPER_GOAL_S = 10.0  # issue goal on one H100/H200: the paper scene's 300,000 steps
PILE_GOAL = 1e9  # particle-steps per second at 1,000,000 disks


def judge(name: str, out: dict, stored: dict) -> None:
    """Set ``out["pass"]`` (True, False, or None where the part is reported, not judged) and
    ``out["checks"]`` (one row per compared quantity)."""
    res = out.get("result")
    correctness = name.startswith(("golden", "small"))
    if res is None:
        out["pass"] = False if correctness else None
        return
    if name.startswith("golden"):
        prec = name.split("-")[1]
        rows = []
        for key, limit in crosscheck.GPU_GOLDEN_TOLERANCE[prec].items():
            diff = res["differences"][key]
            rows.append({"key": key, "value": diff, "limit": limit, "ok": diff <= limit})
        out["checks"] = rows
        out["pass"] = all(r["ok"] for r in rows)
    elif name.startswith("small"):
        ref = out.get("reference")
        if ref is None:  # no CPU reference: correctness not shown
            out["pass"] = False
            return
        out["checks"] = crosscheck.compare(res["stats"], ref)
        out["pass"] = not crosscheck.failures(out["checks"])
    elif name == "paper":
        ref = out.get("reference")
        if ref:
            out["checks"] = crosscheck.compare(res["stats"], ref)  # reported, not judged
        out["pass"] = None
    else:
        out["pass"] = None


def _fmt_checks(rows) -> list[str]:
    lines = []
    for r in rows or []:
        mark = {True: "ok", False: "FAIL", None: "--"}[r["ok"]]
        if "ref" in r:
            lines.append(f"      {r['key']:<18} {r['value']:>12.6g}  CPU {r['ref']:>12.6g}  "
                         f"diff {r['diff']:.3g} (limit {r['limit']:.3g})  {mark}")
        else:
            lim = "no reference" if r["limit"] is None else f"limit {r['limit']:.3g}"
            lines.append(f"      {r['key']:<18} max |diff| {r['value']:.3g} ({lim})  {mark}")
    return lines


def text_report(report: dict) -> str:
    env = report["environment"]
    lines = [f"taichi_dem GPU check, {report['started_utc']} UTC, --arch "
             f"{report['arch_requested']}{' --quick' if report['quick'] else ''}",
             f"device: {env['device']}",
             f"Taichi {env['taichi']}, Python {env['python']}, {env['platform']}",
             f"host CPU: {env['cpu']} ({env['cpu_count']} logical cores)"]
    if env.get("mesa_vulkan_drivers"):
        lines.append(f"mesa-vulkan-drivers {env['mesa_vulkan_drivers']}")
    lines.append(f"total {report['total_s']:.0f} s of a {report['budget_s']:.0f} s budget")
    if report["probe"]["status"] != "done":
        lines.append(f"--arch {report['arch_requested']} did not start: "
                     f"{report['probe'].get('why', report['probe']['status'])}")
    for name, p in report["parts"].items():
        verdict = {True: "PASS", False: "FAIL", None: "reported"}[p.get("pass")] \
            if p["status"] == "done" else p["status"].upper()
        lines.append(f"  {name:<13} {verdict}" + (f": {p['why']}" if p.get("why") else ""))
        res = p.get("result")
        if p["status"] != "done" and p.get("last_progress"):
            lines.append(f"      last progress: {p['last_progress']}")
        if not res:
            continue
        where = f"{res['arch']} {res['precision']} {res['mode']}"
        if name.startswith("golden"):
            lines.append(f"      {where}, {res['steps']} steps, {res['wall_s']:.1f} s")
        elif name.startswith(("small", "paper")):
            lines.append(f"      {where}, {res['n']} disks, {res['steps']} steps: setup "
                         f"{res['setup_s']:.1f} s, loop {res['loop_s']:.2f} s "
                         f"({res['steps_per_s']:.0f} steps/s); CPU reference: "
                         f"{p.get('reference_source', '-')}")
            if res.get("settling_steps"):
                lines.append(f"      still moving at {res['steps']} steps (trimmed KE "
                             f"{res['trimmed_ke_at_steps_J']:.2g} J a disk): "
                             f"{res['settling_steps']} more steps to "
                             f"{res['trimmed_ke_per_disk_J']:.2g} J")
            if name == "paper":
                goal = "met" if res["loop_s"] < PAPER_GOAL_S else "not met"
                lines.append(f"      goal (a 300,000-step loop under {PAPER_GOAL_S:.0f} s on "
                             f"one H100/H200): {goal if res['steps'] >= 300_000 else 'n/a'}")
                s = res["stats"]
                lines.append(f"      contacts {s['n_contacts']}, packing fraction "
                             f"{s['packing_fraction']:.4f}, height {s['height_m']:.4f} m, "
                             f"balance {s['balance']:.2e}")
        else:
            mem = res.get("device_memory_used_MiB")
            lines.append(f"      {where}, {res['n']} disks, {res['steps']} steps: "
                         f"{res['particle_steps_per_s']:.3g} particle-steps/s (loop "
                         f"{res['loop_s']:.2f} s; setup {res['setup_s']:.1f} s; pile built in "
                         f"{res['build_s']:.1f} s); fields {res['field_bytes'] / 2**20:.0f} MiB"
                         f" ({res['bytes_per_disk']:.0f} B/disk)"
                         + (f", device memory {mem:.0f} MiB" if mem is not None else ""))
            if res["n"] >= 1_000_000:
                goal = "met" if res["particle_steps_per_s"] >= PILE_GOAL else "not met"
                lines.append(f"      goal (>= 1e9 particle-steps/s at 1,000,000 disks): {goal}")
        lines.extend(_fmt_checks(p.get("checks")))
    return "\n".join(lines) + "\n"
