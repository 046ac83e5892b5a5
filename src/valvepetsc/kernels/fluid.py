"""Incompressible Navier–Stokes on P2+–P1disc triangles (Eqs. 1–3, 10, 11, 19).

Element dofs: ``[ux0, uy0, …, ux6, uy6, p0, p1, p2]`` (17).  Residual, tested with
(w, q):

    ∫ ρ/Δt (u − uⁿ)·w + ρ ((u − u_grid)·∇u)·w + 2η D(u):D(w) − p ∇·w − f·w
    −∫ q ∇·u

``inv_dt = 0`` gives the steady equations.  Geometry is the (possibly curved) P2 map.
With ``jac = False`` the kernel fills only the residual (a Newton iteration that keeps
its factorisation needs no Jacobian).  Signature as every kernel's: the element arrays
``A, b`` first, then the cells, the data, and ``jac`` last.
"""

import numpy as np
from numba import njit

NDOF = 17


@njit(cache=True, fastmath={"reassoc", "contract"})
def fluid_cells(A, b, cells, nodes, coords, u, uold, ugrid, pe, xc, h, force, rho, eta, inv_dt,
                qw, phi, dphi, geo, dgeo, jac):
    """Fill b (k, 17) and, if ``jac``, A (k, 17, 17) of the triangles ``cells`` (k,).

    Per triangle of the mesh: ``nodes`` (nt, 7) P2+ nodes, ``coords`` (nt, 6, 2) geometry,
    ``pe`` (nt, 3) pressure dofs, ``xc, h`` the P1disc centres and scales, ``force``
    (nt, nq, 2) body force per volume at the quadrature points; ``u, uold, ugrid``
    (n_p2plus, 2) nodal velocities; ``qw, phi, dphi, geo, dgeo`` the reference rule and
    tabulations.

    Every quantity at the quadrature points is an array over the points (the point index
    last), built by loops over nodes with the points innermost, and the residual and
    Jacobian entries are sums over points: all of it vectorises.
    """
    k = cells.shape[0]
    nq = qw.shape[0]
    phiT = np.ascontiguousarray(phi[:, :7].T)  # (7, nq)
    dphi0 = np.ascontiguousarray(dphi[:, :7, 0].T)  # (7, nq) reference gradients
    dphi1 = np.ascontiguousarray(dphi[:, :7, 1].T)
    geoT = np.ascontiguousarray(geo.T)  # (6, nq)
    dgeo0 = np.ascontiguousarray(dgeo[:, :, 0].T)
    dgeo1 = np.ascontiguousarray(dgeo[:, :, 1].T)
    J = np.empty((4, nq))  # dx_i/dX_j, ij = 00, 01, 10, 11
    X = np.empty((2, nq))  # physical point
    dx = np.empty(nq)
    G0 = np.empty((7, nq))  # ∂φ_a/∂x
    G1 = np.empty((7, nq))  # ∂φ_a/∂y
    f = np.empty((6, nq))  # u0, u1, u_old 0, 1, u_grid 0, 1
    g = np.empty((4, nq))  # ∂u_c/∂x_d, cd = 00, 01, 10, 11
    ps = np.empty((3, nq))  # ψ_m
    r = np.empty((6, nq))  # residual factors of φ_i (2), of ∂φ_i/∂x, ∂φ_i/∂y (2 × 2) … dx
    div = np.empty(nq)
    wf = np.empty((7, nq))  # test function φ_i dx
    wg0 = np.empty((7, nq))  # ∂φ_i/∂x dx
    wg1 = np.empty((7, nq))
    adv = np.empty((7, nq))  # ρ (φ_j/Δt + c·∇φ_j)
    gu = np.empty((4, nq))  # ρ ∂u_c/∂x_d dx
    for c in range(k):
        e = cells[c]
        J[:] = 0.0
        X[:] = 0.0
        for m in range(6):
            cx = coords[e, m, 0]
            cy = coords[e, m, 1]
            for q in range(nq):
                J[0, q] += cx * dgeo0[m, q]
                J[1, q] += cx * dgeo1[m, q]
                J[2, q] += cy * dgeo0[m, q]
                J[3, q] += cy * dgeo1[m, q]
                X[0, q] += cx * geoT[m, q]
                X[1, q] += cy * geoT[m, q]
        for q in range(nq):
            det = J[0, q] * J[3, q] - J[1, q] * J[2, q]
            dx[q] = qw[q] * abs(det)
            r_det = 1.0 / det  # no division in the loops: they vectorise (residual 1.5× faster)
            i00 = J[3, q] * r_det
            i01 = -J[1, q] * r_det
            i10 = -J[2, q] * r_det
            i11 = J[0, q] * r_det
            for a in range(7):
                G0[a, q] = dphi0[a, q] * i00 + dphi1[a, q] * i10
                G1[a, q] = dphi0[a, q] * i01 + dphi1[a, q] * i11
        f[:] = 0.0
        g[:] = 0.0
        for a in range(7):
            n = nodes[e, a]
            ua0, ua1 = u[n, 0], u[n, 1]
            uo0, uo1 = uold[n, 0], uold[n, 1]
            wa0, wa1 = ugrid[n, 0], ugrid[n, 1]
            for q in range(nq):
                fa = phiT[a, q]
                f[0, q] += fa * ua0
                f[1, q] += fa * ua1
                f[2, q] += fa * uo0
                f[3, q] += fa * uo1
                f[4, q] += fa * wa0
                f[5, q] += fa * wa1
                g[0, q] += ua0 * G0[a, q]
                g[1, q] += ua0 * G1[a, q]
                g[2, q] += ua1 * G0[a, q]
                g[3, q] += ua1 * G1[a, q]
        x0, x1, r_h = xc[e, 0], xc[e, 1], 1.0 / h[e]
        p0, p1, p2 = pe[e, 0], pe[e, 1], pe[e, 2]
        for q in range(nq):
            ps[0, q] = 1.0
            ps[1, q] = (X[0, q] - x0) * r_h
            ps[2, q] = (X[1, q] - x1) * r_h
            p = p0 + p1 * ps[1, q] + p2 * ps[2, q]
            c0 = f[0, q] - f[4, q]
            c1 = f[1, q] - f[5, q]
            w = dx[q]
            # momentum residual per component, applied to φ_i and ∇φ_i
            r[0, q] = (rho * (inv_dt * (f[0, q] - f[2, q]) + c0 * g[0, q] + c1 * g[1, q]) - force[e, q, 0]) * w
            r[1, q] = (rho * (inv_dt * (f[1, q] - f[3, q]) + c0 * g[2, q] + c1 * g[3, q]) - force[e, q, 1]) * w
            r[2, q] = (2.0 * eta * g[0, q] - p) * w  # σ_00
            r[3, q] = eta * (g[1, q] + g[2, q]) * w  # σ_01
            r[4, q] = (2.0 * eta * g[3, q] - p) * w  # σ_11
            div[q] = (g[0, q] + g[3, q]) * w
        for i in range(7):
            b0 = b1 = 0.0
            for q in range(nq):
                b0 += r[0, q] * phiT[i, q] + r[2, q] * G0[i, q] + r[3, q] * G1[i, q]
                b1 += r[1, q] * phiT[i, q] + r[3, q] * G0[i, q] + r[4, q] * G1[i, q]
            b[c, 2 * i] = b0
            b[c, 2 * i + 1] = b1
        for m in range(3):
            s = 0.0
            for q in range(nq):
                s += ps[m, q] * div[q]
            b[c, 14 + m] = -s
        if not jac:
            continue
        for q in range(nq):
            c0 = f[0, q] - f[4, q]
            c1 = f[1, q] - f[5, q]
            for i in range(7):
                wf[i, q] = phiT[i, q] * dx[q]
                wg0[i, q] = G0[i, q] * dx[q]
                wg1[i, q] = G1[i, q] * dx[q]
                adv[i, q] = rho * (inv_dt * phiT[i, q] + c0 * G0[i, q] + c1 * G1[i, q])
            for m in range(4):
                gu[m, q] = rho * g[m, q]
        # ∂R_ic/∂u_jd = Σ_q [ρ(φ_j/Δt + c·∇φ_j) φ_i + ρ ∂_d u_c φ_j φ_i
        #               + η ∇φ_j·∇φ_i δ_cd + η ∂_c φ_j ∂_d φ_i] dx   (d: the δ_cd part)
        for i in range(7):
            for j in range(7):
                k00 = k01 = k10 = k11 = 0.0
                for q in range(nq):
                    v00 = wg0[i, q] * G0[j, q]
                    v01 = wg1[i, q] * G0[j, q]
                    v10 = wg0[i, q] * G1[j, q]
                    v11 = wg1[i, q] * G1[j, q]
                    d = wf[i, q] * adv[j, q] + eta * (v00 + v11)
                    fij = wf[i, q] * phiT[j, q]
                    k00 += d + gu[0, q] * fij + eta * v00
                    k01 += gu[1, q] * fij + eta * v01
                    k10 += gu[2, q] * fij + eta * v10
                    k11 += d + gu[3, q] * fij + eta * v11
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
