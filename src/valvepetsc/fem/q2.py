"""Nine-node biquadratic quadrilateral Q2 and its discontinuous P1 pressure (§4.1.3).

Reference square [-1, 1]².  Local node order: the four corners counter-clockwise
(-1,-1), (1,-1), (1,1), (-1,1); the mid-edge nodes of edges 01, 12, 23, 30; the centre.
Local edge ``k`` runs from corner ``k`` to corner ``(k + 1) % 4`` through mid-edge node
``4 + k`` (counter-clockwise, so the outward normal is the tangent turned clockwise).

Tabulations return ``phi`` (nq, 9) and ``dphi`` (nq, 9, 2) at reference points ``X`` (nq, 2),
like :mod:`valvepetsc.fem.elements`.  The pressure space is the Crouzeix–Raviart-type
discontinuous P1 of the Q2–P1 pair: three functions per quad, ``1, (X − Xc)/h, (Y − Yc)/h``
in *reference (material) coordinates* of the solid, i.e. unmapped P1 (the stable choice).
"""

from __future__ import annotations

import numpy as np

from valvepetsc.fem.line import tabulate as edge_tabulate  # the edge basis (start, middle, end)

#: (9, 2) reference coordinates of the Q2 nodes in local order.
NODES = np.array(
    [[-1, -1], [1, -1], [1, 1], [-1, 1], [0, -1], [1, 0], [0, 1], [-1, 0], [0, 0]],
    dtype=np.float64,
)
#: (4, 3) local nodes of each edge in counter-clockwise order: corner, mid-edge, corner.
EDGES = np.array([[0, 4, 1], [1, 5, 2], [2, 6, 3], [3, 7, 0]], dtype=np.int64)


def _line(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """1D quadratic Lagrange basis at nodes -1, 0, 1 (values (n, 3), derivatives (n, 3))."""
    phi, dphi = edge_tabulate(0.5 * (np.asarray(s, dtype=np.float64) + 1.0))
    return phi, 0.5 * dphi


# 1D index (0 ↔ -1, 1 ↔ 0, 2 ↔ +1) of every local node in each direction.
_IX = np.array([0, 2, 2, 0, 1, 2, 1, 0, 1])
_IY = np.array([0, 0, 2, 2, 0, 1, 2, 1, 1])


def tabulate(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Q2 basis ``phi`` (nq, 9) and reference gradients ``dphi`` (nq, 9, 2) at ``X`` (nq, 2)."""
    X = np.atleast_2d(np.asarray(X, dtype=np.float64))
    lx, dlx = _line(X[:, 0])
    ly, dly = _line(X[:, 1])
    phi = lx[:, _IX] * ly[:, _IY]
    dphi = np.stack([dlx[:, _IX] * ly[:, _IY], lx[:, _IX] * dly[:, _IY]], axis=-1)
    return phi, dphi


def geometry_map(coords: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Points (nc, nq, 2) of reference points ``X`` in Q2 cells with ``coords`` (nc, 9, 2)."""
    phi, _ = tabulate(X)
    return np.einsum("qk,ckd->cqd", phi, coords)


def geometry_jacobian(coords: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Jacobians dx/dξ (nc, nq, 2, 2) of the Q2 map at reference points ``X``."""
    _, dphi = tabulate(X)
    return np.einsum("qkj,cki->cqij", dphi, coords)


def pressure_scale(coords: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre (nc, 2) and length scale (nc,) of the P1disc pressure basis of Q2 cells.

    The centre is the image of the reference centre (node 8); the scale is √area, so the
    three pressure dofs have the same units (value, scaled gradient).
    """
    coords = np.asarray(coords, dtype=np.float64)
    from valvepetsc.fem.quadrature import square

    X, w = square(3)
    J = geometry_jacobian(coords, X)
    det = J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0]
    area = np.abs(det) @ w
    return coords[:, 8, :].copy(), np.sqrt(area)


def pressure_basis(x: np.ndarray, xc: np.ndarray, h: np.ndarray) -> np.ndarray:
    """P1disc pressure basis (nc, nq, 3) at material points ``x`` (nc, nq, 2)."""
    r = (x - xc[:, None, :]) / h[:, None, None]
    return np.concatenate([np.ones(x.shape[:2] + (1,)), r], axis=2)
