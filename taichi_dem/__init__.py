"""taichi_dem: a Taichi discrete element simulator for 2D granular media.

Importing the package allocates nothing and does not call ``ti.init``; entry points call
:func:`taichi_dem.engine.backend.runtime.init` with the arch and precision they want.
"""

__version__ = "0.1.0"
