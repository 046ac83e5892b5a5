"""Quadrature rules on the reference edge, triangle and square: ``(points, weights)``.

Reference cells: edge [0, 1]; triangle with vertices (0, 0), (1, 0), (0, 1); square
[-1, 1]².  Points are (nq, dim) arrays, weights (nq,).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np


@lru_cache(maxsize=None)
def gauss_line(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``n``-point Gauss–Legendre rule on [0, 1] (exact to degree 2n − 1)."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


#: Dunavant's symmetric 12-point rule of degree 6 (Int. J. Numer. Meth. Eng. 21, 1985):
#: per orbit its weight (of a triangle of area 1) and barycentric coordinates
_DUNAVANT6 = (
    (0.1167862757263517, (0.24928674517092755, 0.24928674517092755)),  # (1 − 2a, a, a), 3 points
    (0.05084490637020166, (0.06308901449149872, 0.06308901449149872)),
    (0.08285107561839, (0.05314504984482849, 0.31035245103377074)),  # (c, d, 1 − c − d), 6 points
)


def _symmetric(orbits) -> tuple[np.ndarray, np.ndarray]:
    """Points and weights of a rule given by its orbits of barycentric coordinates."""
    pts, w = [], []
    for weight, (a, b) in orbits:
        lam = {tuple(np.roll(q, k)) for q in [(1.0 - a - b, a, b), (1.0 - a - b, b, a)] for k in range(3)}
        for l0, l1, l2 in sorted(lam):
            pts.append((l1, l2))
            w.append(0.5 * weight)
    return np.array(pts), np.array(w)


@lru_cache(maxsize=None)
def triangle(degree: int) -> tuple[np.ndarray, np.ndarray]:
    """A rule exact for polynomials of ``degree`` on the triangle: Dunavant's 12 points for
    degree 6 (the fluid kernels' rule: 25 % fewer points than the collapsed rule), else the
    collapsed (Duffy) Gauss rule."""
    if degree == 6:
        return _symmetric(_DUNAVANT6)
    n = max(1, (degree + 3) // 2)
    s, ws = gauss_line(n)
    u, v = np.meshgrid(s, s, indexing="ij")
    wu, wv = np.meshgrid(ws, ws, indexing="ij")
    x = u.ravel()
    y = (v * (1.0 - u)).ravel()
    w = (wu * wv * (1.0 - u)).ravel()
    return np.column_stack([x, y]), w


@lru_cache(maxsize=None)
def square(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Tensor ``n × n`` Gauss–Legendre rule on [-1, 1]²."""
    x, w = np.polynomial.legendre.leggauss(n)
    X, Y = np.meshgrid(x, x, indexing="ij")
    W = np.outer(w, w)
    return np.column_stack([X.ravel(), Y.ravel()]), W.ravel()
