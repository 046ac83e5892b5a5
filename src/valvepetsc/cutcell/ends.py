"""Open-curve ends as vertices of the adapted mesh, so that γ^f reaches them.

Where an open γ^s ends inside a fluid triangle, the cut of §4.1.1 leaves the last piece
of the curve (up to the size of that triangle) without γ^f: §4.2's last paragraph names
the leakage through it as an error of the method that a free-end multiplier only
reduces.  Going beyond the paper, the ends of a leaflet become vertices of the adapted
mesh and γ^f reaches them.  Two stages:

:func:`follow` (before the cut, on the base mesh): the base vertex nearest an interior
end moves onto it and the vertices within ``rings`` edge-layers of it by a share
decaying linearly with their layer.  The cells around the end thus move with it: the
tip of a leaflet, where the flow is singular (a plate edge), sits at a vertex with the
base mesh's own star wherever the leaflet lies.  Measured on a rigid leaflet with two
elements across the gap under its tip, this is what makes the pressure drop across it
independent of its place in the mesh (8 shifts within one element: 0.4 % spread with
two rings, against 4.4 % when the end is only inserted into the cut mesh and 2.8 % for
body-fitted gmsh meshes of the same size).  The move is skipped where it would squash
a cell (an end next to a wall).

:func:`insert_end` (after the cut, where :func:`follow` did not apply): ``x_e`` lies in a
triangle ``c`` incident to the last γ^f vertex ``V``; one of three changes puts a vertex
there —

* a vertex ``W`` of ``c`` moves onto ``x_e`` — ``V`` itself (the short piece is then
  dropped: the γ^f edge before ``V`` ends at ``x_e``) or a free vertex (not on γ^s, not
  on the boundary);
* an interior edge of ``c`` not on γ^f is split at ``x_e`` (both its triangles in two);
* ``c`` is split into three about ``x_e``.

Of the changes that leave every triangle positive, the one that leaves the largest
minimum angle in the patch of triangles around ``c``'s vertices wins (ties in this
order): the rule of §4.1.1 for the two-cut split, "the best-shaped sub-triangles".  An
end outside every triangle incident to ``V`` (beyond a wall) stays a free end.
"""

from __future__ import annotations

import numpy as np

from valvepetsc.cutcell.smooth import layers_from

#: a vertex move may not leave an incident triangle with less of its area than this
MIN_AREA_RATIO = 0.1
#: edge-layers around the vertex that follows an end (measured: 1 → 0.55 %, 2 → 0.42 %,
#: 3 → 0.41 % spread of the rigid-leaflet pressure drop over 8 shifts)
RINGS = 2
#: :func:`follow` keeps every cell it moves above this share of its base area
FOLLOW_AREA_RATIO = 0.2


def follow(P, tri, area2, vkind, locator, nptr, nidx, tptr, tidx, ends, rings=RINGS):
    """Move base vertices so that each end in ``ends`` (k, 2) is one (in place on ``P``).

    ``tri``, ``area2`` (twice the signed areas), ``vkind`` (0 interior), ``locator`` and
    the CSR vertex graphs (``nptr/nidx`` neighbours, ``tptr/tidx`` triangles) are the
    base mesh's.  Returns the vertex at each end, −1 where none moved (see the module
    doc).  The ends whose moves keep their cells are moved at once, from the base
    positions: a vertex in several rings moves by the sum of its shares of the ends'
    moves, divided by the sum of the shares where that exceeds one, and a vertex that
    two ends would take is taken by neither.  So the result does not depend on the order
    of the ends (two mirror-image leaflets whose rings overlap get a mirror-image mesh).
    Where that squashes a cell, the same with fewer rings (down to the end vertices
    alone), and where even that does, one end after the other, each from the positions
    the ones before left, an end whose move would squash a cell skipped.
    """
    ends = np.asarray(ends, dtype=np.float64)
    cells, _, found = locator.locate(ends, tol=1e-9)
    boundary = vkind != 0

    def vertex(i, held):  # the vertex of end i: the nearest free one of its cell
        tv = tri[cells[i]]
        free = tv[~held[tv]] if found[i] else tv[:0]
        return int(free[np.argmin(np.linalg.norm(P[free] - ends[i], axis=1))]) if len(free) else -1

    def together(idx, rings):  # the moves of ends idx blended; whether they keep every cell
        held = boundary.copy()
        held[at[idx]] = True
        D, W, near = np.zeros_like(P), np.zeros(len(P)), []
        for i in idx:
            moved, share, cells_i = _ring(P, nptr, nidx, tptr, tidx, held, at[i], rings)
            D[moved] += share[:, None] * (ends[i] - P[at[i]])
            W[moved] += share
            near.append(cells_i)
        Z = P + D / np.maximum(W, 1.0)[:, None]
        Z[at[idx]] = ends[idx]
        return Z, all(_keeps_area(Z, tri, area2, c) for c in near)

    # each end's vertex, a vertex that two ends would take taken by neither (two
    # mirror-image tips both nearest a vertex on the mirror line)
    contested = boundary.copy()
    while True:
        at = np.array([vertex(i, contested) for i in range(len(ends))], dtype=np.int64)
        taken, count = np.unique(at[at >= 0], return_counts=True)
        if np.all(count == 1):
            break
        contested[taken[count > 1]] = True
    alone = [i for i in np.flatnonzero(at >= 0) if together([i], rings)[1]]
    for r in range(rings, -1, -1):  # ends whose rings overlap: smaller rings
        Z, ok = together(alone, r)
        if ok:
            P[:] = Z
            at[np.setdiff1d(np.arange(len(ends)), alone)] = -1
            return at
    held = boundary.copy()
    for i in range(len(ends)):
        at[i] = vertex(i, held)
        if at[i] < 0:
            continue
        moved, share, near = _ring(P, nptr, nidx, tptr, tidx, held, at[i], rings)
        Z = P.copy()
        Z[moved] += share[:, None] * (ends[i] - P[at[i]])
        Z[at[i]] = ends[i]
        if _keeps_area(Z, tri, area2, near):
            P[:] = Z
            held[at[i]] = True
        else:
            at[i] = -1
    return at


def _ring(P, nptr, nidx, tptr, tidx, held, w, rings):
    """The vertices within ``rings`` edge-layers of ``w`` that are not ``held`` (nor
    ``w``), their shares of ``w``'s move (decaying linearly with the layer), and the
    triangles around ``w`` and them."""
    layer = layers_from(np.array([w]), nptr, nidx, len(P), rings)
    share = np.where((layer <= rings) & ~held, 1.0 - layer / (rings + 1.0), 0.0)
    share[w] = 0.0
    moved = np.flatnonzero(share > 0)
    return moved, share[moved], np.unique(np.concatenate([tidx[tptr[v]:tptr[v + 1]] for v in [w, *moved]]))


def _keeps_area(Z, tri, area2, cells):
    return bool(np.all(_area2(Z, tri[cells]) >= FOLLOW_AREA_RATIO * area2[cells]))


def _area2(X, tri):
    p = X[tri]
    return ((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
            - (p[:, 2, 0] - p[:, 0, 0]) * (p[:, 1, 1] - p[:, 0, 1]))


def _min_angle(X, tri):
    """Smallest angle (radians) of the triangles ``tri`` (k, 3)."""
    p = X[tri]
    worst = np.pi
    for i in range(3):
        u = p[:, (i + 1) % 3] - p[:, i]
        w = p[:, (i + 2) % 3] - p[:, i]
        c = np.einsum("kd,kd->k", u, w) / (np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1))
        worst = min(worst, float(np.arccos(np.clip(c, -1.0, 1.0)).min()))
    return worst


def _barycentric(X, tri, x):
    a = _area2(X, tri[None])[0]
    lam = np.empty(3)
    for k in range(3):
        Y = X[tri].copy()
        Y[k] = x
        lam[k] = _area2(Y, np.array([[0, 1, 2]]))[0] / a
    return lam


def _is_boundary_vertex(tri, around, w):
    """Whether vertex ``w`` lies on the boundary: some neighbour shares one triangle only."""
    others = tri[around][tri[around] != w]
    _, counts = np.unique(others, return_counts=True)
    return bool(np.any(counts == 1))


def insert_end(X, tri, parent, on_curve, v, xe, hold=None):
    """Make ``xe`` a vertex next to chain vertex ``v`` (see the module doc).

    ``X`` (nv, 2) positions, ``tri`` (nt, 3) ccw triangles, ``parent`` (nt,) base
    triangle of each, ``on_curve`` (nv,) whether a vertex lies on γ^s, ``hold`` (nv,)
    vertices that may not move (``v`` too: on another curve as well).  Returns
    (X, tri, parent, vertex at xe, how) with ``how`` one of ``"moved"`` (the vertex may be
    ``v``), ``"edge"``, ``"cell"``; or ``None`` when ``xe`` lies in no triangle around
    ``v``.
    """
    xe = np.asarray(xe, dtype=np.float64)
    around = np.flatnonzero((tri == v).any(axis=1))
    lam = np.array([_barycentric(X, tri[t], xe) for t in around])
    best = int(np.argmax(lam.min(axis=1)))
    if lam[best].min() < -1e-9:
        return None
    c = int(around[best])
    tc = tri[c]
    n = len(X)
    Y = np.vstack([X, xe[None]])
    options = []  # (min angle, order, result)
    for k in range(3):  # move a vertex of c onto xe
        w = int(tc[k])
        if (w != v and on_curve[w]) or (hold is not None and hold[w]):
            continue
        near = np.flatnonzero((tri == w).any(axis=1))
        if _is_boundary_vertex(tri, near, w):
            continue
        Z = X.copy()
        Z[w] = xe
        if np.all(_area2(Z, tri[near]) >= MIN_AREA_RATIO * _area2(X, tri[near])):
            options.append((0, (Z, tri, parent, w, "moved")))
    for k in range(3):  # split the edge opposite vertex k
        b, d = tc[(k + 1) % 3], tc[(k + 2) % 3]
        if on_curve[b] and on_curve[d]:
            continue  # a γ^f edge (or along one)
        nb = np.flatnonzero(np.isin(tri, [b, d]).sum(axis=1) == 2)
        nb = nb[nb != c]
        if len(nb) != 1:
            continue  # a boundary edge
        new, par = [], []
        for t in (c, int(nb[0])):
            r = tri[t]
            j = int(np.flatnonzero((r != b) & (r != d))[0])  # the vertex off the edge
            p, q, s = r[j], r[(j + 1) % 3], r[(j + 2) % 3]
            new += [(p, q, n), (p, n, s)]
            par += [parent[t], parent[t]]
        new = np.array(new, dtype=np.int64)
        if np.all(_area2(Y, new) > 0):
            T, P = _replace(tri, parent, [c, int(nb[0])], new, np.array(par))
            options.append((1, (Y, T, P, n, "edge")))
    new = np.array([(tc[0], tc[1], n), (tc[1], tc[2], n), (tc[2], tc[0], n)], dtype=np.int64)
    if np.all(_area2(Y, new) > 0):
        T, P = _replace(tri, parent, [c], new, np.full(3, parent[c]))
        options.append((2, (Y, T, P, n, "cell")))
    if not options:
        return None
    # judge every option on the same patch: the triangles around c's vertices (and xe)
    patch = np.append(tc, n)
    score = [(_min_angle(Z, T[np.isin(T, patch).any(axis=1)]), -order) for order, (Z, T, *_) in options]
    return options[max(range(len(options)), key=lambda i: score[i])][1]


def _replace(tri, parent, old, new, new_parent):
    """Triangles ``old`` replaced by ``new``; the children of each base triangle stay
    consecutive (stable order by parent)."""
    keep = np.ones(len(tri), dtype=bool)
    keep[old] = False
    T = np.concatenate([tri[keep], new])
    P = np.concatenate([parent[keep], new_parent])
    o = np.argsort(P, kind="stable")
    return T[o], P[o]

