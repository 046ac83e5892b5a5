"""Global numbering of the six unknown fields of §4.5 and their PETSc index sets.

The global vector is field-contiguous in the order ``uf pf us ps lf lc``; a field's
local index ``i`` is global ``offset[name] + i``.  Rows are owned in contiguous blocks
(PETSc's default split), so a rank's ownership range cuts across fields.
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
        rank, nranks = comm.rank, comm.size
        counts = [n // nranks + (r < n % nranks) for r in range(nranks)]
        self.r0 = sum(counts[:rank])
        self.r1 = self.r0 + counts[rank]

    @property
    def n_owned(self) -> int:
        return self.r1 - self.r0

    def field_slice(self, name: str) -> slice:
        """Global index range of a field."""
        return slice(self.offset[name], self.offset[name] + self.sizes[name])

    def field_is(self, name: str, system=None) -> PETSc.IS:
        """Index set of the owned rows of field ``name`` (for fieldsplit and diagnostics).

        ``system`` (an :class:`~valvepetsc.assembly.System`: ``keep`` the sorted layout
        index of each of its unknowns, rows ``[r0, r1)`` owned) numbers the rows of a
        system that lacks some dofs (static condensation); default: the layout's own.
        """
        s = self.field_slice(name)
        if system is None:
            start, stop, r0, r1 = s.start, s.stop, self.r0, self.r1
        else:
            start, stop = np.searchsorted(system.keep, [s.start, s.stop])
            r0, r1 = system.r0, system.r1
        lo, hi = max(start, r0), min(stop, r1)
        idx = np.arange(lo, max(lo, hi), dtype=PETSc.IntType)
        return PETSc.IS().createGeneral(idx, comm=self.comm)

    def set_fieldsplit(self, pc: PETSc.PC, system=None) -> None:
        """Name the non-empty fields on ``pc`` so ``-pc_type fieldsplit`` can use them."""
        pc.setFieldSplitIS(*[(f, self.field_is(f, system)) for f in FIELDS if self.sizes[f]])
