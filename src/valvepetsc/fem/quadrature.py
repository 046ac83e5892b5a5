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


@lru_cache(maxsize=None)
def triangle(degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Collapsed (Duffy) Gauss rule exact for polynomials of ``degree`` on the triangle."""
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
