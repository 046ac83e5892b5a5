"""Weighted Laplacian smoothing near γ^f (§4.1.2, Eq. 17).

``x_j ← Σ_k w_k x_k / Σ_k w_k`` over the vertices ``k`` sharing an edge with ``j``, for
the vertices within ``layers`` edge-layers of γ^f that are neither on γ^f nor on the
fluid boundary.  The weight of a neighbour is ``weights[layer]`` by its layer (0 = on
γ^f; the last weight repeats): weights above one for the inner layers pull vertices
towards γ^f, the refinement across the boundary layer the paper mentions.  Gauss–Seidel
sweeps in vertex order (deterministic).  A move is rejected when an incident triangle
would get an area below ``min_area`` times its area before the move, and, with
``keep_quality``, when the worst shape quality of the incident triangles would drop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit


@dataclass(frozen=True)
class SmoothingOptions:
    """Parameters of Eq. 17 smoothing (read-only).

    Attributes
    ----------
    layers : band width in edge layers around γ^f (0 switches smoothing off).
    iterations : Gauss–Seidel sweeps.
    weights : neighbour weight by layer, 0 = on γ^f; the last entry repeats.
    keep_quality : reject moves that lower the worst incident triangle quality.
    min_area : reject moves leaving an incident triangle below this fraction of its area.
    """

    layers: int = 2
    iterations: int = 3
    weights: tuple[float, ...] = (1.0,)
    keep_quality: bool = True
    min_area: float = 0.05

    def __post_init__(self):
        if self.layers < 0 or self.iterations < 0 or not self.weights:
            raise ValueError("smoothing: layers, iterations ≥ 0 and at least one weight")
        if any(w <= 0 for w in self.weights):
            raise ValueError("smoothing: weights must be positive")

    def weight_array(self) -> np.ndarray:
        n = max(self.layers + 2, len(self.weights))
        w = list(self.weights) + [self.weights[-1]] * (n - len(self.weights))
        return np.array(w, dtype=np.float64)


@njit(cache=True)
def vertex_graph(T, E, nv):
    """CSR vertex→triangles and vertex→neighbour vertices."""
    nt = T.shape[0]
    c = np.zeros(nv + 1, dtype=np.int64)
    for t in range(nt):
        for i in range(3):
            c[T[t, i] + 1] += 1
    tptr = np.cumsum(c)
    fill = tptr[:-1].copy()
    tidx = np.empty(tptr[-1], dtype=np.int64)
    for t in range(nt):
        for i in range(3):
            v = T[t, i]
            tidx[fill[v]] = t
            fill[v] += 1
    c = np.zeros(nv + 1, dtype=np.int64)
    for e in range(E.shape[0]):
        c[E[e, 0] + 1] += 1
        c[E[e, 1] + 1] += 1
    nptr = np.cumsum(c)
    fill = nptr[:-1].copy()
    nidx = np.empty(nptr[-1], dtype=np.int64)
    for e in range(E.shape[0]):
        a = E[e, 0]
        b = E[e, 1]
        nidx[fill[a]] = b
        fill[a] += 1
        nidx[fill[b]] = a
        fill[b] += 1
    return tptr, tidx, nptr, nidx


@njit(cache=True)
def layers_from(seeds, nptr, nidx, nv, nlayers):
    """Edge distance (0 at seeds) up to ``nlayers``; larger distances get nlayers + 1."""
    layer = np.full(nv, nlayers + 1, dtype=np.int64)
    front = np.empty(nv, dtype=np.int64)
    nf = 0
    for v in seeds:
        if layer[v] != 0:
            layer[v] = 0
            front[nf] = v
            nf += 1
    for d in range(1, nlayers + 1):
        nxt = np.empty(nv, dtype=np.int64)
        nn = 0
        for i in range(nf):
            v = front[i]
            for q in range(nptr[v], nptr[v + 1]):
                w = nidx[q]
                if layer[w] > d:
                    layer[w] = d
                    nxt[nn] = w
                    nn += 1
        front = nxt
        nf = nn
    return layer


@njit(cache=True)
def _quality(px, py):
    a2 = (px[1] - px[0]) * (py[2] - py[0]) - (px[2] - px[0]) * (py[1] - py[0])
    s = 0.0
    for i in range(3):
        j = (i + 1) % 3
        s += (px[j] - px[i]) ** 2 + (py[j] - py[i]) ** 2
    return 2.0 * np.sqrt(3.0) * a2 / s, 0.5 * a2


@njit(cache=True)
def _star(P, T, tptr, tidx, v, x, y):
    """Worst quality and smallest area of the triangles around v with v at (x, y)."""
    qmin = 1e300
    amin = 1e300
    px = np.empty(3)
    py = np.empty(3)
    for q in range(tptr[v], tptr[v + 1]):
        t = tidx[q]
        for i in range(3):
            w = T[t, i]
            px[i] = x if w == v else P[w, 0]
            py[i] = y if w == v else P[w, 1]
        qq, aa = _quality(px, py)
        qmin = min(qmin, qq)
        amin = min(amin, aa)
    return qmin, amin


@njit(cache=True)
def weighted_sum(V, v, nptr, nidx, layer, weights):
    """Σ w_k, Σ w_k V_k (x, y) over the neighbours k of vertex ``v`` (Eq. 17); the weight of
    a neighbour is ``weights`` at its layer (the last entry repeats)."""
    sw = 0.0
    sx = 0.0
    sy = 0.0
    for q in range(nptr[v], nptr[v + 1]):
        w = nidx[q]
        wk = weights[min(layer[w], weights.shape[0] - 1)]
        sw += wk
        sx += wk * V[w, 0]
        sy += wk * V[w, 1]
    return sw, sx, sy


@njit(cache=True)
def smooth(P, T, tptr, tidx, nptr, nidx, movable, layer, weights, iterations,
           keep_quality, min_area):
    """Eq. 17 sweeps over the ``movable`` vertices (in place); returns moves made."""
    nv = P.shape[0]
    moves = 0
    px = np.empty(3)
    py = np.empty(3)
    for _ in range(iterations):
        for v in range(nv):
            if not movable[v]:
                continue
            sw, sx, sy = weighted_sum(P, v, nptr, nidx, layer, weights)
            if sw == 0.0:
                continue
            x = sx / sw
            y = sy / sw
            ok = True
            for q in range(tptr[v], tptr[v + 1]):
                t = tidx[q]
                for i in range(3):
                    w = T[t, i]
                    px[i] = P[w, 0]
                    py[i] = P[w, 1]
                a_old = 0.5 * ((px[1] - px[0]) * (py[2] - py[0]) - (px[2] - px[0]) * (py[1] - py[0]))
                for i in range(3):
                    if T[t, i] == v:
                        px[i] = x
                        py[i] = y
                a_new = 0.5 * ((px[1] - px[0]) * (py[2] - py[0]) - (px[2] - px[0]) * (py[1] - py[0]))
                if a_new <= 0.0 or a_new < min_area * a_old:
                    ok = False
                    break
            if ok and keep_quality:
                q_old, _ = _star(P, T, tptr, tidx, v, P[v, 0], P[v, 1])
                q_new, _ = _star(P, T, tptr, tidx, v, x, y)
                ok = q_new >= q_old
            if ok:
                P[v, 0] = x
                P[v, 1] = y
                moves += 1
    return moves
