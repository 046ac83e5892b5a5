"""Small dense helpers so kernels read like the maths.  ``@njit(cache=True)`` only."""

import numpy as np
from numba import njit


@njit(cache=True)
def p2_jacobian(coords, dgeo_q, J):
    """J[i, j] = dx_i/dX_j of the P2 geometry map at one point; returns det J."""
    J[0, 0] = J[0, 1] = J[1, 0] = J[1, 1] = 0.0
    for k in range(coords.shape[0]):
        for i in range(2):
            for j in range(2):
                J[i, j] += coords[k, i] * dgeo_q[k, j]
    return J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]


@njit(cache=True)
def physical_gradients(dphi_q, J, det, G):
    """G[a, d] = ∂φ_a/∂x_d from reference gradients ``dphi_q`` (nb, 2) and J."""
    i00 = J[1, 1] / det
    i01 = -J[0, 1] / det
    i10 = -J[1, 0] / det
    i11 = J[0, 0] / det
    for a in range(dphi_q.shape[0]):
        g0, g1 = dphi_q[a, 0], dphi_q[a, 1]
        G[a, 0] = g0 * i00 + g1 * i10
        G[a, 1] = g0 * i01 + g1 * i11


@njit(cache=True)
def p1disc_basis(x0, x1, xc, h, psi):
    """Discontinuous P1 basis 1, (x − xc)/h, (y − yc)/h at one physical point."""
    psi[0] = 1.0
    psi[1] = (x0 - xc[0]) / h
    psi[2] = (x1 - xc[1]) / h
