"""How much memory a scene will take, and a refusal before placement when the machine lacks it.

The engine's fields cost a fixed number of bytes per disk plus a number per neighbour slot of
the contact table (partner, spring, force, touching flag, effective mass), and the slots per
disk are the table's packing bound, known from the scene's sizes alone
(:func:`taichi_dem.core.sizes.scene_bound`). Both were measured from the fields of
``Simulation.fields()`` in team mode, the largest (tests/test_memory.py checks the estimate
against the fields a Simulation allocates). A run also holds NumPy copies of the fields: the
checkpoint's bulk copy and the snapshot of the outputs, so it needs a few times its fields.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..config import SceneConfig
from ..core.errors import ConfigError
from ..core.sizes import neighbour_bound, scene_bound

# (bytes a disk, bytes a slot) of the fields in team mode: small scene at 7 and 13 slots and
# the polydisperse example at 12 (docs/PERFORMANCE.md, "Memory"). Rolling resistance adds a
# spring a slot, gear5 three derivatives a disk: MARGIN covers them.
FIELD_BYTES = {"f64": (325.0, 48.0), "mixed": (209.0, 28.0), "f32": (177.0, 28.0)}
GRID_BYTES = 32.0  # the cell grid, per disk (17 - 29 measured)
MARGIN = 1.25  # options beyond the measured scenes: rolling springs, Gear's derivatives, walls
COPIES = 2.5  # the fields, their bulk copy for a checkpoint, a snapshot and the file's buffer
TAICHI_BYTES = 0.5e9  # Taichi's runtime and compiled kernels, the interpreter, NumPy


@dataclass(frozen=True)
class MemoryEstimate:
    n: int
    slots: int
    precision: str
    field_bytes: float  # the engine's fields
    total_bytes: float  # what the run needs at its peak

    def describe(self) -> str:
        per_disk = self.field_bytes / max(self.n, 1)
        return (f"{self.n} disks need about {self.total_bytes / 1e9:.3g} GB "
                f"({self.field_bytes / 1e9:.3g} GB of fields at {per_disk:.0f} bytes a disk in "
                f"{self.precision} with {self.slots} contact slots, and their copies for "
                f"checkpoints and snapshots)")


def estimate(n: int, slots: int, precision: str) -> MemoryEstimate:
    per_disk, per_slot = FIELD_BYTES[precision]
    fields = MARGIN * n * (per_disk + per_slot * slots + GRID_BYTES)
    return MemoryEstimate(n, slots, precision, fields, COPIES * fields + TAICHI_BYTES)


def scene_slots(cfg: SceneConfig, radius=None) -> int:
    """The contact table's slots the scene gets: ``numerics.contact_slots`` capped at the
    packing bound of its sizes (the engine's ``slots_needed``): from the seeded sizes before
    any disk is placed, or from the radii of disks read from a file."""
    if radius is None:
        bound = scene_bound(cfg.packing, cfg.numerics)
    else:
        r_min, r_max = float(radius.min()), float(radius.max())
        bound = neighbour_bound(r_min, r_max, cfg.numerics.skin * 2.0 * r_max,
                                cfg.numerics.max_overlap_ratio)
    return min(cfg.numerics.contact_slots, bound)


def available_bytes() -> float | None:
    """Memory the machine can give a new process now (``MemAvailable`` of /proc/meminfo), or
    None where that is not known."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:  # pragma: no cover - not on Linux
        return None
    return None  # pragma: no cover - a kernel older than 3.14


def check_memory(n: int, slots: int, precision: str, available: float | None = None) -> None:
    """ConfigError (exit 2) naming the estimate and the limit, when the run cannot fit."""
    need = estimate(n, slots, precision)
    have = available_bytes() if available is None else available
    if have is None or need.total_bytes <= have:
        return
    smaller = {p: estimate(n, slots, p).total_bytes for p in FIELD_BYTES if p != precision}
    cheaper = min(smaller, key=smaller.get)
    hint = (f"--precision {cheaper} (about {smaller[cheaper] / 1e9:.3g} GB), "
            if smaller[cheaper] <= have else "")
    raise ConfigError(f"{need.describe()}, more than the {have / 1e9:.3g} GB this machine has "
                      f"available: use fewer disks, {hint}or a machine with more memory")
