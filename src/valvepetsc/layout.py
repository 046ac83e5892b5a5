"""Global numbering of the six unknown fields of §4.5 and their PETSc index sets.

The global vector is field-contiguous in the order ``uf pf us ps lf lc``; a field's
local index ``i`` is global ``offset[name] + i``.  Which rank owns which rows is the
assembler's :class:`~valvepetsc.numbering.Numbering`, a permutation of this index.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Mapping

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np

FIELDS = ("uf", "pf", "us", "ps", "lf", "lc")


class Layout:
    """Sizes, offsets and ownership of the fields (§4.5).  Collective on ``comm``."""

    def __init__(self, sizes: Mapping[str, int], comm: MPI.Comm = MPI.COMM_WORLD):
        unknown = set(sizes) - set(FIELDS)
        if unknown:
            raise KeyError(f"unknown fields {sorted(unknown)}; fields are {FIELDS}")
        self.comm = comm
        self.sizes = MappingProxyType({f: int(sizes.get(f, 0)) for f in FIELDS})
        off, n = {}, 0
        for f in FIELDS:
            off[f] = n
            n += self.sizes[f]
        self.offset = MappingProxyType(off)
        self.size = n

    def field_slice(self, name: str) -> slice:
        """Global index range of a field."""
        return slice(self.offset[name], self.offset[name] + self.sizes[name])

    def field_is(self, name: str, system) -> PETSc.IS:
        """Index set of the owned rows of field ``name`` (for fieldsplit and diagnostics)
        in ``system``, an :class:`~valvepetsc.assembly.System` (``index`` the row of every
        layout dof, −1 if condensed; rows ``[r0, r1)`` owned)."""
        idx = system.index[self.field_slice(name)]
        idx = np.sort(idx[(idx >= system.r0) & (idx < system.r1)]).astype(PETSc.IntType)
        return PETSc.IS().createGeneral(idx, comm=self.comm)

    def set_fieldsplit(self, pc: PETSc.PC, system) -> None:
        """Name the non-empty fields on ``pc`` so ``-pc_type fieldsplit`` can use them."""
        pc.setFieldSplitIS(*[(f, self.field_is(f, system)) for f in FIELDS if self.sizes[f]])
