"""Derived quantities: error norms, drag and lift by a volume integral, point values."""

from __future__ import annotations

from functools import lru_cache
from typing import Callable

import numpy as np

from valvepetsc.cutcell.locate import Locator
from valvepetsc.fem import elements, quadrature
from valvepetsc.mesh import TriMesh


def fluid_errors(mesh: TriMesh, u: np.ndarray, p: np.ndarray,
                 u_exact: Callable, grad_u_exact: Callable, p_exact: Callable,
                 degree: int = 10) -> tuple[float, float, float]:
    """L2 and H1-seminorm velocity errors and L2 pressure error on the P2 geometry.

    ``u`` (n_p2plus, 2) nodal velocity, ``p`` (nt, 3) P1disc dofs; exact fields take
    points (…, 2) and return (…, 2), (…, 2, 2) (``[c, d] = ∂u_c/∂x_d``) and (…,).
    """
    X, w = quadrature.triangle(degree)
    coords = mesh.cell_coords()
    phi, dphi = elements.p2plus(X)
    x = elements.geometry_map(coords, X)
    J = elements.geometry_jacobian(coords, X)
    det = J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0]
    Jinv = np.linalg.inv(J)
    ue = u[mesh.cell_nodes()]  # (nt, 7, 2)
    uh = np.einsum("qa,tac->tqc", phi, ue)
    grad_ref = np.einsum("qaj,tac->tqcj", dphi, ue)
    grad = np.einsum("tqcj,tqjd->tqcd", grad_ref, Jinv)
    xc, h = elements.p1disc_scale(coords[:, :3])
    ph = np.einsum("tqm,tm->tq", elements.p1disc(x, xc, h), p)
    dx = w[None, :] * np.abs(det)
    eu = np.sum(dx * np.sum((uh - u_exact(x)) ** 2, axis=-1))
    eg = np.sum(dx * np.sum((grad - grad_u_exact(x)) ** 2, axis=(-1, -2)))
    ep = np.sum(dx * (ph - p_exact(x)) ** 2)
    return float(np.sqrt(eu)), float(np.sqrt(eg)), float(np.sqrt(ep))


def locate(mesh: TriMesh, points: np.ndarray, tol: float = 1e-10) -> tuple[np.ndarray, np.ndarray]:
    """Triangle and reference coordinates of ``points`` (m, 2) in the curved P2 mesh.

    Raises ``ValueError`` for a point outside the mesh.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    cells, ref, found = _locator(mesh).locate(points, tol)
    if not np.all(found):
        raise ValueError(f"point {points[~found][0].tolist()} is not inside the mesh")
    return cells, ref


@lru_cache(maxsize=4)
def _locator(mesh: TriMesh) -> Locator:
    return Locator(mesh.cell_coords())


def velocity_at(mesh: TriMesh, u: np.ndarray, points: np.ndarray) -> np.ndarray:
    """P2+ velocity (n_p2plus, 2 nodal values) at physical ``points`` (m, 2)."""
    cells, ref = locate(mesh, points)
    phi, _ = elements.p2plus(ref)
    return np.einsum("ma,mac->mc", phi, u[mesh.cell_nodes()[cells]])


def flux_x(mesh: TriMesh, u: np.ndarray, x: float, y0: float, y1: float, n: int = 64) -> float:
    """∫ u_1 dy over the vertical segment x = const, y ∈ [y0, y1] (Gauss, ``n`` points)."""
    s, w = quadrature.gauss_line(n)
    pts = np.column_stack([np.full(n, x), y0 + (y1 - y0) * s])
    return float(np.sum(w * velocity_at(mesh, u, pts)[:, 0]) * (y1 - y0))


def pressure_at(mesh: TriMesh, p: np.ndarray, points: np.ndarray) -> np.ndarray:
    """P1disc pressure (nt, 3 dofs) at physical ``points`` (m, 2)."""
    cells, _ = locate(mesh, points)
    coords = mesh.cell_coords()[cells]
    xc, h = elements.p1disc_scale(coords[:, :3])
    psi = elements.p1disc(np.asarray(points, float)[:, None, :], xc, h)[:, 0, :]
    return np.sum(psi * p[cells], axis=1)
