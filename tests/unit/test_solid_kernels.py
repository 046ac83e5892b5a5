"""Element Jacobians of the solid, follower-pressure and contact kernels against central
finite differences of their residuals (consistent tangents, §4.5)."""

import numpy as np
import pytest

from valvepetsc.contact import Circle, HalfPlane, Line
from valvepetsc.solid import (ContactTerm, FollowerPressure, RigidContact, SolidProblem,
                              SolidTerm, layout_for)
from valvepetsc.solidmesh import strip


def _fd_check(term, x, cells, h=1e-6):
    A, _ = term.element_arrays(x, np.asarray(cells))
    worst = 0.0
    for k, e in enumerate(cells):
        d = term.dofs[e]
        fd = np.zeros_like(A[k])
        for j, g in enumerate(d):
            xp, xm = x.copy(), x.copy()
            xp[g] += h
            xm[g] -= h
            fd[:, j] = (term.element_arrays(xp, np.array([e]))[1][0]
                        - term.element_arrays(xm, np.array([e]))[1][0]) / (2 * h)
        worst = max(worst, np.abs(fd - A[k]).max() / max(np.abs(A[k]).max(), 1e-300))
    return worst


@pytest.fixture(scope="module")
def setup():
    m = strip((0, 0), (1, 0.3), 0.1, 4, 2, side="centre")
    body = Circle((0.5, 1.0), 0.5)
    layout = layout_for(SolidProblem(m, 2.0, contacts=(RigidContact(("left",), body),)))
    rng = np.random.default_rng(0)
    xn = m.X + 0.01 * rng.standard_normal(m.X.shape)
    x = 0.05 * rng.standard_normal(layout.size)
    return m, layout, xn, x, rng


def test_neohookean_tangent(setup):
    m, layout, xn, x, _ = setup
    term = SolidTerm(m, 2.0, layout, xn, dt=0.7)
    assert term.dofs.shape == (m.nc, 21)
    assert _fd_check(term, x, [0, 3, 7]) < 1e-8


def test_follower_pressure_tangent(setup):
    m, layout, xn, x, _ = setup
    for part in ("left", "right", "tip"):
        term = FollowerPressure(m, part, 3.0, layout, xn, dt=0.7)
        assert _fd_check(term, x, [0, term.dofs.shape[0] - 1]) < 1e-8


def test_follower_pressure_total_force_on_a_closed_boundary_vanishes(setup):
    """∮ p n ds = 0: a uniform pressure on the whole boundary is self-equilibrated."""
    m, layout, xn, x, _ = setup
    f = np.zeros(layout.size)
    for part in ("left", "right", "tip", "attachment"):
        t = FollowerPressure(m, part, 3.0, layout, xn, dt=0.7)
        _, b = t.element_arrays(x, np.arange(len(t.dofs)))
        np.add.at(f, t.dofs.ravel(), b.ravel())
    us = f[layout.field_slice("us")].reshape(-1, 2)
    assert np.abs(us.sum(axis=0)).max() < 1e-13


@pytest.mark.parametrize("body", [Circle((0.5, 1.0), 0.5), Circle((0.5, 0.0), 2.0, inside=True),
                                  Line((0, 0.2), (1, 0.25)), HalfPlane((0, -1), (0.3, 1))])
def test_contact_tangent_both_branches(setup, body):
    m, layout, xn, x, rng = setup
    term = ContactTerm(m, "left", body, layout, c=2.0, xn=xn, dt=0.7)
    x = x.copy()
    lam, delta, _ = term.state(x)
    # half the nodes active (λ > c δ), half released, away from the kink
    x[term.lc0:term.lc0 + term.n] = 2.0 * delta + np.where(np.arange(term.n) % 2, 0.3, -0.3)
    _, _, active = term.state(x)
    assert active.any() and (~active).any()
    assert _fd_check(term, x, list(range(term.n))) < 1e-7
