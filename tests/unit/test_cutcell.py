"""Cut-cell adapter (§4.1.1–4.1.3, §4.2): invariants, Fig. 4, the §5.1 counts, bad input."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from valvepetsc.cutcell import Curve, CutCellError, SmoothingOptions, adapt
from valvepetsc.cutcell.adapt import _JAC_X, JACOBIAN_FLOOR
from valvepetsc.cutcell.intersect import NEAR_TOL, NODE, NODE_LOCKED, NODE_SHAPE, NODE_WALL
from valvepetsc.fem.elements import geometry_jacobian
from valvepetsc.cutcell.testing import (closed_curve, leaflet_along_wall, leaflet_to_wall,
                                        open_curve, rect_mesh)

# every adapted triangle keeps at least this fraction of its base (parent) triangle's
# area; the ε̂ shifts are limited to 10 % (min_area_ratio), new nodes lie at ε ≥ ε̂ or
# next to a vertex already on γ^s, which gives thinner children only for curves that
# graze a vertex
AREA_FLOOR = 1e-4

BASE = rect_mesh(16, 16, jitter=0.25, seed=3)
H = 1.0 / 16


def maxabs(x):
    x = np.asarray(x)
    return float(np.abs(x).max()) if x.size else 0.0


def areas(mesh):
    p = mesh.points[mesh.triangles]
    d1, d2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    return 0.5 * (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])


def min_angle(mesh):
    p = mesh.points[mesh.triangles]
    ang = []
    for i in range(3):
        u = p[:, (i + 1) % 3] - p[:, i]
        v = p[:, (i + 2) % 3] - p[:, i]
        c = np.sum(u * v, 1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)
        ang.append(np.degrees(np.arccos(np.clip(c, -1, 1))))
    return float(np.min(ang))


def check_invariants(base, am, eps_hat, smoothed, area_floor=AREA_FLOOR, ends="cut"):
    """The adapted mesh's invariants; with ``ends="vertex"`` the counts of the paper's cut
    (children per cut triangle, vertices moved only by ε̂) give way to the end vertices."""
    m = am.mesh
    # conforming: every edge in one (boundary) or two triangles; boundary = tagged
    cnt = np.bincount(m.tri_edges.ravel(), minlength=m.ne)
    assert set(np.unique(cnt)) <= {1, 2}
    assert np.all((cnt == 1) == (m.edge_tags > 0))
    assert m.nv - m.ne + m.nt == base.nv - base.ne + base.nt  # Euler characteristic
    # boundary parts keep their tags and lengths
    for name, tid in base.tag_names.items():
        lb = np.linalg.norm(np.diff(base.points[base.edges[base.edge_tags == tid]], axis=1), axis=2).sum()
        la = np.linalg.norm(np.diff(m.points[m.edges[m.edge_tags == tid]], axis=1), axis=2).sum()
        assert la == pytest.approx(lb, rel=1e-12), name
    # area: preserved, positive above the floor
    a, a0 = areas(m), areas(base)
    assert a.sum() == pytest.approx(a0.sum(), rel=1e-12)
    assert np.all(a >= area_floor * a0[am.parent])
    assert np.array_equal(am.child_ptr, np.searchsorted(am.parent, np.arange(base.nt + 1)))
    if ends == "vertex":
        check_ends(am)
        return check_gamma_f(am)
    # counts: a triangle with c cut edges becomes c + 1
    ncut = np.zeros(base.ne, int)
    ncut[am.cut_edges] = 1
    per_tri = ncut[base.tri_edges].sum(axis=1)
    assert np.array_equal(np.diff(am.child_ptr), per_tri + 1)
    assert m.nt == base.nt + per_tri.sum()
    assert m.nv == base.nv + len(am.cut_edges)
    assert np.array_equal(am.parent, np.repeat(np.arange(base.nt), per_tri + 1))
    # ε̂ rule for every cut edge; no vertex moved twice
    assert len(np.unique(am.shift_vertices)) == len(am.shift_vertices)
    E = base.edges
    for e, v, eps in zip(am.shift_edges, am.shift_vertices, am.shift_eps):
        assert (v == E[e, 0] and eps < eps_hat) or (v == E[e, 1] and eps > 1 - eps_hat)
    for e, eps, act in zip(am.cut_edges, am.cut_eps, am.cut_action):
        if act == NODE:
            assert eps_hat <= eps <= 1 - eps_hat
        else:
            assert eps < eps_hat or eps > 1 - eps_hat
            near = E[e, 0] if eps < eps_hat else E[e, 1]
            if act == NODE_LOCKED:
                assert am.vertex_segment[near] >= 0
            elif act == NODE_WALL:
                assert np.any(base.edges[base.edge_tags > 0] == near)
            else:
                assert act == NODE_SHAPE
    if not smoothed:
        moved = np.flatnonzero(np.any(m.points[: base.nv] != base.points, axis=1))
        hits = np.flatnonzero(am.vertex_segment[: base.nv] >= 0)
        assert set(moved) <= set(am.shift_vertices) | set(hits)
        dist = np.linalg.norm(m.points[: base.nv][moved] - base.points[moved], axis=1)
        assert np.all(dist <= 0.5 * H * 2)
    check_gamma_f(am)


def check_ends(am):
    """Open curves inside the domain: γ^f runs from end to end, the ends are vertices."""
    m = am.mesh
    assert am.free_ends == ()
    for ci, c in enumerate(am.curves):
        if c.closed:
            continue
        v = am.gamma_f_vertices[ci]
        assert maxabs(m.points[v[[0, -1]]] - c.nodes[[0, -1]]) <= 1e-12
        tau = am.gamma_f_segment[ci] + am.gamma_f_s[ci]
        assert tau[0] == 0.0 and tau[-1] == c.n_segments


def check_gamma_f(am):
    """γ^f on γ^s, one ordered chain per curve, midside nodes on γ^s along the normal."""
    m = am.mesh
    assert am.n_chain_breaks == 0
    n_off = 0
    for ci, c in enumerate(am.curves):
        v, e = am.gamma_f_vertices[ci], am.gamma_f_edges[ci]
        x = c.evaluate(am.gamma_f_segment[ci], am.gamma_f_s[ci])
        assert maxabs(m.points[v] - x) <= 1e-12
        tau = am.gamma_f_segment[ci] + am.gamma_f_s[ci]
        assert np.all(np.diff(tau) > 0)
        assert len(e) == (len(v) if c.closed else max(len(v) - 1, 0))
        assert np.all(e >= 0)
        w = np.roll(v, -1)[: len(e)]
        assert np.array_equal(np.sort(m.edges[e], axis=1), np.sort(np.column_stack([v[: len(e)], w]), axis=1))
        xm = c.evaluate(am.gamma_f_mid_segment[ci], am.gamma_f_mid_s[ci])
        off_curve = np.linalg.norm(m.midpoints[e] - xm, axis=1) > 1e-12
        n_off += int(off_curve.sum())
        chord = m.points[w] - m.points[v[: len(e)]]
        off = m.midpoints[e] - 0.5 * (m.points[w] + m.points[v[: len(e)]])
        assert maxabs(np.sum(chord * off, 1)) <= 1e-9 * H * H
    assert am.n_coupling_edges == sum(len(e) for e in am.gamma_f_edges)
    # curved midside nodes lie on γ^s unless pulled back to keep a cell unfolded
    assert n_off <= am.n_straightened
    det = np.linalg.det(geometry_jacobian(m.cell_coords(), _JAC_X)).min(axis=1)
    assert np.all(det >= JACOBIAN_FLOOR * 2 * areas(m) * (1 - 1e-9))


def min_curvature_radius(c):
    """Smallest radius of curvature of a curve (per segment x'' = 2b is constant)."""
    S = c.segments
    b = 2.0 * (S[:, 0] - 2.0 * S[:, 1] + S[:, 2])
    s = np.linspace(0, 1, 9)
    k = np.arange(c.n_segments)
    t = c.tangent(k[:, None], s[None, :])
    cross = np.abs(t[..., 0] * b[:, None, 1] - t[..., 1] * b[:, None, 0])
    kappa = cross / np.linalg.norm(t, axis=-1) ** 3
    return 1.0 / max(kappa.max(), 1e-300)


def resolved(c):
    """γ^s resolved by the base mesh: curvature radius at least the mesh size h.

    Below that a curve can cross one edge twice within one triangle; the paper keeps
    one of the two intersections, and γ^f may then break into pieces.
    """
    return min_curvature_radius(c) >= H


open_curves = st.builds(
    lambda ax, ay, ang, length, amp, waves, nseg: open_curve(
        (ax, ay), (ax + length * np.cos(ang), ay + length * np.sin(ang)), amp * length, waves, nseg
    ),
    st.floats(0.25, 0.75), st.floats(0.25, 0.75), st.floats(0, 2 * np.pi),
    st.floats(0.05, 0.6), st.floats(-0.15, 0.15), st.integers(1, 2), st.integers(3, 30),
).filter(lambda c: np.all((c.nodes > 0.05) & (c.nodes < 0.95)) and resolved(c))

# loops narrower than ~3 cells can pass twice through one fan of triangles, crossing
# edges twice (one intersection kept): the smallest half-width is kept ≥ 1.5 h
closed_curves = st.builds(
    lambda cx, cy, r, d, w, ph, n, asp: closed_curve((cx, cy), r, d, w, ph, n, asp),
    st.floats(0.4, 0.6), st.floats(0.4, 0.6), st.floats(0.1, 0.3), st.floats(0, 0.2),
    st.integers(2, 4), st.floats(0, 2 * np.pi), st.integers(8, 40), st.floats(0.6, 1.0),
).filter(lambda c: resolved(c) and np.ptp(c.nodes, axis=0).min() >= 3 * H)

# the profile's number of examples (100; tests/conftest.py's "search" profile: 3000)
FAST = settings(deadline=None, suppress_health_check=[HealthCheck.filter_too_much])


@FAST
@given(open_curves, st.floats(0.05, 0.5))
def test_open_curves_invariants(curve, eps_hat):
    am = adapt(BASE, curve, eps_hat, smoothing=None)
    check_invariants(BASE, am, eps_hat, smoothed=False)
    # γ^s ends inside the domain: both ends either γ^f vertices or reported as free
    assert len(am.free_ends) <= 2
    for fe in am.free_ends:
        t = am.mesh.points[am.mesh.triangles[fe.triangle]]
        assert fe.triangle >= 0 and np.linalg.norm(t.mean(0) - fe.point) < 2 * H


# a curve shorter than its cell, crossing no edge: the vertex that followed its start
# moved on to its end, which left the start free
SHORT = (0.75, 0.75), 0.0547, 0.6875


@FAST
@given(open_curves, st.floats(0.05, 0.49))
@example(open_curve(SHORT[0], np.add(SHORT[0], SHORT[1] * np.array([np.cos(SHORT[2]), np.sin(SHORT[2])])),
                    0.0, 1, 3), 0.25)
def test_open_curve_ends_become_vertices(curve, eps_hat):
    """ends="vertex": both ends of a curve inside the fluid are γ^f vertices (no free end),
    with and without smoothing."""
    for smoothing in (None, SmoothingOptions()):
        am = adapt(BASE, curve, eps_hat, smoothing=smoothing, ends="vertex")
        check_invariants(BASE, am, eps_hat, smoothed=True, ends="vertex")


@FAST
@given(closed_curves, st.floats(0.05, 0.5))
def test_closed_curves_invariants(curve, eps_hat):
    am = adapt(BASE, curve, eps_hat, smoothing=None)
    check_invariants(BASE, am, eps_hat, smoothed=False)
    assert am.free_ends == ()


# draws of test_closed_curves_invariants that failed before merge_corners: ε̂ moves a base
# vertex next to a node where γ^s turns by 21-34° (all but the fourth), or onto γ^s leaving
# it almost along an edge (the fourth), and γ^s then crosses both of the vertex's edges in
# one triangle close to it: a corner child of 1e-6 … 9e-5 of its parent (floor 1e-4)
CORNERS = [
    ((0.4850882750870776, 0.4850882750870776), 0.287109375, 0.115234375, 4, 0.0, 8, 0.6015625),
    ((0.519049315322438, 0.5022040774928548), 0.21768065413582305, 0.14332580913664714, 4,
     0.6967424994571434, 9, 0.865632139938717),
    ((0.46768056327522034, 0.40202317993655645), 0.2854968733149876, 0.11627183587773843, 4,
     4.790423863256403, 10, 0.9574649987157924),
    ((0.4333563543159861, 0.4806380186247409), 0.17184516925760818, 0.12455332268522419, 4,
     6.185433557732873, 9, 0.8721284969944787),
    ((0.5339876389674781, 0.5239142510309804), 0.15301061593471785, 0.19323416281956818, 4,
     5.4181503496555745, 38, 0.958179344586898),
]


@pytest.mark.parametrize("args", CORNERS, ids=range(len(CORNERS)))
def test_corner_cut_next_to_a_vertex_on_the_curve_is_that_vertex(args):
    """Two cuts at a vertex on γ^s cutting off less than NEAR_TOL of a triangle: the nearer
    one, the vertex's neighbour along γ^s, is the vertex (merge_corners), no sliver."""
    c = closed_curve(*args)
    for eps_hat in (0.45, 0.5):
        am = adapt(BASE, c, eps_hat, smoothing=None)
        check_invariants(BASE, am, eps_hat, smoothed=False)
        assert am.free_ends == ()


def test_corner_cut_merged_is_the_one_next_to_the_vertex():
    """γ^s crosses edge v–a at 0.002 of its length from v, then v–b at 0.004, then passes
    through v: the cut next to v along γ^s (on v–b, the farther one) is v, so the corner
    child of 8e-6 goes and γ^f runs along v–a from the cut on it to v."""
    X = BASE.points
    v = np.flatnonzero(np.all(np.abs(X - 0.5) < 0.6 * H, axis=1))[0]
    tri = BASE.triangles[np.flatnonzero((BASE.triangles == v).any(axis=1))[0]]
    i = np.flatnonzero(tri == v)[0]
    a, b = tri[(i + 1) % 3], tri[(i + 2) % 3]
    xa, xb = X[v] + 0.002 * (X[a] - X[v]), X[v] + 0.004 * (X[b] - X[v])
    u = (xa - xb) / np.linalg.norm(xa - xb)
    out = (X[a] - X[v]) / np.linalg.norm(X[a] - X[v]) + (X[b] - X[v]) / np.linalg.norm(X[b] - X[v])
    c = Curve.from_polyline([xa + 0.25 * u, xb - 0.5 * np.linalg.norm(xa - xb) * u, X[v],
                             X[v] - 0.25 * out / np.linalg.norm(out)])
    for eps_hat in (0.05, 0.2):
        am = adapt(BASE, c, eps_hat, smoothing=None)
        check_invariants(BASE, am, eps_hat, smoothed=False)
        cut_at = BASE.edges[am.cut_edges]
        assert np.any(np.all(np.sort(cut_at, axis=1) == np.sort([v, a]), axis=1))
        assert not np.any(np.all(np.sort(cut_at, axis=1) == np.sort([v, b]), axis=1))


@settings(max_examples=50, deadline=None)
@given(st.one_of(open_curves, closed_curves), st.floats(0.1, 0.5))
def test_invariants_with_smoothing(curve, eps_hat):
    check_invariants(BASE, adapt(BASE, curve, eps_hat), eps_hat, smoothed=True)


def test_deterministic():
    c = closed_curve((0.5, 0.5), 0.27, 0.1, 3, 0.3, 24)
    a, b = adapt(BASE, c, 0.2), adapt(BASE, c, 0.2)
    assert np.array_equal(a.mesh.points, b.mesh.points)
    assert np.array_equal(a.mesh.triangles, b.mesh.triangles)
    assert np.array_equal(a.mesh.midpoints, b.mesh.midpoints)
    assert np.array_equal(a.gamma_f_edges[0], b.gamma_f_edges[0])


def test_fig4_small_eps_hat_makes_more_elements():
    """Fig. 4: ε̂ = 0.2 adds more triangles than ε̂ = 0.5, which gives better shapes."""
    c = open_curve((0.1, 0.3), (0.9, 0.6), 0.08, 1, 20)
    a2, a5 = adapt(BASE, c, 0.2, smoothing=None), adapt(BASE, c, 0.5, smoothing=None)
    print(f"Fig. 4: base {BASE.nt}, ε̂=0.2 → {a2.n_triangles} (min angle {min_angle(a2.mesh):.1f}°), "
          f"ε̂=0.5 → {a5.n_triangles} (min angle {min_angle(a5.mesh):.1f}°)")
    assert a2.n_triangles > a5.n_triangles > BASE.nt - 1
    assert min_angle(a5.mesh) > min_angle(a2.mesh)


def test_curve_through_a_vertex_exactly():
    v = np.flatnonzero(np.all(np.abs(BASE.points - 0.5) < 0.6 * H, axis=1))[0]
    x = BASE.points[v]
    c = Curve.from_polyline([x - [0.3, 0.1], x, x + [0.3, 0.12]])
    am = adapt(BASE, c, 0.2, smoothing=None)
    assert v in am.gamma_f_vertices[0] and v not in am.shift_vertices
    assert np.array_equal(am.mesh.points[v], x)
    check_invariants(BASE, am, 0.2, smoothed=False)


def test_two_intersections_on_one_edge():
    """A small loop crosses an edge twice: one intersection is taken, the mesh stays valid."""
    e = np.flatnonzero(BASE.edge_tags == 0)[200]
    a, b = BASE.points[BASE.edges[e]]
    L = np.linalg.norm(b - a)
    c = closed_curve(0.5 * (a + b), 0.3 * L, 0.0, 2, 0.0, 8)
    am = adapt(BASE, c, 0.2, smoothing=None)
    m = am.mesh
    cnt = np.bincount(m.tri_edges.ravel(), minlength=m.ne)
    assert set(np.unique(cnt)) <= {1, 2}
    assert areas(m).sum() == pytest.approx(areas(BASE).sum(), rel=1e-12)
    assert np.all(areas(m) > 0)


def test_contact_tip_on_wall_slides_along_it():
    """γ^s ending on the bottom wall (contact): the wall vertex moves along the wall only."""
    base = rect_mesh(16, 8, lx=1.0, ly=0.5)
    for x_tip in np.linspace(0.41, 0.47, 7):
        c = Curve.from_polyline(np.linspace([0.5, 0.5], [x_tip, 0.0], 11))
        am = adapt(base, c, 0.2, smoothing=None)
        check_invariants(base, am, 0.2, smoothed=False)
        m = am.mesh
        last = am.gamma_f_vertices[0][-1]
        assert np.allclose(m.points[last], [x_tip, 0.0], atol=1e-14, rtol=0)
        assert m.points[last, 1] == 0.0
        bottom = m.edges[m.edge_tags == m.tag("bottom")]
        assert np.all(m.points[bottom.ravel(), 1] == 0.0)
        assert am.free_ends == ()


DATA = Path(__file__).resolve().parents[1] / "data"
# the tip on the wall up to round-off, on either side (contact)
WALL_OFFSETS = [0.0, 1e-27, -1e-27, 1e-15, -1e-15]


def check_tip_on_wall(am, axis=1, wall=0.0):
    """γ^f runs to the curve end, its last vertex on the wall x[axis] = wall, no free end."""
    c = am.curves[0]
    assert am.n_chain_breaks == 0 and am.chord_misses == 0
    assert am.gamma_f_segment[0][-1] == c.n_segments - 1
    assert am.gamma_f_s[0][-1] == 1.0
    last = am.gamma_f_vertices[0][-1]
    assert am.mesh.points[last, axis] == wall
    # the end itself, or a vertex within NEAR_TOL of it taken as the end
    wall_edges = am.base.edges[am.base.edge_tags > 0]
    h = np.linalg.norm(np.diff(am.base.points[wall_edges], axis=1), axis=2).max()
    assert np.linalg.norm(am.mesh.points[last] - c.nodes[-1]) <= NEAR_TOL * h
    assert not [f for f in am.free_ends if not f.at_start]
    assert np.all(am.gamma_f_edges[0] >= 0)


@pytest.mark.parametrize("dy", [None] + WALL_OFFSETS)
def test_contact_tip_on_axis_saved_curve(dy):
    """FSI step with the tip sliding on the axis (tip y = 9.3e-27): γ^f used to stop at
    segment 19, s = 0.07, leaving 0.9 mm of leaflet as a free end the fluid leaked through."""
    pytest.importorskip("gmsh")
    from valvepetsc.cutcell.figure import slab_base

    nodes = np.load(DATA / "curve_tip_on_axis.npy")
    if dy is not None:  # None: as saved, y = 9.3e-27
        nodes[-1, 1] = dy
    base = slab_base()
    am = adapt(base, Curve(nodes), 0.2, SmoothingOptions(layers=2), allow_outside=True)
    check_tip_on_wall(am)
    m = am.mesh
    assert np.all(m.points[m.edges[m.edge_tags == m.tag("axis")].ravel(), 1] == 0.0)


SLAB = rect_mesh(40, 8, lx=0.1, ly=0.02, jitter=0.25, seed=1)
SLAB_WALL_X = np.sort(SLAB.points[SLAB.points[:, 1] == 0.0, 0])


@FAST
@given(st.floats(0.03, 0.07), st.floats(-0.012, 0.012), st.booleans(), st.floats(-0.5, 0.5),
       st.one_of(st.floats(1e-4, 0.02), st.floats(0.02, 1.5)), st.integers(6, 30),
       st.sampled_from(WALL_OFFSETS), st.sampled_from([0.05, 0.2, 0.5]))
def test_contact_tip_on_wall_reaches_it(x0, dx, at_vertex, bend, end_angle, n_seg, dy, eps_hat):
    """Random leaflet-like curves with the tip on the bottom wall (y = 0, ±1e-27, ±1e-15),
    also exactly at a wall vertex and with a last segment nearly tangent to the wall."""
    xt = x0 + dx
    if at_vertex:
        xt = SLAB_WALL_X[np.argmin(np.abs(SLAB_WALL_X - xt))]
    c = leaflet_to_wall((x0, 0.02), (xt, 0.0), bend, end_angle, n_seg)
    assume(np.all(c.nodes[:-1, 1] > 0.0) and np.all(c.nodes[:, 1] <= 0.02))
    assume(not c.self_intersects())
    nodes = c.nodes.copy()
    nodes[-1, 1] = dy
    am = adapt(SLAB, Curve(nodes), eps_hat, SmoothingOptions(layers=2), allow_outside=True)
    check_tip_on_wall(am)
    m = am.mesh
    cnt = np.bincount(m.tri_edges.ravel(), minlength=m.ne)
    assert set(np.unique(cnt)) <= {1, 2}
    assert np.all(areas(m) > 0)
    assert areas(m).sum() == pytest.approx(areas(SLAB).sum(), rel=1e-12)
    assert np.all(m.points[m.edges[m.edge_tags == m.tag("bottom")].ravel(), 1] == 0.0)


def test_contact_tip_at_a_corner():
    """Tip on the axis next to the inlet corner, at the corner, and on the inlet wall."""
    base = rect_mesh(16, 8, lx=1.0, ly=0.5)
    for tip, axis in (([1e-3, 1e-27], 1), ([0.0, 0.0], 1), ([-1e-27, 1e-27], 1),
                      ([0.0, 0.0], 0), ([-1e-27, 1e-27], 0), ([1e-27, 0.1], 0)):
        c = Curve.from_polyline(np.linspace([0.3, 0.5], tip, 9))
        am = adapt(base, c, 0.2, smoothing=None, allow_outside=True)
        check_tip_on_wall(am, axis)
        x = am.mesh.points[am.gamma_f_vertices[0][-1]]
        assert np.allclose(x, tip, rtol=0, atol=1e-15)
        check_invariants(base, am, 0.2, smoothed=False)


def check_wall_stretch(am, x0, x1, tag, wall=0.0):
    """γ^f along a stretch of γ^s lying on the wall y = wall between x0 < x1 (contact).

    No chain break; every wall vertex under the stretch is a γ^f vertex, and chain edges
    with both ends on the wall are pieces of the wall (its Dirichlet edges, Eq. 18).
    """
    m = am.mesh
    v, e = np.asarray(am.gamma_f_vertices[0]), np.asarray(am.gamma_f_edges[0])
    assert am.n_chain_breaks == 0 and am.chord_misses == 0 and np.all(e >= 0)
    bottom = m.edges[m.edge_tags == m.tag(tag)]
    wv = np.unique(bottom.ravel())
    h = np.linalg.norm(np.diff(am.base.points[am.base.edges[am.base.edge_tags > 0]], axis=1),
                       axis=2).max()
    x = m.points[wv, 0]
    under = wv[(x > x0 + NEAR_TOL * h) & (x < x1 - NEAR_TOL * h)]
    assert set(under.tolist()) <= set(v.tolist())
    both = (m.points[v[:-1], 1] == wall) & (m.points[v[1:], 1] == wall)
    assert np.all(m.edge_tags[e[both]] == m.tag(tag))
    return int(both.sum())


@pytest.fixture(scope="module")
def mitral_base(tmp_path_factory):
    pytest.importorskip("gmsh")
    from valvepetsc import geometry
    from valvepetsc.mesh import read_msh

    path = tmp_path_factory.mktemp("mitral") / "mitral_coarse.msh"
    geometry.build("mitral_coarse", path)
    return read_msh(path)


@pytest.mark.parametrize("name", ["curve_along_axis_t0342", "curve_along_axis_t0343"])
@pytest.mark.parametrize("dy", [None] + WALL_OFFSETS)
def test_contact_along_axis_saved_curve(mitral_base, name, dy):
    """§5.2 at t = 0.342 s: the coupled side lies on the axis over ~1 mm (solid nodes at
    y = ±1e-28); the wall vertex under it was missed (its segment's box lies 1e-28 below
    the axis), two consecutive γ^f points on the axis had no edge between them and the
    FSI step failed.  The next step's curve (t0343) worked by luck of an ε̂ shift."""
    nodes = np.load(DATA / f"{name}.npy")
    on = np.abs(nodes[:, 1]) < 1e-20
    assert on.sum() >= 4
    if dy is not None:
        nodes[on, 1] = dy
    am = adapt(mitral_base, Curve(nodes), 0.2, SmoothingOptions(layers=2), allow_outside=True)
    x = nodes[on, 0]
    assert check_wall_stretch(am, x.min(), x.max(), "axis") >= 2
    # the leaflet passes 1e-6 above the next wall vertex, which may not leave the wall:
    # cut cells there keep only ~1e-6 of their parent (as before this stretch was handled)
    check_invariants(mitral_base, am, 0.2, smoothed=True, area_floor=1e-7)
    m = am.mesh
    assert np.all(m.points[m.edges[m.edge_tags == m.tag("axis")].ravel(), 1] == 0.0)


def _clear_of_wall_vertices(*xs, h=0.1 / 40):
    """Each x exactly at a wall vertex or 0.02 h from all: γ^s grazing a wall vertex that
    may not leave the wall gives cut cells of ~distance/h of their parent, below the floor
    (a limit of the ε̂ rule, not of the contact)."""
    d = np.abs(np.subtract.outer(np.asarray(xs), SLAB_WALL_X)).min(axis=1)
    return bool(np.all((d <= 1e-15) | (d >= 0.02 * h)))


def _snap_left(x, x_max):
    """The wall vertex of SLAB nearest to x, not right of x_max (the stretch runs to −x)."""
    w = SLAB_WALL_X[SLAB_WALL_X <= x_max]
    return w[np.argmin(np.abs(w - x))]


@FAST
@given(st.floats(0.035, 0.07), st.floats(-0.012, 0.0), st.floats(0.2, 3.0),
       st.sampled_from(["free", "start", "end", "both"]), st.floats(-0.5, 0.5),
       st.floats(0.3, 1.5), st.integers(6, 24), st.integers(1, 4),
       st.sampled_from(WALL_OFFSETS), st.sampled_from([0.05, 0.2, 0.5]))
def test_contact_along_wall_at_the_end(x0, dx, n_h, snap, bend, end_angle, n_seg, n_along,
                                       dy, eps_hat):
    """Random leaflets whose last 0.2–3 element lengths lie along the bottom wall (y = 0,
    ±1e-27, ±1e-15), the stretch starting and/or ending at a wall vertex or not: γ^f has
    no break, follows the wall edges under the stretch and reaches the tip."""
    h = 0.1 / 40
    xt = x0 + dx
    if snap in ("start", "both"):
        xt = _snap_left(xt, x0)
    length = n_h * h
    if snap in ("end", "both"):
        cand = xt - SLAB_WALL_X
        cand = cand[cand >= 0.2 * h]
        length = cand[np.argmin(np.abs(cand - length))]
    assume(xt - length > 0.005 and _clear_of_wall_vertices(xt, xt - length))
    c = leaflet_along_wall((x0, 0.02), (xt, 0.0), length, bend, end_angle, n_seg, n_along, dy)
    assume(np.all(c.nodes[: 2 * n_seg, 1] > 0.0) and np.all(c.nodes[:, 1] <= 0.02))
    assume(not c.self_intersects())
    am = adapt(SLAB, c, eps_hat, SmoothingOptions(layers=2), allow_outside=True)
    check_wall_stretch(am, xt - length, xt, "bottom")
    check_tip_on_wall(am)
    check_invariants(SLAB, am, eps_hat, smoothed=True)
    m = am.mesh
    assert np.all(m.points[m.edges[m.edge_tags == m.tag("bottom")].ravel(), 1] == 0.0)


@FAST
@given(st.floats(0.045, 0.07), st.floats(-0.012, 0.0), st.floats(0.5, 3.0), st.booleans(),
       st.floats(-0.5, 0.5), st.floats(0.3, 1.5), st.integers(6, 24), st.integers(1, 4),
       st.floats(0.3, 1.2), st.floats(0.002, 0.008), st.integers(2, 8),
       st.sampled_from(WALL_OFFSETS), st.sampled_from([0.2, 0.5]))
def test_contact_along_wall_and_off_again(x0, dx, n_h, at_vertex, bend, end_angle, n_seg,
                                          n_along, leave_angle, rise, n_leave, dy, eps_hat):
    """Random leaflets lying along the bottom wall over 0.5–3 element lengths and leaving
    it again (5.2: the leaflet's middle in contact).

    Shorter stretches between a steep touch-down and lift-off (a notch narrower than the
    wall triangle), or ε̂ = 0.05 with a shallow lift-off, can enter and leave the wall
    triangle through one edge: one of the two crossings is kept (§4.1.1) and γ^f breaks,
    as it does for any curve the mesh does not resolve."""
    h = 0.1 / 40
    xt = x0 + dx
    length = n_h * h
    if at_vertex:
        xt = _snap_left(xt, x0)
    assume(xt - length > 0.012 and _clear_of_wall_vertices(xt, xt - length))
    c = leaflet_along_wall((x0, 0.02), (xt, 0.0), length, bend, end_angle, n_seg, n_along, dy,
                           leave=(leave_angle, rise, n_leave))
    n_on = 2 * n_seg + 2 * n_along + 1
    assume(np.all(c.nodes[: 2 * n_seg, 1] > 0.0) and np.all(c.nodes[n_on:, 1] > 0.0))
    assume(np.all(c.nodes[:, 1] <= 0.02) and np.all(c.nodes[:, 0] > 0.002))
    assume(not c.self_intersects())
    am = adapt(SLAB, c, eps_hat, SmoothingOptions(layers=2), allow_outside=True)
    check_wall_stretch(am, xt - length, xt, "bottom")
    check_invariants(SLAB, am, eps_hat, smoothed=True)
    assert [f.at_start for f in am.free_ends] in ([], [False])


def test_curve_along_a_wall_uses_wall_edges():
    """γ^s running along the bottom wall: the wall edges under it become γ^f."""
    base = rect_mesh(16, 8, lx=1.0, ly=0.5)
    c = Curve.from_polyline([[0.8, 0.3], [0.6, 0.0], [0.2, 0.0], [0.1, 0.2]])
    am = adapt(base, c, 0.2, smoothing=None)
    check_invariants(base, am, 0.2, smoothed=False)
    m = am.mesh
    e = am.gamma_f_edges[0]
    on_wall = m.edge_tags[e] == m.tag("bottom")
    assert on_wall.sum() >= int(0.4 * 16) - 1


def test_slab_counts_5_1():
    """§5.1 base mesh, straight leaflet, ε̂ = 0.2: the paper's 3402 base triangles become
    3424–3472 (the cut adds 22–70), 26–40 coupling edges.  (Our base has 72 more at the
    inlet's wall corner, far from the leaflet: ``geometry.slab``.)"""
    pytest.importorskip("gmsh")
    from valvepetsc.cutcell.figure import leaflet_curve, slab_base

    base = slab_base()
    am = adapt(base, leaflet_curve(), 0.2)
    print(f"§5.1: base {base.nt}, adapted {am.n_triangles}, coupling {am.n_coupling_edges}, "
          f"min angle {min_angle(am.mesh):.1f}°")
    assert 22 <= am.n_triangles - base.nt <= 70
    assert 26 <= am.n_coupling_edges <= 40
    check_invariants(base, am, 0.2, smoothed=True)
    assert len(am.free_ends) == 1 and not am.free_ends[0].at_start


@pytest.mark.parametrize("eps_hat", [0.0, -0.1, 0.51, 1.0, float("nan")])
def test_bad_eps_hat(eps_hat):
    c = open_curve((0.2, 0.2), (0.8, 0.7), 0.0, 1, 4)
    with pytest.raises(CutCellError, match="eps_hat"):
        adapt(BASE, c, eps_hat)


def test_curve_leaving_the_domain():
    c = open_curve((0.5, 0.5), (1.2, 0.6), 0.0, 1, 6)
    with pytest.raises(CutCellError, match="leaves the fluid domain"):
        adapt(BASE, c, 0.2)
    assert issubclass(CutCellError, ValueError)


def test_self_intersecting_curve():
    th = np.linspace(0, 2 * np.pi, 41)
    nodes = np.column_stack([0.5 + 0.3 * np.sin(th), 0.5 + 0.2 * np.sin(2 * th)])  # figure eight
    nodes[-1] = nodes[0]
    with pytest.raises(CutCellError, match="intersects itself"):
        adapt(BASE, Curve(nodes, closed=True), 0.2)


def test_bad_curve_arrays():
    with pytest.raises(CutCellError):
        Curve(np.zeros((4, 2)))
    with pytest.raises(CutCellError):
        Curve(np.array([[0, 0], [1, 0], [1, 1.0]]), closed=True)


def test_smoothing_options_validate():
    with pytest.raises(ValueError):
        SmoothingOptions(weights=(0.0,))
    am = adapt(BASE, closed_curve((0.5, 0.5), 0.2, 0.1, 3, 0.0, 20), 0.2,
               smoothing=SmoothingOptions(layers=3, weights=(3.0, 2.0, 1.0)))
    assert np.all(areas(am.mesh) > 0)


def test_curve_closest_point_and_tangent():
    c = open_curve((0.1, 0.2), (0.9, 0.4), 0.1, 1, 7)
    seg = np.arange(7).repeat(5)
    s = np.tile(np.linspace(0, 1, 5), 7)
    x = c.evaluate(seg, s)
    k, t, p = c.closest_point(x)
    assert maxabs(p - x) < 1e-12
    h = 1e-6
    fd = (c.evaluate(seg, np.clip(s + h, 0, 1)) - c.evaluate(seg, np.clip(s - h, 0, 1)))
    fd /= (np.clip(s + h, 0, 1) - np.clip(s - h, 0, 1))[:, None]
    assert maxabs(c.tangent(seg, s) - fd) < 1e-6


def test_edge_places_interpolate_curve_parameter():
    c = closed_curve((0.5, 0.5), 0.25, 0.1, 3, 0.0, 16)
    am = adapt(BASE, c, 0.2)
    seg, s = am.edge_places(0, [0.0, 1.0])
    v = am.gamma_f_vertices[0]
    assert maxabs(c.evaluate(seg[:, 0], s[:, 0]) - am.mesh.points[v]) < 1e-12
    assert maxabs(c.evaluate(seg[:, 1], s[:, 1]) - am.mesh.points[np.roll(v, -1)]) < 1e-12


def test_several_curves():
    c1 = closed_curve((0.3, 0.3), 0.15, 0.1, 3, 0.0, 16)
    c2 = open_curve((0.55, 0.6), (0.9, 0.85), 0.03, 1, 10)
    am = adapt(BASE, [c1, c2], 0.2)
    check_invariants(BASE, am, 0.2, smoothed=True)
    assert len(am.gamma_f_edges) == 2 and all(len(e) > 3 for e in am.gamma_f_edges)
    assert {fe.curve for fe in am.free_ends} <= {1}


@pytest.mark.mpi
def test_same_mesh_on_every_rank(comm):
    import hashlib

    am = adapt(BASE, closed_curve((0.5, 0.5), 0.27, 0.1, 3, 0.3, 24), 0.2)
    parts = (am.mesh.points, am.mesh.triangles, am.mesh.midpoints, am.mesh.edge_tags,
             am.parent, am.gamma_f_vertices[0], am.gamma_f_edges[0])
    digest = hashlib.sha256(b"".join(np.ascontiguousarray(p).tobytes() for p in parts)).hexdigest()
    assert len(set(comm.allgather(digest))) == 1


def test_curve_poking_through_a_wall_with_allow_outside():
    """A solid penetrating the wall (away from its contact side): refused by default,
    with ``allow_outside`` γ^f ends on the wall and the outside piece is a free end."""
    base = rect_mesh(16, 8, lx=1.0, ly=0.5)
    c = Curve.from_polyline(np.linspace([0.5, 0.5], [0.43, -0.02], 11))
    with pytest.raises(CutCellError, match="leaves the fluid domain"):
        adapt(base, c, 0.2)
    am = adapt(base, c, 0.2, allow_outside=True)
    m = am.mesh
    cnt = np.bincount(m.tri_edges.ravel(), minlength=m.ne)
    assert set(np.unique(cnt)) <= {1, 2}
    assert np.all(m.points[:, 1] >= 0.0)
    last = am.gamma_f_vertices[0][-1]
    assert m.points[last, 1] == 0.0
    (fe,) = am.free_ends
    assert fe.triangle == -1 and fe.vertex == last and not fe.at_start


def test_two_curve_ends_near_one_vertex_both_reached():
    """Two leaflets' tips a fifth of an element apart, near one base vertex: each end is a
    vertex of its own (the first to move holds its vertex), γ^f reaches both."""
    v = np.flatnonzero(np.all(np.abs(BASE.points - 0.5) < 0.6 * H, axis=1))[0]
    x = BASE.points[v]
    c1 = open_curve(x + [-0.3, 0.2], x + [0.05 * H, 0.05 * H], 0.0, 1, 6)
    c2 = open_curve(x + [0.3, -0.25], x + [0.25 * H, -0.05 * H], 0.0, 1, 6)
    for smoothing in (None, SmoothingOptions()):
        am = adapt(BASE, [c1, c2], 0.2, smoothing=smoothing, ends="vertex")
        check_invariants(BASE, am, 0.2, smoothed=True, ends="vertex")



def test_chord_crossed_by_round_off_kept_whole():
    """5.1's leaflet at rest and after one step of 15.6 µs (it moved by 1e-10 m; the curves
    saved from the run): ε̂ puts base vertices on γ^s, and the edges between them are chords
    the straight leaflet crosses by round-off.  ``chords = "cut"`` cuts them (26, then 30
    coupling edges: the flicker of docs/time-steps.md), ``"keep"`` keeps them (one cut)."""
    pytest.importorskip("gmsh")
    from valvepetsc.cutcell.figure import slab_base

    base, data = slab_base(), Path(__file__).parents[1] / "data"
    curves = [Curve(np.load(data / f"curve_slab_t{k}.npy")) for k in (0, 1)]
    cut = [adapt(base, c, 0.2, ends="vertex") for c in curves]
    kept = [adapt(base, c, 0.2, ends="vertex", chords="keep") for c in curves]
    assert [am.n_coupling_edges for am in cut] == [26, 30]
    assert np.array_equal(kept[0].mesh.triangles, kept[1].mesh.triangles)
    assert kept[1].n_coupling_edges == 26
    for am in kept:
        check_invariants(base, am, 0.2, smoothed=True, ends="vertex")
