"""The interactive window's status line: what it shows (:class:`Status`) and the wall-clock
rates it quotes (:class:`Rate`)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Status:
    """What the status line shows."""

    n: int
    time: float  # simulated, s
    step: int
    steps_per_s: float  # simulated steps per wall-clock second (drawing included)
    fps: float  # frames per wall-clock second
    kinetic_energy: float  # J
    paused: bool
    steps_per_frame: int
    drained: int  # disks that left through the orifice
    recording: bool
    message: str

    def line(self) -> str:
        flags = "  PAUSED" * self.paused + "  REC" * self.recording
        drained = f"  drained {self.drained}" if self.drained else ""
        return (f"N {self.n}  t {self.time:.4f} s  {self.steps_per_s:,.0f} steps/s  "
                f"{self.fps:.1f} frames/s  KE {self.kinetic_energy:.3g} J  "
                f"{self.steps_per_frame} steps/frame{drained}{flags}")


class Rate:
    """Counts per wall-clock second over windows of at least ``window`` s (``clock``: a
    function returning seconds, such as time.perf_counter)."""

    def __init__(self, clock, window: float = 0.5):
        self.clock, self.window = clock, window
        self.t0, self.count, self.rate = clock(), 0.0, 0.0

    def add(self, k: float) -> None:
        self.count += k
        now = self.clock()
        if now - self.t0 >= self.window:
            self.rate = self.count / (now - self.t0)
            self.t0, self.count = now, 0.0
