"""``numerics.mode = "auto"`` where it would run a team: the machine is checked first.

A team's threads meet at spin barriers (:mod:`taichi_dem.engine.schedules.team`), several a step. On
a machine where another process holds a core, the OS puts a team thread aside for a time
slice (milliseconds) and every barrier waits for it: a step then costs several times the
serial one (3.3x measured under one busy core, docs/PERFORMANCE.md). Before the run two
looks decide, and the run takes the serial mode if either fails:

1. **Load**: the CPU time other processes used over :data:`LOAD_WINDOW_S` (``/proc/stat``
   less this process's own): the team needs a free core per thread, give or take
   :data:`LOAD_SLACK` of one.
2. **Barriers**: the team passes 2,000 empty barriers, timed, :data:`TRIES` times (the
   launch and the threads' wake-up taken out); a barrier slower on average than
   :data:`BARRIER_LIMIT_S` fails. An idle machine passes one in 0.1 - 8 us here. This look
   alone cannot see load: measured beside a busy loop, freshly woken threads win the CPU
   for the first milliseconds and pass; the load look is what sees it.

No field of the simulation is touched, so the run is, bit for bit, the run of the mode
chosen; ``summary.json`` records it with the probe's figures, and ``numerics.mode = <that
mode>`` reproduces the run. Load that starts after the probe is not seen by it.
"""

from __future__ import annotations

import os
import time
from dataclasses import asdict, dataclass

from . import team as team_mode
from .cpu_load import cpu_busy_seconds

BARRIERS = 2_000  # about 1 ms on an idle machine
# A barrier slower than this means the team's threads do not run at once: at 5 barriers a
# step it would add 100 us to a step of the paper's scene (some 60 us on one core).
BARRIER_LIMIT_S = 20e-6
# Spins before a probe barrier gives up (tens of ms: an idle machine here has hiccups of a few
# ms, which the average over 2,000 barriers absorbs).
PROBE_SPINS = 2_000_000
TRIES = 3  # barrier tries; the slowest counts
LOAD_WINDOW_S = 0.2  # the load look's window
LOAD_SLACK = 0.5  # cores of others' load a team of T threads on T cores tolerates


@dataclass(frozen=True)
class Probe:
    """The verdict: ``mode`` chosen, ``barrier_s`` the team's seconds per empty barrier (inf:
    a barrier gave up), ``threads``."""

    mode: str
    barrier_s: float
    threads: int
    others_cores: float = 0.0  # CPU used by other processes during the load look, cores
    cores: int = 0  # the machine's logical CPUs

    def row(self) -> dict:
        return asdict(self)

    def describe(self) -> str:
        cost = ("had a barrier give up" if self.barrier_s == float("inf") else
                f"took {1e6 * self.barrier_s:.2f} us per barrier")
        return (f"numerics.mode = 'auto': other processes used {self.others_cores:.2f} of "
                f"{self.cores} cores, and the {self.threads}-thread team's barrier probe "
                f"{cost} (limit {1e6 * BARRIER_LIMIT_S:.0f} us): the {self.mode} mode runs "
                f"(numerics.mode = '{self.mode}' reproduces this run)")


def pick(barrier_s: float, limit: float | None = None) -> str:
    """``"team"`` if its barriers are fast enough (``limit``, default BARRIER_LIMIT_S), else
    ``"serial"``."""
    return "team" if barrier_s <= (BARRIER_LIMIT_S if limit is None else limit) else "serial"


def others_cores(window_s: float = LOAD_WINDOW_S) -> float:
    """Cores' worth of CPU that other processes used over the next ``window_s`` (NaN where
    ``/proc/stat`` cannot be read)."""
    b0, c0, t0 = cpu_busy_seconds(), time.process_time(), time.perf_counter()
    time.sleep(window_s)
    elapsed = time.perf_counter() - t0
    return max(0.0, (cpu_busy_seconds() - b0 - (time.process_time() - c0)) / elapsed)


def probe(team) -> Probe:
    """The load look and the barrier look (module docstring) for ``team``, and the verdict."""
    cores = os.cpu_count() or 1
    others = others_cores()
    worst = 0.0
    for _ in range(TRIES):
        worst = max(worst, team_mode.barrier_seconds(team, BARRIERS, PROBE_SPINS))
        if pick(worst) == "serial":
            break
    loaded = others == others and cores - others < team.threads - LOAD_SLACK
    mode = "serial" if loaded else pick(worst)
    return Probe(mode, worst, team.threads, others, cores)
