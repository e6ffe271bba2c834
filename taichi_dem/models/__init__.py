"""The stochastic lattice models the paper compares its DEM pile with (docs/MODELS.md).

NumPy only, no Taichi: ``qmodel`` (the scalar q-model of Coppersmith et al. 1996, and the
brick lattice both models live on), ``alpha_model`` (a vector model with force and torque
balance at every site, after Socolar 1998). Both give per-bond forces as segments scaled to a
grain diameter, so :func:`taichi_dem.render.network.draw_force_network` and
:func:`taichi_dem.analysis.box_counting_dimension` apply to them as to a DEM state.
"""

from taichi_dem.models.alpha_model import AlphaModelResult, ContactTable, run_alpha_model
from taichi_dem.models.qmodel import BrickLattice, QModelResult, mean_field_pdf, run_qmodel

__all__ = [
    "AlphaModelResult",
    "BrickLattice",
    "ContactTable",
    "QModelResult",
    "mean_field_pdf",
    "run_alpha_model",
    "run_qmodel",
]
