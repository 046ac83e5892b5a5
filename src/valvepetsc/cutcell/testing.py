"""Small meshes and curves for tests and benchmarks of the adapter (no gmsh)."""

from __future__ import annotations

import numpy as np

from valvepetsc.cutcell.curve import Curve
from valvepetsc.mesh import TriMesh, from_triangles


def rect_mesh(nx: int = 16, ny: int = 16, lx: float = 1.0, ly: float = 1.0,
              jitter: float = 0.0, seed: int = 0) -> TriMesh:
    """Structured triangulation of [0, lx] × [0, ly] with alternating diagonals.

    Interior vertices are moved by up to ``jitter`` cell sizes (seeded).  Boundary parts
    ``bottom``, ``right``, ``top``, ``left``.
    """
    x, y = np.meshgrid(np.linspace(0, lx, nx + 1), np.linspace(0, ly, ny + 1), indexing="ij")
    P = np.column_stack([x.ravel(), y.ravel()])
    inner = (P[:, 0] > 0) & (P[:, 0] < lx) & (P[:, 1] > 0) & (P[:, 1] < ly)
    rng = np.random.default_rng(seed)
    P[inner] += jitter * rng.uniform(-1, 1, (int(inner.sum()), 2)) * [lx / nx, ly / ny]

    def idx(i, j):
        return i * (ny + 1) + j

    tri = []
    for i in range(nx):
        for j in range(ny):
            a, b, c, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
            tri += [(a, b, c), (a, c, d)] if (i + j) % 2 else [(a, b, d), (b, c, d)]
    bnd = {
        "bottom": [(idx(i, 0), idx(i + 1, 0)) for i in range(nx)],
        "top": [(idx(i, ny), idx(i + 1, ny)) for i in range(nx)],
        "left": [(idx(0, j), idx(0, j + 1)) for j in range(ny)],
        "right": [(idx(nx, j), idx(nx, j + 1)) for j in range(ny)],
    }
    return from_triangles(P, np.array(tri), bnd, tag_ids={"bottom": 1, "right": 2, "top": 3, "left": 4})


def open_curve(a, b, amp: float, waves: int, n_seg: int) -> Curve:
    """Wave ``amp sin(π waves u)`` across the chord a → b, nodes at the Lagrange places."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    u = np.linspace(0.0, 1.0, 2 * n_seg + 1)[:, None]
    d = b - a
    n = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    return Curve(a + u * d + amp * np.sin(np.pi * waves * u) * n, closed=False)


def closed_curve(centre, radius: float, delta: float, waves: int, phase: float,
                 n_seg: int, aspect: float = 1.0) -> Curve:
    """Star-shaped loop r(θ) = radius (1 + delta cos(waves θ + phase))."""
    th = np.linspace(0.0, 2 * np.pi, 2 * n_seg + 1)
    r = radius * (1 + delta * np.cos(waves * th + phase))
    nodes = np.column_stack([centre[0] + r * np.cos(th), centre[1] + aspect * r * np.sin(th)])
    nodes[-1] = nodes[0]
    return Curve(nodes, closed=True)


def leaflet_to_wall(top, tip, bend: float, end_angle: float, n_seg: int) -> Curve:
    """Leaflet-like curve from ``top`` down to ``tip`` on a wall, as in contact.

    Cubic Hermite path: leaves ``top`` heading down (tilted by ``bend``) and meets the
    tip at ``end_angle`` (radians) to the horizontal, so small angles give a last
    segment nearly tangent to a bottom wall.  The last node is exactly ``tip``.
    """
    p0, p1 = np.asarray(top, float), np.asarray(tip, float)
    L = np.linalg.norm(p1 - p0)
    t0 = np.array([bend, -1.0]) / np.hypot(bend, 1.0)
    sx = 1.0 if p1[0] <= p0[0] else -1.0  # arrive moving away from the attachment
    t1 = np.array([-sx * np.cos(end_angle), -np.sin(end_angle)])
    u = np.linspace(0.0, 1.0, 2 * n_seg + 1)[:, None]
    h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
    h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
    nodes = h00 * p0 + h10 * L * t0 + h01 * p1 + h11 * L * t1
    nodes[-1] = p1
    return Curve(nodes, closed=False)


def leaflet_along_wall(top, touch, length: float, bend: float, end_angle: float, n_seg: int,
                       n_along: int, wall_y: float = 0.0, leave=None) -> Curve:
    """Leaflet-like curve coming down onto a bottom wall and lying along it (contact).

    :func:`leaflet_to_wall` from ``top`` to ``touch``, then ``n_along`` straight segments
    along the wall over ``length`` (continuing the arrival direction; the nodes of the
    stretch, ``touch`` included, at y = ``wall_y``: 0 or round-off either side).  With
    ``leave = (angle, rise, n_leave)`` the curve leaves the wall again at ``angle`` and
    ends ``rise`` above it (the mirror image of a touch-down), else it ends on the wall.
    """
    down = leaflet_to_wall(top, touch, bend, end_angle, n_seg).nodes
    p0 = np.asarray(touch, float)
    sx = 1.0 if p0[0] <= top[0] else -1.0
    d = np.array([-sx * length, 0.0])
    u = np.linspace(0.0, 1.0, 2 * n_along + 1)[:, None]
    along = p0 + u * d
    along[:, 1] = wall_y
    parts = [down[:-1], along]
    if leave is not None:
        angle, rise, n_leave = leave
        q0 = along[-1].copy()
        q0[1] = 0.0
        # leaflet_to_wall reversed: from the wall point q0 up to a point `rise` above
        dx = -sx * rise / np.tan(max(angle, 1e-3)) * 0.5
        up = leaflet_to_wall(q0 + [dx, rise], q0, 0.0, angle, n_leave).nodes[::-1]
        parts.append(up[1:])
    return Curve(np.concatenate(parts), closed=False)
