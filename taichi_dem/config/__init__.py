"""Scene configuration: frozen dataclasses in SI units, validated on construction.

A scene is a few groups of settings, each its own table in a TOML file:

- ``[material]``: the contact law and the disks' material (docs/MODEL.md, sections 2-4);
- ``[packing]``: the initial condition and the box (docs/MODEL.md, section 1);
- ``[run]``: time step, integrator, step count, stop criterion, seed, frames;
- ``[numerics]``: capacities and how the steps are driven (no physics);
- ``[output]``: trajectory dumps and the thermo log of a deposition (docs/FORMATS.md);
- ``[[stages]]``: optional, the run as stages in sequence (fill, then open the orifice, ...),
  each with its own step budget, settle test and orifice (:class:`Stage`; docs/FORMATS.md).

Every value is checked when the dataclass is built, before any kernel compiles, and a bad value
raises :class:`~taichi_dem.core.errors.ConfigError` naming the key, the value and the accepted
range.

One module per group (``material``, ``packing``, ``run`` with numerics, model and output,
``walls``, ``stages``), the checks they share (``checks``), and the scene that holds them
with its TOML reading and writing and the presets (``scene``); this package re-exports them.
"""

from .checks import I32_MAX, I64_MAX
from .material import (
    LAWS,
    MASS_MODELS,
    Material,
    damping_ratio_from_restitution,
    restitution_from_damping_ratio,
)
from .packing import LOGNORMAL_CUT, PLACEMENTS, SIZE_DISTRIBUTIONS, SIZE_TABLE_ROWS, Packing
from .run import (
    INTEGRATORS,
    OUTPUT_FORMATS,
    PRECISIONS,
    Model,
    Numerics,
    Output,
    Run,
    gravity_vector,
)
from .scene import (
    _GROUPS,
    _STAGE_KEYS,
    PRESETS,
    SceneConfig,
    _toml_value,
    from_dict,
    load_scene,
    load_toml,
    loads_toml,
    preset,
    to_dict,
    to_toml,
)
from .stages import Stage
from .walls import WALL_IDS, WALL_MOTIONS, WallSpec, lid_height

__all__ = [
    "I32_MAX", "I64_MAX", "INTEGRATORS", "LAWS", "LOGNORMAL_CUT", "MASS_MODELS",
    "OUTPUT_FORMATS", "PLACEMENTS", "PRECISIONS", "PRESETS",
    "SIZE_DISTRIBUTIONS", "SIZE_TABLE_ROWS", "WALL_IDS", "WALL_MOTIONS", "Material", "Model",
    "Numerics", "Output", "Packing", "Run", "SceneConfig", "Stage", "WallSpec",
    "damping_ratio_from_restitution", "from_dict", "gravity_vector", "lid_height", "load_scene",
    "load_toml", "loads_toml", "preset", "restitution_from_damping_ratio", "to_dict", "to_toml",
    "_GROUPS", "_STAGE_KEYS", "_toml_value",
]
