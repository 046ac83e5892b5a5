"""Incompressible Navier–Stokes on P2+–P1disc triangles (Eqs. 1–3, 10, 11, 19).

Element dofs: ``[ux0, uy0, …, ux6, uy6, p0, p1, p2]`` (17).  Residual, tested with
(w, q):

    ∫ ρ/Δt (u − uⁿ)·w + ρ ((u − u_grid)·∇u)·w + 2η D(u):D(w) − p ∇·w − f·w
    −∫ q ∇·u

``inv_dt = 0`` gives the steady equations.  Geometry is the (possibly curved) P2 map.
With ``jac = False`` the kernel fills only the residual (a Newton iteration that keeps
its factorisation needs no Jacobian).
"""

import numpy as np
from numba import njit

from valvepetsc.kernels.tensor import p1disc_basis, p2_jacobian, physical_gradients

NDOF = 17


@njit(cache=True, fastmath={"reassoc", "contract"})
def fluid_cells(cells, nodes, coords, u, uold, ugrid, pe, xc, h, force, rho, eta, inv_dt,
                qw, phi, dphi, geo, dgeo, jac, A, b):
    """Fill b (k, 17) and, if ``jac``, A (k, 17, 17) of the triangles ``cells`` (k,).

    Per triangle of the mesh: ``nodes`` (nt, 7) P2+ nodes, ``coords`` (nt, 6, 2) geometry,
    ``pe`` (nt, 3) pressure dofs, ``xc, h`` the P1disc centres and scales, ``force``
    (nt, nq, 2) body force per volume at the quadrature points; ``u, uold, ugrid``
    (n_p2plus, 2) nodal velocities; ``qw, phi, dphi, geo, dgeo`` the reference rule and
    tabulations.

    The quadrature loop fills per-point factors with the point index last; the Jacobian
    entries are then sums over points, which vectorise.
    """
    k = cells.shape[0]
    nq = qw.shape[0]
    J = np.empty((2, 2))
    G = np.empty((7, 2))
    psi = np.empty(3)
    phiT = np.ascontiguousarray(phi[:, :7].T)  # (7, nq)
    wf = np.empty((7, nq))  # test function φ_i dx
    wg0 = np.empty((7, nq))  # ∂φ_i/∂x dx
    wg1 = np.empty((7, nq))
    adv = np.empty((7, nq))  # ρ (φ_j/Δt + c·∇φ_j)
    eg0 = np.empty((7, nq))  # η ∂φ_j/∂x
    eg1 = np.empty((7, nq))
    gu = np.empty((4, nq))  # ρ ∂u_c/∂x_d, cd = 00, 01, 10, 11
    ps = np.empty((3, nq))  # ψ_m
    for c in range(k):
        e = cells[c]
        for i in range(NDOF):
            b[c, i] = 0.0
        for q in range(nq):
            det = p2_jacobian(coords, e, dgeo, q, J)
            dx = qw[q] * abs(det)
            physical_gradients(dphi, q, J, det, G)
            x0 = 0.0
            x1 = 0.0
            for m in range(6):
                x0 += geo[q, m] * coords[e, m, 0]
                x1 += geo[q, m] * coords[e, m, 1]
            p1disc_basis(x0, x1, xc, h, e, psi)
            u0 = u1 = uo0 = uo1 = w0 = w1 = 0.0
            g00 = g01 = g10 = g11 = 0.0  # ∂u_c/∂x_d
            for a in range(7):
                f = phi[q, a]
                n = nodes[e, a]
                ua0 = u[n, 0]
                ua1 = u[n, 1]
                u0 += f * ua0
                u1 += f * ua1
                uo0 += f * uold[n, 0]
                uo1 += f * uold[n, 1]
                w0 += f * ugrid[n, 0]
                w1 += f * ugrid[n, 1]
                g00 += ua0 * G[a, 0]
                g01 += ua0 * G[a, 1]
                g10 += ua1 * G[a, 0]
                g11 += ua1 * G[a, 1]
            p = psi[0] * pe[e, 0] + psi[1] * pe[e, 1] + psi[2] * pe[e, 2]
            c0 = u0 - w0
            c1 = u1 - w1
            div = g00 + g11
            # momentum residual per component, applied to φ_i and ∇φ_i
            rm0 = rho * (inv_dt * (u0 - uo0) + c0 * g00 + c1 * g01) - force[e, q, 0]
            rm1 = rho * (inv_dt * (u1 - uo1) + c0 * g10 + c1 * g11) - force[e, q, 1]
            s00 = 2.0 * eta * g00 - p
            s11 = 2.0 * eta * g11 - p
            s01 = eta * (g01 + g10)
            for i in range(7):
                fi = phi[q, i] * dx
                gi0 = G[i, 0] * dx
                gi1 = G[i, 1] * dx
                b[c, 2 * i] += rm0 * fi + s00 * gi0 + s01 * gi1
                b[c, 2 * i + 1] += rm1 * fi + s01 * gi0 + s11 * gi1
                if not jac:
                    continue
                wf[i, q] = fi
                wg0[i, q] = gi0
                wg1[i, q] = gi1
                adv[i, q] = rho * (inv_dt * phi[q, i] + c0 * G[i, 0] + c1 * G[i, 1])
                eg0[i, q] = eta * G[i, 0]
                eg1[i, q] = eta * G[i, 1]
            gu[0, q] = rho * g00
            gu[1, q] = rho * g01
            gu[2, q] = rho * g10
            gu[3, q] = rho * g11
            for m in range(3):
                ps[m, q] = psi[m]
                b[c, 14 + m] -= psi[m] * div * dx
        if not jac:
            continue
        # ∂R_ic/∂u_jd = Σ_q [ρ(φ_j/Δt + c·∇φ_j) φ_i + ρ ∂_d u_c φ_j φ_i
        #               + η ∇φ_j·∇φ_i δ_cd + η ∂_c φ_j ∂_d φ_i] dx   (d: the δ_cd part)
        for i in range(7):
            for j in range(7):
                k00 = k01 = k10 = k11 = 0.0
                for q in range(nq):
                    d = wf[i, q] * adv[j, q] + wg0[i, q] * eg0[j, q] + wg1[i, q] * eg1[j, q]
                    fij = wf[i, q] * phiT[j, q]
                    k00 += d + gu[0, q] * fij + wg0[i, q] * eg0[j, q]
                    k01 += gu[1, q] * fij + wg1[i, q] * eg0[j, q]
                    k10 += gu[2, q] * fij + wg0[i, q] * eg1[j, q]
                    k11 += d + gu[3, q] * fij + wg1[i, q] * eg1[j, q]
                A[c, 2 * i, 2 * j] = k00
                A[c, 2 * i, 2 * j + 1] = k01
                A[c, 2 * i + 1, 2 * j] = k10
                A[c, 2 * i + 1, 2 * j + 1] = k11
            for m in range(3):
                b0 = b1 = 0.0
                for q in range(nq):
                    b0 += ps[m, q] * wg0[i, q]
                    b1 += ps[m, q] * wg1[i, q]
                A[c, 2 * i, 14 + m] = A[c, 14 + m, 2 * i] = -b0
                A[c, 2 * i + 1, 14 + m] = A[c, 14 + m, 2 * i + 1] = -b1
        for m in range(3):
            for n in range(3):
                A[c, 14 + m, 14 + n] = 0.0
