"""Small scenes built directly from arrays, for the physics tests."""

import contextlib
import os
import re

import numpy as np
import pytest

from taichi_dem import config
from taichi_dem.setup.scene import Disks


def scene(material=None, run=None, numerics=None, packing=None):
    """A custom scene: no gravity, no global damping unless given."""
    cfg = config.SceneConfig(name="test")
    return cfg.replace(
        material={"gamma_t": 0.0, "gamma_r": 0.0, **(material or {})},
        run={"gravity": 0.0, **(run or {})},
        numerics=numerics or {},
        packing=packing or {},
    )


def disks(pos, vel=None, radius=0.008, omega=None, box=(1.0, 1.0)):
    pos = np.asarray(pos, dtype=np.float64)
    n = len(pos)
    vel = np.zeros((n, 2)) if vel is None else np.asarray(vel, dtype=np.float64)
    radius = np.broadcast_to(np.asarray(radius, dtype=np.float64), (n,)).copy()
    omega = np.zeros(n) if omega is None else np.asarray(omega, dtype=np.float64)
    return Disks(pos, vel, omega, radius, box)


def in_contact_pair(sim) -> bool:
    p = sim.state.pos.to_numpy()
    r = sim.props.radius.to_numpy()
    return bool(np.linalg.norm(p[1] - p[0]) < r[0] + r[1])


@contextlib.contextmanager
def _advanced_optimization(value: str):
    key, old = "TI_ADVANCED_OPTIMIZATION", os.environ.get("TI_ADVANCED_OPTIMIZATION")
    os.environ[key] = value
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = old


def production_compile():
    """``ti.init`` inside this compiles as production runs do (Taichi's advanced IR
    optimisation on: tests/conftest.py turns it off for speed), for the bit-exact tests."""
    return _advanced_optimization("1")


def suite_compile():
    """``ti.init`` inside this compiles as the suite does (tests/conftest.py), also where
    it runs outside pytest (``python -m tests.exact``)."""
    return _advanced_optimization("0")


# The skip reasons of a missing tool, as the tests word them (grep -rn "skip" tests):
# test_bench_lammps.py, test_interop_lammps.py (lammps_deck.skip_reason), test_trajectory.py
# (LAMMPS, the ovito and vtk packages), test_interactive_window.py (Xvfb, Vulkan),
# test_vulkan.py, test_ggui_renderer.py (Vulkan); mpirun for LAMMPS runs on several ranks.
TOOL_SKIP = re.compile(r"LAMMPS not found|LAMMPS \(lmp\) is not installed|\bmpirun\b|Xvfb"
                       r"|no Vulkan driver|the Vulkan probe|the (ovito|vtk|pyvista) package is not "
                       r"installed")


def tools_required() -> bool:
    """Whether a missing optional tool fails the suite instead of skipping:
    TAICHI_DEM_REQUIRE_TOOLS=1 (.ci/run) or CI=true (tests/conftest.py)."""
    return (os.environ.get("TAICHI_DEM_REQUIRE_TOOLS") == "1"
            or os.environ.get("CI", "").lower() == "true")


def tool_part_missing(reason: str) -> None:
    """A part of a test that needs a missing tool (``reason``): where the tools are required
    it fails, else it is reported and left out (the caller returns)."""
    if tools_required():
        pytest.fail(f"{reason} (a required tool is missing: TAICHI_DEM_REQUIRE_TOOLS=1 or "
                    "CI=true)")
    print(f"part skipped: {reason}")


def rest_and_pull_off(net, hi: float = 1e-3) -> tuple[float, float]:
    """(resting overlap, pull-off force) of a cohesive contact whose net pull ``net(delta)``
    (> 0: it pulls) is positive from 0 to its rest: the root by bisection on (0, ``hi``) m,
    the largest pull by a fine scan below it (NumPy; the cohesion tests' reference)."""
    lo = 1e-12
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if net(mid) > 0 else (lo, mid)
    d = np.linspace(1e-12, lo, 1_000_001)
    return lo, float(net(d).max())


def ovito_pipeline(particles, contacts, dim: int = 2):
    """OVITO's pipeline of taichi_dem's LAMMPS dumps: the particle dump(s) ``particles`` (a
    path or a wildcard), with the contact dump(s) ``contacts`` loaded as bonds by a Load
    trajectory modifier, its columns mapped as docs/FORMATS.md tells a user to."""
    from ovito.io import import_file
    from ovito.modifiers import LoadTrajectoryModifier

    from taichi_dem.trajectory.lammps_dump import contact_columns

    pipe = import_file(str(particles))
    load = LoadTrajectoryModifier()
    load.source.load(str(contacts), columns=["Particle Identifiers.1", "Particle Identifiers.2",
                                             *contact_columns(dim)[2:]])
    pipe.modifiers.append(load)
    return pipe


def fresh_runtime():
    """A new Taichi runtime as the ``rt`` fixture makes it, after resetting the current one
    (whose fields are gone then: take their snapshots first). A Simulation of the same scene
    built in it loads the kernels the first one compiled (they reached the kernel cache at the
    reset), where a second Simulation in one runtime compiles them all again (its fields' ids
    are part of the kernels' cache key)."""
    import taichi as ti

    from taichi_dem.engine.backend import runtime

    ti.reset()
    return runtime.init("cpu", "f64", threads=2)


def pull_until_open(sim, ramp, f_pair: float, f_wall: float, r_pair: float,
                    r_wall: float) -> tuple[float | None, float | None]:
    """The cohesion tests' pull-off ramp (disks or spheres, ``sim.dim``): bodies 0 and 1, a
    pair of radius ``r_pair`` along x, are pulled apart by s f_pair, body 2 (radius
    ``r_wall``, on the floor) up by s f_wall, 100 steps at each s of ``ramp``; returns the
    forces at which the pair and the wall contact opened (None: not within the ramp)."""
    up = sim.dim - 1  # y in 2D, z in 3D
    unit = np.eye(sim.dim)
    opened = {"pair": None, "wall": None}
    for s in ramp:
        sim.set_external_force([0, 1, 2], [-s * f_pair * unit[0], s * f_pair * unit[0],
                                           s * f_wall * unit[up]])
        sim.advance(100)
        v = sim.state_view()
        if opened["pair"] is None and v.pos[1, 0] - v.pos[0, 0] > 2 * r_pair:
            opened["pair"] = s * f_pair
        if opened["wall"] is None and v.pos[2, up] > r_wall:
            opened["wall"] = s * f_wall
        if opened["pair"] and opened["wall"]:
            break
    return opened["pair"], opened["wall"]
