"""Fluid–structure coupling by a Lagrange multiplier on γ^f (§2.2, §3 Eq. 14, §4.2, §4.4).

λ^fsi is discontinuous P1 on every γ^f edge (§4.2: 2 nodes × 2 components, field ``lf``:
dof ``4 e + 2 k + c`` of chain edge ``e``, end ``k``, component ``c``), or, with
``continuous=True``, continuous P1 along the chain (dof ``2 v + c`` of chain vertex
``v``).  Why the option: against the P2 fluid trace, the discontinuous space has one
mode per component that only the chain's end vertices see — slope C/h_e on every edge
(∫ φ (ξ − ½) cancels between the two edges of each interior γ^f vertex, and vanishes for
the midside function).  With the chain's start on the wall, the tip a free vertex of
the mesh sees it alone: on 5.1 the fluid–λ pairing is square and its smallest singular
value is 0.0044 of its largest, the mode near its singular vector (measured at 0.004
and 0.03 s).  So λ^fsi carries a saw-tooth as large as its edge means (5.1 at 0.03 s:
17 against 26 Pa rms), held only to the round-off of that weak pairing and of the
solid's rows; its work on a smooth velocity telescopes to the chain's two ends.  The
edge means are unaffected.  One coupling
element per γ^f edge ties the fluid trace (3 nodes of the edge) to the solid velocity at
the same material points of γ^s:

    fluid rows  + ∫_γf w^f · λ          (A^f_fsi)
    solid rows  − ∫_γf w^s · λ          (A^s_fsi)
    λ rows        ∫_γf μ · (u^f − u^s)  (G^f_fsi, G^s_fsi = transposes)

A quadrature point of a γ^f edge is located on γ^s by interpolating the curve parameter
τ = segment + s linearly between the edge's two ends (every γ^f vertex lies on γ^s);
γ^f stays where the step began while the solid moves to x^{n+1}: the coupling ties
material points, consistent with u_s = Δx/Δt.

Where an open γ^s ends inside a fluid triangle (§4.2, last paragraph), two more ``lf``
dofs impose u^f(x_end) = u^s(end) at the curve end.

Eq. 18: a multiplier component whose fluid velocity is prescribed by a Dirichlet
condition (at a γ^f vertex on a wall; at the free end when every fluid node that carries
it is prescribed) is set to zero: λ·n = 0, the coupling is disabled in that direction.
Likewise the λ of a chain edge that an earlier curve's γ^f holds too
(``AdaptedMesh.gamma_f_shared``: two leaflets touching, their chains merged by the
adapter): the fluid there is tied to the earlier leaflet only, the other held against it
by the leaflet–leaflet contact (:mod:`valvepetsc.contact_pair`).
"""

from __future__ import annotations

import numpy as np

from valvepetsc.cutcell.adapt import AdaptedMesh
from valvepetsc.cutcell.curve import CutCellError
from valvepetsc.fem import elements, q2, quadrature
from valvepetsc.solidmesh import SolidMesh

N_QUAD = 4  # Gauss points per γ^f edge: exact for the P1 × P2 products on straight edges


class Coupling:
    """γ^f of one curve of an adapted mesh, tied to the coupled side of one solid body.

    Parameters
    ----------
    adapted : the adapted fluid mesh M* of this step.
    solid : the solid mesh; ``side`` the name of its coupled boundary part (γ^s).
    free_end : add the free-end point multiplier where γ^s ends inside a triangle.
    body : the body's index, which is also its curve's index in ``adapted`` and its block
        in the layout's ``us`` and ``lf`` fields.
    """

    def __init__(self, adapted: AdaptedMesh, solid: SolidMesh, side: str, free_end: bool = True,
                 continuous: bool = False, body: int = 0):
        self.adapted = adapted
        self.continuous = continuous
        self.body = body
        self.chain_nodes = solid.part(side).nodes  # solid nodes along γ^s, 2m + 1
        mesh = adapted.mesh
        self.vertices = np.asarray(adapted.gamma_f_vertices[body], dtype=np.int64)
        self.edges = np.asarray(adapted.gamma_f_edges[body], dtype=np.int64)
        self.tau = np.asarray(adapted.gamma_f_segment[body], float) + np.asarray(adapted.gamma_f_s[body])
        # τ: curve parameter (segment + s) of each chain vertex
        self.n_edges = len(self.edges)
        shared = adapted.gamma_f_shared[body] if adapted.gamma_f_shared else ()
        self.shared = np.asarray(shared, dtype=bool) if len(shared) else np.zeros(self.n_edges, bool)
        if np.any(self.edges < 0):
            raise CutCellError(f"γ^f has {int(np.sum(self.edges < 0))} break(s): no fluid edge "
                               "joins two consecutive γ^f vertices")
        self.ends = None
        if free_end:
            for fe in adapted.free_ends:
                if fe.curve == body and not fe.at_start and fe.triangle >= 0 and \
                        (fe.segment1 + fe.s1) - (fe.segment0 + fe.s0) > 1e-9:
                    self.ends = fe
        self.n_line = 2 * len(self.vertices) if continuous else 4 * self.n_edges
        self.size = self.n_line + (2 if self.ends is not None else 0)
        self._mesh = mesh

    # -- geometry -----------------------------------------------------------------------
    def edge_nodes(self) -> np.ndarray:
        """(ne, 3) fluid P2 nodes (start, end, mid) of each chain edge in chain order."""
        m = self._mesh
        a, b = self.vertices[:-1], self.vertices[1:]
        return np.column_stack([a, b, m.nv + self.edges])

    def _trace_rule(self):
        """Gauss points ξ (nq,) on every chain edge, the fluid trace basis N (nq, 3) in
        (start, end, mid) order and the weights ds (ne, nq) on the curved edges."""
        xi, w = quadrature.gauss_line(N_QUAD)
        N, dN = q2.edge_tabulate(xi)  # fluid trace basis, nodes at ξ = 0, 1/2, 1 ...
        N, dN = N[:, [0, 2, 1]], dN[:, [0, 2, 1]]  # ... reordered to (start, end, mid)
        m = self._mesh
        X = np.concatenate([m.points, m.midpoints])[self.edge_nodes()]  # (ne, 3, 2)
        tang = np.einsum("qa,ead->eqd", dN, X)
        return xi, N, w[None, :] * np.linalg.norm(tang, axis=-1)

    def blocks(self, layout, fluid_dirichlet: np.ndarray):
        """Coupling elements: dofs (ne, nd) and the constant matrices A (ne, nd, nd)."""
        xi, N, ds = self._trace_rule()
        fn = self.edge_nodes()
        seg, s = self.adapted.edge_places(self.body, xi)
        Ns, _ = q2.edge_tabulate(s.ravel())
        Ns = Ns.reshape(*s.shape, 3)
        lo = seg.min(axis=1)
        span = int((seg.max(axis=1) - lo).max()) + 1 if self.n_edges else 1
        n_sn = 2 * span + 1
        # solid nodes of each element: chain positions 2 lo … 2 lo + 2 span
        pos = 2 * lo[:, None] + np.arange(n_sn)
        valid = pos < len(self.chain_nodes)
        snodes = np.where(valid, self.chain_nodes[np.minimum(pos, len(self.chain_nodes) - 1)], -1)
        # value of each element solid node's basis at each point
        Ms = np.zeros((self.n_edges, len(xi), n_sn))
        rel = 2 * (seg - lo[:, None])
        for k in range(3):
            np.put_along_axis(Ms, (rel + k)[..., None], Ns[..., k:k + 1], axis=2)
        mu = np.column_stack([1.0 - xi, xi])  # (nq, 2)
        Mf = np.einsum("eq,qa,qk->eak", ds, N, mu)  # ∫ N_a μ_k
        Msl = np.einsum("eq,eqj,qk->ejk", ds, Ms, mu)  # ∫ N^s_j μ_k
        nf, ns = 6, 2 * n_sn
        nd = nf + ns + 4
        A = np.zeros((self.n_edges, nd, nd))
        for c in range(2):
            rf = 2 * np.arange(3) + c
            rs = nf + 2 * np.arange(n_sn) + c
            rl = nf + ns + 2 * np.arange(2) + c
            A[:, rf[:, None], rl[None, :]] = Mf
            A[:, rs[:, None], rl[None, :]] = -Msl
            A[:, rl[:, None], rf[None, :]] = Mf.transpose(0, 2, 1)
            A[:, rl[:, None], rs[None, :]] = -Msl.transpose(0, 2, 1)
        udofs = layout.dofs("uf", fn).reshape(-1, nf)
        sdofs = np.where(snodes[:, :, None] >= 0, layout.dofs("us", snodes, self.body), -1).reshape(-1, ns)
        stride = 2 if self.continuous else 4
        ldofs = layout.dofs("lf", stride * np.arange(self.n_edges)[:, None] + np.arange(4), self.body)
        dofs = np.hstack([udofs, sdofs, ldofs]).astype(np.int64)
        # an end's multiplier of component c is dropped where that end's velocity is
        # prescribed, except at a no-slip end (both components) of an edge whose other
        # nodes are free, at the curve's start: the edge leaving the wall at the clamped
        # attachment keeps both, so the fluid along it is held (a free end taken onto a
        # wall by the film rule stays free)
        fixed = np.isin(udofs, fluid_dirichlet).reshape(-1, 3, 2)  # (ne, node: start, end, mid, c)
        rest = fixed[:, [1, 0], :] | fixed[:, [2, 2], :]
        start = (np.column_stack([self.tau[:-1], self.tau[1:]]) == 0.0)[:, :, None]
        wall = fixed[:, :2, :].all(axis=2, keepdims=True) & ~rest.any(axis=2, keepdims=True) & start
        disabled = (fixed[:, :2, :] & ~wall).reshape(-1, 4)  # (ne, 4): (start, end) × c
        # an edge shared with an earlier curve's γ^f (two leaflets touching, the fluid
        # between them squeezed out) is coupled to that curve's body only; a continuous
        # λ keeps the end it shares with an edge of its own
        shared = self.shared
        if self.continuous:
            own = np.zeros(len(self.vertices), dtype=bool)
            own[:-1] |= ~shared
            own[1:] |= ~shared
            disabled |= ~np.column_stack([own[:-1], own[:-1], own[1:], own[1:]])
        else:
            disabled |= shared[:, None]
        return dofs, A, np.unique(ldofs[disabled])

    def edge_multipliers(self, lf: np.ndarray) -> np.ndarray:
        """(ne, 2, 2) λ^fsi at the (start, end) of every chain edge, per component."""
        if self.continuous:
            v = lf[: self.n_line].reshape(-1, 2)
            return np.stack([v[:-1], v[1:]], axis=1)
        return lf[: self.n_line].reshape(-1, 2, 2)

    def force(self, lf: np.ndarray) -> np.ndarray:
        """(2,) force of the fluid on the solid, ∫_γf λ^fsi dγ (§4.2: λ^fsi is the
        traction between fluid and solid; the solid rows carry −∫ w^s·λ, so +λ acts on
        the solid), plus the free-end point multiplier when there is one."""
        xi, _, ds = self._trace_rule()
        mu = np.column_stack([1.0 - xi, xi])  # (nq, 2)
        f = np.einsum("eq,qk,ekc->c", ds, mu, self.edge_multipliers(lf))
        return f + (lf[self.n_line:self.n_line + 2] if self.ends is not None else 0.0)

    def end_block(self, layout, fluid_dirichlet: np.ndarray):
        """Free-end point constraint: dofs (1, 18), A (1, 18, 18), disabled λ dofs."""
        fe = self.ends
        mesh = self._mesh
        t = fe.triangle
        coords = np.concatenate([mesh.points[mesh.triangles[t]], mesh.midpoints[mesh.tri_edges[t]]])
        X = _invert_p2(coords, np.asarray(fe.point, float))
        phi, _ = elements.p2plus(X[None])
        nodes = np.concatenate([mesh.triangles[t], mesh.nv + mesh.tri_edges[t], [mesh.nv + mesh.ne + t]])
        tip = self.chain_nodes[-1]
        nd = 14 + 2 + 2
        A = np.zeros((1, nd, nd))
        for c in range(2):
            rf = 2 * np.arange(7) + c
            A[0, rf, 16 + c] = phi[0]
            A[0, 16 + c, rf] = phi[0]
            A[0, 14 + c, 16 + c] = -1.0
            A[0, 16 + c, 14 + c] = -1.0
        ud = layout.dofs("uf", nodes).ravel()
        sd = layout.dofs("us", tip, self.body)
        ld = layout.dofs("lf", self.n_line + np.arange(2), self.body)
        dofs = np.concatenate([ud, sd, ld])[None].astype(np.int64)
        carried = np.abs(phi[0]) > 1e-12
        disabled = [ld[c] for c in range(2)
                    if np.all(np.isin(ud[2 * np.flatnonzero(carried) + c], fluid_dirichlet))]
        return dofs, A, np.array(disabled, dtype=np.int64)


def _invert_p2(coords: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Reference point of physical ``x`` in one P2 triangle (Newton on the map)."""
    X = np.array([1.0 / 3.0, 1.0 / 3.0])
    for _ in range(30):
        xq = elements.geometry_map(coords[None], X[None])[0, 0]
        J = elements.geometry_jacobian(coords[None], X[None])[0, 0]
        dX = np.linalg.solve(J, x - xq)
        X += dX
        if np.linalg.norm(dX) < 1e-15:
            break
    return X


class LinearTerm:
    """A term whose element matrices are constant: residual A x_e (the coupling)."""

    def __init__(self, dofs: np.ndarray, A: np.ndarray):
        self.dofs, self.A = dofs, A

    def element_arrays(self, x, cells, jacobian=True):
        d = self.dofs[cells]
        xe = np.where(d >= 0, x[np.maximum(d, 0)], 0.0)
        A = self.A[cells]
        return A, np.einsum("eij,ej->ei", A, xe)


def coupling_terms(coupling: Coupling, layout, fluid_dirichlet: np.ndarray):
    """The coupling terms of one step and the λ dofs that Eq. 18 sets to zero."""
    dofs, A, off = coupling.blocks(layout, fluid_dirichlet)
    terms = [LinearTerm(dofs, A)]
    disabled = [off]
    if coupling.ends is not None:
        d, Ae, off_e = coupling.end_block(layout, fluid_dirichlet)
        terms.append(LinearTerm(d, Ae))
        disabled.append(off_e)
    return terms, np.concatenate(disabled).astype(np.int64)
