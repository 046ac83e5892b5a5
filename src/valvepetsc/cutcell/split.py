"""Subdivision of cut triangles: 1, 2, 3 cut edges → 2, 3, 4 triangles (§4.1.1).

Local nodes of a triangle: vertices 0, 1, 2 and the new nodes 3 + k on cut local
edges k (edge k joins vertices k and k + 1).  The triangle with its new nodes is a
polygon of 3 + c nodes, so every triangulation has c + 1 triangles.  The candidates:

* one cut on edge k: the new node joined to the opposite vertex (the only one);
* two cuts: the corner triangle at their shared vertex plus one of the two diagonals of
  the remaining quadrilateral;
* three cuts: the four-triangle split, or one of three fans (a vertex joined to the
  node of its opposite edge).

Among the candidates that contain every required chord (the γ^f edges through this
triangle, joining consecutive γ^s points), the one with the largest minimum angle wins
(first in the list on ties): "the best-shaped sub-triangles".  The four-triangle split
is listed first for three cuts.
"""

from __future__ import annotations

import numpy as np
from numba import njit


def _templates():
    tmpl = np.full((8, 4, 4, 3), -1, dtype=np.int64)
    ncand = np.zeros(8, dtype=np.int64)

    def put(mask, tris):
        tmpl[mask, ncand[mask], : len(tris)] = tris
        ncand[mask] += 1

    for k in range(3):
        k1, k2 = (k + 1) % 3, (k + 2) % 3
        put(1 << k, [(k, 3 + k, k2), (3 + k, k1, k2)])
        m = (1 << k) | (1 << k1)
        corner = (3 + k, k1, 3 + k1)
        put(m, [corner, (k, 3 + k, k2), (3 + k, 3 + k1, k2)])
        put(m, [corner, (k, 3 + k, 3 + k1), (k, 3 + k1, k2)])
    put(7, [(0, 3, 5), (3, 1, 4), (4, 2, 5), (3, 4, 5)])
    for k in range(3):
        k1, k2 = (k + 1) % 3, (k + 2) % 3
        put(7, [(3 + k, k1, 3 + k1), (k, 3 + k, 3 + k1), (k, 3 + k1, 3 + k2), (3 + k1, k2, 3 + k2)])
    return tmpl, ncand


TEMPLATES, NCAND = _templates()


@njit(cache=True)
def _min_angle_cos(x, tri):
    """Largest cosine of the angles of a triangle (smaller is better-shaped)."""
    worst = -1.0
    for i in range(3):
        a = tri[i]
        b = tri[(i + 1) % 3]
        c = tri[(i + 2) % 3]
        ux = x[b, 0] - x[a, 0]
        uy = x[b, 1] - x[a, 1]
        vx = x[c, 0] - x[a, 0]
        vy = x[c, 1] - x[a, 1]
        den = np.sqrt((ux * ux + uy * uy) * (vx * vx + vy * vy))
        cs = (ux * vx + uy * vy) / den if den > 0 else 1.0
        worst = max(worst, cs)
    return worst


@njit(cache=True)
def split_triangles(T, TE, enode, X, ch_ptr, ch_a, ch_b, tmpl, ncand):
    """New triangles (children of each triangle consecutive), parent, child pointer, misses.

    ``enode[e]`` is the new node on edge e or −1; ``X`` holds the positions of all
    vertices and new nodes; chords of triangle t are ``ch_a/ch_b[ch_ptr[t]:ch_ptr[t+1]]``
    (local node pairs).  ``misses`` counts triangles where no candidate held all chords.
    """
    nt = T.shape[0]
    ptr = np.zeros(nt + 1, dtype=np.int64)
    for t in range(nt):
        c = 0
        for k in range(3):
            if enode[TE[t, k]] >= 0:
                c += 1
        ptr[t + 1] = ptr[t] + 1 + c
    out = np.empty((ptr[nt], 3), dtype=np.int64)
    parent = np.empty(ptr[nt], dtype=np.int64)
    loc = np.empty(6, dtype=np.int64)
    misses = 0
    for t in range(nt):
        mask = 0
        for k in range(3):
            loc[k] = T[t, k]
            loc[3 + k] = enode[TE[t, k]]
            if loc[3 + k] >= 0:
                mask |= 1 << k
        p = ptr[t]
        if mask == 0:
            out[p, 0] = T[t, 0]
            out[p, 1] = T[t, 1]
            out[p, 2] = T[t, 2]
            parent[p] = t
            continue
        ntri = ptr[t + 1] - p
        best = -1
        best_hit = -1
        best_q = 1e300
        for c in range(ncand[mask]):
            hit = 0
            for q in range(ch_ptr[t], ch_ptr[t + 1]):
                found = False
                for j in range(ntri):
                    ok_a = False
                    ok_b = False
                    for i in range(3):
                        if tmpl[mask, c, j, i] == ch_a[q]:
                            ok_a = True
                        if tmpl[mask, c, j, i] == ch_b[q]:
                            ok_b = True
                    if ok_a and ok_b:
                        found = True
                        break
                if found:
                    hit += 1
            worst = -1.0
            tri = np.empty(3, dtype=np.int64)
            for j in range(ntri):
                for i in range(3):
                    tri[i] = loc[tmpl[mask, c, j, i]]
                worst = max(worst, _min_angle_cos(X, tri))
            if hit > best_hit or (hit == best_hit and worst < best_q - 1e-14):
                best = c
                best_hit = hit
                best_q = worst
        if best_hit < ch_ptr[t + 1] - ch_ptr[t]:
            misses += 1
        for j in range(ntri):
            for i in range(3):
                out[p + j, i] = loc[tmpl[mask, best, j, i]]
            parent[p + j] = t
    return out, parent, ptr, misses
