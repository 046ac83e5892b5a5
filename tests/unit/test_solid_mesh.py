"""Q2 element and structured solid strip meshes (issue 3: meshes, bad input)."""

import numpy as np
import pytest

from valvepetsc.fem import q2
from valvepetsc.mesh import MeshError
from valvepetsc.solidmesh import from_quads, strip, strip_along


def test_q2_nodal_partition_of_unity_and_exact_biquadratics():
    phi, dphi = q2.tabulate(q2.NODES)
    assert np.allclose(phi, np.eye(9), atol=1e-15)
    X = np.random.default_rng(0).uniform(-1, 1, (20, 2))
    phi, dphi = q2.tabulate(X)
    assert np.allclose(phi.sum(axis=1), 1.0, atol=1e-14)
    assert np.allclose(dphi.sum(axis=1), 0.0, atol=1e-13)
    f = lambda x, y: 1 + 2 * x - y + 3 * x * y + x**2 * y**2 - 0.5 * x**2 * y  # in Q2
    fx = lambda x, y: 2 + 3 * y + 2 * x * y**2 - x * y
    v = f(*q2.NODES.T)
    assert np.allclose(phi @ v, f(*X.T), atol=1e-13)
    assert np.allclose(dphi[:, :, 0] @ v, fx(*X.T), atol=1e-13)


def test_q2_edge_basis_is_the_trace():
    s = np.linspace(0, 1, 7)
    e_phi, e_dphi = q2.edge_tabulate(s)
    for k, (a, m, b) in enumerate(q2.EDGES):
        pts = (1 - s)[:, None] * q2.NODES[a] + s[:, None] * q2.NODES[b]
        phi, _ = q2.tabulate(pts)
        assert np.allclose(phi[:, [a, m, b]], e_phi, atol=1e-14)
        assert np.allclose(np.delete(phi, [a, m, b], axis=1), 0.0, atol=1e-14)


@pytest.mark.parametrize("side", ["left", "right", "centre"])
def test_strip_parts_area_and_orientation(side):
    p0, p1, t = np.array([0.3, 2.0]), np.array([-0.7, 0.1]), 0.05
    m = strip(p0, p1, t, 20, 2, side=side)
    assert m.nc == 40 and m.nn == 41 * 5
    assert set(m.parts) == {"attachment", "tip", "left", "right"}
    L = np.linalg.norm(p1 - p0)
    assert m.area() == pytest.approx(L * t, rel=1e-13)
    d = (p1 - p0) / L
    nl = np.array([-d[1], d[0]])
    for name in ("left", "right"):
        part = m.part(name)
        assert len(part.nodes) == 41 and part.ne == 20
        eta = (m.X[part.nodes] - p0) @ nl
        assert np.ptp(eta) < 1e-12
        assert np.all(np.diff((m.X[part.nodes] - p0) @ d) > 0)  # ordered along the strip
    off = {"left": (0, t), "right": (-t, 0), "centre": (-t / 2, t / 2)}[side]
    assert (m.X[m.part("right").nodes[0]] - p0) @ nl == pytest.approx(off[0], abs=1e-14)
    assert (m.X[m.part("left").nodes[0]] - p0) @ nl == pytest.approx(off[1], abs=1e-14)
    # ccw flag: the outward normal of a ccw edge (tangent turned clockwise) points away
    centre = m.X.mean(axis=0)
    for name, part in m.parts.items():
        e = np.where(part.ccw[:, None], part.edges, part.edges[:, ::-1])
        tang = m.X[e[:, 2]] - m.X[e[:, 0]]
        n_out = np.column_stack([tang[:, 1], -tang[:, 0]])
        mid = m.X[e[:, 1]]
        cell_c = m.X[m.quads[part.cells, 8]]
        assert np.all(np.sum(n_out * (mid - cell_c), axis=1) > 0), name
    # sides share their corner nodes
    assert m.part("attachment").nodes[0] == m.part("right").nodes[0]
    assert m.part("tip").nodes[-1] == m.part("left").nodes[-1]


def test_curve_of_a_side_follows_the_configuration():
    m = strip((0, 0), (1, 0), 0.1, 4, 2)
    x = m.X + np.array([0.5, -0.25])
    c = m.curve("right", x)
    assert c.points.shape == (9, 2) and c.edges.shape == (4, 3)
    assert np.allclose(c.points, x[m.part("right").nodes])
    assert np.array_equal(c.edges[:, 0][1:], c.edges[:, 2][:-1])  # a chain
    assert np.all(q2.EDGES[c.local][:, 1] >= 4)


def test_curved_strip_annulus_sector_area():
    R, t, th = 1.0, 0.05, np.pi / 2
    m = strip_along(lambda s: R * np.column_stack([np.cos(th * s), np.sin(th * s)]),
                    t, 50, 2, side="centre")
    exact = th / 2 * ((R + t / 2) ** 2 - (R - t / 2) ** 2)
    assert m.area() == pytest.approx(exact, rel=1e-6)
    r = np.linalg.norm(m.X[m.part("left").nodes], axis=1)
    assert np.allclose(r, R - t / 2, atol=1e-9)  # left of ccw travel = towards the centre


def test_inverted_element_is_a_mesh_error():
    m = strip((0, 0), (1, 0), 0.1, 2, 1)
    quads = m.quads.copy()
    quads[1] = quads[1][[0, 3, 2, 1, 7, 6, 5, 4, 8]]  # clockwise
    with pytest.raises(MeshError, match="inverted"):
        from_quads(m.X, quads)
    X = m.X.copy()
    X[m.quads[0, 8]] += [0.0, 0.2]  # centre node pushed outside its cell
    with pytest.raises(MeshError, match="inverted"):
        m.replace(X=X)
    # a centre-line curving tighter than half the thickness folds the strip
    with pytest.raises(MeshError, match="inverted"):
        strip_along(lambda s: 0.01 * np.column_stack([np.cos(6 * s), np.sin(6 * s)]),
                    0.05, 10, 2)


def test_unknown_part_is_a_mesh_error():
    m = strip((0, 0), (1, 0), 0.1, 2, 1)
    with pytest.raises(MeshError, match="unknown solid boundary part 'top'.*attachment"):
        m.part("top")
    with pytest.raises(MeshError):
        m.boundary_nodes(["left", "nope"])
    with pytest.raises(MeshError):
        strip((0, 0), (0, 0), 0.1, 2, 1)
