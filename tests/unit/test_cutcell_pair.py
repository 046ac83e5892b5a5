"""Cut-cell adapter with two γ^s curves meeting within ε̂ of each other (issue 13).

Two leaflets touching, tips meeting on the axis, the fluid between them squeezed out:
curve pairs at decreasing distances (1e-1 h … 0, touching, crossing by 1e-9), along a
line of the mesh (the mirror line of a mirror-symmetric base mesh) and across it.  The
adapted mesh must stay valid (all areas positive, conforming, Euler characteristic) with
every curve an unbroken γ^f chain, shared with the earlier curve where the two are
within ``MERGE_TOL`` of each other.
"""

from pathlib import Path

import numpy as np
import pytest

from valvepetsc.cutcell import Curve, SmoothingOptions, adapt
from valvepetsc.cutcell.adapt import SAG_CAP
from valvepetsc.cutcell.intersect import MERGE_TOL
from valvepetsc.cutcell.testing import leaflet_to_wall, open_curve, rect_mesh

from test_cutcell import areas, maxabs  # noqa: E402  (tests/unit is on the path)

BASE = rect_mesh(16, 16)  # mirror-symmetric about y = 1/2 (alternating diagonals)
H = 1.0 / 16
HMAX = np.sqrt(2.0) * H  # the longest base edge
DISTANCES = [1e-1 * H, 3e-2 * H, 1e-2 * H, 1e-3 * H, 1e-4 * H, 1e-8 * H, 0.0, -1e-9]


def check_pair(base, am, ends, hmax=HMAX):
    """Valid mesh; each curve one chain on it (shared vertices: on the earlier curve and
    within MERGE_TOL h of this one); shared edges marked; the ends reached."""
    m = am.mesh
    cnt = np.bincount(m.tri_edges.ravel(), minlength=m.ne)
    assert set(np.unique(cnt)) <= {1, 2}
    assert np.all((cnt == 1) == (m.edge_tags > 0))
    assert m.nv - m.ne + m.nt == base.nv - base.ne + base.nt
    a = areas(m)
    assert np.all(a > 0)
    assert a.sum() == pytest.approx(areas(base).sum(), rel=1e-12)
    assert am.n_chain_breaks == 0 and am.chord_misses == 0
    # how far the curves bulge from their γ^f chords (the curved midside nodes on γ^s)
    ge = np.concatenate(am.gamma_f_edges)
    sag = min(maxabs(m.midpoints[ge] - 0.5 * m.points[m.edges[ge]].sum(axis=1)), SAG_CAP * hmax)
    edge_curves = {}
    for ci, c in enumerate(am.curves):
        v, e = am.gamma_f_vertices[ci], am.gamma_f_edges[ci]
        assert np.all(e >= 0) and len(e) == max(len(v) - 1, 0)
        tau = am.gamma_f_segment[ci] + am.gamma_f_s[ci]
        assert np.all(np.diff(tau) > 0)
        dist = np.linalg.norm(m.points[v] - c.evaluate(am.gamma_f_segment[ci], am.gamma_f_s[ci]), axis=1)
        own = am.vertex_curve[v] == ci
        assert np.all(dist[own] <= 1e-12)
        assert np.all(dist[~own] <= MERGE_TOL * hmax + sag)
        for k in np.flatnonzero(~own):  # a shared vertex lies on its first curve
            cf = am.curves[am.vertex_curve[v[k]]]
            assert np.min(np.linalg.norm(cf.closest_point(m.points[v[k]])[2] - m.points[v[k]])) <= 1e-12
        w = v[1:]
        assert np.array_equal(np.sort(m.edges[e], axis=1), np.sort(np.column_stack([v[:-1], w]), axis=1))
        for i, ei in enumerate(e):
            assert am.gamma_f_shared[ci][i] == (int(ei) in edge_curves)
            edge_curves.setdefault(int(ei), ci)
    if ends == "vertex":  # the ends reached, or one just beyond MERGE_TOL of the other curve
        for fe in am.free_ends:
            other = am.curves[1 - fe.curve]
            gap = np.linalg.norm(other.closest_point(np.array(fe.point))[2] - fe.point)
            assert gap <= 2 * MERGE_TOL * hmax + sag


def parallel(y0, d):
    c1 = Curve.from_polyline(np.linspace([0.1, y0 + d / 2], [0.9, y0 + d / 2], 13))
    c2 = Curve.from_polyline(np.linspace([0.13, y0 - d / 2], [0.87, y0 - d / 2], 11))
    return c1, c2


def mirror_tips(d):
    top = leaflet_to_wall((0.5, 1.0), (0.43, 0.5 + d / 2), 0.2, 0.3, 10)
    bottom = Curve(np.column_stack([top.nodes[:, 0], 1.0 - top.nodes[:, 1]]))
    return top, bottom


def bent(d):
    """A bent leaflet (curvature radius 20 h) and a copy moved off by d, other nodes."""
    a, b = np.array([0.12, 0.41]), np.array([0.88, 0.63])
    c1 = open_curve(a, b, 0.05, 1, 14)
    nrm = np.array([a[1] - b[1], b[0] - a[0]]) / np.linalg.norm(b - a)
    u = np.linspace(0.0, 1.0, 25)[2:-2, None]
    return c1, Curve(a + u * (b - a) + (0.05 * np.sin(np.pi * u) - d) * nrm)


CASES = {"parallel on a mesh line": lambda d: parallel(0.5, d),
         "parallel across cells": lambda d: parallel(0.5 + 0.37 * H, d),
         "mirror tips": mirror_tips,
         "bent, off the mesh": bent}


@pytest.mark.parametrize("ends", ["vertex", "cut"])
@pytest.mark.parametrize("smoothed", [False, True])
@pytest.mark.parametrize("d", DISTANCES)
@pytest.mark.parametrize("case", CASES)
def test_two_curves_close(case, d, smoothed, ends):
    curves = CASES[case](d)
    am = adapt(BASE, curves, 0.2, smoothing=SmoothingOptions() if smoothed else None, ends=ends)
    check_pair(BASE, am, ends)
    if case == "parallel on a mesh line" and abs(d) <= MERGE_TOL * H:  # one shared chain
        assert np.sum(am.gamma_f_shared[1]) >= 10


@pytest.mark.parametrize("d", [1.6 * H, 3.2 * H])
def test_mirror_curves_give_a_mirror_mesh(d):
    """Two mirror-image leaflets whose tips are 1.6 and 3.2 cells apart (the rings of
    vertices that follow the ends overlap) on the mirror-symmetric base mesh: the adapted
    mesh is mirror-symmetric, whichever curve is cut first (the ends' moves used to be
    made one after the other, the second from where the first left the shared vertices:
    1.7e-4 m asymmetry on the symmetric bileaflet's mesh).  Not smoothed: Eq. 17's
    Gauss–Seidel sweeps follow the vertex numbering, which this mesh does not mirror (the
    mirrored slab's does).  Tips within one cell fall back to one end after the other."""
    top, bottom = mirror_tips(d)
    for curves in ((top, bottom), (bottom, top)):
        am = adapt(BASE, curves, 0.2, smoothing=None, ends="vertex")
        P = np.concatenate([am.mesh.points, am.mesh.midpoints])
        image = P * [1.0, -1.0] + [0.0, 1.0]
        dist = np.array([np.min(np.hypot(*(P - q).T)) for q in image])
        assert dist.max() <= 1e-13


DATA = Path(__file__).resolve().parents[1] / "data"


def test_mirrored_mesh():
    from valvepetsc.mesh import mirrored

    half = rect_mesh(6, 3, ly=0.5, jitter=0.2, seed=2)
    full = mirrored(half, "bottom")
    assert full.nv == 2 * half.nv - 7 and full.nt == 2 * half.nt
    assert areas(full).sum() == pytest.approx(2 * areas(half).sum(), rel=1e-14)
    assert np.all(areas(full) > 0) and "bottom" not in full.tag_names
    cnt = np.bincount(full.tri_edges.ravel(), minlength=full.ne)
    assert np.all((cnt == 1) == (full.edge_tags > 0))
    top = full.edges[full.edge_tags == full.tag("top")]
    assert sorted(np.unique(full.points[top, 1])) == [-0.5, 0.5]


@pytest.mark.parametrize("name, build, part", [
    ("curve_tip_on_axis", "slab", "axis"),  # 5.1: the tip on the axis
    ("curve_along_axis_t0342", "mitral_coarse", "axis"),  # 5.2: ~1 mm along the axis
    ("curve_along_axis_t0343", "mitral_coarse", "axis"),
])
@pytest.mark.parametrize("dy", [None, 0.0, -1e-9])
def test_mirror_leaflets_on_the_mirrored_mesh(tmp_path, name, build, part, dy):
    """A saved FSI curve in contact with the axis and its mirror image, on the mirrored
    base mesh: the two leaflets touch where the half-model's leaflet touched the axis
    (dy: the contact nodes at y = ±1e-28 as saved, exactly 0, or crossing by 1e-9)."""
    pytest.importorskip("gmsh")
    from valvepetsc import geometry
    from valvepetsc.mesh import mirrored, read_msh

    half = read_msh(geometry.build(build, tmp_path / f"{build}.msh"))
    full = mirrored(half, part)
    nodes = np.load(DATA / f"{name}.npy")
    if dy is not None:
        nodes[np.abs(nodes[:, 1]) < 1e-20, 1] = dy / 2
    image = nodes * [1.0, -1.0]
    am = adapt(full, [Curve(nodes), Curve(image)], 0.2, SmoothingOptions(layers=2), ends="vertex")
    h = np.sqrt(2 * areas(full).max())
    check_pair(full, am, "vertex", hmax=h)
    if dy is None or dy == 0.0:  # touching: the chains meet at a shared vertex at least
        assert len(np.intersect1d(*am.gamma_f_vertices)) >= 1


@pytest.mark.mpi
def test_merged_pair_same_mesh_on_every_rank(comm):
    import hashlib

    am = adapt(BASE, mirror_tips(0.0), 0.2, ends="vertex")
    parts = (am.mesh.points, am.mesh.triangles, am.mesh.midpoints, am.parent,
             *am.gamma_f_vertices, *am.gamma_f_edges, *am.gamma_f_shared)
    digest = hashlib.sha256(b"".join(np.ascontiguousarray(p).tobytes() for p in parts)).hexdigest()
    assert len(set(comm.allgather(digest))) == 1
