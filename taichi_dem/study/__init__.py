"""The speed-accuracy study (docs/SPEED_ACCURACY.md), run by ``apps/speed_accuracy.py``.

Modules: ``ensemble`` (many two-body contacts stepped at once with the engine's integrators
and contact law, each with its own time step), ``stability`` (where each integrator fails,
measured and from the linear theory), ``tradeoff`` (whole depositions: cost, outcomes, errors
against a reference, Pareto front, feature table), ``plan`` (the grids of the quick and full
modes), ``charts`` (matplotlib only; computing never needs it). Also ``comparison``: DEM
against the lattice models with error bars, for ``apps/compare_models.py``
(docs/MODELS.md).
"""
