"""Walls as objects (issue 27; DESIGN "Bodies, walls and the step's problem").

A :class:`RigidWall` is a fluid wall the leaflets' γ^c may touch (§4.3): it owns its contact
surface (the wall itself, a half-plane if it is straight, else the polyline of its edges),
the surface Eq. 15's gap is measured to (moved into the fluid by ``[contact] clearance``)
and the film rule's edge lengths (:meth:`RigidWall.closed_film`).

A compliant wall is a named boundary part of the fluid's base mesh that moves along its
reference normal n by η, a thin elastic wall of the generalized-string kind,

    ρ_w h η_tt + k (η + τ η_t) − T (η_ss + τ η_tss) = f,   k = E h / ((1 − ν²) R²),

(s the arc length, τ a Kelvin–Voigt relaxation time, T a longitudinal tension) driven by
the fluid's traction f = (σ n)·n on it, its two ends fixed (η = 0).  Its unknown is the
normal velocity v = η_t at the wall's P2 nodes (vertices and midside nodes, the fluid's own
boundary nodes), a block of the layout's ``uw`` field; η at t^{n+1} is η̃ + Δt v (the
step's :class:`Scheme`: backward Euler or BDF2 as backward Euler from shifted values).
It is a body of the step's problem (:class:`valvepetsc.problem.Body`): its blocks ``uw``
and ``lw``, its terms, its own state (η, v), the mesh motion it drives and its columns.

Two terms, in the monolithic Newton with the fluid:

- the wall (one element per P2 edge of the part, dofs v of its start, end and middle):
  the weak form above with quadratic elements, M (v − ṽ)/Δt + K (η̃ + (Δt + τ) v) with
  M = ∫ ρ_w h ψ_a ψ_b ds and K = ∫ k ψ_a ψ_b + T ψ_a' ψ_b' ds on the reference wall;
- the coupling (one element per wall node i, dofs u_x, u_y of the fluid there, v_i and the
  multiplier λ_i of the ``lw`` block): the fluid's rows get ℓ_i λ_i, the wall's −ℓ_i λ_i·n_i,
  the multiplier's rows say ℓ_i (u_i − v_i n_i) = 0 (no slip on a wall that moves along n),
  ℓ_i = ∫ ψ_i ds.  λ_i is then the force of the fluid on the wall at node i per ℓ_i (Pa),
  the reaction of the fluid's momentum rows there; the coupling does no work of its own
  (λ·u on the fluid's side equals λ·n v on the wall's).

Where the fluid velocity at a wall node is prescribed by a [[bc]] (a corner shared with an
inlet), that multiplier component is fixed to 0 (as Eq. 18 does on walls for λ^fsi).

The wall is solved where the step began (the fluid mesh of tⁿ, as γ^f in §4.6); its
displacement η n then moves the base mesh (:mod:`valvepetsc.motion`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from valvepetsc.config import ConfigError, Wall
from valvepetsc.contact import HalfPlane, Polyline
from valvepetsc.cutcell.curve import CutCellError
from valvepetsc.fem import line, quadrature
from valvepetsc.mesh import MeshError, TriMesh
from valvepetsc.problem import Blocks, Body, Own, Share

N_QUAD = 3  # Gauss points per wall edge: exact for ψ_a ψ_b on a straight edge


@dataclass(frozen=True, eq=False)
class RigidWall:
    """The rigid wall ``part`` as the leaflets' contact wall (module docstring): ``wall`` its
    surface, admissible side the fluid; ``surface`` the one Eq. 15's gap is measured to (the
    wall moved into the fluid by the clearance; the wall itself without one); ``edges`` its
    edges as a :class:`~valvepetsc.contact.Polyline`; ``film`` the film rule's factor."""

    part: str
    wall: HalfPlane | Polyline
    surface: HalfPlane | Polyline
    edges: Polyline
    film: float

    @classmethod
    def on(cls, mesh: TriMesh, part: str, clearance: float = 0.0, film: float = 0.0,
           where: str = "contact") -> "RigidWall":
        """The wall ``part`` of ``mesh``; :class:`ConfigError` (prefixed ``where``) if the
        clearance is beyond the film rule's reach (a resting tip's film would stay open)."""
        ab = mesh.oriented(mesh.boundary_edges(part))
        edges = Polyline(mesh.points[ab[:, 0]], mesh.points[ab[:, 1]])  # the fluid on the left
        wall = _straight(mesh, part) or edges
        surface = wall
        if clearance:
            reach = film * float(np.min(np.linalg.norm(edges.b - edges.a, axis=1)))
            if not clearance < reach:
                raise ConfigError(f"{where}.clearance = {clearance:g} m must be below cutcell.film × the shortest "
                                  f"edge of '{part}' ({reach:g} m), or the fluid film under a resting tip stays open")
            if isinstance(wall, HalfPlane):
                surface = HalfPlane(tuple(np.asarray(wall.point) + clearance * np.asarray(wall.normal)), wall.normal)
            else:
                n = wall.normals
                surface = Polyline(wall.a + clearance * n, wall.b + clearance * n)
        return cls(part, wall, surface, edges, film)

    def closed_film(self, P: np.ndarray) -> np.ndarray:
        """γ^s's points ``P`` with its free end (the last point) moved onto the wall where the
        gap is below ``film`` × the length of the wall's edge there: the adapted mesh then
        closes the film between tip and wall, instead of cutting cells as thin as the gap
        (README, "The film between a free end and the contact wall")."""
        if self.film == 0:
            return P
        g, _, foot, _ = self.wall.project(P[-1:])
        e = self.edges
        h = np.linalg.norm(e.b - e.a, axis=1)[e.segments_at(foot)[0]]
        if len(h) and g[0] < self.film * h.max():
            P = P.copy()
            P[-1] = foot[0]
        return P


def _straight(mesh: TriMesh, part: str) -> HalfPlane | None:
    """The boundary part ``part`` as a half-plane, admissible side the fluid, if it is
    straight (its points within 1e-9 of its first edge's length of one line), else None."""
    e = mesh.boundary_edges(part)
    p = mesh.points[mesh.edges[e]].reshape(-1, 2)
    t = p[1] - p[0]
    n = np.array([-t[1], t[0]]) / np.linalg.norm(t)
    if np.abs((p - p[0]) @ n).max() > 1e-9 * np.linalg.norm(t):
        return None
    if (mesh.points.mean(axis=0) - p[0]) @ n < 0:
        n = -n
    return HalfPlane(tuple(p[0]), tuple(n))


class WallState(NamedTuple):
    """A wall at one time level: normal displacement ``eta`` and velocity ``v`` (m,); as the
    body's own state, the flat array (η, v) (:meth:`CompliantWall.state`)."""

    eta: np.ndarray
    v: np.ndarray


class Scheme(NamedTuple):
    """One step as backward Euler from shifted values: d/dt y = (yⁿ⁺¹ − ỹ)/``dt``."""

    dt: float
    eta: np.ndarray  # η̃
    v: np.ndarray  # ṽ


def _chain(mesh: TriMesh, part: str) -> tuple[np.ndarray, np.ndarray]:
    """The part's edges in order along it and its vertices (ne + 1), from the end with the
    smaller (x, y); :class:`MeshError` if the part is not one open line."""
    edges = mesh.boundary_edges(part)
    ends = mesh.edges[edges]
    deg = np.bincount(ends.ravel(), minlength=mesh.nv)
    tips = np.flatnonzero(deg == 1)
    if len(edges) == 0 or len(tips) != 2 or np.any(deg > 2):
        raise MeshError(f"compliant wall '{part}' is not one open line of edges")
    start = tips[np.lexsort(mesh.points[tips].T[::-1])[0]]
    by_vertex: dict[int, list[int]] = {}
    for k, (a, b) in enumerate(ends):
        by_vertex.setdefault(int(a), []).append(k)
        by_vertex.setdefault(int(b), []).append(k)
    order, verts, seen = [], [int(start)], np.zeros(len(edges), dtype=bool)
    while len(order) < len(edges):
        k = next(j for j in by_vertex[verts[-1]] if not seen[j])
        seen[k] = True
        order.append(k)
        a, b = ends[k]
        verts.append(int(b if a == verts[-1] else a))
    return edges[order], np.array(verts)


@dataclass(frozen=True, eq=False)
class CompliantWall(Body):
    """One compliant wall of a run (module docstring), body ``index``: its blocks of the
    layout's ``uw`` and ``lw`` fields, its terms, its output columns.

    ``nodes`` (m,) the fluid's P2 nodes along the wall, in order (vertex, middle, vertex, …);
    ``normal`` (m, 2) their reference outward normals; ``elements`` (ne, 3) the wall-local
    (start, end, middle) of each edge; ``length`` (m,) ℓ_i = ∫ ψ_i ds; ``M``, ``K`` (ne, 3, 3)
    the element matrices; ``stations`` the (element, s) of the output points.
    """

    spec: Wall
    index: int
    nodes: np.ndarray
    points: np.ndarray
    normal: np.ndarray
    elements: np.ndarray
    length: np.ndarray
    M: np.ndarray
    K: np.ndarray
    stations: tuple[tuple[int, float], ...]
    k: float
    R: float

    @classmethod
    def on(cls, mesh: TriMesh, spec: Wall, index: int, half_height: float) -> "CompliantWall":
        """The wall ``spec`` on the base mesh ``mesh`` (``half_height``: R where the spec has
        none); :class:`MeshError` if the part is not one open line of the mesh."""
        edges, verts = _chain(mesh, spec.part)
        ne = len(edges)
        nodes = np.empty(2 * ne + 1, dtype=np.int64)
        nodes[0::2], nodes[1::2] = verts, mesh.nv + edges
        X = np.concatenate([mesh.points, mesh.midpoints])[nodes]
        el = np.column_stack([2 * np.arange(ne), 2 * np.arange(ne) + 2, 2 * np.arange(ne) + 1])
        forward = mesh.oriented(edges)[:, 0] == verts[:-1]  # the chain runs as its triangles
        s, w = quadrature.gauss_line(N_QUAD)
        N, dN = line.tabulate(s)
        N, dN = N[:, [0, 2, 1]], dN[:, [0, 2, 1]]  # (start, end, middle)
        Xe = X[el]  # (ne, 3, 2)
        t = line.tangents(dN, Xe)  # (ne, nq, 2), along the chain
        ds = np.linalg.norm(t, axis=-1) * w  # (ne, nq)
        sign = np.where(forward, 1.0, -1.0)[:, None, None]
        # node normals: the edges' at the nodes (a vertex between two edges: their mean)
        _, dNn = line.tabulate(np.array([0.0, 1.0, 0.5]))
        tn = line.tangents(dNn[:, [0, 2, 1]], Xe)
        nn = sign * line.right_normals(tn) / np.linalg.norm(tn, axis=-1)[..., None]
        normal = np.zeros((len(nodes), 2))
        np.add.at(normal, el, nn)
        normal /= np.linalg.norm(normal, axis=1)[:, None]
        R = spec.R if spec.R is not None else half_height
        k = spec.E * spec.thickness / ((1.0 - spec.nu ** 2) * R ** 2)
        mass = np.einsum("eq,qa,qb->eab", ds, N, N)
        dpsi = dN[None, :, :] / np.linalg.norm(t, axis=-1)[..., None]  # d/ds of arc length
        K = k * mass + spec.tension * np.einsum("eq,eqa,eqb->eab", ds, dpsi, dpsi)
        length = np.zeros(len(nodes))
        np.add.at(length, el, np.einsum("eq,qa->ea", ds, N))
        stations = tuple(_station(X, el, np.asarray(p)) for p in spec.stations)
        return cls(spec, index, nodes, X, normal, el, length, spec.rho * spec.thickness * mass, K,
                   stations, k, R)

    # -- the body's blocks, terms and state ------------------------------------------------
    @property
    def n(self) -> int:
        """The wall's nodes (its ``uw`` block; ``lw`` holds two per node)."""
        return len(self.nodes)

    @property
    def ends(self) -> np.ndarray:
        """Wall-local indices of its two fixed ends."""
        return np.array([0, self.n - 1])

    def nodes_in(self, adapted) -> np.ndarray:
        """The wall's nodes in the adapted mesh ``adapted`` (cut from the base mesh: vertices
        keep their numbers, midside nodes follow their edges); :class:`CutCellError` if the
        cut moved a vertex of the wall or split an edge of it (a leaflet on the wall)."""
        mesh, verts = adapted.mesh, self.nodes[0::2]
        nmax = mesh.nv + 1
        ends = np.sort(np.column_stack([verts[:-1], verts[1:]]), axis=1)
        keys, k = mesh.edges[:, 0] * nmax + mesh.edges[:, 1], ends[:, 0] * nmax + ends[:, 1]
        pos = np.minimum(np.searchsorted(keys, k), len(keys) - 1)
        if np.any(keys[pos] != k) or np.any(mesh.points[verts] != adapted.base.points[verts]):
            raise CutCellError(f"a leaflet's γ^s cuts the compliant wall '{self.spec.part}' (not available)")
        out = np.empty_like(self.nodes)
        out[0::2], out[1::2] = verts, mesh.nv + pos
        return out

    @property
    def moving(self) -> np.ndarray:
        """The base mesh's nodes it moves: its own."""
        return self.nodes

    @property
    def part(self) -> str:
        return self.spec.part

    def rest(self) -> np.ndarray:
        """The wall at rest (η = 0, v = 0), as its own state (η, v)."""
        return np.zeros(2 * self.n)

    def state(self, own: np.ndarray) -> WallState:
        """Its own state ``own`` as η and v."""
        return WallState(own[:self.n], own[self.n:])

    def scheme(self, dt: float, shifted: np.ndarray) -> Scheme:
        """The step's :class:`Scheme` from Δt_eff and the shifted own state."""
        return Scheme(dt, *self.state(shifted))

    def check(self, cfg, base: TriMesh, leaflets) -> None:
        """Refuse what a compliant wall cannot do yet: be the contact wall, carry a leaflet's
        attachment, or cross a flux section (its ends are the rigid channel's)."""
        where = f"{cfg.path}: wall[{self.index}] ('{self.spec.part}')"
        if self.spec.part == cfg.contact.wall:
            raise ConfigError(f"{where}: a compliant contact wall is not available; make the contact wall rigid")
        for b in leaflets:
            X = b.mesh.X[b.mesh.boundary_nodes(b.spec.clamp)]
            d = np.min(np.linalg.norm(X[:, None] - self.points[None], axis=-1), axis=1)
            if np.any(d <= 1e-9 * np.ptp(base.points, axis=0).max()):
                raise ConfigError(f"{where}: a leaflet is attached to it; attach leaflets to rigid walls "
                                  "(cut the wall with [mesh] params wall_cuts)")
        lo, hi = self.points[:, 0].min(), self.points[:, 0].max()
        for x in cfg.post.flux_x:
            if lo < x < hi:
                raise ConfigError(f"{where}: post.flux_x = {x:.6g} m crosses it; put flux sections where the "
                                  "walls are rigid")

    def scales(self, scales) -> dict[str, float]:
        """Its rows' residual scales: the wall's are forces (the fluid's), the ties fluxes."""
        return {"uw": scales["uf"], "lw": scales["pf"]}

    def blocks(self, level, own: Own) -> Blocks:
        """Its ``uw`` (v per node) and ``lw`` (λ, two per node) blocks."""
        return Blocks({"uw": self.n, "lw": 2 * self.n}, {"uw": 1, "lw": 2})

    def share(self, level, own: Own, blocks: Blocks) -> Share:
        """Its terms on the step's adapted mesh, Newton starting v from its last value."""
        terms, fixed = self.terms(level.layout, self.scheme(level.scheme.dt, own.shifted), level.fluid_dirichlet,
                                  self.nodes_in(level.adapted))
        return Share(tuple(terms), fixed, ((level.layout.block("uw", self.index), own.now[self.n:]),),
                     {"wall": terms[0]})

    def terms(self, layout, scheme: Scheme, fluid_dirichlet: np.ndarray,
              nodes: np.ndarray | None = None) -> tuple[list, np.ndarray]:
        """The wall's two terms of one step and its Dirichlet dofs (value 0: the fixed ends'
        v, the multipliers where the fluid's velocity is prescribed); ``nodes`` the wall's
        nodes in the step's fluid mesh (default: the base mesh's, :attr:`nodes`)."""
        v = layout.dofs("uw", np.arange(self.n), self.index)
        lam = layout.dofs("lw", np.arange(self.n), self.index)  # (m, 2)
        u = layout.dofs("uf", self.nodes if nodes is None else nodes)  # (m, 2)
        off = lam[np.isin(u, fluid_dirichlet)]
        terms = [WallTerm(v[self.elements], self.M, self.K, scheme, self.spec.damping, self.elements),
                 WallCoupling(np.column_stack([u, v, lam]), self.length, self.normal)]
        return terms, np.concatenate([v[self.ends], off])

    def advance(self, layout, x: np.ndarray, dt: float, own: Own) -> np.ndarray:
        """The wall at tⁿ⁺¹ from Newton's solution ``x``: v, and η = η̃ + Δt v."""
        v = x[layout.block("uw", self.index)].copy()
        return np.concatenate([own.shifted[:self.n] + dt * v, v])

    def displacement(self, own: np.ndarray) -> np.ndarray:
        """(m, 2) displacement η n of the wall's nodes."""
        return own[:self.n, None] * self.normal

    # -- output --------------------------------------------------------------------------
    def columns(self) -> tuple[str, ...]:
        """History columns: η's extremes along the wall and η at each station."""
        p = self.spec.part
        return (f"eta_min_{p}", f"eta_max_{p}", *(f"eta_{p}_{i + 1}" for i in range(len(self.stations))))

    def values(self, own: np.ndarray) -> dict[str, float]:
        """The values of :meth:`columns` in its own state ``own``."""
        eta = own[:self.n]
        vals = [float(eta.min()), float(eta.max())]
        for e, s in self.stations:
            N, _ = line.tabulate(np.array([s]))
            vals.append(float(N[0, [0, 2, 1]] @ eta[self.elements[e]]))
        return dict(zip(self.columns(), vals))

    def row(self, sample) -> dict[str, float]:
        """Its columns at the step's end (``sample``, :class:`valvepetsc.quantities.Sample`)."""
        return self.values(sample.own(self))


def _station(X: np.ndarray, el: np.ndarray, p: np.ndarray) -> tuple[int, float]:
    """(element, s) of the wall point nearest ``p`` (on the chords of its edges)."""
    a, b = X[el[:, 0]], X[el[:, 1]]
    d = b - a
    s = np.clip(np.einsum("ed,ed->e", p - a, d) / np.einsum("ed,ed->e", d, d), 0.0, 1.0)
    e = int(np.argmin(np.linalg.norm(a + s[:, None] * d - p, axis=1)))
    return e, float(s[e])


class WallTerm:
    """The wall's equation on each of its edges (module docstring); linear in v."""

    def __init__(self, dofs: np.ndarray, M: np.ndarray, K: np.ndarray, scheme: Scheme, tau: float,
                 elements: np.ndarray):
        self.dofs = dofs
        self._A = M / scheme.dt + (scheme.dt + tau) * K
        # the residual's constant part: −M ṽ/Δt + K η̃ per element
        self._b0 = (-np.einsum("eab,eb->ea", M, scheme.v[elements]) / scheme.dt
                    + np.einsum("eab,eb->ea", K, scheme.eta[elements]))

    def element_arrays(self, x, cells, jacobian=True):
        A = self._A[cells]
        return (A if jacobian else None), np.einsum("kab,kb->ka", A, x[self.dofs[cells]]) + self._b0[cells]


class WallCoupling:
    """The no-slip tie of the fluid to the wall at each wall node (module docstring): dofs
    (m, 5) u_x, u_y, v, λ_x, λ_y; constant matrices."""

    def __init__(self, dofs: np.ndarray, length: np.ndarray, normal: np.ndarray):
        self.dofs = dofs
        m = len(length)
        A = np.zeros((m, 5, 5))
        for c in (0, 1):
            A[:, c, 3 + c] = A[:, 3 + c, c] = length
            A[:, 2, 3 + c] = A[:, 3 + c, 2] = -length * normal[:, c]
        self._A = A

    def element_arrays(self, x, cells, jacobian=True):
        A = self._A[cells]
        return (A if jacobian else None), np.einsum("kab,kb->ka", A, x[self.dofs[cells]])


def walls_of(run, mesh: TriMesh) -> tuple[CompliantWall, ...]:
    """The run's compliant walls on its base mesh (one line: :class:`ConfigError`)."""
    out = []
    for i, spec in enumerate(run.walls):
        try:
            y = mesh.points[mesh.edges[mesh.boundary_edges(spec.part)], 1]
            out.append(CompliantWall.on(mesh, spec, i, half_height(run, mesh, float(y.mean()))))
        except MeshError as e:
            raise ConfigError(f"{run.path}: wall[{i}]: {e}") from None
    return tuple(out)


def half_height(run, mesh: TriMesh, y_wall: float) -> float:
    """The channel's half-height at a wall whose points have the mean height ``y_wall``: its
    distance to the symmetry axis (a ``slip`` part y = const) if the run has one, else half
    the mesh's height."""
    y = mesh.points[:, 1]
    for bc in run.bcs:
        if bc.kind == "slip":
            ya = mesh.points[mesh.edges[mesh.boundary_edges(bc.boundary)], 1]
            if np.ptp(ya) <= 1e-12 * np.ptp(y):
                return abs(y_wall - float(ya.mean()))
    return 0.5 * float(np.ptp(y))
