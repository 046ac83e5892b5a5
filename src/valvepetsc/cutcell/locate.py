"""Point location in (possibly curved) P2 triangulations: a uniform grid index (§4.6).

Every cell is registered in the grid cells its box overlaps (box of the vertices and of
the Bézier control points of its edges, so curved cells are covered); a query tests the
few cells of its grid cell.  Straight cells are inverted exactly by barycentric
coordinates, curved ones by Newton on the P2 map started there.  With thousands of
cells a grid cell holds a handful of triangles, so the cost per point is O(1); a walk
over the adjacency would only pay off with far larger meshes.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def cell_boxes(coords):
    """(nt, 4) boxes of P2 cells ``coords`` (nt, 6, 2)."""
    nt = coords.shape[0]
    out = np.empty((nt, 4))
    for t in range(nt):
        x0 = 1e300
        y0 = 1e300
        x1 = -1e300
        y1 = -1e300
        for i in range(3):
            x0 = min(x0, coords[t, i, 0])
            x1 = max(x1, coords[t, i, 0])
            y0 = min(y0, coords[t, i, 1])
            y1 = max(y1, coords[t, i, 1])
        for k in range(3):
            a = k
            b = (k + 1) % 3
            cx = 2.0 * coords[t, 3 + k, 0] - 0.5 * (coords[t, a, 0] + coords[t, b, 0])
            cy = 2.0 * coords[t, 3 + k, 1] - 0.5 * (coords[t, a, 1] + coords[t, b, 1])
            x0 = min(x0, cx)
            x1 = max(x1, cx)
            y0 = min(y0, cy)
            y1 = max(y1, cy)
        out[t, 0] = x0
        out[t, 1] = y0
        out[t, 2] = x1
        out[t, 3] = y1
    return out


@njit(cache=True)
def _cells_of_box(boxes, t, geo, nx, ny):
    """The range of grid cells (i0, i1, j0, j1) that box ``t`` overlaps."""
    i0 = min(nx - 1, max(0, int((boxes[t, 0] - geo[0]) / geo[2])))
    i1 = min(nx - 1, max(0, int((boxes[t, 2] - geo[0]) / geo[2])))
    j0 = min(ny - 1, max(0, int((boxes[t, 1] - geo[1]) / geo[3])))
    j1 = min(ny - 1, max(0, int((boxes[t, 3] - geo[1]) / geo[3])))
    return i0, i1, j0, j1


@njit(cache=True)
def build_grid(boxes, active):
    """Uniform grid over the boxes of the active cells: (origin+size (4,), dims (2,), ptr, idx)."""
    nt = boxes.shape[0]
    x0 = 1e300
    y0 = 1e300
    x1 = -1e300
    y1 = -1e300
    nact = 0
    area = 0.0
    for t in range(nt):
        if not active[t]:
            continue
        nact += 1
        x0 = min(x0, boxes[t, 0])
        y0 = min(y0, boxes[t, 1])
        x1 = max(x1, boxes[t, 2])
        y1 = max(y1, boxes[t, 3])
        area += (boxes[t, 2] - boxes[t, 0]) * (boxes[t, 3] - boxes[t, 1])
    if nact == 0:
        x0, y0, x1, y1 = 0.0, 0.0, 1.0, 1.0
    w = max(x1 - x0, 1e-300)
    h = max(y1 - y0, 1e-300)
    # cell size of about the mean box size: a few cells per box, a few boxes per cell
    cs = np.sqrt(max(area / max(nact, 1), 1e-300))
    nx = max(1, min(4096, int(w / cs) + 1))
    ny = max(1, min(4096, int(h / cs) + 1))
    geo = np.array([x0, y0, w / nx, h / ny])
    dims = np.array([nx, ny])
    count = np.zeros(nx * ny + 1, dtype=np.int64)
    for t in range(nt):
        if not active[t]:
            continue
        i0, i1, j0, j1 = _cells_of_box(boxes, t, geo, nx, ny)
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                count[j * nx + i + 1] += 1
    ptr = np.cumsum(count)
    fill = ptr[:-1].copy()
    idx = np.empty(ptr[-1], dtype=np.int64)
    for t in range(nt):
        if not active[t]:
            continue
        i0, i1, j0, j1 = _cells_of_box(boxes, t, geo, nx, ny)
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                c = j * nx + i
                idx[fill[c]] = t
                fill[c] += 1
    return geo, dims, ptr, idx


@njit(cache=True)
def _cell_shapes(coords):
    """Per P2 cell of ``coords`` (nt, 6, 2): curved (a midside node off its chord's middle by
    more than 1e-14 of the cell's largest coordinate), Σ_k |δ_k| the midside nodes' offsets
    from their chords' middles, the largest row 2-norm of the inverse of the straight
    triangle's Jacobian J (inf where J is singular) and local_coords' size h."""
    nt = coords.shape[0]
    curved = np.zeros(nt, dtype=np.bool_)
    bend = np.zeros(nt)
    inverse = np.full(nt, np.inf)
    size = np.zeros(nt)
    for t in range(nt):
        c = coords[t]
        scale = 0.0
        for i in range(3):
            scale = max(scale, abs(c[i, 0]), abs(c[i, 1]))
        off = 0.0
        for k in range(3):
            b = (k + 1) % 3
            dx = c[3 + k, 0] - 0.5 * (c[k, 0] + c[b, 0])
            dy = c[3 + k, 1] - 0.5 * (c[k, 1] + c[b, 1])
            off = max(off, abs(dx), abs(dy))
            bend[t] += np.sqrt(dx * dx + dy * dy)
        curved[t] = off > 1e-14 * (scale + 1e-300)
        j00 = c[1, 0] - c[0, 0]
        j10 = c[1, 1] - c[0, 1]
        j01 = c[2, 0] - c[0, 0]
        j11 = c[2, 1] - c[0, 1]
        det = abs(j00 * j11 - j01 * j10)
        if det > 0.0:
            inverse[t] = max(np.sqrt(j00 * j00 + j10 * j10), np.sqrt(j01 * j01 + j11 * j11)) / det
        size[t] = max(abs(j00) + abs(j10), abs(j01) + abs(j11))
    return curved, bend, inverse, size


@njit(cache=True)
def _affine_local(coords, t, x, y):
    ax, ay = coords[t, 0, 0], coords[t, 0, 1]
    j00 = coords[t, 1, 0] - ax
    j10 = coords[t, 1, 1] - ay
    j01 = coords[t, 2, 0] - ax
    j11 = coords[t, 2, 1] - ay
    det = j00 * j11 - j01 * j10
    if det == 0.0:
        return 0.0, 0.0, False
    rx = x - ax
    ry = y - ay
    return (j11 * rx - j01 * ry) / det, (-j10 * rx + j00 * ry) / det, True


@njit(cache=True)
def p2_map(coords, t, X, Y):
    """Physical point and Jacobian (dx/dX, dx/dY, dy/dX, dy/dY) of cell t's P2 map."""
    l0 = 1.0 - X - Y
    n0 = l0 * (2 * l0 - 1)
    n1 = X * (2 * X - 1)
    n2 = Y * (2 * Y - 1)
    n3 = 4 * l0 * X
    n4 = 4 * X * Y
    n5 = 4 * Y * l0
    g0 = -(4 * l0 - 1)
    a1 = 4 * X - 1
    b2 = 4 * Y - 1
    a3 = 4 * (l0 - X)
    b3 = -4 * X
    a4 = 4 * Y
    b4 = 4 * X
    a5 = -4 * Y
    b5 = 4 * (l0 - Y)
    c = coords[t]
    x = n0 * c[0, 0] + n1 * c[1, 0] + n2 * c[2, 0] + n3 * c[3, 0] + n4 * c[4, 0] + n5 * c[5, 0]
    y = n0 * c[0, 1] + n1 * c[1, 1] + n2 * c[2, 1] + n3 * c[3, 1] + n4 * c[4, 1] + n5 * c[5, 1]
    a = g0 * c[0, 0] + a1 * c[1, 0] + a3 * c[3, 0] + a4 * c[4, 0] + a5 * c[5, 0]
    b = g0 * c[0, 0] + b2 * c[2, 0] + b3 * c[3, 0] + b4 * c[4, 0] + b5 * c[5, 0]
    cc = g0 * c[0, 1] + a1 * c[1, 1] + a3 * c[3, 1] + a4 * c[4, 1] + a5 * c[5, 1]
    d = g0 * c[0, 1] + b2 * c[2, 1] + b3 * c[3, 1] + b4 * c[4, 1] + b5 * c[5, 1]
    return x, y, a, b, cc, d


@njit(cache=True)
def local_coords(coords, curved, t, x, y):
    """Reference coordinates of (x, y) in cell t (Newton on curved cells); ok flag, false
    where the map is singular or Newton ends away from the point: far from a thin curved
    cell the quadratic map may have no preimage, and the iterates can stop anywhere, also
    inside the reference triangle (seen in 5.2's ALE map: a node 0.7 mm above a 59 µm
    cell "found" in it, with a grid velocity of 0.66 m/s)."""
    X, Y, ok = _affine_local(coords, t, x, y)
    if not ok or not curved[t]:
        return X, Y, ok
    for _ in range(25):
        px, py, a, b, c, d = p2_map(coords, t, X, Y)
        det = a * d - b * c
        if det == 0.0:
            return X, Y, False
        rx = x - px
        ry = y - py
        dX = (d * rx - b * ry) / det
        dY = (-c * rx + a * ry) / det
        X += dX
        Y += dY
        if abs(dX) + abs(dY) < 1e-15:
            break
    px, py, _, _, _, _ = p2_map(coords, t, X, Y)
    v = coords[t]
    h = max(abs(v[1, 0] - v[0, 0]) + abs(v[1, 1] - v[0, 1]), abs(v[2, 0] - v[0, 0]) + abs(v[2, 1] - v[0, 1]))
    return X, Y, abs(x - px) + abs(y - py) <= 1e-10 * h


@njit(cache=True)
def _best(coords, curved, active, prefer, reach, ptr, idx, c, x, y, tol, skip):
    """The cell of grid cell ``c`` chosen for (x, y) (:func:`locate_points`): (cell, depth,
    X, Y).  With ``skip`` a curved cell whose straight triangle misses the point by more
    than its ``reach`` is not inverted: the point is then outside it (:class:`Locator`)."""
    best = -1e300
    bestpref = False
    bt = -1
    bX = 0.0
    bY = 0.0
    for q in range(ptr[c], ptr[c + 1]):
        t = idx[q]
        if not active[t]:
            continue
        if skip and curved[t]:
            X, Y, ok = _affine_local(coords, t, x, y)
            if ok and min(X, Y, 1.0 - X - Y) < -tol - reach[t]:
                continue
        X, Y, ok = local_coords(coords, curved, t, x, y)
        if not ok:
            continue
        m = min(X, Y, 1.0 - X - Y)
        inside = m >= -tol
        pr = inside and prefer[t]
        if (pr and not bestpref) or (pr == bestpref and m > best):
            best = m
            bestpref = pr
            bt = t
            bX = X
            bY = Y
    return bt, best, bX, bY


@njit(cache=True)
def locate_points(coords, curved, active, prefer, reach, geo, dims, ptr, idx, pts, tol):
    """Cell and reference coordinates of every point.

    Among the active cells holding a point (barycentrics ≥ −tol) it takes a ``prefer``
    cell if there is one, else the cell the point is deepest in.  A point in no cell
    gets the nearest candidate of its grid cell with clamped coordinates and
    ``found = False`` (cell −1 if the grid cell is empty).  Curved cells that cannot hold
    the point (``reach``, :class:`Locator`) are passed over, unless no cell holds it.
    """
    n = pts.shape[0]
    cell = np.full(n, -1, dtype=np.int64)
    loc = np.zeros((n, 2))
    found = np.zeros(n, dtype=np.bool_)
    nx, ny = dims[0], dims[1]
    for p in range(n):
        x, y = pts[p, 0], pts[p, 1]
        i = min(max(int(np.floor((x - geo[0]) / geo[2])), 0), nx - 1)
        j = min(max(int(np.floor((y - geo[1]) / geo[3])), 0), ny - 1)
        c = j * nx + i
        bt, best, bX, bY = _best(coords, curved, active, prefer, reach, ptr, idx, c, x, y, tol, True)
        if best < -tol:  # in no cell: the nearest candidate among all
            bt, best, bX, bY = _best(coords, curved, active, prefer, reach, ptr, idx, c, x, y, tol, False)
        if bt >= 0:
            cell[p] = bt
            found[p] = best >= -tol
            if not found[p]:
                # clamp onto the reference triangle
                bX = max(bX, 0.0)
                bY = max(bY, 0.0)
                s = bX + bY
                if s > 1.0:
                    bX /= s
                    bY /= s
            loc[p, 0] = bX
            loc[p, 1] = bY
    return cell, loc, found


class Locator:
    """Grid index of a P2 triangulation for repeated point location.

    Parameters
    ----------
    coords : (nt, 6, 2) P2 cell coordinates.
    active : (nt,) bool, cells that may hold points (default all).
    """

    def __init__(self, coords: np.ndarray, active: np.ndarray | None = None):
        self.coords = np.ascontiguousarray(coords, dtype=np.float64)
        nt = len(self.coords)
        self.active = np.ones(nt, dtype=np.bool_) if active is None else np.asarray(active, bool)
        self.curved, self._bend, self._inverse, self._size = _cell_shapes(self.coords)
        self.grid = build_grid(cell_boxes(self.coords), self.active)

    def locate(self, pts: np.ndarray, tol: float = 1e-10, prefer: np.ndarray | None = None):
        """(cell, reference coords (n, 2), found) of points ``pts`` (n, 2)."""
        pts = np.ascontiguousarray(pts, dtype=np.float64).reshape(-1, 2)
        if prefer is None:
            prefer = np.zeros(len(self.coords), dtype=np.bool_)
        return locate_points(self.coords, self.curved, self.active, prefer, self.reach(tol), *self.grid, pts, tol)

    def reach(self, tol: float) -> np.ndarray:
        """(nt,) how far (in barycentrics) a point held by a cell (barycentrics ≥ −``tol``)
        can lie outside its straight triangle.  The P2 map is the affine one plus
        Σ_k 4 λ_a λ_b δ_k (δ_k the midside node's offset from its chord's middle), at most
        (1 + 3 tol)² Σ_k |δ_k| away, the preimage local_coords accepts at most 1e-10 h off
        the point; J⁻¹ takes that to at most 2 max_i |row_i(J⁻¹)| in each barycentric.
        1e-9 more covers round-off."""
        with np.errstate(invalid="ignore"):  # a singular cell: nan, never passed over
            return 2.0 * self._inverse * ((1.0 + 3.0 * tol) ** 2 * self._bend + 1e-10 * self._size) + 1e-9
