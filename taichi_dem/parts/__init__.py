"""Contact parts: the sub-models a scene composes its contact law from (docs/ARCHITECTURE.md,
"Contact parts"; docs/MODEL.md for each part's equations).

:mod:`~taichi_dem.parts.kit` says what a part declares; each other module here is one part,
registered by one line of :data:`PART_MODULES`. No Taichi at import: a part's kernels are
made by the engine after ``ti.init``.
"""

from importlib import import_module

from .kit import (
    FAMILIES,
    LAW_FAMILIES,
    LAW_PRESETS,
    MODEL_KEY,
    NONE,
    OPTIONAL,
    TABLE_FAMILIES,
    History,
    Param,
    Part,
    Reference,
    Registry,
)

# One line a part: the module that defines it as PART.
PART_MODULES = (
    "normal_linear",
    "normal_hertz",
    "damping_viscoelastic",
    "damping_tsuji",
    "damping_coeff_restitution",
    "tangential_linear_history",
    "tangential_mindlin",
    "rolling_epsd",
    "twisting_marshall",
    "cohesion_sjkr",
)

PARTS = Registry(import_module(f"{__name__}.{name}").PART for name in PART_MODULES)

__all__ = ["FAMILIES", "LAW_FAMILIES", "LAW_PRESETS", "MODEL_KEY", "NONE", "OPTIONAL", "PARTS",
           "PART_MODULES", "TABLE_FAMILIES", "History", "Param", "Part", "Reference", "Registry"]
