"""Taichi on the CPU backend, initialised and reset around every test (fields made before a
ti.reset fail after it, so each test builds its own state).

Where the optional tools must be there (``TAICHI_DEM_REQUIRE_TOOLS=1``, which .ci/run sets,
or ``CI=true``), a test skipped for a missing tool (LAMMPS's ``lmp``, ``mpirun``, Xvfb, a
Vulkan driver, the ovito or vtk package: the reasons in ``helpers.TOOL_SKIP``) fails instead,
with the skip's reason: CI installs all of them, and a skip there would pass green over a
part of the suite that never ran. Other skips stay skips."""

import os

import matplotlib
import pytest
import taichi as ti

from .helpers import TOOL_SKIP, tools_required

matplotlib.use("Agg")

# Taichi's kernel cache holds 100 MB by default and, once over it, drops the least recently
# used quarter at every ti.reset(). The suite compiles some 2,500 kernel variants (about
# 130 MB), so under the default it recompiles what it dropped, warm or cold. The apps the
# tests start as subprocesses inherit the setting.
os.environ.setdefault("TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES", str(1 << 30))
# The tests compile without Taichi's advanced IR optimisation, which takes about 40 % of the
# compile time, and compiling is most of a cold run. It changes the arithmetic at round-off
# level only, below every tolerance of the physics tests; the bit-exact comparisons with the
# stored end states (tests/exact.py, tests/golden.py) compile as production runs do
# (tests.helpers.production_compile).
os.environ.setdefault("TI_ADVANCED_OPTIMIZATION", "0")
# One compile thread per worker: the suite already runs a worker per core, and Taichi's
# default of 4 threads per process oversubscribed them (five modules, cold, in pairs on the
# 2-core AMD EPYC, 2026-12-24: 77.4 and 78.4 s against 84.4 and 85.8 s with 4 threads, 83.7
# against 81.9 s with 2; from the warm cache 51.6 against 58.2 s). The compiled code is
# the same.
os.environ.setdefault("TI_NUM_COMPILE_THREADS", "1")


# The heaviest modules first, by their measured cold time (worker seconds in an instrumented
# cold run, 2-core AMD EPYC, 2026-12-24, 1cd08aa): xdist's --dist loadfile with
# --no-loadscope-reorder (pyproject.toml) hands modules to the workers in collection order,
# so the last to finish are small ones and the two workers end together. (By default xdist
# orders the modules by their number of tests: the one-test heavy modules came last and the
# workers ended 37 s apart.) Unlisted modules follow in their own order.
HEAVY_FIRST = (
    "test_interop_lammps.py", "test_stability.py", "test_lammps_3d.py", "test_team.py",
    "test_interactive_controller.py", "test_doc_recipes.py", "test_reorder.py",
    "test_exact.py", "test_cli.py", "test_periodic.py", "test_integrators.py", "test_grid.py",
    "test_reliability_fuzz.py", "test_reliability_restart.py", "test_spheres_servo_lid.py",
    "test_resume_modes.py", "test_deposition.py", "test_moving_walls.py",
    "test_close_packing.py", "test_trajectory.py", "test_parallel_deposition.py",
    "test_rolling_resistance.py", "test_config.py", "test_interactive_window.py",
    "test_rotation.py", "test_hertz_mindlin.py", "test_bench_lammps.py",
    "test_analytic_motion.py", "test_cohesion_sjkr.py", "test_stages.py",
)


def pytest_collection_modifyitems(session, config, items):
    rank = {name: k for k, name in enumerate(HEAVY_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: in-module order


@pytest.fixture
def rt():
    from taichi_dem.engine.backend import runtime

    r = runtime.init("cpu", "f64", threads=2)
    yield r
    ti.reset()


@pytest.fixture
def make_rt():
    """Initialise with a chosen precision: ``make_rt("mixed")``."""
    from taichi_dem.engine.backend import runtime

    def make(precision="f64", **kwargs):
        return runtime.init("cpu", precision, threads=2, **kwargs)

    yield make
    ti.reset()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """A skip for a missing tool becomes a failure where the tools are required (a skip in
    setup, from a skipif mark or a fixture, then reads as an error, in the test as a
    failure: both fail the run). An xfail is left alone."""
    outcome = yield
    report = outcome.get_result()
    if not report.skipped or hasattr(report, "wasxfail") or not tools_required():
        return
    longrepr = report.longrepr
    reason = longrepr[2] if isinstance(longrepr, tuple) else str(longrepr)
    if TOOL_SKIP.search(reason):
        report.outcome = "failed"
        report.longrepr = (f"{reason}\n(a required tool is missing: TAICHI_DEM_REQUIRE_TOOLS=1 "
                           "or CI=true make this skip a failure; install the tool, or unset "
                           "both to let it skip)")
