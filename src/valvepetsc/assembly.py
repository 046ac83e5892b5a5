"""Sparsity once per mesh, numba scatter of element arrays per Newton iteration.

A *term* is any object with ``dofs`` — an (ne, nd) int64 array of the global dofs of
each of its "elements" (−1 for an unused slot) — and
``element_arrays(x, cells) -> (A, b)``: element Jacobians (k, nd, nd) and residuals
(k, nd) of the elements ``cells`` at the full global state ``x``.  Residual
convention: F(x) = 0 with A = dF/dx.  Fluid, solid, FSI coupling and contact are
separate terms; the :class:`Assembler` adds them and replaces Dirichlet rows by
``x_i − g_i``.  Each rank computes only the elements touching its own rows, so no
communication is needed beyond having ``x`` everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np
from numba import njit


class Term(Protocol):
    dofs: np.ndarray

    def element_arrays(self, x: np.ndarray, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        ...


@dataclass(frozen=True, eq=False)
class Pattern:
    """CSR sparsity of the owned rows ``[r0, r1)`` and the element → slot maps."""

    n: int
    r0: int
    r1: int
    indptr: np.ndarray  # (n_owned + 1,) int32
    indices: np.ndarray  # global columns, int32
    diag: np.ndarray  # (n_owned,) slot of each diagonal entry
    cells: tuple  # per term: element ids touching owned rows
    rows: tuple  # per term: (k, nd) local row of each dof, −1 if not owned
    slots: tuple  # per term: (k, nd, nd) CSR slot, −1 if row not owned


def build_pattern(n: int, r0: int, r1: int, dofs_list: Sequence[np.ndarray]) -> Pattern:
    """Build the CSR pattern of rows ``[r0, r1)`` from the terms' dof arrays.

    The diagonal is always in the pattern (it carries the Dirichlet rows).
    """
    nown = r1 - r0
    cells, rows, cols = [], [], []
    for dofs in dofs_list:
        dofs = np.asarray(dofs, dtype=np.int64)
        owned = (dofs >= r0) & (dofs < r1)
        c = np.flatnonzero(owned.any(axis=1))
        d = np.ascontiguousarray(dofs[c])
        cells.append(c)
        rows.append(np.where(owned[c], d - r0, -1))
        cols.append(d)
    diag = np.arange(nown, dtype=np.int64).reshape(-1, 1)
    blocks = list(zip(rows, cols)) + [(diag, diag + r0)]
    count = np.zeros(nown + 1, dtype=np.int64)
    for r, d in blocks:
        _count_entries(r, d, count)
    start = np.cumsum(count)
    bucket = np.empty(start[-1], dtype=np.int32)
    fill = start[:-1].copy()
    for r, d in blocks:
        _fill_entries(r, d, fill, bucket)
    indptr, indices, where = _distinct_sorted(n, start, bucket)
    fill = start[:-1].copy()
    slots = tuple(_slots(r, d, fill, where) for r, d in blocks)
    return Pattern(n, r0, r1, indptr.astype(np.int32), indices, slots[-1].reshape(-1),
                   tuple(cells), tuple(rows), slots[:-1])


@njit(cache=True)
def _count_entries(rows, cols, count):
    """count[r + 1] += the number of columns an element gives its owned row r."""
    for e in range(rows.shape[0]):
        m = 0
        for j in range(cols.shape[1]):
            if cols[e, j] >= 0:
                m += 1
        for i in range(rows.shape[1]):
            if rows[e, i] >= 0:
                count[rows[e, i] + 1] += m


@njit(cache=True)
def _fill_entries(rows, cols, fill, bucket):
    """Append each element's columns to the buckets of its owned rows."""
    for e in range(rows.shape[0]):
        for i in range(rows.shape[1]):
            r = rows[e, i]
            if r < 0:
                continue
            at = fill[r]
            for j in range(cols.shape[1]):
                if cols[e, j] >= 0:
                    bucket[at] = cols[e, j]
                    at += 1
            fill[r] = at


@njit(cache=True)
def _distinct_sorted(n, start, bucket):
    """Per row, the distinct columns of its bucket in increasing order (CSR), and the CSR
    slot of every bucket entry."""
    nown = start.size - 1
    seen = np.full(n, -1, dtype=np.int64)  # the last row that met the column, then nown + slot
    indptr = np.zeros(nown + 1, dtype=np.int64)
    indices = np.empty(start[nown], dtype=np.int32)
    where = np.empty(start[nown], dtype=np.int32)
    nnz = 0
    for r in range(nown):
        lo = nnz
        for p in range(start[r], start[r + 1]):
            c = bucket[p]
            if seen[c] != r:
                seen[c] = r
                at = nnz  # insertion sort: rows hold a few dozen columns
                while at > lo and indices[at - 1] > c:
                    indices[at] = indices[at - 1]
                    at -= 1
                indices[at] = c
                nnz += 1
        for s in range(lo, nnz):
            seen[indices[s]] = nown + s
        for p in range(start[r], start[r + 1]):
            where[p] = seen[bucket[p]] - nown
        indptr[r + 1] = nnz
    return indptr, indices[:nnz], where


@njit(cache=True)
def _slots(rows, cols, fill, where):
    """CSR slot of every element entry (−1 where the row is not owned or the column
    unused), walking the buckets in the order :func:`_fill_entries` filled them."""
    k, nd = rows.shape
    nc = cols.shape[1]
    slots = np.full((k, nd, nc), -1, dtype=np.int64)
    for e in range(k):
        for i in range(nd):
            r = rows[e, i]
            if r < 0:
                continue
            at = fill[r]
            for j in range(nc):
                if cols[e, j] >= 0:
                    slots[e, i, j] = where[at]
                    at += 1
            fill[r] = at
    return slots


@njit(cache=True)
def scatter(data, F, rows, slots, A, b):
    """Add element arrays into CSR ``data`` and the owned residual ``F``."""
    k, nd = rows.shape
    for e in range(k):
        for i in range(nd):
            r = rows[e, i]
            if r < 0:
                continue
            F[r] += b[e, i]
            for j in range(nd):
                s = slots[e, i, j]
                if s >= 0:
                    data[s] += A[e, i, j]


@njit(cache=True)
def _replace_rows(data, F, indptr, diag, rows_local, x_owned, g):
    for m in range(rows_local.size):
        r = rows_local[m]
        for s in range(indptr[r], indptr[r + 1]):
            data[s] = 0.0
        data[diag[r]] = 1.0
        F[r] = x_owned[r] - g[m]


@dataclass(eq=False)
class Dirichlet:
    """Rows replaced by ``x_i − g_i`` (global dof numbers and values; values may change)."""

    dofs: np.ndarray
    values: np.ndarray

    @staticmethod
    def empty() -> "Dirichlet":
        return Dirichlet(np.zeros(0, np.int64), np.zeros(0))


class Assembler:
    """Residual and Jacobian of a sum of terms on one pattern (built once per mesh)."""

    def __init__(self, layout, terms: Sequence[Term], dirichlet: Dirichlet | None = None):
        self.layout = layout
        self.terms = list(terms)
        self.dirichlet = dirichlet or Dirichlet.empty()
        self.pattern = build_pattern(layout.size, layout.r0, layout.r1, [t.dofs for t in self.terms])
        d = np.asarray(self.dirichlet.dofs, dtype=np.int64)
        if len(np.unique(d)) != len(d):
            raise ValueError("a dof is constrained twice by Dirichlet conditions")
        self._own_bc = np.flatnonzero((d >= layout.r0) & (d < layout.r1))

    def raw(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Owned residual and CSR values of the terms alone (no Dirichlet rows)."""
        p = self.pattern
        data = np.zeros(len(p.indices))
        F = np.zeros(p.r1 - p.r0)
        for term, cells, rows, slots in zip(self.terms, p.cells, p.rows, p.slots):
            if len(cells):
                A, b = term.element_arrays(x, cells)
                scatter(data, F, rows, slots, A, b)
        return F, data

    def evaluate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Owned residual F(x) and CSR Jacobian values at the full state ``x``."""
        F, data = self.raw(x)
        p = self.pattern
        d = self.dirichlet
        own = self._own_bc
        _replace_rows(data, F, p.indptr, p.diag, d.dofs[own] - p.r0, x[p.r0:p.r1], d.values[own])
        return F, data
