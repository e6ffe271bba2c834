"""The bench's tables and chart (``taichi-dem bench``, :mod:`taichi_dem.cli.bench`): report.md
from the medians, ratios and profiles of a summary, and scaling.png."""

from __future__ import annotations

from pathlib import Path

from ..files.io import atomic_savefig


def report(s: dict) -> str:
    """Markdown tables of the medians, the ratios and the profiles."""
    out = [f"engine source {s['engine']}; LAMMPS: {s['lammps']}", ""]
    out += ["| scene | N | code | mode | threads/ranks | precision | steps | repeats | "
            "loop wall (s) | loop CPU (s) | process wall (s) | M particle-steps/s | "
            "bytes/particle | builds | height (m) | contacts | others (cores) |",
            "|---|---:|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for t in sorted(s["medians"], key=lambda t: (t["scene"] != "paper", t["n"], t["code"],
                                                  t["workers"], t["precision"])):
        out.append(f"| {t['scene']} | {t['n']} | {t['code']} | {t['mode']} | {t['workers']} | "
                   f"{t['precision']} | {t['steps']} | {t['repeats']} | {t['loop_wall_s']:.2f} | "
                   f"{t['loop_cpu_s']:.2f} | {t['process_wall_s']:.2f} | "
                   f"{t['particle_steps_per_s'] / 1e6:.2f} | {t['bytes_per_particle']:.0f} | "
                   f"{t['neighbour_builds']:.0f} | {t['final_height_m']:.3f} | "
                   f"{t['final_n_contacts']:.0f} | {t['others_cores_during']:.2f} |")
    out += ["", "| scene | best taichi_dem | its loop (s) | LAMMPS 1 rank / it | "
                "LAMMPS 2 ranks / it |", "|---|---|---:|---:|---:|"]
    for scene, r in sorted(s["ratios"].items()):
        out.append(f"| {scene} | {r['best_taichi']} | {r['best_taichi_loop_s']:.2f} | "
                   f"{r.get('lammps_1_ranks_over_best_taichi', float('nan')):.2f} | "
                   f"{r.get('lammps_2_ranks_over_best_taichi', float('nan')):.2f} |")
    for p in s["profiles"]:
        out += ["", f"Profile {p['scene']}: N = {p['n']}, {p['mode']}, {p['threads']} thread(s), "
                    f"{p['precision']}; real step {p['step_us']:.1f} us (CPU "
                    f"{p['step_cpu_us']:.1f} us), {p['builds_per_step']:.4f} builds/step, "
                    f"other processes {p['others_cores_during']:.2f} cores", "",
                "| phase | us per step (wall) | us (CPU, all threads) | CPU share of the step |",
                "|---|---:|---:|---:|"]
        for k, v in p["phases_us"].items():
            c = p["phases_cpu_us"][k]
            out.append(f"| {k} | {v:.2f} | {c:.2f} | {100 * c / p['step_cpu_us']:.1f} % |")
        for k in ("launch per step_us", "step minus phases_us", "step minus net work_us",
                  "neighbour build amortised_us"):
            if k in p:
                out.append(f"| {k[:-3]} | {p[k]:.2f} | | |")
        if "team_step_us" in p:
            out += ["", f"Team mode on {p['team_threads']} threads (the phases above are its "
                        f"functions on one thread): step {p['team_step_us']:.1f} us (CPU "
                        f"{p['team_step_cpu_us']:.1f} us), one barrier "
                        f"{p['team_barrier_us']:.2f} us (2 a step), parallel efficiency "
                        f"{p['team_efficiency']:.2f} (serial step / threads / team step)."]
    return "\n".join(out) + "\n"


def plot(s: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    piles_ = [t for t in s["medians"] if t["scene"].startswith("pile")]
    keys = sorted({(t["code"], t["mode"], t["workers"], t["precision"]) for t in piles_})
    for key in keys:
        pts = sorted((t["n"], t["particle_steps_per_s"]) for t in piles_
                     if (t["code"], t["mode"], t["workers"], t["precision"]) == key)
        label = (f"LAMMPS {key[2]} rank{'s' if key[2] > 1 else ''}" if key[0] == "lammps"
                 else f"taichi_dem {key[1]} {key[2]}t {key[3]}")
        ax.plot([p[0] for p in pts], [p[1] / 1e6 for p in pts],
                "s--" if key[0] == "lammps" else "o-", label=label)
    ax.set_xscale("log")
    ax.set_xlabel("disks N (settled piles)")
    ax.set_ylabel("million particle-steps per second")
    ax.set_title("taichi_dem and LAMMPS, same piles and model, 2-core CPU\n"
                 "(medians of the loop wall time; see others_cores_during for the load)",
                 fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=120)
    plt.close(fig)
