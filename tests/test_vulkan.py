"""The Vulkan backend (a GPU's, or Debian's software lavapipe: mesa-vulkan-drivers), where a
Vulkan driver exists; skipped, with the reason, where none does.

1. Taichi 1.7's SPIR-V layout bug (taichi_dem/engine/backend/layout.py): an f64 field placed after
an odd
   number of 4-byte words overwrites the word before it; :func:`layout.misaligned` predicts
   exactly when, and :func:`layout.pad_for_spirv` cures it.
2. The quenched pile (taichi_dem/bench/crosscheck.py: the ``small`` scene's 400 disks
   deposited by drop and roll, relaxed 4,000 steps under gravity with strong damping) on
   Vulkan in f64, parallel mode, against the CPU's serial mode, by the statistics of
   docs/RELIABILITY.md section 5 with its 400-disk tolerances. Over six CPU runs nudged by
   k * 1e-12 m this pile's statistics did not spread at all (691 to 692 contacts, packing
   fraction 0.79461): the damping takes the chaos out, so those tolerances, made for runs that
   differ in round-off, are a loose bound here. About 15 s warm on lavapipe (2 ms a step).
"""

import os
import subprocess
import sys

import numpy as np
import pytest
import taichi as ti

from taichi_dem.bench import crosscheck
from taichi_dem.core.errors import ConfigError
from taichi_dem.engine.backend import layout, runtime
from taichi_dem.engine.simulation import Simulation


def _vulkan_reason() -> str:
    """'' where Taichi starts on Vulkan here, else why not (probed in a fresh interpreter:
    a failed probe can take the process with it)."""
    code = ("import taichi as ti; ti.init(arch=ti.vulkan, log_level=ti.ERROR); "
            "print(str(ti.lang.impl.current_cfg().arch).split('.')[-1])")
    try:
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                              timeout=120)
    except subprocess.TimeoutExpired:
        return "the Vulkan probe did not answer in 120 s"
    if done.returncode == 0 and done.stdout.strip().endswith("vulkan"):
        return ""
    return ("no Vulkan driver found (Debian: apt-get install mesa-vulkan-drivers): "
            + (done.stderr.strip().splitlines() or ["Taichi fell back to the CPU"])[-1])


REASON = _vulkan_reason()
pytestmark = pytest.mark.skipif(bool(REASON), reason=REASON or "-")


@pytest.fixture
def vulkan():
    os.environ.setdefault("LP_NUM_THREADS", "2")  # lavapipe's threads: the suite's two cores
    yield runtime.init("vulkan", "f64")
    ti.reset()


@pytest.mark.parametrize("pad", [False, True], ids=["bare", "padded"])
def test_the_spirv_layout_misplaces_an_f64_field_exactly_where_predicted(vulkan, pad):
    words = ti.field(ti.i32, shape=3)  # 12 bytes: the f64 field after it starts at 4 mod 8
    wide = ti.field(ti.f64, shape=2)
    padding = layout.pad_for_spirv(vulkan.arch) if pad else []
    words.from_numpy(np.array([1, 2, 3], dtype=np.int32))
    wide.from_numpy(np.array([0.5, 1.5]))
    clobbered = not np.array_equal(words.to_numpy(), [1, 2, 3])
    predicted = layout.misaligned({"wide": wide})
    assert clobbered == bool(predicted), (words.to_numpy(), predicted)
    if predicted:  # the engine's refusal, naming the field
        with pytest.raises(ConfigError, match="wide"):
            layout.refuse_misaligned(vulkan.arch, {"wide": wide})
    if pad:
        assert padding and not clobbered
        assert np.array_equal(wide.to_numpy(), [0.5, 1.5])


def test_an_f64_beside_an_f32_in_one_cell_is_misplaced_as_predicted(vulkan):
    """The grouped disk cell of mixed precision (hence layout.disk_layout's ``soa``)."""
    narrow, wide = ti.field(ti.f32), ti.field(ti.f64)
    ti.root.dense(ti.i, 8).place(narrow, wide)
    values = np.arange(8) * 1.1 + 0.1
    wide.from_numpy(values)
    narrow.from_numpy(np.arange(8, dtype=np.float32) + 0.5)
    clobbered = not np.array_equal(wide.to_numpy(), values)
    assert clobbered == bool(layout.misaligned({"wide": wide}))


def test_the_engine_on_vulkan_has_no_misplaced_field_in_mixed_precision_and_odd_n():
    """An odd disk count makes every (n,) i32 and f32 field 4 mod 8 bytes long; mixed
    precision mixes 4- and 8-byte members in a cell (placed SoA there)."""
    rt = runtime.init("vulkan", "mixed")
    try:
        cfg = crosscheck.small_config().replace(packing={"n_columns": 19, "n_rows": 21})
        sim = Simulation(cfg, rt)  # refuses (ConfigError) if a field is still misplaced
        assert sim.n == 399 and layout.disk_layout(rt) == "soa"
        assert layout.misaligned(sim.fields()) == []
    finally:
        ti.reset()


def test_a_quenched_pile_settles_on_vulkan_as_on_the_cpu():
    cfg, disks = crosscheck.quenched_pile()
    stats = {}
    for arch in ("cpu", "vulkan"):
        if arch == "vulkan":
            os.environ.setdefault("LP_NUM_THREADS", "2")
        rt = runtime.init(arch, "f64", threads=2 if arch == "cpu" else None)
        try:
            sim = Simulation(cfg, rt, disks)
            assert sim.mode == ("serial" if arch == "cpu" else "parallel")
            sim.advance(crosscheck.QUENCH_STEPS)
            stats[arch] = crosscheck.pile_statistics(sim.snapshot())
        finally:
            ti.reset()
    rows = crosscheck.compare(stats["vulkan"], stats["cpu"])
    assert not crosscheck.failures(rows), crosscheck.failures(rows)
    assert stats["cpu"]["n_contacts"] > 600  # loaded: about 3.4 contacts a disk
