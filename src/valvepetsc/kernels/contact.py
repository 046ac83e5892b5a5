"""Numba kernel of node-to-rigid-surface contact by collocation (§2.3 Eqs. 8–9, §3 Eq. 15, §4.3).

One "element" per solid node i of γ^c, local dofs (u_x, u_y, λ_i).  With the gap
δ_i ≥ 0 on the admissible side and n^c the unit normal of the rigid surface pointing into
the admissible side (towards the solid), the node feels the force λ_i n^c (λ ≥ 0 pushes it
away from the wall) and the complementarity row (semismooth form of Eq. 15) is

    C_i = λ_i − max(0, λ_i − c δ_i) = 0
        ⇔  λ_i ≥ 0, δ_i ≥ 0, λ_i δ_i = 0,

i.e. "contact" (Eq. 8): C_i = c δ_i when λ_i − c δ_i ≥ 0, "no contact" (Eq. 9): C_i = λ_i
otherwise.  (At the kink λ = δ = 0 the contact branch is taken, so a body resting on the
wall with zero gap is supported from the first Newton iteration.)  The switch is re-evaluated at every call, hence at every Newton iteration.
The Jacobian is the generalised derivative of that branch: ∂δ/∂x = n^c (signed distance),
∂(λ n^c)/∂x = λ ∂n^c/∂x (the curvature term; zero for a line).
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def contact_nodes(A, b, lam, delta, normal, dndx, c, dt):
    """Element arrays (A (k, 3, 3), b (k, 3)) of k contact nodes (§4.3, Eq. 15).

    Parameters
    ----------
    A, b : out, local dofs (u_x, u_y, λ).
    lam : (k,) multipliers λ_i.
    delta : (k,) gaps δ_i at x^{n+1} (≥ 0 on the admissible side).
    normal : (k, 2) unit normals n^c at the closest points (towards the admissible side).
    dndx : (k, 2, 2) ∂n^c/∂x at x^{n+1}.
    c : float64 > 0, complementarity scaling (force per length², e.g. G).
    dt : time step (x^{n+1} = x^n + Δt u_s).
    """
    for e in range(lam.shape[0]):
        for r in range(3):
            b[e, r] = 0.0
            for s in range(3):
                A[e, r, s] = 0.0
        la = lam[e]
        for i in range(2):
            b[e, i] = -la * normal[e, i]
            A[e, i, 2] = -normal[e, i]
            for k in range(2):
                A[e, i, k] = -la * dndx[e, i, k] * dt
        if la - c * delta[e] >= 0.0:  # contact, Eq. (8): δ = 0
            b[e, 2] = c * delta[e]
            A[e, 2, 0] = c * normal[e, 0] * dt
            A[e, 2, 1] = c * normal[e, 1] * dt
        else:  # no contact, Eq. (9): λ = 0
            b[e, 2] = la
            A[e, 2, 2] = 1.0
    return 0
