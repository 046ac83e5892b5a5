"""Fluid edges ∩ γ^s and the ε̂ rule (§4.1.1, Fig. 3).

Our reading of the rule, made robust and deterministic:

* Every fluid edge keeps one intersection with γ^s, the first along the curve
  (smallest global parameter τ = segment + s); the paper takes "one, arbitrarily chosen".
* An intersection within ``1e-9`` (relative) of an edge end is a *vertex hit*: the curve
  passes through that vertex, which then lies on γ^s without moving (it is snapped onto
  γ^s if interior) and counts as moved.  An intersection within ``1e-3`` of an end that
  already lies on γ^s is dropped: the curve grazes that vertex and recrosses the edge
  below the mesh's resolution (a second intersection of the edge; we take the vertex).
  The same holds for two cuts (:func:`merge_corners`): where both edges of a triangle
  at a vertex on γ^s are cut and the corner they cut off is less than ``1e-3`` of the
  triangle (the product of their relative distances from the vertex), the nearer one is
  that vertex, if it is the vertex's neighbour along γ^s: the curve passes round the
  vertex below the mesh's resolution (a vertex moved next to a node where γ^s turns, or
  a curve leaving the vertex almost along one of its edges).
* An end of an open curve lying on a wall edge (within ``END_TOL`` of its length, on
  either side: the tip in contact, the wall line at round-off) is an intersection of
  that edge at the curve end, as if the curve crossed the wall there.  γ^s points within
  ``NEAR_TOL`` (of the wall edge length) of such an end are that end: wall crossings
  there are dropped, a vertex hit there takes the end's place.  Without this, a tip
  1e-27 inside the wall has no root (its box misses the wall) and γ^f stops one element
  short of it, an uncoupled free end the fluid leaks through.
* The collinear case (a segment on the edge's line, e.g. γ^s along a wall): edge ends on
  the segment are vertex hits, and an edge with both ends on γ^s is not cut (it is a γ^f
  edge).  On a wall edge a segment also counts as collinear when its three nodes lie
  within ``END_TOL`` (of the edge length) of the wall line, on either side: a solid in
  contact lies along the wall up to round-off, and its noisy roots must not stand for
  the contact (segment boxes are padded by ``T_TOL`` for the same reason: a stretch
  1e-28 below the wall has a box that misses the wall line).  Of a stretch of collinear
  segments only its two ends (where it reaches and leaves the line) are intersections,
  first along the curve as the roots; a stretch along a wall that runs to the curve end
  takes that end, so the curve reaches it (unless the first intersection is within ε̂
  of a vertex and the end is not: that vertex moves onto it, and the next pass gives the
  edge left the end); likewise a stretch's exit wins over the first intersection when
  only the exit is within ε̂ of a vertex not on γ^s.  With every wall vertex under a
  stretch a vertex hit, consecutive γ^f points on the wall are joined by wall edge
  pieces (any point of the edge's stretch lies on its one wall triangle, as do its chain
  neighbours).
* Shifts are made in passes: intersect, then process the candidate edges (ε < ε̂ or
  ε > 1 − ε̂) nearest-vertex-first (ties by edge number); the near vertex moves onto the
  intersection unless it is already on γ^s (each vertex moves at most once), it is a
  wall corner, it is a wall vertex and the edge is not that wall (a wall vertex may only
  slide along its straight wall), or the move would leave an incident triangle with less
  than ``min_area_ratio`` of its base area.  Edges touching a vertex moved in the same
  pass wait for the next pass, which intersects the moved mesh again.  Passes stop when
  nothing moves; the cut edges left then get a new node each, with a reason code.
* Several curves are cut one after the other (:mod:`valvepetsc.cutcell.adapt`); the
  vertices on earlier curves are ``locked`` (no ε̂ shift moves them) and their γ^f
  edges are ``barrier`` edges (never cut: their crossings are dropped, a curve closer
  to another than ``MERGE_TOL`` shares its chain, see :func:`merge_hits`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from valvepetsc.cutcell.curve import _closest_on_segment, _eval, _line_roots

# action codes of a cut edge
SHIFT_V0 = 0  # first vertex (edges[e, 0]) moved onto γ^s, ε < ε̂
SHIFT_V1 = 1  # second vertex moved, ε > 1 − ε̂
NODE = 2  # node added, ε̂ ≤ ε ≤ 1 − ε̂
NODE_LOCKED = 3  # node added, the near vertex already lies on γ^s
NODE_WALL = 4  # node added, the near vertex may not leave its wall (or is a corner)
NODE_SHAPE = 5  # node added, moving the near vertex would squash a triangle

T_TOL = 1e-9  # relative distance along an edge that counts as its end vertex
# an intersection this close (relative) to an end already on γ^s is that end: the curve
# grazes the vertex and crosses back below the mesh's resolution ("take one")
NEAR_TOL = 1e-3
# a curve end this close (relative to the edge length) to a wall edge's line lies on it;
# so does a segment with its three nodes this close (contact along a wall)
END_TOL = 1e-9
# an edge end this close (relative) to a collinear segment is a vertex hit; covers the
# quadratic between nodes within END_TOL (its Lagrange basis sums to at most 1.25)
ALONG_TOL = 2.0 * END_TOL
# a vertex on an earlier curve this close (relative to its longest edge, plus how far
# that curve bulges from its γ^f chords there) to a later curve lies on both: where two
# leaflets touch, their γ^f is one chain (the fluid between them squeezed out); the
# graze rule (NEAR_TOL) then drops the later curve's crossings next to it
MERGE_TOL = NEAR_TOL


@njit(cache=True)
def _near_wall_line(S, g, ax, ay, dx, dy, L2):
    """Whether the three nodes of segment g lie within ``END_TOL`` of the line a + t d."""
    tol = END_TOL * L2
    for i in range(3):
        if abs(dx * (S[g, i, 1] - ay) - dy * (S[g, i, 0] - ax)) > tol:
            return False
    return True


@njit(cache=True)
def _along(S, g, ax, ay, dx, dy, L2, wall):
    """Whether segment g lies on the line of the edge a + t d (see the module doc)."""
    n, _, _ = _line_roots(S, g, ax, ay, -dy, dx)
    return n == -1 or (wall and _near_wall_line(S, g, ax, ay, dx, dy, L2))


@njit(cache=True)
def _end_hits(P, E, S, ebound, end_g, end_s):
    """Open-curve ends lying on wall edges (within ``END_TOL``, on either side).

    Returns per edge the end on it (−1 none) and its t; per end its point and the
    squared radius (``NEAR_TOL`` × its longest wall edge)² within which a γ^s point is
    that end (0 for an end on no wall edge).
    """
    ne = E.shape[0]
    K = end_g.shape[0]
    hit = np.full(ne, -1, dtype=np.int64)
    ht = np.zeros(ne)
    ex = np.empty(K)
    ey = np.empty(K)
    r2 = np.zeros(K)
    for k in range(K):
        px, py = _eval(S, end_g[k], end_s[k])
        ex[k] = px
        ey[k] = py
        for e in range(ne):
            if not ebound[e]:
                continue
            a = E[e, 0]
            b = E[e, 1]
            ax, ay = P[a, 0], P[a, 1]
            dx = P[b, 0] - ax
            dy = P[b, 1] - ay
            L2 = dx * dx + dy * dy
            t = ((px - ax) * dx + (py - ay) * dy) / L2
            if t < -T_TOL or t > 1.0 + T_TOL:
                continue
            # signed distance to the edge line, relative to the edge length
            if abs(dx * (py - ay) - dy * (px - ax)) > END_TOL * L2:
                continue
            r2[k] = max(r2[k], NEAR_TOL * NEAR_TOL * L2)
            if hit[e] < 0:
                hit[e] = k
                ht[e] = min(1.0, max(0.0, t))
    return hit, ht, ex, ey, r2


@njit(cache=True)
def _near_end(px, py, ex, ey, r2):
    """The open-curve end on a wall that the point (px, py) is, or −1."""
    for k in range(ex.shape[0]):
        if r2[k] > 0.0 and (px - ex[k]) ** 2 + (py - ey[k]) ** 2 <= r2[k]:
            return k
    return -1


@njit(cache=True)
def _eps_movable(t, a, b, on_seg, eps_hat):
    """Whether a cut at t moves a vertex not yet on γ^s by the ε̂ rule (shape aside)."""
    return (t < eps_hat and on_seg[a] < 0) or (t > 1.0 - eps_hat and on_seg[b] < 0)


@njit(cache=True)
def merge_hits(P, S, sbox, locked, reach, on_seg, on_s, closed):
    """Vertices on other curves within ``reach`` (per vertex) of γ^s.

    Each such ``locked`` vertex becomes a vertex hit of this curve at its closest place
    (in place on ``on_seg``, ``on_s``) without moving: it stays on its first curve.  Not
    beyond an open curve's ends (closest place at an end): an end is a vertex of its own.
    """
    m = S.shape[0]
    for v in range(P.shape[0]):
        if not locked[v] or on_seg[v] >= 0:
            continue
        x, y = P[v, 0], P[v, 1]
        tol = reach[v]
        best = tol * tol
        for g in range(S.shape[0]):
            if (x < sbox[g, 0] - tol or x > sbox[g, 2] + tol
                    or y < sbox[g, 1] - tol or y > sbox[g, 3] + tol):
                continue
            s, _, _, d2 = _closest_on_segment(S, g, x, y)
            if d2 <= best:
                best = d2
                on_seg[v] = g
                on_s[v] = s
        if not closed and ((on_seg[v] == 0 and on_s[v] <= 0.0)
                           or (on_seg[v] == m - 1 and on_s[v] >= 1.0)):
            on_seg[v] = -1


@njit(cache=True)
def edge_cuts(P, E, S, sbox, on_seg, on_s, ebound, end_g, end_s, seg_next, eps_hat, barrier):
    """First intersection of every edge with γ^s away from its ends.

    Vertex hits (intersections at an edge end) are recorded in ``on_seg``/``on_s``
    (in place) instead.  ``end_g``, ``end_s`` (k,) are the places of the open-curve
    ends; those on a wall edge (``ebound``) are intersections of it, and γ^s points
    next to them are taken as the end.  ``seg_next`` (M,) is the segment following
    each along its curve (−1 at an open end); ``eps_hat`` decides between a stretch's
    first intersection and the curve end it runs to (see the module doc); ``barrier``
    (ne,) edges of earlier curves' γ^f are never cut.  Returns cut (ne,) bool, t (ne,),
    seg (ne,), s (ne,).
    """
    ne = E.shape[0]
    M = S.shape[0]
    cut = np.zeros(ne, dtype=np.bool_)
    tt = np.zeros(ne)
    sg = np.full(ne, -1, dtype=np.int64)
    ss = np.zeros(ne)
    best = np.full(ne, 1e300)
    along = np.zeros(ne, dtype=np.bool_)
    seg_prev = np.full(M, -1, dtype=np.int64)
    for g in range(M):
        if seg_next[g] >= 0:
            seg_prev[seg_next[g]] = g
    # ends of collinear stretches inside an edge: [0] entry, [1] exit (first along γ^s)
    sbest = np.full((ne, 2), 1e300)
    sg_st = np.full((ne, 2), -1, dtype=np.int64)
    ss_st = np.zeros((ne, 2))
    tt_st = np.zeros((ne, 2))
    # curve ends on wall edges: vertex hits first, so the end's own place wins
    hit, ht, ex, ey, r2 = _end_hits(P, E, S, ebound, end_g, end_s)
    for e in range(ne):
        k = hit[e]
        if k < 0:
            continue
        v = E[e, 0] if ht[e] <= T_TOL else (E[e, 1] if ht[e] >= 1.0 - T_TOL else -1)
        if v >= 0 and on_seg[v] < 0:
            on_seg[v] = end_g[k]
            on_s[v] = end_s[k]
    for g in range(M):
        x0, y0, x1, y1 = sbox[g, 0], sbox[g, 1], sbox[g, 2], sbox[g, 3]
        for e in range(ne):
            a = E[e, 0]
            b = E[e, 1]
            ax, ay, bx, by = P[a, 0], P[a, 1], P[b, 0], P[b, 1]
            # boxes padded: a segment along a wall 1e-28 outside it still meets the wall
            pad = T_TOL * (abs(bx - ax) + abs(by - ay))
            if (max(ax, bx) < x0 - pad or min(ax, bx) > x1 + pad
                    or max(ay, by) < y0 - pad or min(ay, by) > y1 + pad):
                continue
            dx = bx - ax
            dy = by - ay
            L2 = dx * dx + dy * dy
            n, r0, r1 = _line_roots(S, g, ax, ay, -dy, dx)
            if n != -1 and ebound[e] and _near_wall_line(S, g, ax, ay, dx, dy, L2):
                n = -1  # along the wall up to round-off: its roots are noise
            if n == -1:
                # the segment lies on the edge's line: ends of either inside the other
                along[e] = True
                L = np.sqrt(L2)
                for v in (a, b):
                    s, px, py, d2 = _closest_on_segment(S, g, P[v, 0], P[v, 1])
                    if np.sqrt(d2) <= ALONG_TOL * L and on_seg[v] < 0:
                        k = _near_end(px, py, ex, ey, r2)
                        on_seg[v] = g if k < 0 else end_g[k]
                        on_s[v] = s if k < 0 else end_s[k]
                for i in range(2):
                    # a stretch of collinear segments enters (s = 0) or leaves (s = 1)
                    # the line here, unless the neighbouring segment goes on along it
                    nb = seg_prev[g] if i == 0 else seg_next[g]
                    if nb >= 0 and _along(S, nb, ax, ay, dx, dy, L2, ebound[e]):
                        continue
                    s = float(i)
                    px, py = _eval(S, g, s)
                    t = ((px - ax) * dx + (py - ay) * dy) / L2
                    if T_TOL < t < 1.0 - T_TOL and g + s < sbest[e, i]:
                        sbest[e, i] = g + s
                        sg_st[e, i] = g
                        ss_st[e, i] = s
                        tt_st[e, i] = t
                continue
            if barrier[e]:
                n = 0
            for i in range(n):
                s = r0 if i == 0 else r1
                px, py = _eval(S, g, s)
                t = ((px - ax) * dx + (py - ay) * dy) / L2
                if t < -T_TOL or t > 1.0 + T_TOL:
                    continue
                k = _near_end(px, py, ex, ey, r2)
                if k >= 0 and ebound[e]:
                    continue  # a wall crossing at a curve end on the wall: that end
                if t <= T_TOL or t >= 1.0 - T_TOL:
                    v = a if t <= T_TOL else b
                    if on_seg[v] < 0:
                        on_seg[v] = g if k < 0 else end_g[k]
                        on_s[v] = s if k < 0 else end_s[k]
                    continue
                if (t < NEAR_TOL and on_seg[a] >= 0) or (t > 1.0 - NEAR_TOL and on_seg[b] >= 0):
                    continue
                if g + s < best[e]:
                    best[e] = g + s
                    cut[e] = True
                    tt[e] = t
                    sg[e] = g
                    ss[e] = s
    # ends of collinear stretches, first along γ^s as the roots; not next to a vertex on
    # γ^s (that vertex ends the stretch), nor at a curve end on a wall: that end, and it
    # wins over every other intersection if the stretch runs along the wall up to it
    end_wins = np.zeros(ne, dtype=np.bool_)
    for e in range(ne):
        a = E[e, 0]
        b = E[e, 1]
        for i in range(2):
            g = sg_st[e, i]
            t = tt_st[e, i]
            if g < 0:
                continue
            if (t < NEAR_TOL and on_seg[a] >= 0) or (t > 1.0 - NEAR_TOL and on_seg[b] >= 0):
                continue
            px, py = _eval(S, g, ss_st[e, i])
            k = _near_end(px, py, ex, ey, r2)
            if k >= 0 and ebound[e]:
                if i == 1 and hit[e] == k:
                    end_wins[e] = True
                continue
            # the exit also wins if only it is within ε̂ of a free vertex: that vertex
            # moves onto it and the curve leaves the wall from the vertex (else it can
            # cross the wall triangle's edge it came in by, one crossing lost)
            if sbest[e, i] < best[e] or (i == 1 and _eps_movable(t, a, b, on_seg, eps_hat)
                                         and not _eps_movable(tt[e], a, b, on_seg, eps_hat)):
                best[e] = sbest[e, i]
                cut[e] = True
                tt[e] = t
                sg[e] = g
                ss[e] = ss_st[e, i]
    # the curve ends on wall edges, unless another crossing comes first along the curve
    # (not if a stretch runs along the wall to the end) or a vertex next to the end
    # already lies on γ^s (taken as the end, see above)
    for e in range(ne):
        k = hit[e]
        t = ht[e]
        if k < 0 or t <= T_TOL or t >= 1.0 - T_TOL:
            continue
        if end_wins[e] and (t < eps_hat or t > 1.0 - eps_hat
                            or not (cut[e] and (tt[e] < eps_hat or tt[e] > 1.0 - eps_hat))):
            best[e] = 1e300  # unless the first one moves a vertex by ε̂ and the end not
        a = E[e, 0]
        b = E[e, 1]
        if (t < NEAR_TOL and on_seg[a] >= 0) or (t > 1.0 - NEAR_TOL and on_seg[b] >= 0):
            continue
        if end_g[k] + end_s[k] < best[e]:
            best[e] = end_g[k] + end_s[k]
            cut[e] = True
            tt[e] = t
            sg[e] = end_g[k]
            ss[e] = end_s[k]
    # an edge running along γ^s between two of its points is not cut (it is γ^f), nor
    # is another curve's γ^f
    for e in range(ne):
        if cut[e] and (barrier[e] or (along[e] and on_seg[E[e, 0]] >= 0
                                      and on_seg[E[e, 1]] >= 0)):
            cut[e] = False
    return cut, tt, sg, ss


@njit(cache=True)
def _shape_ok(P, T, v2t_ptr, v2t_idx, area0, v, x, y, min_ratio):
    for q in range(v2t_ptr[v], v2t_ptr[v + 1]):
        t = v2t_idx[q]
        px = np.empty(3)
        py = np.empty(3)
        for i in range(3):
            w = T[t, i]
            if w == v:
                px[i] = x
                py[i] = y
            else:
                px[i] = P[w, 0]
                py[i] = P[w, 1]
        a2 = (px[1] - px[0]) * (py[2] - py[0]) - (px[2] - px[0]) * (py[1] - py[0])
        if a2 < min_ratio * area0[t]:
            return False
    return True


@njit(cache=True)
def _block_reason(P, T, E, S, v2t_ptr, v2t_idx, area0, vkind, ebound, on_seg, locked, e, v, g,
                  s, min_ratio):
    """0 if vertex v may move onto (g, s) along edge e, else the NODE_* reason."""
    if on_seg[v] >= 0 or locked[v]:
        return NODE_LOCKED
    if vkind[v] == 2 or (vkind[v] == 1 and not ebound[e]):
        return NODE_WALL
    x, y = _eval(S, g, s)
    if not _shape_ok(P, T, v2t_ptr, v2t_idx, area0, v, x, y, min_ratio):
        return NODE_SHAPE
    return 0


@njit(cache=True)
def apply_eps_rule(P, T, E, S, sbox, eps_hat, vkind, ebound, v2t_ptr, v2t_idx, area0,
                   min_ratio, on_seg, on_s, max_pass, end_g, end_s, seg_next, locked, barrier):
    """Shift vertices onto γ^s by the ε̂ rule (in place on P, on_seg, on_s).

    ``end_g``, ``end_s``, ``seg_next`` : the open-curve ends and the segment order;
    ``locked`` (nv,) vertices on earlier curves, ``barrier`` (ne,) their γ^f edges (see
    :func:`edge_cuts`).

    Returns the final cuts (cut, t, seg, s, action per edge) and the shift records
    (edge, vertex, ε) in the order made.
    """
    nv = P.shape[0]
    ne = E.shape[0]
    rec_e = np.empty(nv, dtype=np.int64)
    rec_v = np.empty(nv, dtype=np.int64)
    rec_t = np.empty(nv)
    nrec = 0
    cut, tt, sg, ss = edge_cuts(P, E, S, sbox, on_seg, on_s, ebound, end_g, end_s, seg_next,
                               eps_hat, barrier)
    for _ in range(max_pass):
        key = np.full(ne, 2.0)
        for e in range(ne):
            if cut[e]:
                if tt[e] < eps_hat:
                    key[e] = tt[e]
                elif tt[e] > 1.0 - eps_hat:
                    key[e] = 1.0 - tt[e]
        order = np.argsort(key, kind="mergesort")
        touched = np.zeros(nv, dtype=np.bool_)
        nmoved = 0
        for e in order:
            if key[e] > 1.0:
                break
            a = E[e, 0]
            b = E[e, 1]
            if touched[a] or touched[b]:
                continue
            v = a if tt[e] < eps_hat else b
            if _block_reason(P, T, E, S, v2t_ptr, v2t_idx, area0, vkind, ebound, on_seg,
                             locked, e, v, sg[e], ss[e], min_ratio) != 0:
                continue
            x, y = _eval(S, sg[e], ss[e])
            if vkind[v] == 1:
                # a wall vertex stays exactly on its wall line (γ^s meets it to roundoff)
                x = P[a, 0] + tt[e] * (P[b, 0] - P[a, 0])
                y = P[a, 1] + tt[e] * (P[b, 1] - P[a, 1])
            P[v, 0] = x
            P[v, 1] = y
            on_seg[v] = sg[e]
            on_s[v] = ss[e]
            touched[v] = True
            rec_e[nrec] = e
            rec_v[nrec] = v
            rec_t[nrec] = tt[e]
            nrec += 1
            nmoved += 1
        if nmoved == 0:
            break
        cut, tt, sg, ss = edge_cuts(P, E, S, sbox, on_seg, on_s, ebound, end_g, end_s, seg_next,
                                    eps_hat, barrier)
    action = np.full(ne, -1, dtype=np.int64)
    for e in range(ne):
        if not cut[e]:
            continue
        if tt[e] < eps_hat or tt[e] > 1.0 - eps_hat:
            v = E[e, 0] if tt[e] < eps_hat else E[e, 1]
            r = _block_reason(P, T, E, S, v2t_ptr, v2t_idx, area0, vkind, ebound, on_seg,
                              locked, e, v, sg[e], ss[e], min_ratio)
            action[e] = r if r != 0 else NODE
        else:
            action[e] = NODE
    return cut, tt, sg, ss, action, rec_e[:nrec], rec_v[:nrec], rec_t[:nrec]


@njit(cache=True)
def vertex_kinds(P, E, ebound, etag, nv):
    """0 interior, 1 on a straight wall (may slide along it), 2 corner / fixed."""
    cnt = np.zeros(nv, dtype=np.int64)
    nb = np.full((nv, 2), -1, dtype=np.int64)
    for e in range(E.shape[0]):
        if not ebound[e]:
            continue
        for v in (E[e, 0], E[e, 1]):
            if cnt[v] < 2:
                nb[v, cnt[v]] = e
            cnt[v] += 1
    kind = np.zeros(nv, dtype=np.int64)
    for v in range(nv):
        if cnt[v] == 0:
            continue
        if cnt[v] != 2 or etag[nb[v, 0]] != etag[nb[v, 1]]:
            kind[v] = 2
            continue
        e0 = nb[v, 0]
        e1 = nb[v, 1]
        d0x = P[E[e0, 1], 0] - P[E[e0, 0], 0]
        d0y = P[E[e0, 1], 1] - P[E[e0, 0], 1]
        d1x = P[E[e1, 1], 0] - P[E[e1, 0], 0]
        d1y = P[E[e1, 1], 1] - P[E[e1, 0], 1]
        cr = abs(d0x * d1y - d0y * d1x)
        if cr <= 1e-10 * np.sqrt((d0x * d0x + d0y * d0y) * (d1x * d1x + d1y * d1y)):
            kind[v] = 1
        else:
            kind[v] = 2
    return kind


@njit(cache=True)
def _next_to(c, v, prev, nxt, tau, m, closed):
    """Whether γ^s point c is v's neighbour along the curve and not an open curve's end."""
    return (prev[c] == v or nxt[c] == v) and (closed or 0.0 < tau < m)


@njit(cache=True)
def merge_corners(cut, tt, sg, ss, T, E, TE, on_seg, on_s, locked, m, closed):
    """Drop (in ``cut``) the intersections that cut off less than ``NEAR_TOL`` of a
    triangle's corner at a vertex on γ^s: the graze rule for two cuts (module doc).

    Where both edges of triangle t at its vertex v on γ^s are cut, at relative distances
    d1, d2 from v, the split (:mod:`~valvepetsc.cutcell.split`) makes the corner child
    (c1, v, c2) of d1·d2 of t's area.  Below ``NEAR_TOL`` a cut next to v along γ^s (no
    γ^s point between them; γ^s places ``sg + ss`` of the cuts, ``on_seg + on_s`` of the
    vertices, ``m`` segments) is v, the nearer if both are: its other neighbour shares a
    triangle of the cut's edge, hence one with v, so γ^f stays a chain.  Not an open
    curve's end (on a wall edge): an end is a point of its own; not at a vertex of an
    earlier curve (``locked``): the cuts there beyond ``merge_hits``' reach are the film
    between the two curves.
    """
    nv = on_seg.shape[0]
    ne = E.shape[0]
    # γ^s points in curve order (as adapt._cut_curve orders them): v → v, cut e → nv + e
    n = 0
    key = np.empty(nv + ne, dtype=np.int64)
    tau = np.empty(nv + ne)
    for v in range(nv):
        if on_seg[v] >= 0:
            key[n] = v
            tau[n] = on_seg[v] + on_s[v]
            n += 1
    for e in range(ne):
        if cut[e]:
            key[n] = nv + e
            tau[n] = sg[e] + ss[e]
            n += 1
    key, tau = key[:n], tau[:n]
    if closed:
        tau[tau >= m] = 0.0
    order = np.argsort(tau, kind="mergesort")
    prev = np.full(nv + ne, -1, dtype=np.int64)
    nxt = np.full(nv + ne, -1, dtype=np.int64)
    for i in range(n - 1):
        nxt[key[order[i]]] = key[order[i + 1]]
        prev[key[order[i + 1]]] = key[order[i]]
    if closed and n > 2:
        nxt[key[order[n - 1]]] = key[order[0]]
        prev[key[order[0]]] = key[order[n - 1]]
    for t in range(T.shape[0]):
        for i in range(3):
            v = T[t, i]
            e1 = TE[t, i]  # local edge i joins vertices i, i + 1; edge i + 2 joins i + 2, i
            e2 = TE[t, (i + 2) % 3]
            if on_seg[v] < 0 or locked[v] or not cut[e1] or not cut[e2]:
                continue
            d1 = tt[e1] if E[e1, 0] == v else 1.0 - tt[e1]
            d2 = tt[e2] if E[e2, 0] == v else 1.0 - tt[e2]
            if d1 * d2 >= NEAR_TOL:
                continue
            # the cuts next to v along γ^s (not an open curve's end: a point of its own)
            ok1 = _next_to(nv + e1, v, prev, nxt, sg[e1] + ss[e1], m, closed)
            ok2 = _next_to(nv + e2, v, prev, nxt, sg[e2] + ss[e2], m, closed)
            if not (ok1 or ok2):
                continue
            e = e1 if (ok1 and (not ok2 or d1 < d2 or (d1 == d2 and e1 < e2))) else e2
            c = nv + e
            cut[e] = False
            if prev[c] >= 0:
                nxt[prev[c]] = nxt[c]
            if nxt[c] >= 0:
                prev[nxt[c]] = prev[c]
