"""The CSR pattern and scatter against a dense sum of the same element arrays."""

import numpy as np
import pytest

from valvepetsc.assembly import build_pattern, condense, condensed_rhs, recover_local, scatter


def dense_sum(n, dofs_list, arrays):
    A = np.zeros((n, n))
    b = np.zeros(n)
    for dofs, (Ae, be) in zip(dofs_list, arrays):
        for d, a, f in zip(dofs, Ae, be):
            used = d >= 0
            A[np.ix_(d[used], d[used])] += a[np.ix_(used, used)]
            np.add.at(b, d[used], f[used])
    return A, b


@pytest.mark.parametrize("paired", [False, True], ids=["scalar", "node pairs"])
@pytest.mark.parametrize("r0, r1", [(0, 60), (17, 41)])
def test_pattern_scatter_matches_dense(r0, r1, paired):
    """Also with dofs in node pairs (2 a, 2 a + 1), whose rows share their columns."""
    rng = np.random.default_rng(3)
    n = 60
    first = rng.choice(n // 2, size=(25, 4), replace=True)
    dofs_list = [(2 * first[:, :, None] + np.arange(2)).reshape(25, 8) if paired else
                 rng.choice(n, size=(25, 7), replace=True),
                 np.where(rng.random((9, 4)) < 0.3, -1, rng.integers(0, n, (9, 4)))]
    for d in dofs_list:  # an element never names a dof twice
        for row in d:
            _, first = np.unique(row, return_index=True)
            dup = np.setdiff1d(np.arange(len(row)), first)
            row[dup] = -1
    arrays = [(rng.standard_normal((len(d), d.shape[1], d.shape[1])),
               rng.standard_normal(d.shape)) for d in dofs_list]
    p = build_pattern(n, r0, r1, dofs_list)
    data = np.zeros(len(p.indices))
    F = np.zeros(r1 - r0)
    for (Ae, be), cells, rows, slots in zip(arrays, p.cells, p.rows, p.slots):
        scatter(data, F, rows, slots, Ae[cells], be[cells])
    A, b = dense_sum(n, dofs_list, arrays)
    A_csr = np.zeros((r1 - r0, n))
    for r in range(r1 - r0):
        cols = p.indices[p.indptr[r]:p.indptr[r + 1]]
        assert np.all(np.diff(cols) > 0), "columns sorted and distinct"
        A_csr[r, cols] = data[p.indptr[r]:p.indptr[r + 1]]
        assert p.indices[p.diag[r]] == r0 + r
    assert np.allclose(A_csr, A[r0:r1], atol=1e-13)
    assert np.allclose(F, b[r0:r1], atol=1e-13)
    # exactly the entries that elements touch, plus the diagonal
    touched = (A[r0:r1] != 0) | (np.arange(n)[None, :] == np.arange(r0, r1)[:, None])
    assert (p.indptr[-1]) == touched.sum()


def test_condensation_solves_the_full_system():
    """Eliminating element-interior dofs and recovering them reproduces J⁻¹ r exactly."""
    rng = np.random.default_rng(5)
    nd, local, k, n_shared = 6, np.array([4, 5]), 7, 12
    # k elements share dofs 0 … n_shared−1 (4 each) and own two interior dofs each
    shared = np.array([rng.choice(n_shared, 4, replace=False) for _ in range(k)])
    dofs = np.column_stack([shared, n_shared + 2 * np.arange(k)[:, None] + np.arange(2)])
    n = n_shared + 2 * k
    A = rng.standard_normal((k, nd, nd)) + 4 * np.eye(nd)
    J = np.zeros((n, n))
    for d, a in zip(dofs, A):
        J[np.ix_(d, d)] += a
    fixed_dof = 3  # a Dirichlet row: identity in J
    J[fixed_dof] = 0.0
    J[fixed_dof, fixed_dof] = 1.0
    r = rng.standard_normal(n)
    y_full = np.linalg.solve(J, r)
    fixed = dofs == fixed_dof
    Minv, Alo, Aol = np.empty((k, 2, 2)), np.empty((k, 2, nd)), np.empty((k, nd, 2))
    S_el = A.copy()
    condense(S_el, np.arange(k), local, fixed, Minv, Alo, Aol)
    keep = np.arange(n_shared)
    S = np.zeros((n_shared, n_shared))
    for d, a in zip(dofs, S_el):
        S[np.ix_(d[:4], d[:4])] += a[:4, :4]
    S[fixed_dof] = 0.0
    S[fixed_dof, fixed_dof] = 1.0
    rhs = r[keep].copy()
    rows = np.where(dofs < n_shared, dofs, -1)  # rows of the condensed system (all owned)
    condensed_rhs(r, dofs, local, Minv, Aol, rows, rhs)
    y = np.zeros(n)
    y[keep] = np.linalg.solve(S, rhs)
    recover_local(r, y, dofs, local, Minv, Alo, dofs, y)
    assert np.allclose(y, y_full, rtol=1e-12, atol=1e-12)
