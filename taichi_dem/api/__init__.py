"""taichi_dem from a script: a scene built from arrays, run in chunks with callbacks, walls
moved, servoed and read by name, frames written with one call each (docs/API.md).

    import taichi_dem.api as dem

    rt = dem.init("cpu", "f64")                  # Taichi starts here, never at import
    scene = dem.scene(pos, radius=0.008, box=(0.2, 0.3))
    sim = dem.simulation(scene, rt)
    dem.run(sim, 10_000, every=1000, callback=lambda step, view: print(step, view.pos.mean(0)))
    print(sim.wall("bottom").force)              # N
    dem.write_dump(sim, "out/frames")            # LAMMPS dumps; dem.write_vtk: VTK

Importing this module imports neither Taichi nor the engine: :func:`init` starts Taichi, and
:func:`simulation` builds the engine. The objects it hands out are the engine's own:
:class:`~taichi_dem.engine.simulation.Simulation` (``wall(name)``, ``wall_forces()``,
``state_view()``, ``set_gravity``, ``set_material``, ``park``, ``activate``...), the CLI's
deposition runs on the same methods.
"""

from __future__ import annotations

from ..config import SceneConfig, WallSpec, load_toml, preset
from ..core.errors import ConfigError, SimulationError
from ..setup.scene import Disks, disks_from_arrays
from ..trajectory.write import write_dump, write_vtk
from .build import Scene, init, pour, run, scene, simulation

__all__ = ["ConfigError", "Disks", "Scene", "SceneConfig", "SimulationError", "WallSpec",
           "disks_from_arrays", "init", "load_toml", "pour", "preset", "run", "scene",
           "simulation", "write_dump", "write_vtk"]
