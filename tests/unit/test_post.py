"""Post-processing: interface stresses from each side's elements are exact for P2 fields."""

import numpy as np

from valvepetsc import post
from valvepetsc.mesh import rectangle


def test_interface_shear_stress_of_a_quadratic_flow():
    m = rectangle(8, 8)
    xn = m.node_coords()
    chain = np.flatnonzero(np.isclose(m.points[:, 1], 0.5))
    chain = chain[np.argsort(m.points[chain, 0])]
    u = np.column_stack([xn[:, 1] ** 2, np.zeros(len(xn))])  # D = [[0, y], [y, 0]]
    p = np.zeros((m.nt, 3))
    p[:, 0] = np.where(m.cell_coords()[:, :3, 1].mean(axis=1) > 0.5, 2.0, -1.0)  # a jump
    eta = 0.3
    r = post.interface_stress(m, u, p, chain, eta)
    assert np.allclose(r["tau_left"], eta * 2 * 0.5, atol=1e-12)  # n_L = +y, t = +x
    assert np.allclose(r["tau_right"], -eta * 2 * 0.5, atol=1e-12)
    assert np.allclose(r["p_left"], 2.0) and np.allclose(r["p_right"], -1.0)
    assert np.isclose(r["s"].max(), 1.0, atol=0.2) and np.all(np.diff(r["s"]) > 0)
