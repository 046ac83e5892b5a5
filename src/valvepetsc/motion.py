"""Mesh motion: the base mesh follows its compliant walls (issue 27; DESIGN "Compliant walls
move the base mesh").

The displacement d of the base mesh's P2 nodes (vertices and midside nodes) is the harmonic
extension of the walls' displacement,

    ∇·(κ ∇d) = 0 in Ω,  d = η n on the compliant walls,  d = 0 on the other boundaries,

in P2 on the reference (base) mesh, each cell's stiffness κ = (|K̄| / |K|)^χ (|K̄| the mean
cell area, χ = ``stiffening``): small cells — near a leaflet, a cylinder, a corner — are
stiffer and move nearly rigidly, the large ones take up the deformation (Jacobian-based
stiffening, Tezduyar et al.).  The problem is linear on the fixed base mesh: its matrix is
factorised once (:class:`~valvepetsc.petsc.LocalSolver`, options ``-motion_*``) and each
motion is two solves.  Every rank computes the same motion.  Boundary nodes off the walls
stay put (the walls' ends are fixed), so the domain changes only where a wall moves.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from valvepetsc.assembly import build_pattern, scatter
from valvepetsc.fem import elements, quadrature
from valvepetsc.mesh import TriMesh

#: PETSc options prefix of the mesh motion's solver
PREFIX = "motion_"
#: reference points where a moved cell's Jacobian determinant must stay positive: the P2
#: nodes, the centroid and the degree-4 rule's points
_CHECK = np.concatenate([elements.reference_nodes(), quadrature.triangle(4)[0]])


class MeshFolded(ValueError):
    """A mesh motion turned cells over (their Jacobian determinant ≤ 0 somewhere)."""


def jacobian_determinants(mesh: TriMesh, X: np.ndarray = _CHECK) -> np.ndarray:
    """det(dx/dX) (nt, len(X)) of the P2 geometry map at reference points ``X``."""
    return _determinants(np.ascontiguousarray(mesh.cell_coords()), np.ascontiguousarray(elements.p2(X)[1]))


@njit(cache=True)
def _determinants(coords, dphi):
    """det(dx/dX) (nt, nq) of the P2 cells ``coords`` (nt, 6, 2), ``dphi`` (nq, 6, 2) the
    P2 basis's reference gradients at the points."""
    nt, nq = coords.shape[0], dphi.shape[0]
    out = np.empty((nt, nq))
    for t in range(nt):
        for q in range(nq):
            xX = xY = yX = yY = 0.0
            for k in range(6):
                xX += dphi[q, k, 0] * coords[t, k, 0]
                xY += dphi[q, k, 1] * coords[t, k, 0]
                yX += dphi[q, k, 0] * coords[t, k, 1]
                yY += dphi[q, k, 1] * coords[t, k, 1]
            out[t, q] = xX * yY - xY * yX
    return out


def area(mesh: TriMesh) -> float:
    """|Ω| of the curved P2 mesh (exact: det J is quadratic)."""
    X, w = quadrature.triangle(2)
    return float(np.sum(jacobian_determinants(mesh, X) @ w))


def volume_balance(rows, volume0: float) -> float:
    """The geometric conservation law over a run's history ``rows`` (``volume``, the
    mesh's area, and ``inflow_volume``, the net inflow's integral): the largest
    |change of volume − inflow volume| relative to the largest volume change."""
    change = np.array([r["volume"] for r in rows]) - volume0
    return float(np.max(np.abs(change - [r["inflow_volume"] for r in rows])) / max(np.max(np.abs(change)), 1e-300))


class MeshMotion:
    """The harmonic extension of the displacement of the base mesh's P2 nodes ``moving``
    (module docstring).  Not collective (each rank builds its own, the same)."""

    def __init__(self, base: TriMesh, moving: np.ndarray, stiffening: float = 1.0, settings=None):
        from valvepetsc.petsc import LocalSolver

        self.base = base
        self.moving = np.asarray(moving, dtype=np.int64)
        n = base.nv + base.ne
        nodes = base.cell_nodes()[:, :6]
        count = np.bincount(base.tri_edges.ravel(), minlength=base.ne)
        edges = np.flatnonzero(count == 1)
        fixed = np.zeros(n, dtype=bool)
        fixed[base.edges[edges].ravel()] = True
        fixed[base.nv + edges] = True
        self.free = np.flatnonzero(~fixed)
        index = np.full(n, -1, dtype=np.int64)
        index[self.free] = np.arange(len(self.free))
        self._nodes, self._fixed = nodes, fixed
        self._A = self._stiffness(stiffening)  # (nt, 6, 6)
        dofs = index[nodes]
        m = len(self.free)
        p = build_pattern(m, 0, m, [dofs])
        data = np.zeros(len(p.indices))
        scatter(data, np.zeros(m), p.rows[0], p.slots[0], self._A[p.cells[0]], np.zeros((0, 0)))
        self._index = index
        self._near = np.flatnonzero(np.isin(nodes, self.moving).any(axis=1))  # cells the walls' motion reaches
        self._solver = LocalSolver(p.indptr, p.indices, data, PREFIX, settings)

    def _stiffness(self, chi: float) -> np.ndarray:
        """Element matrices ∫ κ ∇φ_a · ∇φ_b of the P2 nodes, κ = (|K̄| / |K|)^χ."""
        X, w = quadrature.triangle(4)
        coords = self.base.cell_coords()
        _, dphi = elements.p2(X)
        J = elements.geometry_jacobian(coords, X)
        det = J[..., 0, 0] * J[..., 1, 1] - J[..., 0, 1] * J[..., 1, 0]
        G = np.einsum("qaj,tqji->tqai", dphi, np.linalg.inv(J))
        size = det @ w
        kappa = (size.mean() / size) ** chi
        return np.einsum("t,q,tq,tqai,tqbi->tab", kappa, w, det, G, G)

    def displacement(self, d_moving: np.ndarray) -> np.ndarray:
        """(nv + ne, 2) displacement of every P2 node for the displacement ``d_moving``
        (len(moving), 2) of the moving ones."""
        d = np.zeros((self.base.nv + self.base.ne, 2))
        d[self.moving] = d_moving
        near = self._near  # the other cells' nodes carry no values yet
        r = -np.einsum("tab,tbc->tac", self._A[near], d[self._nodes[near]])
        rows = self._index[self._nodes[near]]
        own = rows >= 0
        rhs = np.stack([np.bincount(rows[own], r[..., c][own], minlength=len(self.free)) for c in (0, 1)], axis=1)
        d[self.free] = self._solver.solve(rhs)
        return d

    def moved(self, d_moving: np.ndarray) -> TriMesh:
        """The base mesh with its P2 nodes displaced (:meth:`displacement`); raises
        :class:`MeshFolded` if a cell turns over."""
        b = self.base
        d = self.displacement(d_moving)
        mesh = b.replace(points=b.points + d[:b.nv], midpoints=b.midpoints + d[b.nv:])
        bad = np.flatnonzero((jacobian_determinants(mesh) <= 0.0).any(axis=1))
        if len(bad):
            c = mesh.cell_coords()[bad[0], :3].mean(axis=0)
            raise MeshFolded(f"the wall motion folds {len(bad)} cell(s) of the mesh (the first near "
                             f"({c[0]:.6g}, {c[1]:.6g}) m)")
        return mesh

    def close(self) -> None:
        """Free the factorisation."""
        self._solver.close()
