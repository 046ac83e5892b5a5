"""The papillary-muscle rod and stop: consistent Jacobian, both branches of the switch."""

import numpy as np
import pytest

from valvepetsc.layout import Layout
from valvepetsc.muscle import ChordTerm


@pytest.mark.parametrize("on_stop", [False, True])
def test_jacobian_matches_finite_differences(on_stop):
    rng = np.random.default_rng(3)
    xn = np.array([[0.0, 0.0], [0.06, 0.002]])
    term = ChordTerm(Layout({"us": 5, "lc": 2}), 1,  # two solid nodes + u_A; (μ, λ_A)
                     xn, a_n=0.09, y_A=0.01, ell=0.031, a_stop=0.0902 if on_stop else 0.2,
                     c=1e3, dt=1e-3)
    x = np.zeros(7)
    x[2:5] = rng.normal(size=3) * 0.1
    x[5] = 0.7
    x[6] = 5.0 if on_stop else -1.0
    A, b = term.element_arrays(x, np.array([0]))
    d = term.dofs[0]
    fd = np.empty((5, 5))
    for j in range(5):
        h = 1e-7 * max(1.0, abs(x[d[j]]))
        xp, xm = x.copy(), x.copy()
        xp[d[j]] += h
        xm[d[j]] -= h
        fd[:, j] = (term.element_arrays(xp, np.array([0]))[1][0] - term.element_arrays(xm, np.array([0]))[1][0]) / (2 * h)
    assert np.allclose(A[0], fd, rtol=1e-6, atol=1e-8 * np.abs(A).max())


def test_rod_length_error_and_stop_gap():
    xn = np.array([[0.0, 0.0], [0.06, 0.001]])
    ell = float(np.hypot(0.09 - 0.06, 0.01 - 0.001))
    term = ChordTerm(Layout({"us": 5, "lc": 2}), 1,  # two solid nodes + u_A; (μ, λ_A)
                      xn, 0.09, 0.01, ell, 0.11, 1e3, 1e-3)
    s = term.state(np.zeros(7))
    assert abs(s["rod_error"]) < 1e-15 and s["stop_gap"] == pytest.approx(0.02)
