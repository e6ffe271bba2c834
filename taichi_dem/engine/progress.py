"""A progress line for long runs: steps, simulated time, kinetic energy, steps/s, ETA."""

from __future__ import annotations

import sys
import time


class Progress:
    """Writes to stderr: in place on a terminal, else one line every ``every_s`` seconds."""

    def __init__(self, total: int, enabled: bool = True, every_s: float = 5.0, stream=None):
        self.total = total
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.tty = getattr(self.stream, "isatty", lambda: False)()
        self.every_s = every_s
        self.start = time.perf_counter()
        self.last = -1e9
        self.line = ""

    def update(self, done: int, sim_time: float, kinetic_energy: float) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not self.tty and now - self.last < self.every_s and done < self.total:
            return
        self.last = now
        rate = done / max(now - self.start, 1e-9)
        eta = (self.total - done) / rate if rate > 0 else float("inf")
        self.line = (f"step {done:>9d}/{self.total} | t = {sim_time:8.4f} s | "
                     f"KE = {kinetic_energy:9.3e} J | {rate:8.0f} steps/s | ETA {eta:6.0f} s")
        self.stream.write(("\r" + self.line) if self.tty else (self.line + "\n"))
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty and self.line:
            self.stream.write("\n")
            self.stream.flush()
