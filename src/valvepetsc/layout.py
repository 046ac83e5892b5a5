"""Global numbering of the fields of §4.5 and their PETSc index sets.

The global vector is field-contiguous: the six fields of §4.5 in the order ``uf pf us ps
lf lc``, then the fields a body of another kind brings (a compliant wall's ``uw lw``,
:mod:`valvepetsc.walls`), in the order the sizes name them, each with its width; a field's
local index ``i`` is global ``offset[name] + i``.  The body fields (all but ``uf pf``) hold
one contiguous block per body, in body order (§4.5 with several solids): :meth:`Layout.dofs`
numbers a body's nodes, cells or multipliers in one place.  Which rank owns which rows is
the assembler's :class:`~valvepetsc.numbering.Numbering`, a permutation of this index.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Mapping, Sequence

from mpi4py import MPI
from petsc4py import PETSc

import numpy as np

#: The fields of §4.5, always present (size 0 where a run has none).
FIELDS = ("uf", "pf", "us", "ps", "lf", "lc")
#: The fields with one value: the fluid's.
FLUID_FIELDS = ("uf", "pf")
#: Dofs per node (velocities), per cell (P1disc pressures) or per multiplier, in 2D; in 3D
#: the fluid's are 3 and 4 (:attr:`Layout.width`).
WIDTH = MappingProxyType({"uf": 2, "pf": 3, "us": 2, "ps": 3, "lf": 1, "lc": 1})


class Layout:
    """Sizes, offsets and body blocks of the fields (§4.5).

    ``sizes[f]`` is the size of field ``f``; for the body fields it may be a sequence,
    the sizes of the bodies' blocks (a plain number: one body).  A field beyond
    :data:`FIELDS` needs its dofs per item in ``widths``.  ``dim`` is the fluid mesh's
    dimension: ``width`` the dofs per fluid node (d) and per fluid cell (d + 1).
    ``fields`` the fields in their order in the global vector.
    """

    def __init__(self, sizes: Mapping[str, int | Sequence[int]], comm: MPI.Comm = MPI.COMM_WORLD,
                 dim: int = 2, widths: Mapping[str, int] = MappingProxyType({})):
        self.fields = FIELDS + tuple(f for f in sizes if f not in FIELDS)
        unknown = [f for f in self.fields if f not in WIDTH and f not in widths]
        if unknown:
            raise KeyError(f"fields {unknown} need their widths; the fields of §4.5 are {FIELDS}")
        self.comm = comm
        self.width = MappingProxyType({**{f: widths.get(f, WIDTH.get(f)) for f in self.fields},
                                       "uf": dim, "pf": dim + 1})
        blocks = {f: tuple(int(b) for b in np.atleast_1d(sizes.get(f, 0))) for f in self.fields}
        if any(len(blocks[f]) > 1 for f in FLUID_FIELDS):
            raise KeyError(f"the fluid's fields {FLUID_FIELDS} have no blocks per body")
        self.blocks = MappingProxyType(blocks)
        self.sizes = MappingProxyType({f: sum(b) for f, b in blocks.items()})
        off, n = {}, 0
        for f in self.fields:
            off[f] = n
            n += self.sizes[f]
        self.offset = MappingProxyType(off)
        self.size = n

    def block(self, name: str, body: int = 0) -> slice:
        """Global index range of body ``body``'s block of field ``name``."""
        b = self.blocks[name]
        start = self.offset[name] + sum(b[:body])
        return slice(start, start + (b[body] if body < len(b) else 0))

    def dofs(self, name: str, items, body: int = 0) -> np.ndarray:
        """Global dofs of field ``name`` at ``items`` (nodes, cells or multipliers, local to
        the body's block): shape ``items.shape + (width[name],)``, or ``items.shape`` for
        one-dof items; node ``a``, component ``i`` → ``width a + i`` in the block."""
        items = np.asarray(items, dtype=np.int64)
        w = self.width[name]
        start = self.block(name, body).start
        return start + items if w == 1 else start + w * items[..., None] + np.arange(w)

    def field_slice(self, name: str) -> slice:
        """Global index range of a field."""
        return slice(self.offset[name], self.offset[name] + self.sizes[name])

    def field_is(self, name: str, system) -> PETSc.IS:
        """Index set of the owned rows of field ``name`` (for fieldsplit and diagnostics)
        in ``system``, an :class:`~valvepetsc.assembly.System` (``index`` the row of every
        layout dof, −1 if condensed; rows ``[r0, r1)`` owned)."""
        idx = system.index[self.field_slice(name)]
        idx = np.sort(idx[(idx >= system.r0) & (idx < system.r1)]).astype(PETSc.IntType)
        iset = PETSc.IS().createGeneral(idx, comm=self.comm)
        if len(idx) % self.width[name] == 0:  # a node's components, a cell's pressures: together
            iset.setBlockSize(self.width[name])
        return iset

    def set_fieldsplit(self, pc: PETSc.PC, system) -> None:
        """Name the non-empty fields on ``pc`` so ``-pc_type fieldsplit`` can use them."""
        pc.setFieldSplitIS(*[(f, self.field_is(f, system)) for f in self.fields if self.sizes[f]])
