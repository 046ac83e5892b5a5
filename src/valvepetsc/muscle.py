"""The papillary muscle of experiment 5.2 (§5.2, Fig. 6): an almost rigid body pinned to
the leaflet tip, sliding at its point A along a fluid wall, A stopped by a contact wall.

Our model (the paper gives no equations for Ω^sp): a rigid rod of length ℓ from the
leaflet's tip node P (a free pivot) to A = (a, y_A), A sliding without friction along
the wall line y = y_A (one unknown: its velocity u_A along x, a^{n+1} = aⁿ + Δt u_A), the
stop a ≤ a_stop a contact constraint.  The muscle does not interact with the fluid (the
paper couples only the leaflet; a chorda is thin).  Unknowns: u_A (the last dof of its
leaflet's ``us`` block), the rod multiplier μ and the stop multiplier λ_A (the last two of
its ``lc`` block).  Residual rows, with d = P − A at tⁿ⁺¹ and g = (|d|² − ℓ²)/(2ℓ):

    tip rows   + 2 μ d                       (rod force on the leaflet)
    A row      − 2 μ d_x + λ_A                (rod force, stop force pushing A back)
    μ row        c g = 0                      (the pivot stays attached)
    λ_A row      λ_A − max(0, λ_A − c δ_A),  δ_A = a_stop − a   (Eq. 15's switch)

When A slides freely its row gives μ = 0: the rod carries force only once A rests on
the stop, so it pulls like a chorda and never pushes.  The μ row carries the factor c
of the stop row, so both are forces per length like the contact rows (Newton's
per-field test holds the ``lc`` rows to one scale, :mod:`valvepetsc.newton`).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def chord(A, b, P, a, yA, ell, a_stop, mu, lam, c, dt):
    """Element arrays (A (1, 5, 5), b (1, 5)) of the rod + stop; local dofs
    (u_Px, u_Py, u_A, μ, λ_A).  ``P`` (2,) tip and ``a`` at tⁿ⁺¹."""
    A[:] = 0.0
    b[:] = 0.0
    dx = P[0] - a
    dy = P[1] - yA
    b[0, 0] = 2.0 * mu * dx
    b[0, 1] = 2.0 * mu * dy
    b[0, 2] = -2.0 * mu * dx + lam
    b[0, 3] = c * (dx * dx + dy * dy - ell * ell) / (2.0 * ell)
    A[0, 0, 0] = 2.0 * mu * dt
    A[0, 1, 1] = 2.0 * mu * dt
    A[0, 0, 2] = -2.0 * mu * dt
    A[0, 2, 0] = -2.0 * mu * dt
    A[0, 2, 2] = 2.0 * mu * dt
    A[0, 0, 3] = 2.0 * dx
    A[0, 1, 3] = 2.0 * dy
    A[0, 2, 3] = -2.0 * dx
    A[0, 2, 4] = 1.0
    A[0, 3, 0] = c * dx * dt / ell
    A[0, 3, 1] = c * dy * dt / ell
    A[0, 3, 2] = -c * dx * dt / ell
    delta = a_stop - a
    if lam - c * delta >= 0.0:  # A on the stop: δ_A = 0
        b[0, 4] = c * delta
        A[0, 4, 2] = -c * dt
    else:  # A free: λ_A = 0
        b[0, 4] = lam
        A[0, 4, 4] = 1.0


class ChordTerm:
    """The rod between the leaflet tip node ``tip`` and the sliding point A (one element).

    Parameters
    ----------
    layout : a Layout whose ``us`` and ``lc`` blocks of body ``body`` (the leaflet the muscle
        is pinned to) end with u_A and with (μ, λ_A).
    tip : solid node number of the pivot P; ``xn`` (nn, 2) the solid at tⁿ.
    a_n, y_A : A's position at tⁿ on the wall line y = y_A.
    ell : rod length; ``a_stop`` the stop (A may not pass it in +x).
    c : scaling of the stop's complementarity row and of the rod row (force per length²).
    """

    def __init__(self, layout, tip: int, xn: np.ndarray, a_n: float, y_A: float, ell: float,
                 a_stop: float, c: float, dt: float, body: int = 0):
        self.body = body
        self.uA = layout.block("us", body).stop - 1
        self.mu = layout.block("lc", body).stop - 2
        self.dofs = np.array([[*layout.dofs("us", tip, body), self.uA, self.mu, self.mu + 1]], dtype=np.int64)
        self.P_n = np.array(xn[tip], dtype=np.float64)
        self.a_n, self.y_A, self.ell, self.a_stop = float(a_n), float(y_A), float(ell), float(a_stop)
        self.c, self.dt = float(c), float(dt)

    def positions(self, x: np.ndarray) -> tuple[np.ndarray, float]:
        """P and a at tⁿ⁺¹ from the global state."""
        d = self.dofs[0]
        return self.P_n + self.dt * x[d[:2]], self.a_n + self.dt * x[d[2]]

    def state(self, x: np.ndarray) -> dict:
        """A's position, the stop gap and force, the rod force and its length error."""
        P, a = self.positions(x)
        d = self.dofs[0]
        mu, lam = x[d[3]], x[d[4]]
        length = float(np.hypot(P[0] - a, P[1] - self.y_A))
        return {"A_x": a, "stop_gap": self.a_stop - a, "stop_force": lam,
                "rod_force": 2.0 * mu * length, "rod_error": length - self.ell}

    def switches(self, x) -> np.ndarray:
        """Whether A rests on the stop at ``x`` (the branch of its λ_A row)."""
        _, a = self.positions(x)
        lam = x[self.dofs[0, 4]]
        return np.array([lam - self.c * (self.a_stop - a) >= 0.0])

    def element_arrays(self, x, cells, jacobian=True):
        P, a = self.positions(x)
        d = self.dofs[0]
        A = np.empty((1, 5, 5))
        b = np.empty((1, 5))
        chord(A, b, P, a, self.y_A, self.ell, self.a_stop, x[d[3]], x[d[4]], self.c, self.dt)
        return A, b
