"""The machine's CPU use, read from /proc/stat (no Taichi: the bench's timing loop and
``taichi-dem bench --help`` read it too)."""

import os


def cpu_busy_seconds() -> float:
    """CPU seconds all processes of the machine have used since boot (/proc/stat), or NaN."""
    try:
        with open("/proc/stat") as fh:
            fields = [float(v) for v in fh.readline().split()[1:]]
    except OSError:  # pragma: no cover - not on Linux
        return float("nan")
    # user nice system idle iowait irq softirq steal ...: all but idle and iowait are busy
    busy = sum(fields[:3]) + sum(fields[5:8])
    return busy / os.sysconf("SC_CLK_TCK")
