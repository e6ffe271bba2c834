"""A run as stages in sequence (``[[stages]]``, :class:`~taichi_dem.config.Stage`): opening
the orifice at a stage's start, the stage's stop tests, and the discharge table of a stage
whose orifice is open (docs/FORMATS.md, "Stages").

A scene without ``[[stages]]`` is one stage of ``run.steps`` steps with ``run.settle_ke``
that leaves the floor as it is: :class:`StageRunner` then makes exactly the one
``Simulation.run`` call a deposition always made. Host side only: the engine is driven
through :class:`~taichi_dem.engine.simulation.Simulation`, the table is NumPy.

The runner's position (which stage, whether it started, where, the table so far) is a few
values that a checkpoint carries (:meth:`StageRunner.extra`), so a resumed run continues
inside the stage it stopped in, with the orifice as the checkpoint's walls hold it.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field

import numpy as np

from ..analysis.discharge import flow_rate
from ..config import SceneConfig, Stage
from ..core.errors import ConfigError

# Columns of the discharge table (discharge.csv; one row per callback of an open stage).
DISCHARGE_COLUMNS = ("stage", "step", "time_s", "disks_out", "mass_out_kg")
DISCHARGE_CSV = "discharge.csv"


@dataclass(frozen=True)
class Planned:
    """A stage with its orifice resolved to metres (None: the floor is left as it is)."""

    index: int
    stage: Stage
    orifice: tuple[float, float] | None


def mean_diameter(radius: np.ndarray) -> float:
    """The number mean of the disks' diameters, m (the unit of ``orifice_diameters``)."""
    return 2.0 * float(np.mean(radius))


def plan(cfg: SceneConfig, radius: np.ndarray, box_width: float) -> tuple[Planned, ...]:
    """The stages of ``cfg`` with their orifices in metres, checked against the floor
    [0, box_width] (ConfigError naming the stage). No ``[[stages]]``: one stage "run"."""
    stages = cfg.stages or (Stage(name="run", steps=cfg.run.steps,
                                  settle_ke=cfg.run.settle_ke),)
    d_mean = mean_diameter(radius)
    out = []
    for i, s in enumerate(stages):
        o = s.orifice_in_metres(box_width, d_mean)
        if o is not None and (o[0] < 0 or o[1] > box_width):
            what = (f"orifice_diameters = {s.orifice_diameters} ({o[1] - o[0]:.4g} m)"
                    if s.orifice_diameters else f"orifice = {list(s.orifice)}")
            raise ConfigError(f"stages[{s.name}].{what}: the gap must lie on the floor "
                              f"[0, {box_width:.4g}] m")
        out.append(Planned(i, s, o))
    return tuple(out)


def active_count_and_mass(sim) -> tuple[int, float]:
    """Disks in play (not parked) and their total mass, kg."""
    view = sim.state_view()
    return int(view.active.sum()), float(view.mass[view.active].sum())


@dataclass
class StageProgress:
    """Where the stage in progress started, and what was in play then (for disks out)."""

    index: int
    start_step: int
    start_time: float  # s
    n0: int  # disks in play at the start
    m0: float  # their mass, kg


@dataclass
class StageResult:
    """One finished stage. ``ended_by``: "steps", "settled", "out_fraction" or "stop_when"
    (the caller's test); disks_out / mass_out: left through the orifice during the stage."""

    name: str
    index: int
    start_step: int
    end_step: int
    start_time: float
    end_time: float
    wall_time_s: float
    ended_by: str
    orifice: list[float] | None
    disks_at_start: int
    disks_out: int
    mass_out_kg: float
    extra: dict = field(default_factory=dict)


class StageRunner:
    """Runs the stages of ``cfg`` on ``sim`` in order (``run``); ``extra`` (from a checkpoint
    written with :meth:`extra`) continues a stopped run where it stopped."""

    def __init__(self, sim, cfg: SceneConfig, log=print, extra: dict | None = None):
        extra = extra or {}
        self.sim, self.cfg, self.log = sim, cfg, log
        self.plans = plan(cfg, sim.disks.radius[:sim.n_scene], sim.disks.box[0])
        self.verbose = bool(cfg.stages)  # the implicit single stage logs nothing of its own
        self.index = int(extra.get("stage_index", 0))
        self.results: list[dict] = json.loads(str(extra.get("stage_results", "[]")))
        rows = np.asarray(extra.get("discharge_rows", np.zeros((0, 5))), dtype=np.float64)
        self.rows: list[tuple] = [tuple(r) for r in rows.reshape(-1, 5)]
        self.progress: StageProgress | None = None
        if extra.get("stage_started"):
            self.progress = StageProgress(self.index, int(extra["stage_start_step"]),
                                          float(extra["stage_start_time"]),
                                          int(extra["stage_n0"]), float(extra["stage_m0"]))
        elif "stage_index" not in extra and sim.step > 0 and not cfg.stages:
            # A checkpoint written before stages existed: inside the one stage, from step 0.
            self.progress = StageProgress(0, 0, 0.0, *active_count_and_mass(sim))
        if self.index > len(self.plans):
            raise ConfigError(f"the checkpoint is in stage {self.index + 1}, the scene has "
                              f"{len(self.plans)}")

    @property
    def complete(self) -> bool:
        return self.index >= len(self.plans)

    @property
    def current(self) -> Planned | None:
        return None if self.complete else self.plans[self.index]

    def extra(self) -> dict:
        """The runner's position, for ``save_checkpoint(extra=...)``."""
        p = self.progress
        out = {"stage_index": self.index, "stage_started": p is not None,
               "stage_results": json.dumps(self.results),
               "discharge_rows": np.asarray(self.rows, dtype=np.float64).reshape(-1, 5)}
        if p is not None:
            out.update(stage_start_step=p.start_step, stage_start_time=p.start_time,
                       stage_n0=p.n0, stage_m0=p.m0)
        return out

    def discharging(self) -> bool:
        lo, hi = self.sim.orifice
        return self.progress is not None and hi > lo

    def out_now(self) -> tuple[int, float]:
        """Disks and mass (kg) that left since the stage in progress started."""
        n, m = active_count_and_mass(self.sim)
        return self.progress.n0 - n, self.progress.m0 - m

    def _record(self) -> None:
        n_out, m_out = self.out_now()
        s, p = self.sim, self.progress
        self.rows.append((p.index, s.step, s.time - p.start_time, n_out, m_out))

    def _start(self, planned: Planned) -> None:
        sim = self.sim
        if planned.orifice is not None:
            sim.set_orifice(*planned.orifice)
        n0, m0 = active_count_and_mass(sim)
        self.progress = StageProgress(planned.index, sim.step, sim.time, n0, m0)
        if self.verbose:
            lo, hi = sim.orifice
            gap = f"orifice [{lo:.4g}, {hi:.4g}] m open" if hi > lo else "floor closed"
            self.log(f"stage {planned.index + 1}/{len(self.plans)} {planned.stage.name!r} "
                     f"starts at step {sim.step} (t = {sim.time:.4g} s): {n0} disks, {gap}, "
                     f"at most {planned.stage.steps} steps")
        if self.discharging():
            self._record()

    def run(self, callback=None, callback_every: int = 0, progress=False,
            signalled=lambda: False, on_stage_end=None, stop_when=None) -> bool:
        """Run the stages left; True once all are done, False when a signal stopped the run
        (``signalled()`` says whether one came). ``callback(sim)`` every ``callback_every``
        steps (after the discharge row of that step); ``on_stage_end(planned, result)`` after
        each stage (the runner already points at the next); ``stop_when(runner)`` True ends
        the stage in progress (a clog test, say)."""
        sim = self.sim
        while not self.complete:
            if signalled():
                return False
            planned = self.current
            if self.progress is None:
                self._start(planned)
            stage, p = planned.stage, self.progress
            ended: list[str] = []

            def on_chunk(s, stage=stage, ended=ended):
                if self.discharging():
                    self._record()
                if callback is not None:
                    callback(s)
                if stage.stop_fraction_out and self.discharging() \
                        and self.out_now()[0] >= stage.stop_fraction_out * self.progress.n0:
                    ended.append("out_fraction")
                elif stop_when is not None and stop_when(self):
                    ended.append("stop_when")
                if ended:
                    s.stop_requested = True

            left = stage.steps - (sim.step - p.start_step)
            result = sim.run(left, settle_ke=stage.settle_ke, callback=on_chunk,
                             callback_every=callback_every, progress=progress)
            if ended and not signalled():
                sim.stop_requested = False  # the stage's own test, not a signal
            why = ("settled" if result.settled else ended[0] if ended
                   else "steps" if sim.step - p.start_step >= stage.steps else None)
            if why is None:  # a signal: the stage goes on after a resume
                return False
            self._finish(planned, why, result.wall_time_s, on_stage_end)
        return True

    def _finish(self, planned: Planned, why: str, wall: float, on_stage_end) -> None:
        sim, p = self.sim, self.progress
        if self.discharging() and (not self.rows or self.rows[-1][1] != sim.step):
            self._record()
        n_out, m_out = self.out_now()
        res = StageResult(planned.stage.name, planned.index, p.start_step, sim.step,
                          p.start_time, sim.time, wall, why,
                          list(planned.orifice) if planned.orifice else None, p.n0, n_out,
                          m_out)
        rows = self.table(planned.index)
        if len(rows) > 1:
            rate = flow_rate(rows[:, 2], rows[:, 4], rows[:, 3], p.n0)
            res.extra = {"mass_flow_rate_kg_s": rate.rate, "mass_flow_rate_err_kg_s": rate.err,
                         "flow_window_s": [rate.t0, rate.t1],
                         "flow_window_complete": rate.complete}
        self.results.append(asdict(res))
        self.index, self.progress = self.index + 1, None
        if self.verbose:
            self.log(f"stage {planned.index + 1}/{len(self.plans)} {planned.stage.name!r} ends "
                     f"at step {sim.step} (t = {sim.time:.4g} s, {why}): {n_out} disks "
                     f"({m_out:.4g} kg) left" + (
                         f", flow rate {res.extra['mass_flow_rate_kg_s']:.4g} kg/s"
                         if np.isfinite(res.extra.get("mass_flow_rate_kg_s", np.nan)) else ""))
        if on_stage_end is not None:
            on_stage_end(planned, res)

    def table(self, index: int | None = None) -> np.ndarray:
        """The discharge rows (k, 5), of stage ``index`` or of all; columns
        :data:`DISCHARGE_COLUMNS`."""
        a = np.asarray(self.rows, dtype=np.float64).reshape(-1, 5)
        return a if index is None else a[a[:, 0] == index]

    def csv_text(self) -> str:
        lines = [",".join(DISCHARGE_COLUMNS)]
        for st, step, t, n, m in self.rows:
            name = self.plans[int(st)].stage.name
            lines.append(f"{name},{int(step)},{t:.9g},{int(n)},{m:.9g}")
        return "\n".join(lines) + "\n"
