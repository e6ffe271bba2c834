"""The trajectory files of one deposition: what is due at a callback, writing it, and
trimming what an interrupted run left past its checkpoint before a resume appends.

Frames (``output.dump_every``) and thermo rows (``output.thermo_every``) land exactly on
their steps: :func:`taichi_dem.runs.cadence.cadence` makes the run's callback come at every
one of them. A finished run (done or settled) also records its last step if it was not on
the cadence; an interrupted one does not (the resumed run records it, or passes it by, as
an uninterrupted run would). Everything is written before the checkpoint of the same step,
so after a resume from step S the frames and rows at steps <= S are kept and later ones
(written after the last checkpoint by a run that then died) are dropped.
"""

from __future__ import annotations

import re
from pathlib import Path

from ..config import SceneConfig
from ..files.io import atomic_write_text
from . import thermo, vtk_xml
from .write import current_frame, dump_frame, vtk_frame

FOLDER = "trajectory"
THERMO = "thermo.csv"
ENERGY_PLOT = "energy.png"
_STEP_FILE = re.compile(r"^(dump\.particles|dump\.contacts|frame)\.(\d+)\.(txt|vtp)$")


class Recorder:
    def __init__(self, out: Path, cfg: SceneConfig, callback_every: int,
                 resume_step: int | None, log=print, thermo_every: int | None = None):
        """``callback_every``: the run's callback cadence (:func:`.cadence.cadence`), which
        the automatic thermo cadence is a multiple of; ``thermo_every``: the run's thermo
        cadence as resolved there (:func:`.cadence.thermo_every`), instead."""
        o = cfg.output
        self.cfg, self.log = cfg, log
        self.dump_every = o.dump_every
        self.thermo_every = thermo_every or o.thermo_cadence(cfg.max_steps, callback_every)
        self.formats = o.formats if o.dump_every else ()
        self.folder = Path(out) / FOLDER
        self.thermo_path = Path(out) / THERMO
        self.pvd = self.folder / vtk_xml.COLLECTION
        self.last_dump = self.last_row = -1
        self.frames = self.rows = 0
        if resume_step is None:
            self._clear()
        else:
            self._trim(resume_step)
        if self.formats:
            self.folder.mkdir(parents=True, exist_ok=True)
        if not self.thermo_path.exists():
            atomic_write_text(self.thermo_path, thermo.HEADER + "\n")

    def cadences(self) -> tuple[int, ...]:
        """Steps between the records this run makes (for the callback cadence)."""
        return tuple(c for c in (self.dump_every if self.formats else 0, self.thermo_every)
                     if c)

    def on_step(self, sim, final: bool = False) -> None:
        """Record what is due at ``sim.step`` (and, with ``final``, the last step itself)."""
        step = sim.step
        dump = self.formats and step != self.last_dump and (
            final or step % self.dump_every == 0)
        row = step != self.last_row and (final or step % self.thermo_every == 0)
        if not (dump or row):
            return
        snap = sim.snapshot()
        if dump:
            self._dump(current_frame(sim, snap))
        if row:
            from ..setup.scene import mass_and_inertia

            inertia = mass_and_inertia(snap["radius"], self.cfg.material)[1]
            values = thermo.thermo_row(snap, inertia, self.cfg.run.settle_trim)
            with self.thermo_path.open("a", encoding="utf-8") as fh:
                fh.write(thermo.format_row(values))
            self.last_row, self.rows = step, self.rows + 1

    def finish(self, sim, finished: bool) -> None:
        """At the end of a run: the last step of a finished run, and energy.png."""
        if finished:
            self.on_step(sim, final=True)
        if self.rows:
            thermo.plot_energy(self.thermo_path, self.thermo_path.parent / ENERGY_PLOT,
                               f"{self.cfg.name}: settling")

    def _dump(self, frame) -> None:
        if "lammps" in self.formats:
            dump_frame(self.folder, frame)
        if "vtk" in self.formats:
            vtk_frame(self.folder, frame)
        self.last_dump, self.frames = frame.step, self.frames + 1

    def _step_files(self) -> list[tuple[int, Path]]:
        if not self.folder.is_dir():
            return []
        found = ((_STEP_FILE.match(p.name), p) for p in self.folder.iterdir())
        return [(int(m.group(2)), p) for m, p in found if m]

    def _clear(self) -> None:
        """A new run (or --overwrite): no frame or row of an earlier run survives."""
        for _, path in self._step_files():
            path.unlink()
        for path in (self.pvd, self.thermo_path, self.thermo_path.parent / ENERGY_PLOT):
            path.unlink(missing_ok=True)

    def _trim(self, last_step: int) -> None:
        """Drop the frames and rows past the checkpoint's step ``last_step``."""
        dropped = 0
        for step, path in self._step_files():
            if step > last_step:
                path.unlink()
                dropped += 1
        if self.pvd.exists():
            names = {p.name for _, p in self._step_files()}
            vtk_xml.write_collection(self.pvd, [e for e in vtk_xml.read_collection(self.pvd)
                                                if e[1] in names])
        lines = thermo.kept_lines(self.thermo_path, last_step)
        atomic_write_text(self.thermo_path, thermo.HEADER + "\n" + "".join(lines))
        if dropped:
            self.log(f"resume: dropped {dropped} trajectory files past step {last_step}")
        steps = sorted({s for s, _ in self._step_files()})
        self.last_dump = steps[-1] if steps else -1
        self.frames = len(steps)
        self.rows = len(lines)
        self.last_row = int(lines[-1].split(",")[0]) if lines else -1
