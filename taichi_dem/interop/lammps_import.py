"""A LAMMPS run of an exported scene, read back into taichi_dem's ``final.npz``.

``read_run(folder, step)`` reads the frame at ``step`` (default: the last) of the three dumps
the export's deck writes (particles, contacts, walls; columns in
:mod:`taichi_dem.interop.lammps_layout`) and returns the state dict of docs/FORMATS.md with the
scene's configuration; ``import_run(folder, out)`` writes ``final.npz`` (through
:func:`taichi_dem.files.io.save_state`), ``summary.json`` and the figures. NumPy only.

Contacts: ``compute pair/local`` lists every neighbour pair within the force cutoff; a pair is
a contact when its centres are closer than the sum of the radii (taichi_dem's test,
docs/MODEL.md, 3.1), each pair once with i < j and the force on i from j (normal ``fx fy``
plus tangential ``p1 p2``, both on ``patom1``; swapped and negated where patom1 is the larger
index). Wall contacts: the per-atom arrays of the floor and side-wall fixes (one of each, or
in the 2021 form one of each per atom type, named in the manifest), the side wall told by the
disk's side of the box. The dumps are those the manifest names (``.gz`` read through gzip),
followed by the parts ``in.resume`` wrote (``particles.from<step>.dump``): a step is read from
the newest part holding it. A frame cut short at the end of a dump (the run stopped or still
writing) is refused only when it is the one asked for. A missing file, frame or column is a
ConfigError naming it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..config import SceneConfig, loads_toml
from ..core.errors import ConfigError
from ..core.walls import WALL_BOTTOM, WALL_LEFT, WALL_RIGHT
from . import lammps_layout as layout
from .lammps_dump import DumpError, MissingFileError, read_frame_of


def read_manifest(folder: Path) -> dict:
    path = folder / layout.MANIFEST
    if not path.is_file():
        raise MissingFileError(f"{str(path)!r}: no such file: {str(folder)!r} is not a folder "
                          f"written by `taichi-dem export`")
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{str(path)!r}: not readable JSON ({exc})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != layout.MANIFEST_FORMAT:
        raise ConfigError(f"{str(path)!r}: format {manifest.get('format')!r}, expected "
                          f"{layout.MANIFEST_FORMAT!r}" if isinstance(manifest, dict) else
                          f"{str(path)!r}: not a JSON object")
    if manifest.get("format_version") != layout.MANIFEST_VERSION:
        raise ConfigError(f"{str(path)!r}: format_version {manifest.get('format_version')!r}, "
                          f"this taichi_dem reads {layout.MANIFEST_VERSION}")
    for key in ("box", "dt", "n_particles"):
        if key not in manifest:
            raise ConfigError(f"{str(path)!r}: no {key!r}: the manifest is incomplete")
    return manifest


def read_config(folder: Path, manifest: dict) -> SceneConfig:
    path = folder / manifest.get("files", {}).get("scene", layout.SCENE)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise MissingFileError(f"{str(path)!r}: cannot read the scene ({exc.strerror})"
                               ) from None
    return loads_toml(text, name=str(manifest.get("scene", "lammps")))


def dump_paths(folder: Path, manifest: dict, key: str) -> list[Path]:
    """The dump ``key`` ("particles", "contacts", "walls") in parts, oldest first: the file
    the manifest names (``.gz`` where the export gzipped it), then those in.resume wrote
    (``particles.from<step>.dump``), by their first step."""
    name = manifest.get("files", {}).get(key) or layout.dump_files()[key]
    first = folder / name
    pattern = layout.resumed_name(name, "*")
    head, _, tail = pattern.partition("*")

    def start(path: Path) -> int:
        text = path.name[len(head):len(path.name) - len(tail)]
        return int(text) if text.isdigit() else -1

    parts = sorted((p for p in folder.glob(pattern) if start(p) >= 0), key=start)
    return [first, *parts]


def _need(frame, names: dict[str, str], keys) -> dict[str, np.ndarray]:
    return {k: frame.column(k, names[k]) for k in keys}


def _indices(ids: np.ndarray, known: np.ndarray, path: Path, what: str) -> np.ndarray:
    """0-based disk indices of atom ids (``known`` sorted)."""
    k = np.searchsorted(known, ids)
    bad = (k >= len(known)) | (known[np.minimum(k, len(known) - 1)] != ids)
    if np.any(bad):
        raise DumpError(f"{str(path)!r}: {what} names atom id {int(ids[bad][0])}, which the "
                        f"particle dump of the same step does not hold")
    return k


def _particles(folder: Path, step: int | None, manifest: dict):
    frame = read_frame_of(dump_paths(folder, manifest, "particles"), step)
    col = _need(frame, layout.PARTICLE_COLUMNS, layout.PARTICLE_NEEDED)
    ids = col["id"].astype(np.int64)
    order = np.argsort(ids)
    ids = ids[order]
    if np.any(np.diff(ids) == 0):
        raise DumpError(f"{str(frame.path)!r} (step {frame.step}): atom ids repeat")
    n = manifest["n_particles"]
    if len(ids) != n:
        raise DumpError(f"{str(frame.path)!r} (step {frame.step}): {len(ids)} atoms, the "
                        f"export had {n} (disks lost through the open top or a wall?)")
    c = {k: v[order] for k, v in col.items()}
    for k, v in c.items():
        if not np.all(np.isfinite(v)):
            raise DumpError(f"{str(frame.path)!r} (step {frame.step}): column {k!r} is not "
                            f"finite everywhere (the LAMMPS run blew up?)")
    return frame.step, ids, {
        "pos": np.column_stack([c["x"], c["y"]]),
        "vel": np.column_stack([c["vx"], c["vy"]]),
        "omega": c["omegaz"],
        "radius": c["radius"],
        "mass": c["mass"],
    }


def _contacts(paths: list[Path], step: int, ids: np.ndarray, radius: np.ndarray):
    frame = read_frame_of(paths, step)
    col = _need(frame, layout.CONTACT_COLUMNS, layout.CONTACT_COLUMNS)
    names = list(layout.CONTACT_COLUMNS)
    i = _indices(col[names[0]].astype(np.int64), ids, frame.path, "a contact")
    j = _indices(col[names[1]].astype(np.int64), ids, frame.path, "a contact")
    dist = col[names[2]]
    force = np.column_stack([col[names[3]] + col[names[5]], col[names[4]] + col[names[6]]])
    touching = (dist < radius[i] + radius[j]) & (i != j)
    i, j, force = i[touching], j[touching], force[touching]
    swap = i > j
    i, j = np.where(swap, j, i), np.where(swap, i, j)
    force = np.where(swap[:, None], -force, force)
    # A pair listed twice (with newton off, a pair across two ranks may be) is kept once.
    _, first = np.unique(i * len(ids) + j, return_index=True)
    first.sort()
    return i[first].astype(np.int64), j[first].astype(np.int64), force[first]


def wall_fixes(manifest: dict) -> dict[str, list[str]]:
    """The floor and side-wall fix ids of the export (manifest "wall_fixes", or the defaults)."""
    fixes = manifest.get("wall_fixes", layout.DEFAULT_WALL_FIXES)
    ok = (isinstance(fixes, dict) and all(
        isinstance(fixes.get(k), list) and fixes[k] and all(isinstance(f, str) for f in fixes[k])
        for k in ("floor", "side_walls")))
    if not ok:
        raise ConfigError(f"export manifest: 'wall_fixes' = {fixes!r}: expected lists of fix "
                          f"ids under 'floor' and 'side_walls'")
    return fixes


def _walls(paths: list[Path], step: int, ids: np.ndarray, pos: np.ndarray, width: float,
           fixes: dict[str, list[str]]):
    frame = read_frame_of(paths, step)
    columns = layout.wall_columns(fixes)
    col = _need(frame, columns, columns)
    k = _indices(col["id"].astype(np.int64), ids, frame.path, "a wall row")
    rows = []
    # A disk is in one atom-type group: it meets one floor fix and one side-wall fix.
    for side, names in ((False, fixes["floor"]), (True, fixes["side_walls"])):
        for fix in names:
            on = col[f"f_{fix}[1]"] > 0.5
            disk = k[on]
            if side:
                wid = np.where(pos[disk, 0] < 0.5 * width, WALL_LEFT, WALL_RIGHT)
            else:
                wid = np.full(disk.size, WALL_BOTTOM)
            rows.append((disk, wid, np.column_stack([col[f"f_{fix}[2]"][on],
                                                     col[f"f_{fix}[3]"][on]])))
    disk = np.concatenate([r[0] for r in rows]).astype(np.int64)
    wid = np.concatenate([r[1] for r in rows]).astype(np.int64)
    force = np.concatenate([r[2] for r in rows]).reshape(-1, 2)
    order = np.lexsort((wid, disk))  # by disk, then wall: as taichi_dem lists them
    return disk[order], wid[order], force[order]


def read_run(folder: str | Path, step: int | None = None) -> tuple[dict, SceneConfig]:
    """(state dict of docs/FORMATS.md, the scene's config) of the frame at ``step``."""
    folder = Path(folder)
    if not folder.is_dir():
        raise MissingFileError(f"{str(folder)!r}: no such folder")
    manifest = read_manifest(folder)
    cfg = read_config(folder, manifest)
    step, ids, state = _particles(folder, step, manifest)
    width = float(manifest["box"][0])
    ci, cj, cf = _contacts(dump_paths(folder, manifest, "contacts"), step, ids, state["radius"])
    wi, wid, wf = _walls(dump_paths(folder, manifest, "walls"), step, ids, state["pos"],
                         width, wall_fixes(manifest))
    state.update(
        contact_i=ci, contact_j=cj, contact_force=cf,
        wall_contact_i=wi, wall_id=wid, wall_force=wf,
        box=np.asarray(manifest["box"], dtype=np.float64),
        gravity=np.asarray(cfg.run.gravity_vector, dtype=np.float64),
        step=np.int64(step), time=np.float64(step * float(manifest["dt"])),
    )
    return state, cfg



def import_run(folder: str | Path, out: str | Path, step: int | None = None,
               figures: bool = True) -> dict:
    """Write ``final.npz``, ``summary.json`` and (``figures``) force_chains.png,
    force_pdf.png and bottom_forces.png into ``out``; returns the summary."""
    from ..analysis.summary import summarise
    from ..files.io import atomic_write_text, jsonable, save_state

    state, cfg = read_run(folder, step)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    save_state(out / "final.npz", state, cfg)
    ke = 0.5 * float(np.sum(state["mass"] * np.sum(state["vel"] ** 2, axis=1)))
    summary = {"scene": cfg.name, "source": "lammps", "lammps_folder": str(Path(folder)),
               "n_particles": len(state["radius"]), "steps": int(state["step"]),
               "dt": cfg.run.dt, "sim_time": float(state["time"]),
               "translational_kinetic_energy": ke, **summarise(state)}
    summary = jsonable(summary)
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    if figures:
        from ..render import figures as fig

        fig.save_force_chains(state, out / "force_chains.png")
        fig.save_force_pdf(state, out / "force_pdf.png")
        fig.save_bottom_forces(state, out / "bottom_forces.png")
    return summary
