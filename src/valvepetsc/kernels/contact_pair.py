"""Numba kernel of contact between two deformable bodies (§2.3, §3 Eq. 15, §4.3 generalised).

The design (slave nodes, master segments, the traction carried across by segment
integration) is explained in :mod:`valvepetsc.contact_pair`; this module is the arithmetic.

Surfaces.  The slave and the master surface are chains of quadratic edges, each ordered
counter-clockwise around its own body, given as indices into one array ``pts`` (np, 2) of
current positions x^{n+1}: the slave chain is ``pts[0:ms]`` (edge k: 2k, 2k+1, 2k+2), the
master chain ``pts[ms:]``.  On an edge with nodes (a, b, c) and parameter s ∈ [0, 1] the
point is N_a a + N_b b + N_c c (basis of :func:`valvepetsc.fem.q2.edge_tabulate`); the
master's outward normal n is its tangent turned clockwise.

Zones.  A slave point p belongs to master edge j when it lies between the normal lines of
j's two corners: with the corner directions t̄_k (the mean unit tangent of the two master
edges meeting at corner k, the one tangent at a chain end) and
s_k(p) = (p − z_k)·t̄_k, p is in zone j when s_j ≥ 0 > s_{j+1}.  The zones tile the plane
near the master without gaps or overlaps, so every slave point has one master point
π(p): the closest point of (the quadratic of) its zone's edge.

Elements.  One element per slave node i (chain index), local dofs

    0 … 9            u_s of the slave chain nodes s_lo … s_hi (≤ 5: the node's edges)
    10 … 10+2M−1     u_s of the master chain nodes of its window (M padded)
    10+2M            λ_i

The window is the range [k0, k1) of master edges found near the node at the start of the
step (:func:`valvepetsc.contact_pair.candidate_windows`) plus one edge either side (the
halo, which only gives the window's end corners their two-sided direction).  A slave
point whose zone is outside [k0, k1) sees no master: at a chain end that is the master's
edge; elsewhere it is flagged ``escaped`` (the window was too small).

Rows.  Complementarity of node i (Eq. 15, semismooth, re-decided at every call):

    C_i = w_i λ_i − max(0, w_i λ_i − c δ_i),   δ_i = (x_i − π(x_i))·n   (collocated)
                                        or δ_i = ḡ_i = ∫ Φ_i g ds / ∫ Φ_i ds   (weighted)

with g = (p − π(p))·n the pointwise gap (w_i the node's tributary length at x^n, so
w_i λ_i is a nodal force as in :mod:`valvepetsc.kernels.contact`); a node that sees no
master has C_i = w_i λ_i.

Forces: the traction t = λ_h n with λ_h = Σ_i Φ_i λ_i (Φ_i piecewise linear on the slave
edges' halves) acts on the slave at p and, reversed, on the master at π(p):

    r_slave,a  = −Σ_i λ_i ∫ Φ_i N_a(ξ) n ds,
    r_master,b = +Σ_i λ_i ∫ Φ_i N_b(η(ξ)) n ds,

integrated over the slave in sub-segments cut at the slave edge's middle and where it
crosses a corner's normal line (the zones' borders), Gauss points on each.  Element i
carries the i-th term of these sums.  Its Jacobian is exact: it differentiates the
sub-segment ends (break points), η(ξ) (closest point), n, ds and the basis at the moving
points, for both bodies (forward-mode derivatives over the element's position dofs).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

#: A slave node up to this fraction of the end edge's chord beyond the master chain's end
#: still sees that edge (continued).  Where the two surfaces end at the same place (a
#: patch test, mirror-image leaflets' tips) the converged end node sits exactly on the
#: master's end, and with a tolerance of 1e-9 Newton's iterates toggled it between seen
#: and free (measured: a 4-cycle, the solve failed after 25 iterations; 1e-3: 4–6).
END_TOL = 1e-3


@njit(cache=True)
def _basis(s):
    """Quadratic edge basis at s ∈ [0, 1]: values and d/ds (nodes start, middle, end)."""
    return ((1.0 - s) * (1.0 - 2.0 * s), 4.0 * s * (1.0 - s), s * (2.0 * s - 1.0),
            4.0 * s - 3.0, 4.0 - 8.0 * s, 4.0 * s - 1.0)


@njit(cache=True)
def _point(pts, a, s):
    """Point and tangent d/ds at s of the edge with nodes pts[a], pts[a+1], pts[a+2]."""
    n0, n1, n2, d0, d1, d2 = _basis(s)
    x = n0 * pts[a, 0] + n1 * pts[a + 1, 0] + n2 * pts[a + 2, 0]
    y = n0 * pts[a, 1] + n1 * pts[a + 1, 1] + n2 * pts[a + 2, 1]
    tx = d0 * pts[a, 0] + d1 * pts[a + 1, 0] + d2 * pts[a + 2, 0]
    ty = d0 * pts[a, 1] + d1 * pts[a + 1, 1] + d2 * pts[a + 2, 1]
    return x, y, tx, ty


@njit(cache=True)
def _closest(pts, a, px, py):
    """Parameter η of the closest point to p on the quadratic through pts[a:a+3].

    Newton on (p − x(η))·x'(η) = 0 from the chord's projection; the quadratic is followed
    beyond [0, 1] (a point near a kinked corner may project slightly past its edge's end).
    """
    cx, cy = pts[a + 2, 0] - pts[a, 0], pts[a + 2, 1] - pts[a, 1]
    eta = ((px - pts[a, 0]) * cx + (py - pts[a, 1]) * cy) / (cx * cx + cy * cy)
    ddx = 4.0 * (pts[a, 0] - 2.0 * pts[a + 1, 0] + pts[a + 2, 0])
    ddy = 4.0 * (pts[a, 1] - 2.0 * pts[a + 1, 1] + pts[a + 2, 1])
    for _ in range(30):
        x, y, tx, ty = _point(pts, a, eta)
        r = (px - x) * tx + (py - y) * ty
        dr = -(tx * tx + ty * ty) + (px - x) * ddx + (py - y) * ddy
        step = r / dr
        eta = min(2.0, max(-1.0, eta - step))
        if abs(step) < 1e-15:
            break
    return eta


@njit(cache=True)
def _corners(pts, ms, k0, k1, lo, hi, tb, dtb, jac):
    """Directions t̄_k (tb[k − k0]) of the corners k0 … k1 and, with ``jac``, their
    derivatives dtb (·, 2, nx) over the element's position dofs (master node m of the
    chain at column 10 + 2 (m − 2 lo) + component)."""
    for k in range(k0, k1 + 1):
        row = k - k0
        ux = 0.0
        uy = 0.0
        if jac:
            dtb[row, :, :] = 0.0
        for side in range(2):
            e = k - 1 + side  # the edge ending at k, then the edge starting at k
            if e < lo or e >= hi:
                continue
            a = ms + 2 * e
            _, _, _, d0, d1, d2 = _basis(1.0 - side)
            tx = d0 * pts[a, 0] + d1 * pts[a + 1, 0] + d2 * pts[a + 2, 0]
            ty = d0 * pts[a, 1] + d1 * pts[a + 1, 1] + d2 * pts[a + 2, 1]
            T = np.sqrt(tx * tx + ty * ty)
            tx /= T
            ty /= T
            ux += tx
            uy += ty
            if jac:  # d(t/|t|) = (I − τ τᵀ) dt / |t|
                col = 10 + 2 * (2 * e - 2 * lo)
                for q, dq in ((0, d0), (1, d1), (2, d2)):
                    f = dq / T
                    dtb[row, 0, col + 2 * q] += (1.0 - tx * tx) * f
                    dtb[row, 0, col + 2 * q + 1] += -tx * ty * f
                    dtb[row, 1, col + 2 * q] += -tx * ty * f
                    dtb[row, 1, col + 2 * q + 1] += (1.0 - ty * ty) * f
        U = np.sqrt(ux * ux + uy * uy)
        tb[row, 0] = ux / U
        tb[row, 1] = uy / U
        if jac:
            for m in range(dtb.shape[2]):
                p = tb[row, 0] * dtb[row, 0, m] + tb[row, 1] * dtb[row, 1, m]
                dtb[row, 0, m] = (dtb[row, 0, m] - tb[row, 0] * p) / U
                dtb[row, 1, m] = (dtb[row, 1, m] - tb[row, 1] * p) / U


@njit(cache=True)
def _zone(pts, ms, k0, k1, nem, tb, px, py, tol):
    """Master edge j ∈ [k0 − 1, k1] whose zone holds p (k0 − 1: before the window, k1:
    after it).  ``tol`` (a length) widens the zones at the master chain's two ends.  Where
    the window folds back (both faces of a thin body round its tip) several zones hold p:
    the one whose edge is nearest p (measured: a node 1 mm off one face of a 0.5 mm leaflet
    got the far face's zone, gap −1.3 mm, and Newton cycled)."""
    best, bestd = -2, np.inf
    before = True  # p lies on the far side of the previous corner's normal line
    for k in range(k0, k1 + 1):
        s = (px - pts[ms + 2 * k, 0]) * tb[k - k0, 0] + (py - pts[ms + 2 * k, 1]) * tb[k - k0, 1]
        if k == 0:
            s += tol
        if k == nem:
            s -= tol
        if s < 0.0 and before:
            d = _distance(pts, ms, k - 1, nem, px, py)
            if best == -2 or d < bestd:
                best, bestd = k - 1, d
        before = s >= 0.0
    if before:
        d = _distance(pts, ms, k1, nem, px, py)
        if best == -2 or d < bestd:
            best = k1
    return best


@njit(cache=True)
def _distance(pts, ms, j, nem, px, py):
    """Distance from p to master edge j's quadratic (inf beyond the chain's ends)."""
    if j < 0 or j >= nem:
        return np.inf
    eta = _closest(pts, ms + 2 * j, px, py)
    x, y, _, _ = _point(pts, ms + 2 * j, eta)
    return np.sqrt((px - x) ** 2 + (py - y) ** 2)


@njit(cache=True)
def signed_distances(points, chain):
    """Signed distance (n,) of ``points`` to the quadratic chain with nodes ``chain``
    (2 ne + 1, 2): the closest point on each edge (:func:`_closest`, kept on the edge), the
    nearest of them; > 0 on the side of the chain's outward normal (the tangent turned
    clockwise); +inf where that point is an end of the chain (beyond it, no side)."""
    ne = (chain.shape[0] - 1) // 2
    out = np.empty(points.shape[0])
    for i in range(points.shape[0]):
        px, py = points[i, 0], points[i, 1]
        best, signed, end = np.inf, np.inf, False
        for j in range(ne):
            eta = min(1.0, max(0.0, _closest(chain, 2 * j, px, py)))
            x, y, tx, ty = _point(chain, 2 * j, eta)
            d = np.sqrt((px - x) ** 2 + (py - y) ** 2)
            if d < best:
                best = d
                signed = d if (px - x) * ty - (py - y) * tx >= 0.0 else -d
                end = (j == 0 and eta == 0.0) or (j == ne - 1 and eta == 1.0)
        out[i] = np.inf if end else signed
    return out


@njit(cache=True)
def _crossing(pts, a, zx, zy, tx, ty, xs, xe):
    """Root in (xs, xe) of φ(ξ) = (x(ξ) − z)·t̄ on the slave edge at ``a`` (−1 if φ keeps
    its sign): safeguarded Newton inside the sign-change bracket."""
    x, y, _, _ = _point(pts, a, xs)
    fa = (x - zx) * tx + (y - zy) * ty
    x, y, _, _ = _point(pts, a, xe)
    fb = (x - zx) * tx + (y - zy) * ty
    if fa * fb >= 0.0:
        return -1.0
    lo, hi = xs, xe
    xi = xs + (xe - xs) * fa / (fa - fb)
    for _ in range(60):
        x, y, dx, dy = _point(pts, a, xi)
        f = (x - zx) * tx + (y - zy) * ty
        if f * fa > 0.0:
            lo = xi
        else:
            hi = xi
        nxt = xi - f / (dx * tx + dy * ty)
        if not (lo < nxt < hi):
            nxt = 0.5 * (lo + hi)
        if abs(nxt - xi) < 1e-15:
            return nxt
        xi = nxt
    return xi


#: Scratch arrays of :func:`pair_nodes` (derivative arrays have ``nx`` columns, or 0
#: without the Jacobian): corner directions, break points, the point quantities of
#: :func:`_segment`, and the weighted gap ``gt`` = (∫Φ_i g ds, ∫Φ_i ds) with ``dgt``.
_Work = namedtuple("_Work", "tb dtb bpv bpg order dxi dx1 dJ dR deta dtn dn dh dphi gt dgt")


@njit(cache=True)
def _work(mc, nj, nx):
    return _Work(np.empty((mc, 2)), np.zeros((mc, 2, nj)), np.empty(mc + 2),
                 np.zeros((mc + 2, nj)), np.empty(mc + 2, dtype=np.int64), np.zeros(nx),
                 np.zeros((2, nx)), np.zeros(nx), np.zeros(nx), np.zeros(nx),
                 np.zeros((2, nx)), np.zeros((2, nx)), np.zeros(nx), np.zeros(nx),
                 np.zeros(2), np.zeros((2, nj)))


@njit(cache=True)
def _half(A, b, e, pts, ms, nem, k0, k1, lo, sa, s_lo, xs, f0, la, dt, sq, wq, jac, ws):
    """Add node i's share of the traction over one half [xs, xs + ½] of the slave edge at
    ``sa`` (Φ_i = ``f0`` at xs, linear to 1 − f0): cut at the corners' normal lines, each
    sub-segment integrated against its zone's master edge.  True if a part of it lies in
    a zone beyond the window (escaped)."""
    xe = xs + 0.5
    bpv, bpg, order, tb, dtb = ws.bpv, ws.bpg, ws.order, ws.tb, ws.dtb
    nx = b.shape[1] - 1
    bpv[0], bpv[1] = xs, xe
    if jac:
        bpg[0, :] = 0.0
        bpg[1, :] = 0.0
    nb = 2
    for kk in range(k0, k1 + 1):
        zm, r = ms + 2 * kk, kk - k0
        xc = _crossing(pts, sa, pts[zm, 0], pts[zm, 1], tb[r, 0], tb[r, 1], xs, xe)
        if xc < 0.0:
            continue
        bpv[nb] = xc
        if jac:  # dξ_c = −dφ / φ'(ξ_c), φ = (x(ξ) − z_k)·t̄_k
            x, y, tx, ty = _point(pts, sa, xc)
            n0, n1, n2, _, _, _ = _basis(xc)
            fp = tx * tb[r, 0] + ty * tb[r, 1]
            for m in range(nx):
                bpg[nb, m] = -((x - pts[zm, 0]) * dtb[r, 0, m]
                               + (y - pts[zm, 1]) * dtb[r, 1, m]) / fp
            for q, nq in ((0, n0), (1, n1), (2, n2)):
                cs = 2 * (sa + q - s_lo)
                bpg[nb, cs] -= nq * tb[r, 0] / fp
                bpg[nb, cs + 1] -= nq * tb[r, 1] / fp
            cm = 10 + 2 * (2 * kk - 2 * lo)
            bpg[nb, cm] += tb[r, 0] / fp
            bpg[nb, cm + 1] += tb[r, 1] / fp
        nb += 1
    for q in range(nb):  # sort the break points (insertion sort on indices)
        order[q] = q
        p = q
        while p > 0 and bpv[order[p - 1]] > bpv[order[p]]:
            order[p - 1], order[p] = order[p], order[p - 1]
            p -= 1
    out = False
    slope = (1.0 - 2.0 * f0) / 0.5
    for g in range(nb - 1):
        ga, gb = order[g], order[g + 1]
        xa, xb = bpv[ga], bpv[gb]
        if xb <= xa:
            continue
        x, y, _, _ = _point(pts, sa, 0.5 * (xa + xb))
        j = _zone(pts, ms, k0, k1, nem, tb, x, y, 0.0)
        if j < k0 or j >= k1:
            out |= (j < k0 and k0 > 0) or (j >= k1 and k1 < nem)
            continue
        _segment(A, b, e, pts, sa, s_lo, ms + 2 * j, 10 + 2 * (2 * j - 2 * lo), xa, xb,
                 bpg[ga], bpg[gb], xs, f0, slope, la, dt, sq, wq, jac, ws)
    return out


@njit(cache=True)
def pair_nodes(A, b, delta, status, escaped, cells, pts, ms, window, lam, weight, c, dt,
               sq, wq, weighted, jacobian):
    """Element arrays of slave nodes ``cells`` against the master (§2.3, Eq. 15).

    Parameters
    ----------
    A, b : out (k, nd, nd), (k, nd); local dofs as in the module doc, nd = 11 + 2 M.
        ``A`` is left untouched unless ``jacobian``.
    delta : out (k,) the gap of each node's row: δ_i, or ḡ_i if ``weighted`` (+inf where
        the node sees no master).
    status : out (k,) int64: −1 sees no master, 0 inactive, 1 active.
    escaped : out (k,) bool: part of the node's support is beyond its window.
    cells : (k,) int64 slave chain indices.
    pts : (np, 2) positions x^{n+1}; slave chain ``pts[:ms]``, master chain ``pts[ms:]``.
    window : (ms, 2) int64 active master edges [k0, k1) per slave node (k1 ≤ k0: none).
    lam : (k,) multipliers λ_i (traction, force per current length).
    weight : (k,) w_i > 0, tributary length of node i (the row scale).
    c : float64 > 0, complementarity scaling (force per length²).
    dt : Δt (x^{n+1} = x^n + Δt u_s: ∂/∂u_s = Δt ∂/∂x).
    sq, wq : Gauss rule on [0, 1] for each sub-segment.
    weighted : bool, the row's gap: False the gap δ_i at the node (collocation, §4.3),
        True its mean ḡ_i = ∫ Φ_i g ds / ∫ Φ_i ds over the seen support (mortar).
    jacobian : bool.
    """
    k, nd = b.shape
    nx = nd - 1
    row = nd - 1
    nem = (pts.shape[0] - ms - 1) // 2
    mc = 2
    for i in range(ms):
        mc = max(mc, window[i, 1] - window[i, 0] + 1)
    ws = _work(mc, nx if jacobian else 0, nx)
    for e in range(k):
        i = cells[e]
        b[e, :] = 0.0
        if jacobian:
            A[e, :, :] = 0.0
        escaped[e] = False
        la, wi = lam[e], weight[e]
        k0, k1 = window[i, 0], window[i, 1]
        s_lo = max(i - 2, 0) if i % 2 == 0 else i - 1
        delta[e] = np.inf
        status[e] = -1
        b[e, row] = wi * la  # sees no master (or inactive): λ_i = 0
        if jacobian:
            A[e, row, row] = wi
        if k1 <= k0:
            continue
        lo, hi = max(k0 - 1, 0), min(k1 + 1, nem)
        _corners(pts, ms, k0, k1, lo, hi, ws.tb, ws.dtb, jacobian)
        ws.gt[:] = 0.0
        if jacobian:
            ws.dgt[:, :] = 0.0
        for half in range(2):  # the node's share of the traction, on both bodies
            if i % 2 == 1:
                es, xs = (i - 1) // 2, 0.5 * half
                f0 = 0.0 if half == 0 else 1.0
            else:
                es = i // 2 - 1 + half
                if es < 0 or 2 * es + 2 >= ms:
                    continue
                xs = 0.5 if half == 0 else 0.0
                f0 = 0.0 if half == 0 else 1.0
            if _half(A, b, e, pts, ms, nem, k0, k1, lo, 2 * es, s_lo, xs, f0, la, dt, sq, wq,
                     jacobian, ws):
                escaped[e] = True
        if weighted:
            if ws.gt[1] > END_TOL * wi:
                _row(A, b, delta, status, e, ws.gt[0] / ws.gt[1], wi * la, c, jacobian)
                if jacobian and status[e] == 1:
                    for m in range(nx):
                        A[e, row, m] = c * dt * (ws.dgt[0, m] - delta[e] * ws.dgt[1, m]) / ws.gt[1]
            continue
        # the gap at the node (collocation, §4.3)
        px, py = pts[i, 0], pts[i, 1]
        end = k0 if k0 == 0 else k1 - 1  # a chain-end edge sets the tolerance
        tol = END_TOL * np.sqrt((pts[ms + 2 * end + 2, 0] - pts[ms + 2 * end, 0]) ** 2
                                + (pts[ms + 2 * end + 2, 1] - pts[ms + 2 * end, 1]) ** 2)
        j = _zone(pts, ms, k0, k1, nem, ws.tb, px, py, tol)
        if j < k0 or j >= k1:
            escaped[e] |= (j < k0 and k0 > 0) or (j >= k1 and k1 < nem)
            continue
        a = ms + 2 * j
        eta = _closest(pts, a, px, py)
        x, y, tx, ty = _point(pts, a, eta)
        T = np.sqrt(tx * tx + ty * ty)
        nrx, nry = ty / T, -tx / T
        _row(A, b, delta, status, e, (px - x) * nrx + (py - y) * nry, wi * la, c, jacobian)
        if jacobian and status[e] == 1:  # closest point: ∂δ/∂x_i = n, ∂δ/∂z_b = −N_b(η) n
            A[e, row, 2 * (i - s_lo)] = c * dt * nrx
            A[e, row, 2 * (i - s_lo) + 1] = c * dt * nry
            nb = _basis(eta)
            col = 10 + 2 * (2 * j - 2 * lo)
            for q in range(3):
                A[e, row, col + 2 * q] = -c * dt * nb[q] * nrx
                A[e, row, col + 2 * q + 1] = -c * dt * nb[q] * nry
    return 0


@njit(cache=True)
def _row(A, b, delta, status, e, gap, force, c, jac):
    """Complementarity row of element ``e`` (Eq. 15): contact (``force`` − c gap ≥ 0):
    c gap, whose x-columns the caller fills; no contact: ``force`` (= w_i λ_i)."""
    row = b.shape[1] - 1
    delta[e] = gap
    if force - c * gap >= 0.0:  # contact, Eq. (8): gap = 0
        status[e] = 1
        b[e, row] = c * gap
        if jac:
            A[e, row, row] = 0.0
    else:  # no contact, Eq. (9): λ_i = 0 (the row already says so)
        status[e] = 0


@njit(cache=True)
def _segment(A, b, e, pts, sa, s_lo, ma, cm, xa, xb, ga, gb, xs, f0, slope, la, dt, sq, wq,
             jac, ws):
    """Add λ_i ∫_{ξa}^{ξb} Φ_i (N^slave, −N^master∘π) n ds of one sub-segment (Gauss
    points ``sq``, ``wq``) to element ``e``: slave edge at ``sa`` (local slave node
    sa + q − s_lo), master edge at point ``ma`` (local columns from ``cm``); ``ga``, ``gb``
    the derivatives of the ends ξa, ξb.  Also adds ∫Φ_i g ds and ∫Φ_i ds to ``ws.gt``
    (g = (x − π(x))·n the pointwise gap) and, with ``jac``, their derivatives to ``ws.dgt``."""
    dxi, dx1, dJ, dR, deta = ws.dxi, ws.dx1, ws.dJ, ws.dR, ws.deta
    dtn, dn, dh, dphi, gt, dgt = ws.dtn, ws.dn, ws.dh, ws.dphi, ws.gt, ws.dgt
    row = b.shape[1] - 1
    nx = row
    L = xb - xa
    ddx = 4.0 * (pts[sa, 0] - 2.0 * pts[sa + 1, 0] + pts[sa + 2, 0])  # x1'' (constant)
    ddy = 4.0 * (pts[sa, 1] - 2.0 * pts[sa + 1, 1] + pts[sa + 2, 1])
    mdx = 4.0 * (pts[ma, 0] - 2.0 * pts[ma + 1, 0] + pts[ma + 2, 0])  # x2''
    mdy = 4.0 * (pts[ma, 1] - 2.0 * pts[ma + 1, 1] + pts[ma + 2, 1])
    for qp in range(sq.size):
        s = sq[qp]
        xi = xa + L * s
        W = wq[qp] * L
        phi = f0 + slope * (xi - xs)
        n0, n1, n2, d0, d1, d2 = _basis(xi)
        x1, y1, t1x, t1y = _point(pts, sa, xi)
        J = np.sqrt(t1x * t1x + t1y * t1y)
        eta = _closest(pts, ma, x1, y1)
        m0, m1, m2, e0, e1, e2 = _basis(eta)
        x2, y2, tx, ty = _point(pts, ma, eta)
        T = np.sqrt(tx * tx + ty * ty)
        nrx, nry = ty / T, -tx / T
        h = W * phi * J
        rx, ry = x1 - x2, y1 - y2
        gap = rx * nrx + ry * nry
        gt[0] += h * gap
        gt[1] += h
        ns = (n0, n1, n2)
        nm = (m0, m1, m2)
        for q in range(3):  # residual: −force on the slave, +force on the master
            cs = 2 * (sa + q - s_lo)
            b[e, cs] -= la * h * ns[q] * nrx
            b[e, cs + 1] -= la * h * ns[q] * nry
            b[e, cm + 2 * q] += la * h * nm[q] * nrx
            b[e, cm + 2 * q + 1] += la * h * nm[q] * nry
        if not jac:
            continue
        ds = (d0, d1, d2)
        dm = (e0, e1, e2)
        # ξ, W, Φ, x1, J
        for m in range(nx):
            dxi[m] = (1.0 - s) * ga[m] + s * gb[m]
            dx1[0, m] = t1x * dxi[m]
            dx1[1, m] = t1y * dxi[m]
            dJ[m] = (t1x * ddx + t1y * ddy) / J * dxi[m]
            dphi[m] = slope * dxi[m]
        for q in range(3):
            cs = 2 * (sa + q - s_lo)
            dx1[0, cs] += ns[q]
            dx1[1, cs + 1] += ns[q]
            dJ[cs] += t1x * ds[q] / J
            dJ[cs + 1] += t1y * ds[q] / J
        # η from (x1 − x2(η))·x2'(η) = 0
        Reta = -(tx * tx + ty * ty) + rx * mdx + ry * mdy
        for m in range(nx):
            dR[m] = dx1[0, m] * tx + dx1[1, m] * ty
        for q in range(3):
            dR[cm + 2 * q] += -nm[q] * tx + dm[q] * rx
            dR[cm + 2 * q + 1] += -nm[q] * ty + dm[q] * ry
        for m in range(nx):
            deta[m] = -dR[m] / Reta
            dtn[0, m] = mdx * deta[m]
            dtn[1, m] = mdy * deta[m]
        for q in range(3):
            dtn[0, cm + 2 * q] += dm[q]
            dtn[1, cm + 2 * q + 1] += dm[q]
        # n = (t_y, −t_x)/|t|: dn = −(n·dt) t̂ / |t|
        for m in range(nx):
            p = (nrx * dtn[0, m] + nry * dtn[1, m]) / T
            dn[0, m] = -p * tx / T
            dn[1, m] = -p * ty / T
            dh[m] = wq[qp] * (gb[m] - ga[m]) * phi * J + W * dphi[m] * J + W * phi * dJ[m]
            # dg = (dx1 − dx2)·n + (x1 − x2)·dn with dx2 = Σ N_b dz_b + t dη
            dgt[0, m] += dh[m] * gap + h * ((dx1[0, m] - tx * deta[m]) * nrx
                                            + (dx1[1, m] - ty * deta[m]) * nry
                                            + rx * dn[0, m] + ry * dn[1, m])
            dgt[1, m] += dh[m]
        for q in range(3):
            cs = 2 * (sa + q - s_lo)
            c2 = cm + 2 * q
            dgt[0, c2] -= h * nm[q] * nrx
            dgt[0, c2 + 1] -= h * nm[q] * nry
            A[e, cs, row] -= h * ns[q] * nrx
            A[e, cs + 1, row] -= h * ns[q] * nry
            A[e, c2, row] += h * nm[q] * nrx
            A[e, c2 + 1, row] += h * nm[q] * nry
            for m in range(nx):
                # d(N_a(ξ) h n) and d(N_b(η) h n)
                gs = dh[m] * ns[q] + h * ds[q] * dxi[m]
                gm = dh[m] * nm[q] + h * dm[q] * deta[m]
                A[e, cs, m] -= la * dt * (gs * nrx + h * ns[q] * dn[0, m])
                A[e, cs + 1, m] -= la * dt * (gs * nry + h * ns[q] * dn[1, m])
                A[e, c2, m] += la * dt * (gm * nrx + h * nm[q] * dn[0, m])
                A[e, c2 + 1, m] += la * dt * (gm * nry + h * nm[q] * dn[1, m])
