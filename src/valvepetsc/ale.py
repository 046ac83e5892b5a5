"""Combined ALE and mapping between adapted meshes (§4.6, Fig. 5).

Mesh A is the old adapted mesh M* (the velocity lives there), mesh B the auxiliary mesh
(A with its γ^f nodes moved by u Δt, in increments alternating with Eq. 17 smoothing of
the other vertices near γ^f; we smooth their displacement, so that nothing moves where
γ^f does not), mesh C the new adapted mesh M**.  Every P2+ node of C is
located in B (reference coordinates ξ in cell c), the old velocity is interpolated there
with the P2+ basis of A's nodal values, and the same (c, ξ) mapped through A's geometry
gives the position X_A the node came from.  The grid velocity is

    u_grid = (x_C − X_A) / Δt,

the velocity of the node moving from X_A at t^n to x_C at t^{n+1}; the momentum equation
then convects with ``u − u_grid`` (Eq. 19), which vanishes for a mesh that moves with the
fluid.  Nodes found in a cell of B that coincides with A (none of its nodes moved) get
``X_A = x_C`` and so a grid velocity of exactly zero; so do nodes of C on a node of B
that did not move but found in a folded cell of B that covers it (near a contact wall).

Cells of B whose area dropped to (almost) zero or below are skipped (the paper allows
them near walls in contact); a node in no cell takes the nearest candidate with clamped
coordinates.

**A moving base mesh** (compliant walls, :mod:`valvepetsc.motion`): M* is cut from the base
mesh of tⁿ, M** from the base moved on to tⁿ⁺¹.  B is then M* with every node carried by
the base's motion (:func:`carried`: its reference coordinates in its base cell kept, a node
of the base itself landing exactly on its new place) and the γ^f nodes moved by u Δt as
before; the grid velocity (x_C − X_A)/Δt then includes the mesh motion.  Cells of an uncut
base triangle that B carries exactly onto M** copy their nodal values with the grid
velocity of their nodes (x_C − x_A)/Δt (the flow runs' rule), so the fast path survives
the motion.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from valvepetsc.cutcell.adapt import AdaptedMesh, base_locator
from valvepetsc.cutcell.curve import CutCellError
from valvepetsc.cutcell.intersect import vertex_kinds
from valvepetsc.cutcell.locate import Locator, p2_map
from valvepetsc.cutcell.smooth import SmoothingOptions, layers_from, vertex_graph, weighted_sum
from valvepetsc.fem import elements
from valvepetsc.mesh import TriMesh

AUX_SMOOTHING = SmoothingOptions(layers=3, iterations=2)


@njit(cache=True)
def _smooth_displacement(P0, D, T, tptr, tidx, nptr, nidx, movable, layer, weights, iterations):
    """Eq. 17 applied to the displacement D of the movable vertices (in place).

    Averaging displacements rather than positions leaves the mesh alone where nothing
    moves; a move that would turn an incident triangle over is not made.
    """
    nv = P0.shape[0]
    px = np.empty(3)
    py = np.empty(3)
    for _ in range(iterations):
        for v in range(nv):
            if not movable[v]:
                continue
            sw, sx, sy = weighted_sum(D, v, nptr, nidx, layer, weights)
            dx = sx / sw
            dy = sy / sw
            if dx == D[v, 0] and dy == D[v, 1]:
                continue
            ok = True
            for q in range(tptr[v], tptr[v + 1]):
                t = tidx[q]
                for i in range(3):
                    w = T[t, i]
                    if w == v:
                        px[i] = P0[w, 0] + dx
                        py[i] = P0[w, 1] + dy
                    else:
                        px[i] = P0[w, 0] + D[w, 0]
                        py[i] = P0[w, 1] + D[w, 1]
                a2 = (px[1] - px[0]) * (py[2] - py[0]) - (px[2] - px[0]) * (py[1] - py[0])
                if a2 <= 0.0:
                    ok = False
                    break
            if ok:
                D[v, 0] = dx
                D[v, 1] = dy


@njit(cache=True)
def _p2plus(X, Y, phi):
    l0 = 1.0 - X - Y
    b = 27.0 * l0 * X * Y
    phi[0] = l0 * (2 * l0 - 1) + b / 9.0
    phi[1] = X * (2 * X - 1) + b / 9.0
    phi[2] = Y * (2 * Y - 1) + b / 9.0
    phi[3] = 4 * l0 * X - 4.0 * b / 9.0
    phi[4] = 4 * X * Y - 4.0 * b / 9.0
    phi[5] = 4 * Y * l0 - 4.0 * b / 9.0
    phi[6] = b


@njit(cache=True)
def _interpolate(cell, loc, cnodes, u_old, old_coords, unchanged, x_new, dt):
    n = cell.shape[0]
    ncomp = u_old.shape[1]
    u = np.zeros((n, ncomp))
    ug = np.zeros((n, 2))
    phi = np.empty(7)
    for i in range(n):
        c = cell[i]
        if c < 0:
            continue
        X = loc[i, 0]
        Y = loc[i, 1]
        _p2plus(X, Y, phi)
        for k in range(7):
            nk = cnodes[c, k]
            for d in range(ncomp):
                u[i, d] += phi[k] * u_old[nk, d]
        if not unchanged[c]:
            xa, ya, _, _, _, _ = p2_map(old_coords, c, X, Y)
            ug[i, 0] = (x_new[i, 0] - xa) / dt
            ug[i, 1] = (x_new[i, 1] - ya) / dt
    return u, ug


def _wall_tangents(mesh):
    """Unit tangent of the wall at each vertex (0 for interior vertices and corners)."""
    cnt = np.bincount(mesh.tri_edges.ravel(), minlength=mesh.ne)
    ebound = cnt == 1
    kind = vertex_kinds(mesh.points, mesh.edges, ebound, mesh.edge_tags, mesh.nv)
    tan = np.zeros((mesh.nv, 2))
    be = np.flatnonzero(ebound)
    d = mesh.points[mesh.edges[be, 1]] - mesh.points[mesh.edges[be, 0]]
    d /= np.linalg.norm(d, axis=1)[:, None]
    tan[mesh.edges[be, 0]] = d
    tan[mesh.edges[be, 1]] = d
    return kind, tan


def carried(old: AdaptedMesh, base: TriMesh) -> np.ndarray:
    """(nv + ne, 2) the P2 nodes of ``old`` (cut from the base mesh ``old.base``) carried by
    the base's motion to ``base`` (the same base mesh moved on): each keeps its reference
    coordinates in its base cell; a node of the base itself (a vertex, or the midside node
    of an edge the cut left alone) lands exactly on its new place."""
    m, b0 = old.mesh, old.base
    nodes = np.concatenate([m.points, m.midpoints])
    out = np.full_like(nodes, np.nan)
    v = np.arange(b0.nv)
    own = v[np.all(m.points[v] == b0.points[v], axis=1)]
    out[own] = base.points[own]
    nmax = m.nv + 1
    keys = b0.edges[:, 0] * nmax + b0.edges[:, 1]  # sorted (build_edges)
    k = m.edges[:, 0] * nmax + m.edges[:, 1]
    pos = np.minimum(np.searchsorted(keys, k), len(keys) - 1)
    e = np.flatnonzero((keys[pos] == k) & (m.edges[:, 1] < b0.nv))
    e = e[np.all(m.midpoints[e] == b0.midpoints[pos[e]], axis=1)]
    out[m.nv + e] = base.midpoints[pos[e]]
    rest = np.flatnonzero(np.isnan(out[:, 0]))
    if len(rest):
        cell, xi, _ = base_locator(b0).locate(nodes[rest], tol=1e-10)
        phi, _ = elements.p2(xi)
        out[rest] = np.einsum("nk,nkd->nd", phi, base.cell_coords()[cell])
    return out


def auxiliary_mesh(
    old: AdaptedMesh,
    displacement: np.ndarray,
    increments: int = 4,
    smoothing: SmoothingOptions | None = AUX_SMOOTHING,
    carried: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and midside nodes of mesh B: γ^f nodes of ``old`` moved by ``displacement``.

    ``displacement`` is (n_p2plus, 2) (only γ^f entries are used).  On a wall a γ^f vertex
    keeps only the tangential part of its move, at a corner none.  ``carried`` (nv + ne, 2):
    where the base mesh's motion takes the P2 nodes (:func:`carried`; default: where they
    are), the γ^f nodes still ending at their place moved by ``displacement``.  Returns
    (points (nv, 2), midpoints (ne, 2)).
    """
    m = old.mesh
    nv = m.nv
    start = np.concatenate([m.points, m.midpoints]) if carried is None else carried
    P0, mid0 = start[:nv], start[nv:]
    gnodes = old.gamma_f_nodes()
    gv = gnodes[gnodes < nv]
    ge = gnodes[gnodes >= nv] - nv
    kind, tan = _wall_tangents(m)
    dv = displacement[gv].copy()
    wall = kind[gv] == 1
    dv[wall] = np.sum(dv[wall] * tan[gv[wall]], axis=1)[:, None] * tan[gv[wall]]
    dv[kind[gv] == 2] = 0.0
    dv -= P0[gv] - m.points[gv]  # from where the base's motion takes them (0 without)
    D = np.zeros((nv, 2))
    if smoothing is not None and smoothing.layers > 0 and len(gv):
        tptr, tidx, nptr, nidx = vertex_graph(m.triangles, m.edges, nv)
        layer = layers_from(gv, nptr, nidx, nv, smoothing.layers)
        movable = (layer >= 1) & (layer <= smoothing.layers) & (kind == 0)
        w = smoothing.weight_array()
    for i in range(1, increments + 1):
        D[gv] = (i / increments) * dv
        if smoothing is not None and smoothing.layers > 0 and len(gv):
            _smooth_displacement(P0, D, m.triangles, tptr, tidx, nptr, nidx, movable,
                                 layer, w, smoothing.iterations)
    P = P0 + D
    mid = mid0 + 0.5 * (D[m.edges[:, 0]] + D[m.edges[:, 1]])
    mid[ge] = m.midpoints[ge] + displacement[nv + ge]
    return P, mid


def ale_map(
    old: AdaptedMesh,
    u_old: np.ndarray,
    dt: float,
    new: AdaptedMesh,
    increments: int = 4,
    smoothing: SmoothingOptions | None = AUX_SMOOTHING,
    gamma_velocity: np.ndarray | None = None,
    carried: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Map the velocity from ``old`` (M*) to ``new`` (M**) and give the grid velocity (§4.6).

    Parameters
    ----------
    old, new : adapted meshes of the two time levels (cut from the same base mesh, or
        from the base mesh at two places of its motion: then ``carried``).
    u_old : (n_p2plus_old, ncomp) nodal P2+ values on ``old`` (velocity, or any field).
    dt : the time step Δt > 0.
    increments : γ^f moves in this many steps, each followed by smoothing.
    smoothing : Eq. 17 smoothing of the auxiliary mesh (``None``: none).
    gamma_velocity : (n_p2plus_old, 2) velocity that moves the γ^f nodes; default
        ``u_old`` (no-slip: the fluid on γ^f moves with the solid).
    carried : (nv_old + ne_old, 2) where the base mesh's motion takes the P2 nodes of
        ``old`` (:func:`carried`); None: the base did not move.

    Returns
    -------
    u_new : (n_p2plus_new, ncomp) the interpolated field on ``new``.
    u_grid : (n_p2plus_new, 2) grid velocity (x_new − X_old)/Δt; the convective velocity
        of Eq. 19 is ``u − u_grid``.
    """
    if not (dt > 0 and np.isfinite(dt)):
        raise CutCellError(f"dt must be positive, got {dt!r}")
    mo = old.mesh
    u_old = np.ascontiguousarray(u_old, dtype=np.float64)
    if u_old.ndim == 1:
        u_old = u_old[:, None]
    if len(u_old) != mo.n_p2plus:
        raise CutCellError(f"u_old has {len(u_old)} rows, old mesh has {mo.n_p2plus} P2+ nodes")
    vel = u_old if gamma_velocity is None else np.asarray(gamma_velocity, dtype=np.float64)
    if vel.shape != (mo.n_p2plus, 2):
        raise CutCellError(f"gamma velocity must have shape ({mo.n_p2plus}, 2), got {vel.shape}")
    P_aux, mid_aux = auxiliary_mesh(old, vel * dt, increments, smoothing, carried)
    old_coords = np.ascontiguousarray(mo.cell_coords())
    aux_coords = np.concatenate([P_aux[mo.triangles], mid_aux[mo.tri_edges]], axis=1)
    unchanged = np.all(aux_coords == old_coords, axis=(1, 2))
    p = aux_coords
    a2 = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 2, 0] - p[:, 0, 0]) * (
        p[:, 1, 1] - p[:, 0, 1]
    )
    q = old_coords
    a2_old = (q[:, 1, 0] - q[:, 0, 0]) * (q[:, 2, 1] - q[:, 0, 1]) - (q[:, 2, 0] - q[:, 0, 0]) * (
        q[:, 1, 1] - q[:, 0, 1]
    )
    active = a2 > 1e-10 * a2_old
    x_new = np.ascontiguousarray(new.mesh.node_coords())
    cn_old = mo.cell_nodes()
    moved = carried is not None
    # Cells of an uncut base triangle that B carries exactly onto M** (without base motion:
    # the same in M*, B and M**) carry their nodes over: copy those values, the grid
    # velocity that of the nodes (zero without base motion: most of the mesh).
    todo = np.ones(len(x_new), dtype=bool)
    copy_new = copy_old = np.zeros(0, dtype=np.int64)
    if new.base is old.base or moved:
        one_new = np.diff(new.child_ptr) == 1
        one_old = np.diff(old.child_ptr) == 1
        tn = np.flatnonzero(one_new[new.parent])
        par = new.parent[tn]
        k = one_old[par]
        tn, to = tn[k], old.child_ptr[par[k]]
        new_coords = new.mesh.cell_coords()
        same = (moved | unchanged[to]) & np.all(new_coords[tn] == aux_coords[to], axis=(1, 2))
        copy_new = new.mesh.cell_nodes()[tn[same]].ravel()
        copy_old = cn_old[to[same]].ravel()
        todo[copy_new] = False
    rest = np.flatnonzero(todo)
    loc = Locator(aux_coords, active)
    cell, xi, found = loc.locate(x_new[rest], tol=1e-10, prefer=unchanged)
    if np.any(cell < 0):
        raise CutCellError(f"{int(np.sum(cell < 0))} nodes of the new mesh lie outside the old one")
    # A node of M** on an unmoved node of B but located in a cell of B that is not one of
    # that node's own is covered by a folded cell (B folds near a contact wall; a folded
    # cell can hold the node deeper than its own): it is that node of M*, with its value
    # and no grid velocity.  (The folded cell's grid velocity, up to 2.9 m/s on the axis
    # in 5.2, stalled the next Newton solve.)  Elsewhere the located value stands.
    a_nodes = np.concatenate([mo.points, mo.midpoints])
    hit, node = _unmoved_nodes(np.concatenate([P_aux, mid_aux]), a_nodes if carried is None else carried,
                               x_new[rest])
    folded = ~np.any(cn_old[cell[hit], :6] == node[:, None], axis=1)
    hit, node = hit[folded], node[folded]
    u_r, g_r = _interpolate(cell, xi, cn_old, u_old, old_coords, unchanged, x_new[rest],
                            float(dt))
    u_r[hit], g_r[hit] = u_old[node], (x_new[rest[hit]] - a_nodes[node]) / dt
    u_new = np.empty((len(x_new), u_old.shape[1]))
    u_grid = np.zeros((len(x_new), 2))
    u_new[copy_new] = u_old[copy_old]
    if moved:
        u_grid[copy_new] = (x_new[copy_new] - mo.node_coords()[copy_old]) / dt
    u_new[rest] = u_r
    u_grid[rest] = g_r
    return u_new, u_grid


def _unmoved_nodes(b_nodes: np.ndarray, c_nodes: np.ndarray, x_new: np.ndarray):
    """(nodes of M**, nodes of M*) pairs where a node of M** lies exactly on a geometry
    node of B that γ^f did not move (``b_nodes`` equal to ``c_nodes``, where the base's
    motion alone takes the nodes of M*: rows of M*'s node numbering; §4.6)."""
    still = np.flatnonzero(np.all(b_nodes == c_nodes, axis=1))
    key = c_nodes[still, 0] + 1j * c_nodes[still, 1]
    order = np.argsort(key)
    key, still = key[order], still[order]
    q = x_new[:, 0] + 1j * x_new[:, 1]
    i = np.minimum(np.searchsorted(key, q), max(len(key) - 1, 0))
    hit = np.flatnonzero(key[i] == q) if len(key) else np.zeros(0, np.int64)
    return hit, still[i[hit]]
