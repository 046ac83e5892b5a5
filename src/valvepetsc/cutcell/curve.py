"""The solid boundary γ^s as a chain of quadratic segments (§4.1.1, §4.1.3).

A :class:`Curve` holds the nodes of the Q2 solid boundary edges in their current
configuration.  Segment ``k`` uses nodes ``2k, 2k+1, 2k+2`` with the quadratic Lagrange
parametrisation ``s ∈ [0, 1]``::

    x(s) = p0 (1 − s)(1 − 2s) + p1 4s(1 − s) + p2 s(2s − 1) = p0 + a s + b s²,
    a = −3 p0 + 4 p1 − p2,   b = 2 (p0 − 2 p1 + p2).

A place on the curve is ``(segment, s)``; the global parameter ``τ = segment + s``
orders places along the curve.  The numba helpers below take the raw node array so the
adapter's kernels can use them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit


class CutCellError(ValueError):
    """Input the cut-cell adapter cannot use (bad ε̂, curve outside the fluid, …)."""


@njit(cache=True)
def _coeffs(S, k):
    p0x, p0y = S[k, 0, 0], S[k, 0, 1]
    p1x, p1y = S[k, 1, 0], S[k, 1, 1]
    p2x, p2y = S[k, 2, 0], S[k, 2, 1]
    ax = -3.0 * p0x + 4.0 * p1x - p2x
    ay = -3.0 * p0y + 4.0 * p1y - p2y
    bx = 2.0 * (p0x - 2.0 * p1x + p2x)
    by = 2.0 * (p0y - 2.0 * p1y + p2y)
    return p0x, p0y, ax, ay, bx, by


@njit(cache=True)
def _eval(S, k, s):
    p0x, p0y, ax, ay, bx, by = _coeffs(S, k)
    return p0x + s * (ax + s * bx), p0y + s * (ay + s * by)


@njit(cache=True)
def _segment_bboxes(S):
    """(m, 4) boxes xmin, ymin, xmax, ymax holding each segment (Bézier hull)."""
    m = S.shape[0]
    out = np.empty((m, 4))
    for k in range(m):
        p0x, p0y = S[k, 0, 0], S[k, 0, 1]
        p2x, p2y = S[k, 2, 0], S[k, 2, 1]
        # Bézier control point of the quadratic through p0, p1 (s = 1/2), p2
        cx = 2.0 * S[k, 1, 0] - 0.5 * (p0x + p2x)
        cy = 2.0 * S[k, 1, 1] - 0.5 * (p0y + p2y)
        out[k, 0] = min(p0x, p2x, cx)
        out[k, 1] = min(p0y, p2y, cy)
        out[k, 2] = max(p0x, p2x, cx)
        out[k, 3] = max(p0y, p2y, cy)
    return out


@njit(cache=True)
def _closest_on_segment(S, k, x, y):
    """Closest point of segment k to (x, y): (s, px, py, distance²)."""
    p0x, p0y, ax, ay, bx, by = _coeffs(S, k)
    best_s = 0.0
    best_d = 1e300
    for i in range(9):
        s = i / 8.0
        px = p0x + s * (ax + s * bx) - x
        py = p0y + s * (ay + s * by) - y
        d = px * px + py * py
        if d < best_d:
            best_d = d
            best_s = s
    s = best_s
    for _ in range(30):
        px = p0x + s * (ax + s * bx) - x
        py = p0y + s * (ay + s * by) - y
        tx = ax + 2.0 * s * bx
        ty = ay + 2.0 * s * by
        g = px * tx + py * ty
        h = tx * tx + ty * ty + 2.0 * (px * bx + py * by)
        if h <= 0.0:
            break
        ds = -g / h
        s_new = min(1.0, max(0.0, s + ds))
        if abs(s_new - s) < 1e-15:
            s = s_new
            break
        s = s_new
    px = p0x + s * (ax + s * bx)
    py = p0y + s * (ay + s * by)
    d = (px - x) ** 2 + (py - y) ** 2
    if d > best_d:  # Newton wandered off: keep the sample
        s = best_s
        px = p0x + s * (ax + s * bx)
        py = p0y + s * (ay + s * by)
        d = best_d
    return s, px, py, d


@njit(cache=True)
def _closest(S, bbox, x, y):
    """Closest point of the whole curve: (segment, s, px, py, distance)."""
    m = bbox.shape[0]
    best = 1e300
    bk, bs, bx_, by_ = 0, 0.0, 0.0, 0.0
    for k in range(m):
        dx = max(bbox[k, 0] - x, 0.0, x - bbox[k, 2])
        dy = max(bbox[k, 1] - y, 0.0, y - bbox[k, 3])
        if dx * dx + dy * dy > best:
            continue
        s, px, py, d = _closest_on_segment(S, k, x, y)
        if d < best:
            best, bk, bs, bx_, by_ = d, k, s, px, py
    return bk, bs, bx_, by_, np.sqrt(best)


@njit(cache=True)
def _line_roots(S, k, ax_, ay_, nx, ny):
    """Parameters s ∈ [0, 1] where segment k meets the line n·(x − A) = 0 (≤ 2, sorted).

    Returns (count, s0, s1); count = −1 flags a segment lying on the line.
    """
    p0x, p0y, ax, ay, bx, by = _coeffs(S, k)
    qa = nx * bx + ny * by
    qb = nx * ax + ny * ay
    qc = nx * (p0x - ax_) + ny * (p0y - ay_)
    scale = abs(qa) + abs(qb) + abs(qc)
    size = np.sqrt(nx * nx + ny * ny) * (abs(ax) + abs(ay) + abs(bx) + abs(by) + 1e-300)
    if scale <= 1e-13 * size:
        return -1, 0.0, 0.0
    r0 = 0.0
    r1 = 0.0
    n = 0
    if abs(qa) <= 1e-14 * (abs(qb) + abs(qc)):
        if qb != 0.0:
            r0 = -qc / qb
            n = 1
    else:
        disc = qb * qb - 4.0 * qa * qc
        if disc < 0.0:
            if disc > -1e-14 * qb * qb:
                disc = 0.0
            else:
                return 0, 0.0, 0.0
        sq = np.sqrt(disc)
        # stable quadratic formula
        q = -0.5 * (qb + sq) if qb >= 0.0 else -0.5 * (qb - sq)
        if q != 0.0:
            r0 = q / qa
            r1 = qc / q
            n = 2
        else:
            r0 = 0.0
            n = 1
    # keep roots in [0, 1] (tiny slack, then clamp)
    c = 0
    s0 = 0.0
    s1 = 0.0
    for i in range(n):
        r = r0 if i == 0 else r1
        if r < -1e-12 or r > 1.0 + 1e-12:
            continue
        r = min(1.0, max(0.0, r))
        if c == 0:
            s0 = r
            c = 1
        elif abs(r - s0) > 1e-15:
            if r < s0:
                s1 = s0
                s0 = r
            else:
                s1 = r
            c = 2
    return c, s0, s1


@njit(cache=True)
def _polyline_self_intersects(S, closed, nsub):
    """True if the curve, sampled by ``nsub`` chords per segment, crosses itself."""
    m = S.shape[0]
    n = m * nsub
    pts = np.empty((n + 1, 2))
    for k in range(m):
        for i in range(nsub):
            x, y = _eval(S, k, i / nsub)
            pts[k * nsub + i, 0] = x
            pts[k * nsub + i, 1] = y
    x, y = _eval(S, m - 1, 1.0)
    pts[n, 0] = x
    pts[n, 1] = y
    for i in range(n):
        ax, ay, bx, by = pts[i, 0], pts[i, 1], pts[i + 1, 0], pts[i + 1, 1]
        for j in range(i + 2, n):
            if closed and i == 0 and j == n - 1:
                continue
            cx, cy, dx, dy = pts[j, 0], pts[j, 1], pts[j + 1, 0], pts[j + 1, 1]
            # touching at sample points (crossings through nodes, up to roundoff)
            lab = abs(bx - ax) + abs(by - ay)
            if abs(cx - ax) + abs(cy - ay) <= 1e-9 * lab:
                return True
            if max(ax, bx) < min(cx, dx) or max(cx, dx) < min(ax, bx):
                continue
            if max(ay, by) < min(cy, dy) or max(cy, dy) < min(ay, by):
                continue
            d1 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
            d2 = (bx - ax) * (dy - ay) - (by - ay) * (dx - ax)
            d3 = (dx - cx) * (ay - cy) - (dy - cy) * (ax - cx)
            d4 = (dx - cx) * (by - cy) - (dy - cy) * (bx - cx)
            if d1 * d2 <= 0.0 and d3 * d4 <= 0.0:
                return True
    return False


@dataclass(frozen=True, eq=False)
class Curve:
    """γ^s: quadratic segments through ``nodes`` (2m+1, 2); closed if first == last.

    Parameters
    ----------
    nodes : (2m+1, 2) float64; segment ``k`` uses nodes ``2k, 2k+1, 2k+2``.
    closed : the curve is a loop; then ``nodes[-1]`` must equal ``nodes[0]``.
    """

    nodes: np.ndarray
    closed: bool = False

    def __post_init__(self):
        nodes = np.ascontiguousarray(self.nodes, dtype=np.float64)
        if nodes.ndim != 2 or nodes.shape[1] != 2 or nodes.shape[0] < 3 or nodes.shape[0] % 2 != 1:
            raise CutCellError(f"curve nodes must have shape (2m+1, 2), got {nodes.shape}")
        if not np.all(np.isfinite(nodes)):
            raise CutCellError("curve nodes are not finite")
        if self.closed and not np.array_equal(nodes[0], nodes[-1]):
            raise CutCellError("closed curve: nodes[-1] must equal nodes[0]")
        object.__setattr__(self, "nodes", nodes)

    @property
    def n_segments(self) -> int:
        return (len(self.nodes) - 1) // 2

    @property
    def segments(self) -> np.ndarray:
        """(m, 3, 2) node triples of the segments."""
        n = self.nodes
        return np.ascontiguousarray(np.stack([n[0:-1:2], n[1::2], n[2::2]], axis=1))

    @classmethod
    def from_polyline(cls, points: np.ndarray, closed: bool = False) -> "Curve":
        """Straight segments between ``points`` (midside nodes at the chord midpoints)."""
        p = np.asarray(points, dtype=np.float64)
        if closed and not np.array_equal(p[0], p[-1]):
            p = np.vstack([p, p[:1]])
        nodes = np.empty((2 * len(p) - 1, 2))
        nodes[0::2] = p
        nodes[1::2] = 0.5 * (p[:-1] + p[1:])
        return cls(nodes, closed)

    def _ks(self, segment, s):
        k = np.asarray(segment, dtype=np.int64)
        s = np.asarray(s, dtype=np.float64)
        if np.any((k < 0) | (k >= self.n_segments)):
            raise CutCellError(f"segment index outside 0..{self.n_segments - 1}")
        return k, s

    def evaluate(self, segment, s) -> np.ndarray:
        """Points x(s) of segments (broadcast): shape (..., 2)."""
        k, s = self._ks(segment, s)
        p0, p1, p2 = self.nodes[2 * k], self.nodes[2 * k + 1], self.nodes[2 * k + 2]
        s = s[..., None]
        return p0 * ((1 - s) * (1 - 2 * s)) + p1 * (4 * s * (1 - s)) + p2 * (s * (2 * s - 1))

    def tangent(self, segment, s) -> np.ndarray:
        """Derivatives dx/ds (not normalised): shape (..., 2)."""
        k, s = self._ks(segment, s)
        p0, p1, p2 = self.nodes[2 * k], self.nodes[2 * k + 1], self.nodes[2 * k + 2]
        s = s[..., None]
        return p0 * (4 * s - 3) + p1 * (4 - 8 * s) + p2 * (4 * s - 1)

    def closest_point(self, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closest places to points ``x`` (..., 2): (segment, s, point)."""
        x = np.asarray(x, dtype=np.float64)
        flat = x.reshape(-1, 2)
        S = self.segments
        bbox = _segment_bboxes(S)
        seg = np.empty(len(flat), dtype=np.int64)
        s = np.empty(len(flat))
        pt = np.empty((len(flat), 2))
        for i, (px, py) in enumerate(flat):
            k, si, qx, qy, _ = _closest(S, bbox, px, py)
            seg[i], s[i], pt[i] = k, si, (qx, qy)
        shape = x.shape[:-1]
        return seg.reshape(shape), s.reshape(shape), pt.reshape(shape + (2,))

    def self_intersects(self, nsub: int = 8) -> bool:
        """Whether the curve crosses itself (checked on ``nsub`` chords per segment)."""
        return bool(_polyline_self_intersects(self.segments, self.closed, nsub))

    def length(self, nq: int = 4) -> float:
        """Arc length by Gauss quadrature per segment."""
        x, w = np.polynomial.legendre.leggauss(nq)
        s = 0.5 * (x + 1)
        k = np.arange(self.n_segments)
        t = self.tangent(k[:, None], s[None, :])
        return float(0.5 * np.sum(np.linalg.norm(t, axis=-1) * w))
