"""Cut-cell adaptive meshing along the solid boundary γ^s (§4.1.1–4.1.3, §4.2).

Deterministic and PETSc-free: every MPI rank builds the same adapted mesh.
"""

from valvepetsc.cutcell.adapt import AdaptedMesh, FreeEnd, adapt
from valvepetsc.cutcell.curve import Curve, CutCellError
from valvepetsc.cutcell.smooth import SmoothingOptions

__all__ = ["AdaptedMesh", "Curve", "CutCellError", "FreeEnd", "SmoothingOptions", "adapt"]
