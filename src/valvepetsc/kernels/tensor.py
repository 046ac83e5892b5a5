"""Small dense helpers so kernels read like the maths.  ``@njit(cache=True)`` only.

They take whole arrays and an index rather than slices: a slice made inside a hot loop
costs a reference-count update, which measured 40 % of the fluid kernel.
"""

from numba import njit


@njit(cache=True)
def p2_jacobian(coords, e, dgeo, q, J):
    """J[i, j] = dx_i/dX_j of cell ``e``'s P2 geometry map at point ``q``; returns det J."""
    J[0, 0] = J[0, 1] = J[1, 0] = J[1, 1] = 0.0
    for k in range(coords.shape[1]):
        for i in range(2):
            for j in range(2):
                J[i, j] += coords[e, k, i] * dgeo[q, k, j]
    return J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]


@njit(cache=True)
def physical_gradients(dphi, q, J, det, G):
    """G[a, d] = ∂φ_a/∂x_d at point ``q`` from reference gradients ``dphi`` (nq, nb, 2)."""
    i00 = J[1, 1] / det
    i01 = -J[0, 1] / det
    i10 = -J[1, 0] / det
    i11 = J[0, 0] / det
    for a in range(dphi.shape[1]):
        g0, g1 = dphi[q, a, 0], dphi[q, a, 1]
        G[a, 0] = g0 * i00 + g1 * i10
        G[a, 1] = g0 * i01 + g1 * i11


@njit(cache=True)
def p1disc_basis(x0, x1, xc, h, e, psi):
    """Discontinuous P1 basis 1, (x − xc)/h, (y − yc)/h of cell ``e`` at one physical point."""
    psi[0] = 1.0
    psi[1] = (x0 - xc[e, 0]) / h[e]
    psi[2] = (x1 - xc[e, 1]) / h[e]
