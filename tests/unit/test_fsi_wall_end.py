"""Coupling of the γ^f edge that leaves a wall at a leaflet's attachment (issue 9, 5.2 under
shifts): where the wall is no-slip, both P1disc multipliers of that edge stay, so its free
fluid trace (midside node and far end) is tied to the solid's; a slip wall's prescribed
component keeps the rule of dropping the multiplier at a prescribed end."""

import numpy as np
import pytest
from mpi4py import MPI

from valvepetsc.cutcell import Curve, adapt
from valvepetsc.cutcell.testing import rect_mesh
from valvepetsc.fsi import Coupling
from valvepetsc.layout import Layout
from valvepetsc.solidmesh import strip

BASE = rect_mesh(8, 8)


def _first_edge(attach_x):
    """The coupling of a strip hanging from the top wall at x = ``attach_x``: its blocks
    and the fluid dofs of the chain's first edge (start, end, mid) × (x, y)."""
    m = strip((attach_x, 1.0), (attach_x - 0.2, 0.45), 0.02, 10, 2, side="left")
    side = "right"
    am = adapt(BASE, [Curve(m.X[m.part(side).nodes])], 0.2, ends="vertex")
    cp = Coupling(am, m, side)
    layout = Layout({"uf": 2 * am.mesh.n_p2plus, "us": 2 * m.nn, "lf": cp.size}, MPI.COMM_SELF)
    fn = cp.edge_nodes()
    assert np.isclose(am.mesh.points[fn[0, 0], 1], 1.0)  # the chain starts on the top wall
    return cp, layout, layout.dofs("uf", fn[0]).reshape(3, 2)


@pytest.mark.parametrize("attach_x", [0.5, 0.53])  # at a base vertex and between two
def test_edge_leaving_a_no_slip_wall_is_held(attach_x):
    cp, layout, uf = _first_edge(attach_x)
    dofs, A, off = cp.blocks(layout, uf[0])  # the wall vertex: u = 0 (both components)
    lf = dofs[0, -4:]
    assert not np.isin(lf, off).any()
    # per component, the edge's two multiplier rows on its free fluid nodes (end, mid):
    # a 2 × 2 block of full rank, so u_f there is fixed by u_s
    nf = 6
    for c in range(2):
        rows = nf + (dofs.shape[1] - nf - 4) + 2 * np.arange(2) + c
        cols = 2 * np.array([1, 2]) + c
        assert np.linalg.matrix_rank(A[0][np.ix_(rows, cols)]) == 2


def test_slip_wall_component_still_dropped():
    cp, layout, uf = _first_edge(0.53)
    dofs, _, off = cp.blocks(layout, uf[0, 1:])  # only u_y prescribed (a symmetry wall)
    lf = dofs[0, -4:]  # (start x, start y, end x, end y)
    assert np.isin(lf, off).tolist() == [False, True, False, False]


def test_free_end_on_a_no_slip_wall_stays_free():
    """A free end taken onto a wall (the film rule, ``[cutcell] film``) is not an
    attachment: at a no-slip wall both its multipliers are dropped, so the tip may lift
    off; keeping them (the attachment's rule) would hold it at the wall's velocity."""
    m = strip((0.53, 1.0), (0.41, 0.0), 0.02, 10, 2, side="left")
    P = m.X[m.part("right").nodes].copy()
    P[-1, 1] = 0.0  # the film rule's foot on the bottom wall
    am = adapt(BASE, [Curve(P)], 0.2, ends="vertex", allow_outside=True)
    cp = Coupling(am, m, "right")
    layout = Layout({"uf": 2 * am.mesh.n_p2plus, "us": 2 * m.nn, "lf": cp.size}, MPI.COMM_SELF)
    fn = cp.edge_nodes()
    assert am.mesh.points[fn[-1, 1], 1] == 0.0  # the chain ends on the bottom wall
    tip = layout.dofs("uf", fn[-1, 1:2]).ravel()  # u = 0 there (both components)
    dofs, _, off = cp.blocks(layout, tip)
    assert np.isin(dofs[-1, -4:], off).tolist() == [False, False, True, True]
