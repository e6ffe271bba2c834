"""Analysis of NumPy state snapshots: NumPy in, NumPy out; never Taichi, never matplotlib.

A state is a dict of arrays with the keys of ``docs/FORMATS.md``. Modules: ``forces`` (force
magnitudes, normalisation, PDF, least-squares exponential tail), ``tails`` (tail exponents by
maximum likelihood, bootstrap intervals, exponential against stretched exponential),
``tailscan`` (the Clauset-Shalizi-Newman f_min scan and its p-value), ``blocks`` (the
depth-stratified spatial block bootstrap, the design effect, the corrected LR test),
``network`` (force-network segments and their box-counting dimension), ``fractal`` (the
dimension's fit-range sensitivity, null models, the correlation dimension), ``structure``
(coordination, packing fraction, floor profile),
``summary`` (all scalar results of a state in one dict), ``discharge`` (a silo's steady flow
rate from its discharge table, Beverloo's law fitted), ``periodic`` (the minimum image of a
state whose box wraps in x, which every branch vector above goes through).
"""

from taichi_dem.analysis.forces import (
    TailFit,
    fit_exponential_tail,
    force_magnitudes,
    force_pdf,
    normalise_by_depth,
    normalise_global,
    wall_contact_points,
)
from taichi_dem.analysis.network import (
    FractalFit,
    box_counting_dimension,
    contact_segments,
    strong_network,
)
from taichi_dem.analysis.structure import (
    Coordination,
    bottom_profile,
    coordination,
    packing_fraction,
    surface_height,
)
from taichi_dem.analysis.summary import summarise

__all__ = [
    "Coordination",
    "FractalFit",
    "TailFit",
    "bottom_profile",
    "box_counting_dimension",
    "contact_segments",
    "coordination",
    "fit_exponential_tail",
    "force_magnitudes",
    "force_pdf",
    "normalise_by_depth",
    "normalise_global",
    "packing_fraction",
    "strong_network",
    "summarise",
    "surface_height",
    "wall_contact_points",
]
