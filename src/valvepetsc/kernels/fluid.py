"""Incompressible Navier–Stokes on P2+–P1disc triangles (Eqs. 1–3, 10, 11, 19).

Element dofs: ``[ux0, uy0, …, ux6, uy6, p0, p1, p2]`` (17).  Residual, tested with
(w, q):

    ∫ ρ/Δt (u − uⁿ)·w + ρ ((u − u_grid)·∇u)·w + 2η D(u):D(w) − p ∇·w − f·w
    −∫ q ∇·u

``inv_dt = 0`` gives the steady equations.  Geometry is the (possibly curved) P2 map.
"""

import numpy as np
from numba import njit

from valvepetsc.kernels.tensor import p1disc_basis, p2_jacobian, physical_gradients

NDOF = 17


@njit(cache=True)
def fluid_cells(coords, ue, uold, ugrid, pe, xc, h, force, rho, eta, inv_dt,
                qw, phi, dphi, geo, dgeo, A, b):
    """Fill A (k, 17, 17) and b (k, 17) for cells with geometry ``coords`` (k, 6, 2).

    ``ue, uold, ugrid`` (k, 7, 2) nodal velocities, ``pe`` (k, 3), ``force`` (k, nq, 2)
    body force per volume at the quadrature points; ``qw, phi, dphi, geo, dgeo`` the
    reference rule and tabulations.
    """
    k = coords.shape[0]
    nq = qw.shape[0]
    J = np.empty((2, 2))
    G = np.empty((7, 2))
    psi = np.empty(3)
    gu = np.empty((2, 2))
    adv = np.empty(7)
    eg0 = np.empty(7)
    eg1 = np.empty(7)
    for e in range(k):
        Ae = A[e]
        be = b[e]
        Ae[:, :] = 0.0
        be[:] = 0.0
        for q in range(nq):
            det = p2_jacobian(coords[e], dgeo[q], J)
            dx = qw[q] * abs(det)
            physical_gradients(dphi[q], J, det, G)
            x0 = 0.0
            x1 = 0.0
            for m in range(6):
                x0 += geo[q, m] * coords[e, m, 0]
                x1 += geo[q, m] * coords[e, m, 1]
            p1disc_basis(x0, x1, xc[e], h[e], psi)
            u0 = u1 = uo0 = uo1 = w0 = w1 = 0.0
            gu[:, :] = 0.0
            for a in range(7):
                f = phi[q, a]
                u0 += f * ue[e, a, 0]
                u1 += f * ue[e, a, 1]
                uo0 += f * uold[e, a, 0]
                uo1 += f * uold[e, a, 1]
                w0 += f * ugrid[e, a, 0]
                w1 += f * ugrid[e, a, 1]
                for c in range(2):
                    gu[c, 0] += ue[e, a, c] * G[a, 0]
                    gu[c, 1] += ue[e, a, c] * G[a, 1]
            p = psi[0] * pe[e, 0] + psi[1] * pe[e, 1] + psi[2] * pe[e, 2]
            c0 = u0 - w0
            c1 = u1 - w1
            div = gu[0, 0] + gu[1, 1]
            # momentum residual per component, applied to φ_i and ∇φ_i
            rm0 = rho * (inv_dt * (u0 - uo0) + c0 * gu[0, 0] + c1 * gu[0, 1]) - force[e, q, 0]
            rm1 = rho * (inv_dt * (u1 - uo1) + c0 * gu[1, 0] + c1 * gu[1, 1]) - force[e, q, 1]
            s00 = 2.0 * eta * gu[0, 0] - p
            s11 = 2.0 * eta * gu[1, 1] - p
            s01 = eta * (gu[0, 1] + gu[1, 0])
            for j in range(7):  # parts of the Jacobian that depend on j only
                adv[j] = rho * (inv_dt * phi[q, j] + c0 * G[j, 0] + c1 * G[j, 1])
                eg0[j] = eta * G[j, 0]
                eg1[j] = eta * G[j, 1]
            for i in range(7):
                fi = phi[q, i] * dx
                gi0 = G[i, 0] * dx
                gi1 = G[i, 1] * dx
                be[2 * i] += rm0 * fi + s00 * gi0 + s01 * gi1
                be[2 * i + 1] += rm1 * fi + s01 * gi0 + s11 * gi1
                rf00 = rho * fi * gu[0, 0]
                rf01 = rho * fi * gu[0, 1]
                rf10 = rho * fi * gu[1, 0]
                rf11 = rho * fi * gu[1, 1]
                for j in range(7):
                    fj = phi[q, j]
                    diag = fi * adv[j] + gi0 * eg0[j] + gi1 * eg1[j]
                    Ae[2 * i, 2 * j] += diag + rf00 * fj + gi0 * eg0[j]
                    Ae[2 * i, 2 * j + 1] += rf01 * fj + gi1 * eg0[j]
                    Ae[2 * i + 1, 2 * j] += rf10 * fj + gi0 * eg1[j]
                    Ae[2 * i + 1, 2 * j + 1] += diag + rf11 * fj + gi1 * eg1[j]
                for m in range(3):
                    Ae[2 * i, 14 + m] -= psi[m] * gi0
                    Ae[2 * i + 1, 14 + m] -= psi[m] * gi1
                    Ae[14 + m, 2 * i] -= psi[m] * gi0
                    Ae[14 + m, 2 * i + 1] -= psi[m] * gi1
            for m in range(3):
                be[14 + m] -= psi[m] * div * dx
