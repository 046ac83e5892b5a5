"""Reference bases: P2 geometry, nodal P2+ velocity, discontinuous P1 pressure (§4.1.3).

Tabulations return ``phi`` of shape (nq, nb) and ``dphi`` of shape (nq, nb, 2) at
reference points ``X`` of shape (nq, 2).  Local node order on the triangle: vertices
(0,0), (1,0), (0,1); midside nodes of edges 01, 12, 20; the centroid (bubble node).
The P2+ basis is nodal (Lagrange at all 7 nodes): P2 functions corrected by the cubic
bubble b = 27 λ0 λ1 λ2 so that each vanishes at the centroid.
"""

from __future__ import annotations

import numpy as np

_DLAM = np.array([[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]])
_EDGES = ((0, 1), (1, 2), (2, 0))


def _barycentric(X: np.ndarray) -> np.ndarray:
    X = np.atleast_2d(np.asarray(X, dtype=np.float64))
    return np.column_stack([1.0 - X[:, 0] - X[:, 1], X[:, 0], X[:, 1]])


def p2(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Quadratic Lagrange basis on the reference triangle (also the geometry map)."""
    lam = _barycentric(X)
    nq = len(lam)
    phi = np.empty((nq, 6))
    dphi = np.empty((nq, 6, 2))
    for i in range(3):
        phi[:, i] = lam[:, i] * (2.0 * lam[:, i] - 1.0)
        dphi[:, i] = (4.0 * lam[:, i] - 1.0)[:, None] * _DLAM[i]
    for k, (i, j) in enumerate(_EDGES):
        phi[:, 3 + k] = 4.0 * lam[:, i] * lam[:, j]
        dphi[:, 3 + k] = 4.0 * (lam[:, j, None] * _DLAM[i] + lam[:, i, None] * _DLAM[j])
    return phi, dphi


def bubble(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cubic bubble 27 λ0 λ1 λ2 (value 1 at the centroid, 0 on the edges)."""
    lam = _barycentric(X)
    b = 27.0 * lam[:, 0] * lam[:, 1] * lam[:, 2]
    db = 27.0 * (
        (lam[:, 1] * lam[:, 2])[:, None] * _DLAM[0]
        + (lam[:, 0] * lam[:, 2])[:, None] * _DLAM[1]
        + (lam[:, 0] * lam[:, 1])[:, None] * _DLAM[2]
    )
    return b, db


def p2plus(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nodal 7-node P2+ basis (P2 enriched by the cubic bubble)."""
    n2, dn2 = p2(X)
    b, db = bubble(X)
    at_centre = p2(np.array([[1.0 / 3.0, 1.0 / 3.0]]))[0][0]  # -1/9 (vertex), 4/9 (edge)
    phi = np.column_stack([n2 - b[:, None] * at_centre, b])
    dphi = np.concatenate(
        [dn2 - db[:, None, :] * at_centre[None, :, None], db[:, None, :]], axis=1
    )
    return phi, dphi


def geometry_map(coords: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Physical points (nt, nq, 2) of reference points ``X`` in P2 cells ``coords`` (nt, 6, 2)."""
    phi, _ = p2(X)
    return np.einsum("qk,tkd->tqd", phi, coords)


def geometry_jacobian(coords: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Jacobians dx/dX (nt, nq, 2, 2) of the P2 geometry map at reference points ``X``."""
    _, dphi = p2(X)
    return np.einsum("qkj,tki->tqij", dphi, coords)


def p1disc_scale(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre (nt, 2) and length scale (nt,) of the P1disc basis of triangles (nt, 3, 2).

    The pressure on a cell is p0 + p1 (x − xc)/h + p2 (y − yc)/h in physical
    coordinates: a value and a (scaled) gradient, P1 also on curved cells.
    """
    xc = vertices.mean(axis=1)
    d1 = vertices[:, 1] - vertices[:, 0]
    d2 = vertices[:, 2] - vertices[:, 0]
    h = np.sqrt(np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]))
    return xc, h


def p1disc(x: np.ndarray, xc: np.ndarray, h: np.ndarray) -> np.ndarray:
    """P1disc basis (nt, nq, 3) at physical points ``x`` (nt, nq, 2)."""
    r = (x - xc[:, None, :]) / h[:, None, None]
    return np.concatenate([np.ones(x.shape[:2] + (1,)), r], axis=2)


def reference_nodes() -> np.ndarray:
    """(7, 2) reference coordinates of the P2+ nodes."""
    return np.array(
        [[0, 0], [1, 0], [0, 1], [0.5, 0], [0.5, 0.5], [0, 0.5], [1 / 3, 1 / 3]], dtype=float
    )
