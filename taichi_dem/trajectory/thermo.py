"""The thermo log of a deposition (``thermo.csv``, one row every ``output.thermo_every``
steps, like LAMMPS's thermo output) and its settling plot (``energy.png``). NumPy only.

Columns and units: docs/FORMATS.md. Wall forces are those of the walls on the disks (as in
summary.json: ``floor_fy`` > 0 carries weight), summed over each wall's contacts; ``_fy`` is
the vertical component (y in 2D, z in 3D: a sphere pile's front and back walls are not
listed). The
trimmed kinetic energy is the settle criterion's (``run.settle_trim``; README, "When is the
pile settled?"), computed here from the snapshot.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..analysis.periodic import pair_separation
from ..core.walls import WALL_BOTTOM, WALL_LEFT, WALL_RIGHT, WALL_TOP, planes_of
from ..files.io import atomic_savefig

COLUMNS = ("step", "time", "n_disks", "ke_trans", "ke_rot", "ke_trimmed_per_disk",
           "n_contacts", "n_wall_contacts", "floor_fx", "floor_fy", "left_fx", "left_fy",
           "right_fx", "right_fy", "top_fx", "top_fy", "max_overlap_ratio")
HEADER = ",".join(COLUMNS)


def trimmed_mean(ke: np.ndarray, trim: float) -> float:
    """Mean of ``ke`` without its largest ``trim`` fraction (at least one value kept)."""
    if not len(ke):
        return 0.0
    keep = max(1, int(math.floor(len(ke) * (1.0 - trim))))
    return float(np.mean(np.partition(ke, keep - 1)[:keep]))


def max_overlap_ratio(snap: dict) -> float:
    """Largest overlap over radius: delta / min(R_i, R_j) for pairs (across a periodic seam
    through the minimum image), delta / R at walls."""
    pos, r = snap["pos"], snap["radius"]
    i, j = snap["contact_i"], snap["contact_j"]
    pair = ((r[i] + r[j] - np.linalg.norm(pair_separation(snap, i, j), axis=1))
            / np.minimum(r[i], r[j]))
    origins, normals = planes_of(snap)
    k, w = snap["wall_contact_i"], snap["wall_id"]
    gap = np.sum((origins[w] - pos[k]) * normals[w], axis=1)  # centre to wall along n
    wall = (r[k] - gap) / r[k]
    return float(max(pair.max(initial=0.0), wall.max(initial=0.0)))


def thermo_row(snap: dict, inertia: np.ndarray, trim: float) -> dict[str, float]:
    """One row of thermo.csv from a snapshot and the disks' moments of inertia (kg m^2)."""
    vel, omega, mass = snap["vel"], snap["omega"], snap["mass"]
    dim = vel.shape[1] if vel.ndim == 2 else 2
    up = dim - 1  # the vertical: y in 2D, z in 3D (a column ``*_fy`` is its component)
    ke_t = 0.5 * mass * np.sum(vel**2, axis=1)
    ke_r = 0.5 * inertia * (omega**2 if omega.ndim == 1 else np.sum(omega**2, axis=1))
    wf, wid = snap["wall_force"], snap["wall_id"]

    def wall(w):
        return wf[wid == w].sum(axis=0) if len(wf) else np.zeros(dim)

    floor, left, right = wall(WALL_BOTTOM), wall(WALL_LEFT), wall(WALL_RIGHT)
    top = wall(WALL_TOP)  # zero without a lid
    return {"step": int(snap["step"]), "time": float(snap["time"]), "n_disks": len(mass),
            "ke_trans": float(ke_t.sum()), "ke_rot": float(ke_r.sum()),
            "ke_trimmed_per_disk": trimmed_mean(ke_t + ke_r, trim),
            "n_contacts": len(snap["contact_i"]), "n_wall_contacts": len(wid),
            "floor_fx": floor[0], "floor_fy": floor[up], "left_fx": left[0],
            "left_fy": left[up], "right_fx": right[0], "right_fy": right[up],
            "top_fx": top[0], "top_fy": top[up],
            "max_overlap_ratio": max_overlap_ratio(snap)}


def format_row(row: dict) -> str:
    return ",".join(str(row[c]) if c in ("step", "n_disks", "n_contacts", "n_wall_contacts")
                    else repr(float(row[c])) for c in COLUMNS) + "\n"


def read_thermo(path: str | Path) -> dict[str, np.ndarray]:
    """The columns of a thermo.csv as arrays (``step`` and counts as int64)."""
    table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {c: (table[:, k].astype(np.int64) if c in ("step", "n_disks", "n_contacts",
                                                     "n_wall_contacts") else table[:, k])
            for k, c in enumerate(COLUMNS)}


def kept_lines(path: Path, last_step: int) -> list[str]:
    """The data lines of an existing thermo.csv up to and including ``last_step`` (a resume's
    checkpoint step); a line cut short by a killed process, or another header, is dropped."""
    if not path.is_file():
        return []
    kept = []
    for line in path.read_text(encoding="utf-8").splitlines(keepends=True):
        fields = line.rstrip("\n").split(",")
        if len(fields) != len(COLUMNS) or not line.endswith("\n"):
            continue
        try:
            step = int(fields[0])
            [float(f) for f in fields[1:]]
        except ValueError:
            continue
        if step <= last_step:
            kept.append(line)
    return kept


def plot_energy(csv: str | Path, png: str | Path, title: str = "") -> Path:
    """The settling curve: kinetic energies per disk (translation, rotation, the trimmed
    total of the settle test) on a log axis against time; contacts on a second axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = read_thermo(csv)
    n = np.maximum(t["n_disks"], 1)
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=120)
    for label, values in (("translational KE / disk", t["ke_trans"] / n),
                          ("rotational KE / disk", t["ke_rot"] / n),
                          ("trimmed KE / disk (settle test)", t["ke_trimmed_per_disk"])):
        shown = np.where(values > 0, values, np.nan)
        ax.plot(t["time"], shown, label=label, lw=1.4, marker="." if len(values) < 40 else None)
    ax.set_yscale("log")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("kinetic energy per disk (J)")
    twin = ax.twinx()
    twin.plot(t["time"], t["n_contacts"], color="0.45", lw=1.0, ls="--",
              label="disk-disk contacts")
    twin.set_ylabel("disk-disk contacts")
    lines = ax.get_legend_handles_labels()
    more = twin.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], loc="lower left", fontsize=8)
    ax.set_title(title or "settling")
    fig.subplots_adjust(left=0.11, right=0.89, bottom=0.12, top=0.91)  # tight_layout: 4 s
    atomic_savefig(fig, png)
    plt.close(fig)
    return Path(png)
