"""Post-processing of leaflets (issue 13): the swept flux of a coupled side oriented
downstream whichever side is coupled, the outlines of several bodies, the depth of points
inside a body — each against an exact value."""

import numpy as np
import pytest

from valvepetsc import post
from valvepetsc.solidmesh import from_quads, strip

L, T, V = 0.7, 0.05, 0.3


def _leaflet():
    """A vertical strip x ∈ [0, T], y ∈ [0, L], slightly bent so the edges are curved."""
    m = strip((0.0, 0.0), (0.0, L), T, 6, 2, side="right")
    X = m.X.copy()
    X[:, 0] += 0.05 * np.sin(np.pi * X[:, 1] / L)
    return from_quads(X, m.quads, {n: p.nodes for n, p in m.parts.items()})


@pytest.mark.parametrize("side", ["left", "right"])
def test_swept_flux_points_downstream_on_either_side(side):
    """A leaflet translating with u = (V, 0) pushes V·L toward +x through either long side;
    u = (0, V) pushes nothing."""
    m = _leaflet()
    part = m.part(side)
    x = m.X[part.edges]
    for u, expect in (((V, 0.0), V * L), ((0.0, V), 0.0)):
        us = np.broadcast_to(np.array(u), x.shape)
        assert abs(post.swept_edges(x, us, part.ccw).sum() - expect) < 1e-12


def test_outlines_and_depth_inside():
    """Two bodies give two closed outlines (shoelace area = the strip's, straight edges), a
    point inside one is as deep as its distance to the nearest side, outside 0."""
    a = strip((0.0, 0.0), (1.0, 0.0), T, 4, 2, side="left")
    b = strip((0.0, 0.2), (1.0, 0.2), T, 3, 2, side="left")
    X = np.vstack([a.X, b.X])
    for samples in (1, 4):
        loops = post.solid_outlines(X, np.vstack([a.quads, b.quads + a.nn]), samples)
        assert len(loops) == 2
        for loop, y0 in zip(loops, (0.0, 0.2)):
            assert np.array_equal(loop[0], loop[-1])
            area = 0.5 * np.sum(loop[:-1, 0] * loop[1:, 1] - loop[1:, 0] * loop[:-1, 1])
            assert abs(area - T) < 1e-14  # counter-clockwise
            assert abs(loop[:, 1].min() - y0) < 1e-15
        d = post.depth_inside(np.array([[0.3, 0.01], [0.5, 0.03], [0.5, 0.06], [0.3, 0.21]]), loops[0])
        assert np.allclose(d, [0.01, 0.02, 0.0, 0.0], atol=1e-15)
        # the distance between the two strips' outlines (outside each other): 0.2 − T
        assert abs(post.polyline_distance(loops[0][:-1], loops[1]).min() - (0.2 - T)) < 1e-15
        assert np.allclose(post.polyline_distance(np.array([[2.0, 0.0], [0.5, -1.0]]), loops[0]), [1.0, 1.0])


def test_sampled_outline_follows_the_quadratic_edges():
    """A ring of Q2 cells, its outer nodes on the unit circle: the sampled outer outline lies
    on the circle to the quadratic's error (≪ the chord polygon's sag), and a point just
    inside the circle between two nodes is seen inside only by the sampled outline."""
    r, n = 1.0, 8
    th = np.linspace(0.0, 2 * np.pi, 2 * n + 1)[:-1]
    ring = r * np.column_stack([np.cos(th), np.sin(th)])
    inner = 0.5 * ring
    X = np.vstack([ring, inner, [[0.0, 0.0]]])  # (the radial edges' mid nodes: the centre)
    # n quads between the inner and the outer ring: ring nodes 2k corners, 2k + 1 mid-edge
    quads = np.array([[2 * n + 2 * k, 2 * k, (2 * k + 2) % (2 * n), 2 * n + (2 * k + 2) % (2 * n),
                       4 * n, 2 * k + 1, 4 * n, 2 * n + 2 * k + 1, 4 * n] for k in range(n)])
    sag = r * (1 - np.cos(np.pi / (2 * n)))  # of the chords through the nodes
    coarse, fine = (post.solid_outlines(X, quads, s)[0] for s in (1, 8))
    assert np.abs(np.linalg.norm(fine, axis=1) - r).max() < 0.05 * sag
    p = np.array([[r - 0.5 * sag * np.cos(np.pi / (2 * n)), 0.0]]) @ np.array(
        [[np.cos(np.pi / (2 * n)), np.sin(np.pi / (2 * n))], [-np.sin(np.pi / (2 * n)), np.cos(np.pi / (2 * n))]])
    assert post.depth_inside(p, coarse)[0] == 0.0 < post.depth_inside(p, fine)[0]
