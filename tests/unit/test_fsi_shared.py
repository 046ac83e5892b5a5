"""Coupling of two leaflets touching (issue 13): where the adapter merged their γ^f chains,
the later leaflet's multipliers on the shared edges are switched off (Eq. 18's way), the
earlier one's are all kept."""

import numpy as np
import pytest
from mpi4py import MPI

from valvepetsc.cutcell import Curve, adapt
from valvepetsc.cutcell.testing import rect_mesh
from valvepetsc.fsi import Coupling
from valvepetsc.layout import Layout
from valvepetsc.solidmesh import strip

BASE = rect_mesh(16, 16)


@pytest.mark.parametrize("continuous", [False, True])
@pytest.mark.parametrize("gap", [0.0, 1e-9, 1e-2 / 16])
def test_shared_edges_are_coupled_once(continuous, gap):
    top = strip((0.1, 0.5 + gap / 2), (0.9, 0.5 + gap / 2), 0.02, 12, 2, side="left")
    bottom = strip((0.13, 0.5 - gap / 2), (0.87, 0.5 - gap / 2), 0.02, 10, 2, side="right")
    bodies = [(top, "right"), (bottom, "left")]
    curves = [Curve(m.X[m.part(side).nodes]) for m, side in bodies]
    am = adapt(BASE, curves, 0.2, ends="vertex")
    cps = [Coupling(am, m, side, continuous=continuous, body=i) for i, (m, side) in enumerate(bodies)]
    layout = Layout({"uf": 2 * am.mesh.n_p2plus, "us": [2 * m.nn for m, _ in bodies],
                     "lf": [c.size for c in cps]}, MPI.COMM_SELF)
    none = np.zeros(0, dtype=np.int64)
    _, _, off0 = cps[0].blocks(layout, none)
    _, _, off1 = cps[1].blocks(layout, none)
    shared = am.gamma_f_shared[1]
    assert len(off0) == 0 and not am.gamma_f_shared[0].any()
    if gap < 1e-3 / 16:  # merged: every edge of the shorter bottom leaflet's chain but its ends'
        assert shared.sum() >= len(shared) - 4
    else:  # a film of fluid between the two: no edge shared
        assert not shared.any()
    lf = layout.block("lf", 1).start
    if continuous:
        own = np.zeros(len(cps[1].vertices), dtype=bool)
        own[:-1] |= ~shared
        own[1:] |= ~shared
        expect = lf + 2 * np.flatnonzero(~own)[:, None] + np.arange(2)
    else:
        expect = lf + 4 * np.flatnonzero(shared)[:, None] + np.arange(4)
    assert np.array_equal(off1, np.sort(expect.ravel()))
