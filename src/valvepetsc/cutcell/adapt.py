"""Cut the base fluid mesh along γ^s: the adapted mesh of §4.1.1–4.1.3.

``adapt(base, curves, eps_hat)`` intersects the base edges with γ^s, applies the ε̂ rule
(see :mod:`valvepetsc.cutcell.intersect`), splits the cut triangles
(:mod:`~valvepetsc.cutcell.split`), collects γ^f (Eq. 16) as one ordered chain per curve,
smooths a band around it (Eq. 17, :mod:`~valvepetsc.cutcell.smooth`) and curves the γ^f
edges by projecting their midside nodes onto γ^s along the edge normal (§4.1.3).

γ^f is built from the γ^s points in curve order: the vertices lying on γ^s (moved by
the ε̂ rule or hit exactly) and the new nodes, sorted by their curve parameter; each
consecutive pair lies on one base triangle, and the split of that triangle is required
to contain the chord joining them.  Chain edge ``i`` of curve ``c`` joins
``gamma_f_vertices[c][i]`` and ``gamma_f_vertices[c][i + 1]`` (wrapping for closed
curves); an entry −1 in ``gamma_f_edges`` would mark a pair with no edge between them
(counted in ``n_chain_breaks``; none for curves resolved by the mesh).

**Several curves** (leaflets, issue 13) are cut one after the other, each into the mesh
the ones before it left (:func:`_cut_curve`); smoothing, curving and the free ends come
once, after the last.  The vertices on earlier curves are locked (no ε̂ shift moves them)
and their γ^f edges are never cut again, so a later curve closer than an element to an
earlier one is still cut (thin cells between the two, the fluid film between two
leaflets).  Where the two meet — touching, crossing by round-off, tips meeting — a
vertex of the earlier curve within ``MERGE_TOL`` × its longest edge of the later one
(plus how far the earlier curve bulges from its chords there, up to ``SAG_CAP`` × that
edge) lies on both (a *shared* vertex: at its place on the earlier curve, within that
reach of the later), and the later curve's crossings next to it are dropped.  Consecutive
shared vertices are joined by the earlier curve's γ^f edge: the two chains then run along
one chain of edges, flagged in ``gamma_f_shared`` for the later curve, so that the
coupling ties that stretch to one curve only (the fluid between the leaflets is squeezed
out; the other leaflet is held there by the leaflet–leaflet contact, not the fluid).  A
curve end within the reach of a shared chain end is that vertex (two tips meeting).
Limit, measured on the synthetic pairs of ``tests/unit/test_cutcell_pair.py``: a curve
end just beyond the reach of the other curve (within 2 × ``MERGE_TOL`` h) may stay a
free end; curves bending on the scale of an element (radius ≲ 2 h) closer than their
chords' bulge may break γ^f (``n_chain_breaks``, the time loop then retries the step).

Deterministic: no hashing, sorts are stable, the kernels run sequentially, so every MPI
rank builds the same mesh from the same input.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from functools import cached_property
from types import MappingProxyType
from typing import NamedTuple

import numpy as np

from valvepetsc.cutcell.curve import Curve, CutCellError, _line_roots, _segment_bboxes
from valvepetsc.cutcell.ends import follow, insert_end
from valvepetsc.cutcell.intersect import (MERGE_TOL, NEAR_TOL, apply_eps_rule, merge_corners, merge_hits,
                                         vertex_kinds)
from valvepetsc.cutcell.locate import Locator
from valvepetsc.cutcell.smooth import SmoothingOptions, layers_from, smooth, vertex_graph
from valvepetsc.cutcell.split import NCAND, TEMPLATES, split_triangles
from valvepetsc.mesh import TriMesh, build_edges

DEFAULT_SMOOTHING = SmoothingOptions()


@dataclass(frozen=True)
class FreeEnd:
    """An end of an open γ^s not reached by γ^f (§4.2, last paragraph).

    The uncoupled piece runs on curve ``curve`` from ``(segment0, s0)`` to
    ``(segment1, s1)`` (increasing parameter); ``vertex`` is the γ^f vertex where it
    meets γ^f, ``point`` the curve end and ``triangle`` the adapted triangle holding it
    (−1 outside the fluid, see ``allow_outside``).  A curve meeting no fluid edge gives
    one entry for the whole curve (``at_start``, ``vertex = −1``, point = its start).
    """

    curve: int
    at_start: bool
    vertex: int
    segment0: int
    s0: float
    segment1: int
    s1: float
    point: tuple[float, float]
    triangle: int


@dataclass(frozen=True, eq=False)
class AdaptedMesh:
    """The fluid mesh cut along γ^s, with γ^f and the maps back to the base mesh.

    Attributes
    ----------
    mesh : the adapted :class:`TriMesh` (γ^f edges curved if ``curved``).
    base : the base mesh it was cut from; curves, eps_hat : the input.
    parent : (nt,) base triangle of every triangle; child_ptr : (nt_base + 1,) children of
        base triangle t are ``child_ptr[t]:child_ptr[t + 1]``.
    node_edge : (nv − nv_base,) base edge split by each new vertex.
    vertex_segment, vertex_s : (nv,) place on γ^s of each vertex (segment local to its
        curve, −1 if the vertex is not on γ^s); vertex_curve : (nv,) its curve or −1 (for
        a shared vertex the curve it lies on, the earlier one).
    gamma_f_vertices, gamma_f_edges : per curve, the ordered chain (see module doc).
    gamma_f_segment, gamma_f_s : per curve, the place on γ^s of each chain vertex.
    gamma_f_mid_segment, gamma_f_mid_s : per curve, the place of each edge's midside node.
    free_ends : the uncoupled end pieces of open curves.
    shift_edges, shift_vertices, shift_eps : the ε̂ shifts made (base edge, base vertex, ε).
    cut_edges, cut_eps, cut_action : base edges that got a node, their ε and the reason
        code (:mod:`valvepetsc.cutcell.intersect`).
    n_chain_breaks, chord_misses : diagnostics, zero when γ^f is one chain per curve.
    n_straightened : γ^f edges whose midside node was pulled back off γ^s because the
        projection would fold a neighbouring cell (thin cut cells next to a bulging γ^s).
    gamma_f_shared : per curve, (n_edges,) bool: the chain edge is γ^f of an earlier
        curve too (merged curves, see the module doc); its midside node lies on that one.
    """

    mesh: TriMesh
    base: TriMesh
    curves: tuple
    eps_hat: float
    parent: np.ndarray
    child_ptr: np.ndarray
    node_edge: np.ndarray
    vertex_segment: np.ndarray
    vertex_s: np.ndarray
    vertex_curve: np.ndarray
    gamma_f_vertices: tuple
    gamma_f_edges: tuple
    gamma_f_segment: tuple
    gamma_f_s: tuple
    gamma_f_mid_segment: tuple
    gamma_f_mid_s: tuple
    free_ends: tuple
    shift_edges: np.ndarray
    shift_vertices: np.ndarray
    shift_eps: np.ndarray
    cut_edges: np.ndarray
    cut_eps: np.ndarray
    cut_action: np.ndarray
    n_chain_breaks: int
    chord_misses: int
    n_straightened: int = 0
    gamma_f_shared: tuple = ()

    @property
    def n_triangles(self) -> int:
        return self.mesh.nt

    @property
    def n_coupling_edges(self) -> int:
        return int(sum(int(np.sum(e >= 0)) for e in self.gamma_f_edges))

    def gamma_f_nodes(self) -> np.ndarray:
        """Sorted P2+ node numbers on γ^f: chain vertices and midside nodes of chain edges."""
        nv = self.mesh.nv
        parts = [np.asarray(v, np.int64) for v in self.gamma_f_vertices]
        parts += [nv + np.asarray(e[e >= 0], np.int64) for e in self.gamma_f_edges]
        return np.unique(np.concatenate(parts)) if parts else np.zeros(0, np.int64)

    def edge_places(self, curve: int, xi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Places on γ^s of points ``xi`` ∈ [0, 1] along every chain edge of ``curve``.

        The curve parameter is interpolated linearly between the edge's two ends (our
        reading of the coupling, DESIGN "Points where the paper is terse").  Returns
        (segment, s), each (n_edges, len(xi)), segments local to the curve.
        """
        c = self.curves[curve]
        m = c.n_segments
        tau = self.gamma_f_segment[curve] + self.gamma_f_s[curve]
        n_e = len(self.gamma_f_edges[curve])
        t0 = tau[:n_e]
        t1 = np.roll(tau, -1)[:n_e] if c.closed else tau[1 : n_e + 1]
        if c.closed:
            t1 = np.where(t1 < t0, t1 + m, t1)
        xi = np.asarray(xi, dtype=np.float64)
        t = t0[:, None] + (t1 - t0)[:, None] * xi[None, :]
        if c.closed:
            t = np.mod(t, m)
        seg = np.minimum(np.floor(t).astype(np.int64), m - 1)
        return seg, t - seg


class _BaseData:
    """Per-mesh tables of the mesh a curve is cut from, kept while the base mesh lives."""

    def __init__(self, base: TriMesh):
        T, E = base.triangles, base.edges
        nv = base.nv
        self.mesh = base
        self.nmax = nv + 8 * base.ne + 16
        cnt = np.bincount(base.tri_edges.ravel(), minlength=base.ne)
        self.ebound = cnt == 1
        self.vkind = vertex_kinds(base.points, E, self.ebound, base.edge_tags, nv)
        self.tptr, self.tidx, self.nptr, self.nidx = vertex_graph(T, E, nv)
        p = base.points[T]
        self.area2 = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (
            p[:, 2, 0] - p[:, 0, 0]
        ) * (p[:, 1, 1] - p[:, 0, 1])
        e2t = np.full((base.ne, 2), -1, dtype=np.int64)
        flat = base.tri_edges.ravel()
        order = np.argsort(flat, kind="stable")
        tri_of = order // 3
        first = np.ones(len(flat), bool)
        first[1:] = flat[order][1:] != flat[order][:-1]
        e2t[flat[order][first], 0] = tri_of[first]
        e2t[flat[order][~first], 1] = tri_of[~first]
        self.e2t = e2t
        self.ekeys = E[:, 0] * self.nmax + E[:, 1]  # sorted: build_edges uses np.unique
        length = np.linalg.norm(base.points[E[:, 1]] - base.points[E[:, 0]], axis=1)
        self.hmax = np.zeros(nv)  # the mesh size at a vertex: its longest edge
        np.maximum.at(self.hmax, E[:, 0], length)
        np.maximum.at(self.hmax, E[:, 1], length)

    @cached_property
    def locator(self) -> Locator:
        return Locator(self.mesh.cell_coords())


_BASE_CACHE: "weakref.WeakKeyDictionary[TriMesh, _BaseData]" = weakref.WeakKeyDictionary()


def _base_data(base: TriMesh) -> _BaseData:
    d = _BASE_CACHE.get(base)
    if d is None:
        d = _BaseData(base)
        _BASE_CACHE[base] = d
    return d


def base_locator(base: TriMesh) -> Locator:
    """The point locator of the base mesh ``base``, built once while it lives (the cut
    builds it for the curves' free ends; the §4.6 map of a moving base asks again)."""
    return _base_data(base).locator


def _eval_many(S, g, s):
    s = s[:, None]
    p0, p1, p2 = S[g, 0], S[g, 1], S[g, 2]
    return p0 * ((1 - s) * (1 - 2 * s)) + p1 * (4 * s * (1 - s)) + p2 * (s * (2 * s - 1))


def _validate(base: TriMesh, bd: _BaseData, curves, eps_hat: float, allow_outside: bool) -> None:
    if not (0.0 < eps_hat <= 0.5) or not np.isfinite(eps_hat):
        raise CutCellError(f"eps_hat must lie in (0, 0.5], got {eps_hat!r}")
    for i, c in enumerate(curves):
        if not isinstance(c, Curve):
            raise CutCellError(f"curve {i} is a {type(c).__name__}, expected Curve")
        if c.self_intersects():
            raise CutCellError(f"curve {i} intersects itself")
        if allow_outside:
            continue
        s = np.linspace(0.0, 1.0, 9)
        k = np.arange(c.n_segments)
        pts = c.evaluate(np.repeat(k, len(s)), np.tile(s, len(k)))
        _, _, found = bd.locator.locate(pts, tol=1e-9)
        if not np.all(found):
            x = pts[np.flatnonzero(~found)[0]]
            raise CutCellError(
                f"curve {i} leaves the fluid domain near ({x[0]:.6g}, {x[1]:.6g})"
            )


def adapt(
    base: TriMesh,
    curves: Curve | list[Curve] | tuple[Curve, ...],
    eps_hat: float,
    smoothing: SmoothingOptions | None = DEFAULT_SMOOTHING,
    *,
    curved: bool = True,
    min_area_ratio: float = 0.1,
    max_pass: int = 8,
    allow_outside: bool = False,
    ends: str = "cut",
    chords: str = "cut",
) -> AdaptedMesh:
    """Cut ``base`` along the curves γ^s and return the adapted mesh (§4.1.1–4.1.3).

    Parameters
    ----------
    base : the base fluid triangulation (straight or curved boundary edges).
    curves : γ^s, one :class:`Curve` or several (open or closed), cut in this order; a
        curve within ``MERGE_TOL`` of an earlier one shares its γ^f there (see the
        module doc).
    eps_hat : ε̂ ∈ (0, 0.5]: cuts within ε̂·length of an end move that end (Fig. 3);
        0.5 is allowed (Fig. 4c: every cut moves a vertex where the rule permits).
    smoothing : Eq. 17 options, ``None`` for no smoothing.
    curved : project the γ^f midside nodes onto γ^s (§4.1.3); ``False`` keeps them
        straight.
    min_area_ratio : an ε̂ shift may not leave a triangle with less of its base area.
    max_pass : limit on the intersect–shift passes.
    allow_outside : accept a curve that pokes through a wall (a solid penetrating a
        wall away from its contact surface, §5.1): its pieces outside the fluid stay
        uncoupled, γ^f ends on the wall there (chain pairs across the outside piece get
        an edge only if a wall edge joins them, else −1); a free end outside the fluid
        has ``triangle = −1``.
    ends : ``"vertex"``: an open curve's ends inside the fluid become mesh vertices, the
        cells around them moving with them, and γ^f reaches them
        (:mod:`valvepetsc.cutcell.ends`); ``"cut"``: the paper's cut only, the last piece
        stays a free end (§4.2).
    chords : ``"keep"``: a base edge whose two ends lie on γ^s (hit or moved there by ε̂)
        and which γ^s follows within ``NEAR_TOL`` × its length in between is not cut
        inside: it is a γ^f edge as it stands (:func:`_keep_chords`); ``"cut"``: it is
        cut where γ^s crosses it, a place set by round-off when γ^s is straight there.

    Raises
    ------
    CutCellError
        ε̂ outside (0, 0.5], a curve leaving the fluid domain (unless ``allow_outside``)
        or crossing itself.
    """
    curves = (curves,) if isinstance(curves, Curve) else tuple(curves)
    if not curves:
        raise CutCellError("no curve given")
    bd = _base_data(base)
    _validate(base, bd, curves, float(eps_hat), allow_outside)
    if ends not in ("vertex", "cut"):
        raise CutCellError(f"ends must be 'vertex' or 'cut', got {ends!r}")
    if chords not in ("keep", "cut"):
        raise CutCellError(f"chords must be 'keep' or 'cut', got {chords!r}")
    args = (base, bd, curves, float(eps_hat), smoothing, curved, float(min_area_ratio), int(max_pass))
    am = _cut(*args, ends=ends, follow_ends=ends == "vertex", keep_chords=chords == "keep")
    if ends == "vertex" and _min_area_ratio(am) < FOLLOW_FLOOR:
        # the ends inserted into the cut instead; the better of the two kept
        redo = _cut(*args, ends=ends, follow_ends=False, keep_chords=chords == "keep")
        if _min_area_ratio(redo) > _min_area_ratio(am):
            am = redo
    return am


#: a cut whose cells around a moved end (``ends.follow``) fall below this share of their
#: base triangle's area is redone with the ends inserted after the cut
FOLLOW_FLOOR = 1e-3


def _area2(X, tri):
    p = X[tri]
    d1, d2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    return d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]


def _min_area_ratio(am: AdaptedMesh) -> float:
    return float(np.min(_area2(am.mesh.points, am.mesh.triangles)
                        / _area2(am.base.points, am.base.triangles)[am.parent]))


class _Chain(NamedTuple):
    """The γ^s points of one curve in curve order: vertex ids, segments, parameters."""

    ids: np.ndarray
    seg: np.ndarray
    s: np.ndarray


class _Pass(NamedTuple):
    """One curve cut into the mesh of the curves before it."""

    X: np.ndarray  # (nv, 2) positions after the ε̂ shifts, new nodes appended
    tri: np.ndarray  # triangles
    parent: np.ndarray  # triangle of the mesh cut
    cut_e: np.ndarray  # edges of the mesh cut that got the new nodes, in node order
    chain: _Chain
    shifts: tuple  # (edge, vertex, ε) of the ε̂ shifts
    eps: np.ndarray  # ε of each cut edge
    action: np.ndarray  # reason code of each cut edge
    misses: int


def _cut(base, bd, curves, eps_hat, smoothing, curved, min_area_ratio, max_pass, *, ends,
         follow_ends, keep_chords=False):
    """The stages of :func:`adapt` on validated input: each curve cut in turn
    (:func:`_cut_curve`), the ends made vertices, boundary tags, smoothing (Eq. 17),
    curved γ^f edges (§4.1.3) and the free ends."""
    nv0 = base.nv
    X = base.points.copy()
    preset = _follow_ends(X, base, bd, curves) if follow_ends else [()] * len(curves)
    tri, parent = base.triangles, np.arange(base.nt, dtype=np.int64)
    node_edge = np.zeros(0, dtype=np.int64)  # base edge of each vertex ≥ nv0 (−1: none)
    mesh, mbd = base, bd
    passes, locks = [], []
    for ci, c in enumerate(curves):
        if ci > 0:
            mesh = _straight_mesh(X, tri, base, bd, node_edge)
            mbd = _BaseData(mesh)
        locked = np.zeros(len(X), dtype=bool)  # on another curve: no ε̂ shift moves it
        for p in passes:
            locked[p.chain.ids] = True
        for k, pre in enumerate(preset):
            locked[[v for v, _, _ in pre if k != ci]] = True
        barrier = _chain_edges(mesh, [p.chain for p in passes], [curves[k] for k in range(ci)])
        sag = np.zeros(len(X))
        for p, ck in zip(passes, curves):
            _add_sag(sag, X, p.chain, ck)
        reach = MERGE_TOL * mbd.hmax + np.minimum(sag, SAG_CAP * mbd.hmax)
        ps = _cut_curve(mesh, mbd, X, c, preset[ci], locked, barrier, reach, eps_hat,
                        min_area_ratio, max_pass, keep_chords)
        pe = _parent_edges(mesh.edges, nv0, node_edge, bd) if ci > 0 else np.arange(base.ne)
        node_edge = np.concatenate([node_edge, pe[ps.cut_e]])
        X, tri, parent = ps.X, ps.tri, parent[ps.parent]
        locks.append(locked)
        passes.append(ps._replace(cut_e=pe[ps.cut_e],
                                  shifts=(pe[ps.shifts[0]],) + tuple(ps.shifts[1:])))
    chains = [p.chain for p in passes]
    nv = len(X)
    on_curve = np.zeros(nv, dtype=bool)
    for ch in chains:
        on_curve[ch.ids] = True
    if ends == "vertex":
        X, tri, parent, chains = _ends_as_vertices(X, tri, parent, chains, curves, on_curve)
        node_edge = np.concatenate([node_edge, np.full(len(X) - nv, -1, dtype=np.int64)])
        nv = len(X)
    child_ptr = np.searchsorted(parent, np.arange(base.nt + 1)).astype(np.int64)
    edges, tri_edges = build_edges(tri)
    nmax = nv + 1
    keys = edges[:, 0] * nmax + edges[:, 1]

    # boundary tags: unchanged base edges and pieces of split base edges keep theirs
    parent_edge = _parent_edges(edges, nv0, node_edge, bd)
    has = parent_edge >= 0
    tags = np.zeros(len(edges), dtype=np.int64)
    tags[has] = base.edge_tags[parent_edge[has]]

    gamma_v = np.unique(np.concatenate([ch.ids for ch in chains]))
    if smoothing is not None and smoothing.layers > 0 and smoothing.iterations > 0:
        _smooth(X, tri, edges, tri_edges, gamma_v, smoothing)

    # midside nodes: straight, except unchanged base edges (may be curved) and γ^f
    a, b = edges[:, 0], edges[:, 1]
    mid = 0.5 * (X[a] + X[b])
    same = has & (b < nv0)
    same &= np.all(X[np.minimum(a, nv0 - 1)] == base.points[np.minimum(a, nv0 - 1)], axis=1)
    same &= np.all(X[np.minimum(b, nv0 - 1)] == base.points[np.minimum(b, nv0 - 1)], axis=1)
    mid[same] = base.midpoints[parent_edge[same]]

    gf = _gamma_f(X, edges, keys, nmax, mid, curves, chains, curved)
    gv, ge, gseg, gs, gmseg, gms, gshared, curved_e, breaks = gf

    n_straightened = 0
    if curved_e:
        n_straightened = _keep_cells_valid(X, tri, tri_edges, edges, mid, np.asarray(curved_e))
    mesh = TriMesh(X, tri, edges, tri_edges, mid, tags, MappingProxyType(dict(base.tag_names)))
    free = _free_ends(mesh, base, bd, child_ptr, curves, chains)

    # a vertex's place is on the curve it was cut for, not one it was merged into
    vcurve = np.full(nv, -1, dtype=np.int64)
    vseg_local = np.full(nv, -1, dtype=np.int64)
    vs_local = np.zeros(nv)
    for ci, (ids, lk, ls) in enumerate(chains):
        lock = locks[ci]
        own = ~lock[np.minimum(ids, len(lock) - 1)] | (ids >= len(lock))
        vcurve[ids[own]], vseg_local[ids[own]], vs_local[ids[own]] = ci, lk[own], ls[own]
    cat = np.concatenate
    return AdaptedMesh(
        mesh=mesh, base=base, curves=curves, eps_hat=eps_hat, parent=parent,
        child_ptr=child_ptr, node_edge=node_edge.copy(), vertex_segment=vseg_local,
        vertex_s=vs_local, vertex_curve=vcurve, gamma_f_vertices=tuple(gv),
        gamma_f_edges=tuple(ge), gamma_f_segment=tuple(gseg), gamma_f_s=tuple(gs),
        gamma_f_mid_segment=tuple(gmseg), gamma_f_mid_s=tuple(gms), free_ends=tuple(free),
        shift_edges=cat([p.shifts[0] for p in passes]),
        shift_vertices=cat([p.shifts[1] for p in passes]),
        shift_eps=cat([p.shifts[2] for p in passes]),
        cut_edges=cat([p.cut_e for p in passes]), cut_eps=cat([p.eps for p in passes]),
        cut_action=cat([p.action for p in passes]),
        n_chain_breaks=int(breaks), chord_misses=int(sum(p.misses for p in passes)),
        n_straightened=int(n_straightened), gamma_f_shared=tuple(gshared),
    )


def _gamma_f(X, edges, keys, nmax, mid, curves, chains, curved):
    """γ^f of every curve: the edges joining consecutive chain points (−1: a break), the
    places of their midside nodes on γ^s, projected there (in place on ``mid``) if
    ``curved`` (§4.1.3), and which edges an earlier curve's γ^f holds already (shared:
    merged curves; curved for the earlier curve only)."""
    gv, ge, gseg, gs, gmseg, gms, gshared = [], [], [], [], [], [], []
    curved_e = []
    breaks = 0
    taken = np.zeros(len(edges), dtype=bool)  # γ^f edges of earlier curves
    for ci, c in enumerate(curves):
        ids, lk, ls = chains[ci]
        npair = len(ids) if (c.closed and len(ids) > 2) else max(len(ids) - 1, 0)
        p = ids[:npair]
        q = ids[(np.arange(npair) + 1) % max(len(ids), 1)]
        lo, hi = np.minimum(p, q), np.maximum(p, q)
        k = lo * nmax + hi
        pos = np.minimum(np.searchsorted(keys, k), len(keys) - 1)
        eid = np.where(keys[pos] == k, pos, -1).astype(np.int64)
        breaks += int(np.sum(eid < 0))
        shared = (eid >= 0) & taken[np.maximum(eid, 0)]
        mseg = np.full(npair, -1, dtype=np.int64)
        ms = np.zeros(npair)
        Sc = c.segments
        for i in range(npair):
            if eid[i] < 0:
                continue
            t0 = lk[i] + ls[i]
            t1 = lk[(i + 1) % len(ids)] + ls[(i + 1) % len(ids)]
            if c.closed and t1 <= t0:
                t1 += c.n_segments
            xm, kk, sm = _project_mid(Sc, c.n_segments, c.closed, X[p[i]], X[q[i]], t0, t1)
            mseg[i], ms[i] = kk, sm
            if curved and not shared[i]:
                mid[eid[i]] = xm
                curved_e.append(eid[i])
        taken[eid[eid >= 0]] = True
        gv.append(ids)
        ge.append(eid)
        gseg.append(lk)
        gs.append(ls)
        gmseg.append(mseg)
        gms.append(ms)
        gshared.append(shared)

    return gv, ge, gseg, gs, gmseg, gms, gshared, curved_e, breaks


def _follow_ends(X, base, bd, curves):
    """:func:`valvepetsc.cutcell.ends.follow` for every open end (in place on ``X``):
    per curve the (vertex, segment, s) of its ends that a vertex now sits at."""
    places = [(i, k, s) for i, c in enumerate(curves) if not c.closed
              for k, s in ((0, 0.0), (c.n_segments - 1, 1.0))]
    pts = np.array([curves[i].evaluate(k, s) for i, k, s in places]).reshape(-1, 2)
    w = follow(X, base.triangles, bd.area2, bd.vkind, bd.locator, bd.nptr, bd.nidx, bd.tptr,
               bd.tidx, pts) if places else np.zeros(0, dtype=np.int64)
    out = [[] for _ in curves]
    for (i, k, s), v in zip(places, w):
        if v >= 0:
            out[i].append((int(v), k, s))
    return out


def _chain_edges(mesh, chains, curves):
    """(ne,) whether an edge of ``mesh`` joins consecutive points of one of ``chains``."""
    out = np.zeros(mesh.ne, dtype=bool)
    nmax = mesh.nv + 1
    keys = mesh.edges[:, 0] * nmax + mesh.edges[:, 1]
    for ch, c in zip(chains, curves):
        ids = ch.ids
        if len(ids) < 2:
            continue
        q = np.roll(ids, -1) if (c.closed and len(ids) > 2) else ids[1:]
        p = ids[: len(q)]
        k = np.minimum(p, q) * nmax + np.maximum(p, q)
        pos = np.minimum(np.searchsorted(keys, k), mesh.ne - 1)
        out[pos[keys[pos] == k]] = True
    return out


def _parent_edges(edges, nv0, node_edge, bd):
    """Base edge each edge of a cut mesh lies on (−1 inside a base triangle): base edges,
    and pieces of a split base edge (ends its vertices or nodes on it)."""
    E0 = bd.mesh.edges
    a, b = edges[:, 0], edges[:, 1]
    pe = np.full(len(edges), -1, dtype=np.int64)
    old = np.flatnonzero(b < nv0)
    k = a[old] * bd.nmax + b[old]
    pos = np.minimum(np.searchsorted(bd.ekeys, k), len(bd.ekeys) - 1)
    ok = bd.ekeys[pos] == k
    pe[old[ok]] = pos[ok]
    ne_of = np.concatenate([np.full(nv0, -1, dtype=np.int64), node_edge])
    ea, eb = ne_of[a], ne_of[b]
    half = np.flatnonzero((a < nv0) & (eb >= 0))
    ok = (E0[eb[half], 0] == a[half]) | (E0[eb[half], 1] == a[half])
    pe[half[ok]] = eb[half[ok]]
    both = (a >= nv0) & (ea >= 0) & (ea == eb)
    pe[both] = ea[both]
    return pe


def _straight_mesh(X, tri, base, bd, node_edge):
    """The mesh cut so far as a :class:`TriMesh` with straight edges and base tags."""
    edges, tri_edges = build_edges(tri)
    pe = _parent_edges(edges, base.nv, node_edge, bd)
    tags = np.where(pe >= 0, base.edge_tags[np.maximum(pe, 0)], 0)
    mid = 0.5 * (X[edges[:, 0]] + X[edges[:, 1]])
    return TriMesh(X.copy(), tri, edges, tri_edges, mid, tags,
                   MappingProxyType(dict(base.tag_names)))


#: the bulge of a curve from its γ^f chords counts towards the merge reach up to this
#: share of the mesh size (a later curve is cut against the chords; ~R ≥ 12 h)
SAG_CAP = 10 * MERGE_TOL


def _add_sag(sag, X, chain, c):
    """Raise ``sag`` at each vertex of ``chain`` to how far curve ``c`` bulges from the
    chain's chords there (the chords are what a later curve is cut against)."""
    ids, lk, ls = chain
    n = len(ids) if (c.closed and len(ids) > 2) else max(len(ids) - 1, 0)
    bulge = np.zeros(n)
    for i in range(n):
        j = (i + 1) % len(ids)
        t0, t1 = lk[i] + ls[i], lk[j] + ls[j]
        if c.closed and t1 <= t0:
            t1 += c.n_segments
        xm, _, _ = _project_mid(c.segments, c.n_segments, c.closed, X[ids[i]], X[ids[j]], t0, t1)
        bulge[i] = np.linalg.norm(xm - 0.5 * (X[ids[i]] + X[ids[j]]))
    nxt = (np.arange(n) + 1) % max(len(ids), 1)
    np.maximum.at(sag, ids[:n], bulge)
    np.maximum.at(sag, ids[nxt], bulge)


def _cut_curve(mesh, bd, X, c, preset, locked, barrier, reach, eps_hat, min_area_ratio,
               max_pass, keep_chords=False):
    """Cut ``mesh`` (positions ``X``) along one curve: ε̂ rule, new nodes, split (§4.1.1);
    with ``keep_chords`` no cut inside an edge that γ^s follows (:func:`_keep_chords`);
    no corner of less than ``NEAR_TOL`` cut off at a vertex on γ^s
    (:func:`~valvepetsc.cutcell.intersect.merge_corners`).

    ``preset`` : (vertex, segment, s) of the ends that vertices already sit at;
    ``locked`` : vertices on other curves, each merged into this one within ``reach``
    of it (:func:`~valvepetsc.cutcell.intersect.merge_hits`); ``barrier`` : edges of
    earlier γ^f.
    """
    T0, E0, TE0 = mesh.triangles, mesh.edges, mesh.tri_edges
    nv0, ne0 = len(X), mesh.ne
    S = np.ascontiguousarray(c.segments)
    m = c.n_segments
    sbox = _segment_bboxes(S)
    # places of the open-curve ends (a tip in contact lies on a wall edge)
    end_g = np.zeros(0, dtype=np.int64) if c.closed else np.array([0, m - 1], dtype=np.int64)
    end_s = np.zeros(0) if c.closed else np.array([0.0, 1.0])
    # the segment after each along the curve (stretches of γ^s along an edge)
    seg_next = np.arange(1, m + 1, dtype=np.int64)
    seg_next[m - 1] = 0 if c.closed else -1

    # ε̂ rule: shifts in place on P
    P = X.copy()
    on_seg = np.full(nv0, -1, dtype=np.int64)
    on_s = np.zeros(nv0)
    for v, k, s in preset:
        on_seg[v], on_s[v] = k, s
    merge_hits(P, S, sbox, locked, reach, on_seg, on_s, c.closed)
    cut, tt, sg, ss, action, rec_e, rec_v, rec_t = apply_eps_rule(
        P, T0, E0, S, sbox, eps_hat, bd.vkind, bd.ebound, bd.tptr, bd.tidx, bd.area2,
        float(min_area_ratio), on_seg, on_s, int(max_pass), end_g, end_s, seg_next, locked,
        barrier,
    )
    if keep_chords and not c.closed:
        _keep_chords(cut, sg, ss, E0, S, on_seg, on_s)
    merge_corners(cut, tt, sg, ss, T0, E0, TE0, on_seg, on_s, locked, m, c.closed)
    # vertex hits: snap interior ones exactly onto γ^s (not those on an earlier curve)
    hit = np.flatnonzero(on_seg >= 0)
    snap = hit[(bd.vkind[hit] == 0) & ~locked[hit]]
    if len(snap):
        P[snap] = _eval_many(S, on_seg[snap], on_s[snap])

    # new nodes, numbered in edge order
    cut_e = np.flatnonzero(cut)
    nn = len(cut_e)
    enode = np.full(ne0, -1, dtype=np.int64)
    enode[cut_e] = nv0 + np.arange(nn)
    Xn = _eval_many(S, sg[cut_e], ss[cut_e])
    # nodes on wall edges lie exactly on the wall line
    wb = bd.ebound[cut_e]
    ew = E0[cut_e[wb]]
    Xn[wb] = P[ew[:, 0]] + tt[cut_e[wb], None] * (P[ew[:, 1]] - P[ew[:, 0]])
    Xall = np.concatenate([P, Xn])
    v_seg = np.concatenate([on_seg, sg[cut_e]])
    v_s = np.concatenate([on_s, ss[cut_e]])

    # γ^s points in curve order, chords per triangle
    pts = np.flatnonzero(v_seg >= 0)
    loc, s = v_seg[pts].copy(), v_s[pts].copy()
    # normalise the junction places: (k, 1) → (k + 1, 0); closed (m−1, 1) → (0, 0)
    j = (s >= 1.0) & (loc < m - 1)
    loc[j] += 1
    s[j] = 0.0
    if c.closed:
        j = (s >= 1.0) & (loc == m - 1)
        loc[j] = 0
        s[j] = 0.0
    order = np.lexsort((pts, loc + s))
    ids = pts[order]
    chain = _Chain(ids, loc[order], s[order])
    ch_t, ch_a, ch_b = [], [], []
    npair = len(ids) if (c.closed and len(ids) > 2) else max(len(ids) - 1, 0)
    for i in range(npair):
        p, q = ids[i], ids[(i + 1) % len(ids)]
        tq = _tris_of(q, nv0, bd, enode, cut_e)
        for t in [t for t in _tris_of(p, nv0, bd, enode, cut_e) if t in tq]:
            la = _local(p, t, nv0, T0, TE0, cut_e)
            lb = _local(q, t, nv0, T0, TE0, cut_e)
            if _same_side(la, lb):
                break  # already joined by (a piece of) a triangle edge
            ch_t.append(t)
            ch_a.append(la)
            ch_b.append(lb)
    ch_t = np.asarray(ch_t, dtype=np.int64)
    o = np.argsort(ch_t, kind="stable")
    ch_ptr = np.searchsorted(ch_t[o], np.arange(mesh.nt + 1)).astype(np.int64)
    ch_a = np.asarray(ch_a, dtype=np.int64)[o]
    ch_b = np.asarray(ch_b, dtype=np.int64)[o]
    tri, parent, _, misses = split_triangles(T0, TE0, enode, Xall, ch_ptr, ch_a, ch_b,
                                             TEMPLATES, NCAND)
    return _Pass(Xall, tri, parent, cut_e, chain, (rec_e.copy(), rec_v.copy(), rec_t.copy()),
                 tt[cut_e].copy(), action[cut_e].copy(), int(misses))


def _keep_chords(cut, sg, ss, E, S, on_seg, on_s, samples: int = 8) -> None:
    """Drop (in ``cut``) the cuts inside edges whose two ends lie on the open curve ``S``
    (places ``on_seg``, ``on_s``) with the cut's place between theirs, where the curve
    between them stays within ``NEAR_TOL`` × the edge's length of it: such an edge is a
    chord of γ^s that the curve crosses only by its round-off (5.1's straight leaflet:
    a vertex wandering along the edge from one step to the next, docs/time-steps.md)."""
    e = np.flatnonzero(cut)
    e = e[(on_seg[E[e, 0]] >= 0) & (on_seg[E[e, 1]] >= 0)]
    a, b = E[e, 0], E[e, 1]
    if not len(e):
        return
    ta, tb, tc = on_seg[a] + on_s[a], on_seg[b] + on_s[b], sg[e] + ss[e]
    lo, hi = np.minimum(ta, tb), np.maximum(ta, tb)
    pa, pb = _eval_many(S, on_seg[a], on_s[a]), _eval_many(S, on_seg[b], on_s[b])
    d = pb - pa
    length = np.linalg.norm(d, axis=1)
    m = len(S)
    far = np.zeros(len(e))
    for f in np.linspace(0.0, 1.0, samples + 2)[1:-1]:
        t = lo + f * (hi - lo)
        k = np.minimum(np.floor(t).astype(np.int64), m - 1)
        q = _eval_many(S, k, t - k) - pa
        far = np.maximum(far, np.abs(q[:, 0] * d[:, 1] - q[:, 1] * d[:, 0]) / length)
    cut[e[(lo < tc) & (tc < hi) & (far <= NEAR_TOL * length)]] = False


def _smooth(X, tri, edges, tri_edges, gamma_v, smoothing):
    """Eq. 17 smoothing of the band of ``smoothing.layers`` around γ^f (in place on X)."""
    nv = len(X)
    tptr, tidx, nptr, nidx = vertex_graph(tri, edges, nv)
    layer = layers_from(gamma_v, nptr, nidx, nv, smoothing.layers)
    bvert = np.zeros(nv, dtype=bool)
    cntn = np.bincount(tri_edges.ravel(), minlength=len(edges))
    bvert[edges[cntn == 1].ravel()] = True
    movable = (layer >= 1) & (layer <= smoothing.layers) & ~bvert
    smooth(X, tri, tptr, tidx, nptr, nidx, movable, layer, smoothing.weight_array(),
           smoothing.iterations, smoothing.keep_quality, smoothing.min_area)


def _free_ends(mesh, base, bd, child_ptr, curves, chains):
    """The uncoupled end pieces of the open curves (:class:`FreeEnd`)."""
    free = []
    for ci, c in enumerate(curves):
        if c.closed:
            continue
        ids, lk, ls = chains[ci]
        m = c.n_segments
        tau_c = lk + ls
        ends = []
        if len(ids) == 0 or tau_c[0] > 1e-12:
            ends.append((True, ids[0] if len(ids) else -1, 0, 0.0,
                         (int(lk[0]), float(ls[0])) if len(ids) else (m - 1, 1.0)))
        if len(ids) and tau_c[-1] < m - 1e-12:
            ends.append((False, ids[-1], m - 1, 1.0, (int(lk[-1]), float(ls[-1]))))
        for at_start, vtx, ke, se, (kv, sv) in ends:
            xe = c.evaluate(ke, se)
            tri_end = _find_child(mesh, base, bd, child_ptr, xe)
            if at_start:
                seg0, s0, seg1, s1 = 0, 0.0, kv, sv
            else:
                seg0, s0, seg1, s1 = kv, sv, m - 1, 1.0
            free.append(FreeEnd(ci, at_start, int(vtx), int(seg0), float(s0), int(seg1),
                                float(s1), (float(xe[0]), float(xe[1])), int(tri_end)))
    return free


_JAC_X = np.array([[0, 0], [1, 0], [0, 1], [0.5, 0], [0.5, 0.5], [0, 0.5], [1 / 3, 1 / 3],
                   [1 / 6, 1 / 6], [2 / 3, 1 / 6], [1 / 6, 2 / 3]])
JACOBIAN_FLOOR = 0.05


def _keep_cells_valid(X, tri, tri_edges, edges, mid, ce):
    """Pull curved γ^f midside nodes back towards the chord where a cell would fold.

    A cell next to a curved edge must keep det J ≥ JACOBIAN_FLOOR × its straight value at
    the vertices, edge midpoints, centroid and three inner points; the curving of an edge
    failing that is halved (up to five times, then dropped).  Returns how many edges
    ended up not on γ^s.
    """
    from valvepetsc.fem.elements import geometry_jacobian

    target = mid[ce].copy()
    chord = 0.5 * (X[edges[ce, 0]] + X[edges[ce, 1]])
    cells = np.flatnonzero(np.isin(tri_edges, ce).any(axis=1))
    p = X[tri[cells]]
    d1, d2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    a2 = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    f = np.ones(len(ce))
    pos = {int(e): i for i, e in enumerate(ce)}
    for it in range(7):
        coords = np.concatenate([X[tri[cells]], mid[tri_edges[cells]]], axis=1)
        det = np.linalg.det(geometry_jacobian(coords, _JAC_X)).min(axis=1)
        bad = det < JACOBIAN_FLOOR * a2
        if not bad.any():
            break
        hit = np.unique(tri_edges[cells[bad]].ravel())
        idx = np.array([pos[int(e)] for e in hit if int(e) in pos], dtype=np.int64)
        f[idx] = 0.0 if it >= 5 else 0.5 * f[idx]
        mid[ce] = chord + f[:, None] * (target - chord)
    return int(np.sum(f < 1.0))


def _ends_as_vertices(X, tri, parent, chains, curves, on_curve):
    """Each open curve's ends not reached by its chain become chain vertices
    (:func:`valvepetsc.cutcell.ends.insert_end`).  A chain end shared with another curve
    does not move; within ``MERGE_TOL`` of the curve end it stands for it (two tips
    meeting).  Nor does a chain's only vertex (a curve shorter than its cell: the vertex
    that followed one end, which moved onto the other, would leave the first free).  Returns the new positions, triangles, parents and chains."""
    chains = list(chains)
    on = np.asarray(on_curve, dtype=bool)
    shared = np.bincount(np.concatenate([ch.ids for ch in chains]), minlength=len(X)) > 1

    def grow(on, n):
        return np.concatenate([on, np.zeros(n - len(on), dtype=bool)])

    for ci, c in enumerate(curves):
        ids, lk, ls = chains[ci]
        m = c.n_segments
        if c.closed or len(ids) == 0:
            continue
        for at_start in (True, False):
            end = 0 if at_start else -1
            tau = lk[end] + ls[end]
            if (at_start and tau <= 1e-12) or (not at_start and tau >= m - 1e-12):
                continue
            ke, se = (0, 0.0) if at_start else (m - 1, 1.0)
            v = ids[end]
            xe = c.evaluate(ke, se)
            if shared[v] and np.linalg.norm(X[v] - xe) <= MERGE_TOL * _size_at(X, tri, v):
                lk, ls = lk.copy(), ls.copy()
                lk[end], ls[end] = ke, se
                continue
            hold = shared.copy()
            hold[v] |= len(ids) == 1  # the chain's only vertex stands for the other end
            got = insert_end(X, tri, parent, on, v, xe, hold=hold)
            if got is None:
                continue
            X, tri, parent, w, _ = got
            on = grow(on, len(X))
            shared = grow(shared, len(X))
            on[w] = True
            if w == v:  # the chain's end vertex moved onto the end: its new place
                ids, lk, ls = (ids[1:], lk[1:], ls[1:]) if at_start else (ids[:-1], lk[:-1], ls[:-1])
            ids, lk, ls = _extend(ids, lk, ls, w, ke, se, at_start)
        chains[ci] = _Chain(ids, lk, ls)
    return X, tri, parent, chains


def _size_at(X, tri, v):
    """The mesh size at vertex v: its longest edge."""
    t = tri[(tri == v).any(axis=1)]
    return float(np.max(np.linalg.norm(X[t] - X[v], axis=2)))


def _extend(ids, lk, ls, v, k, s, at_start):
    """A chain with vertex v at curve place (k, s) added at its start or end."""
    if at_start:
        return np.r_[v, ids], np.r_[k, lk], np.r_[s, ls]
    return np.r_[ids, v], np.r_[lk, k], np.r_[ls, s]


def _tris_of(p, nv0, bd, enode, cut_e):
    if p < nv0:
        return list(bd.tidx[bd.tptr[p] : bd.tptr[p + 1]])
    return [t for t in bd.e2t[cut_e[p - nv0]] if t >= 0]


def _local(p, t, nv0, T0, TE0, cut_e):
    if p < nv0:
        return int(np.flatnonzero(T0[t] == p)[0])
    return 3 + int(np.flatnonzero(TE0[t] == cut_e[p - nv0])[0])


def _same_side(la, lb):
    """Whether local nodes la, lb lie on one local edge (so an edge piece joins them).

    Vertex n lies on local edges n and n + 2 (mod 3), new node 3 + k on edge k.
    """
    def sides(n):
        return {n, (n + 2) % 3} if n < 3 else {n - 3}
    return bool(sides(la) & sides(lb))


def _project_mid(Sc, m, closed, xp, xq, t0, t1):
    """Midside node of chord xp→xq projected onto γ^s along the chord normal (§4.1.3).

    Searches the segments between the chord's curve parameters t0 < t1; falls back to
    the chord midpoint's closest point on that stretch.
    """
    xm = 0.5 * (xp + xq)
    d = xq - xp
    best = None
    k0, k1 = int(np.floor(t0)), int(np.ceil(t1)) - 1
    k1 = max(k1, k0)
    for kk in range(k0, k1 + 1):
        k = kk % m if closed else min(kk, m - 1)
        n, r0, r1 = _line_roots(Sc, k, xm[0], xm[1], d[0], d[1])
        for r in ((r0, r1)[:n] if n > 0 else ()):
            tk = kk + r
            if tk < t0 - 1e-12 or tk > t1 + 1e-12:
                continue
            x = _seg_point(Sc, k, r)
            dist = float(np.hypot(*(x - xm)))
            if best is None or dist < best[0]:
                best = (dist, x, k, r)
    if best is None:
        tm = 0.5 * (t0 + t1)
        k = int(min(np.floor(tm), k1)) % m if closed else int(min(np.floor(tm), m - 1))
        r = float(tm - np.floor(tm)) if np.floor(tm) <= k1 else 1.0
        return _seg_point(Sc, k, r), k, r
    return best[1], best[2], best[3]


def _seg_point(Sc, k, s):
    p0, p1, p2 = Sc[k]
    return p0 * ((1 - s) * (1 - 2 * s)) + p1 * (4 * s * (1 - s)) + p2 * (s * (2 * s - 1))


def _find_child(mesh, base, bd, child_ptr, x):
    cell, _, found = bd.locator.locate(np.asarray(x)[None, :], tol=1e-9)
    t = int(cell[0])
    if t < 0 or not found[0]:
        return -1
    best, bt = -np.inf, -1
    for c in range(child_ptr[t], child_ptr[t + 1]):
        p = mesh.points[mesh.triangles[c]]
        d1, d2 = p[1] - p[0], p[2] - p[0]
        det = d1[0] * d2[1] - d1[1] * d2[0]
        r = np.asarray(x) - p[0]
        l1 = (d2[1] * r[0] - d2[0] * r[1]) / det
        l2 = (-d1[1] * r[0] + d1[0] * r[1]) / det
        mn = min(l1, l2, 1 - l1 - l2)
        if mn > best:
            best, bt = mn, c
    return bt
