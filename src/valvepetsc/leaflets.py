"""The leaflets of an FSI run placed in the channel (issue 12): a Q2 mesh per ``[[solid]]``
table from its shape, checked to lie in the fluid and apart from the others (pure numpy,
and gmsh for mesh files); and each leaflet as a body of the step's problem
(:mod:`valvepetsc.problem`): its layout blocks and its terms.

Shapes (:class:`valvepetsc.config.Leaflet`): ``straight`` (:func:`straight`), ``centreline``
(:func:`along_centreline`: a natural cubic spline through the points, parametrised by
chord length, the strip's cross-sections parallel to the wall at the attachment) and
``mesh`` (:func:`read_quads`: 9-node quadrilaterals from gmsh with named physical lines).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple, Sequence

import numpy as np

from valvepetsc.config import ConfigError, CutCell, Leaflet
from valvepetsc.fsi import Coupling, coupling_terms
from valvepetsc.mesh import MeshError, TriMesh
from valvepetsc.muscle import ChordTerm
from valvepetsc.problem import Blocks, Body as _Body, Share
from valvepetsc.solid import ContactTerm, Inertia, SolidTerm
from valvepetsc.solidmesh import SolidMesh, from_quads, strip, strip_along

#: A centre-line may turn towards the wall up to this sine of the angle between them: the
#: cross-sections are parallel to the wall, so their length is thickness / sine.
MIN_SINE = 0.2
#: Samples per spline piece for the self-intersection check.
SAMPLES = 64


@dataclass(frozen=True, eq=False)
class Body(_Body):
    """One leaflet of a run, placed: its settings, Q2 mesh, index, where its nodes sit in the
    run's configuration ``xs`` (the bodies' nodes one after the other), its γ^c nodes, the
    tip (the coupled side's last node) and its muscle's rod length ℓ.  A body of the step's
    problem (:class:`valvepetsc.problem.Body`) whose state (xⁿ, u_s, …) the runner carries,
    since it cuts the mesh; its history columns are the valve's
    (:class:`valvepetsc.quantities.Valve`: a section's leakage is shared by its leaflets)."""

    spec: Leaflet
    mesh: SolidMesh
    index: int  # its block in the layout's solid fields and its curve in the adapted mesh
    nodes: slice
    contact_nodes: np.ndarray
    tip: int
    ell: float = float("nan")
    pair_lc: int = 0  # multipliers of the leaflet–leaflet contacts it is the slave of
    wall: object = None  # its contact wall (valvepetsc.walls), None: none
    scaling: float | None = None  # c of its contact rows (Eq. 15); None: its material's scale

    @property
    def n_us(self) -> int:
        """Size of its ``us`` block: the nodes' velocities [and the muscle's u_A]."""
        return 2 * self.mesh.nn + (self.spec.muscle is not None)

    @property
    def n_lc(self) -> int:
        """Size of its ``lc`` block: one λ^c per γ^c node (wall), per slave node of each pair
        it is the slave of [and the muscle's μ, λ_A]."""
        return len(self.contact_nodes) + self.pair_lc + 2 * (self.spec.muscle is not None)

    def velocity(self, layout, x: np.ndarray) -> np.ndarray:
        """(nn, 2) u_s of this leaflet in the global state ``x`` (its ``us`` block)."""
        start = layout.block("us", self.index).start
        return x[start:start + 2 * self.mesh.nn].reshape(-1, 2)

    # -- the body of a step's problem (valvepetsc.problem) ------------------------------
    def coupling(self, adapted, cutcell: CutCell) -> Coupling | None:
        """Its γ^f on the step's adapted mesh (§4.2), None if the run switches coupling off."""
        if not cutcell.coupling:
            return None
        return Coupling(adapted, self.mesh, self.spec.coupled, cutcell.free_end, cutcell.multiplier == "p1",
                        self.index)

    def blocks(self, level, own) -> Blocks:
        """Its blocks of the layout's solid fields in the step ``level``, whose γ^f it makes."""
        c = self.coupling(level.adapted, level.cfg.cutcell)
        return Blocks({"us": self.n_us, "ps": 3 * self.mesh.nc, "lf": c.size if c else 0, "lc": self.n_lc}, made=c)

    def share(self, level, own, blocks: Blocks) -> Share:
        """Its share of the step (:meth:`terms`), Newton starting its ``us ps lc`` blocks
        from the step's start."""
        lay, st = level.layout, level.start
        g = self.terms(lay, level.scheme, blocks.made, level.fluid_dirichlet)
        start = []
        for f, v in (("us", st.us), ("ps", st.ps), ("lc", st.lc)):
            b = lay.block(f, self.index)
            start.append((b, v[b.start - lay.offset[f]:b.stop - lay.offset[f]]))
        roles = {"solid": g.solid, "inertia": g.inertia, "contact": g.contact, "chord": g.chord, "coupling": g.coupling}
        return Share(g.terms, g.fixed, tuple(start), roles)

    def terms(self, layout, scheme, coupling: Coupling | None, fluid_dirichlet: np.ndarray) -> "LeafletTerms":
        """Its terms of one step, built with the step's ``scheme`` (the shifted xⁿ, u_s and
        A of every body, Δt_eff; :class:`valvepetsc.problem.Scheme`): the solid (Eqs.
        4–6), its inertia, contact with its wall (Eq. 15), its muscle and the coupling
        (Eqs. 14, 18), and the dofs they fix (the clamp, Eq. 18's multipliers)."""
        i, sp, dt = self.index, self.spec, scheme.dt
        xn = scheme.xs[self.nodes]
        c = self.scaling or sp.material.scale
        solid = SolidTerm(self.mesh, sp.material, layout, xn, dt, body=i)
        first = layout.block("us", i).start - layout.offset["us"]
        inertia = Inertia(self.mesh, sp.rho, layout, scheme.us[first:first + 2 * self.mesh.nn], dt, body=i) \
            if sp.rho > 0 else None
        contact = ContactTerm(self.mesh, sp.contact_parts, self.wall.surface, layout, c, xn, dt, solid=i) \
            if self.wall is not None else None
        m = sp.muscle
        chord = ChordTerm(layout, self.tip, xn, scheme.a[i], m.A[1], self.ell, m.stop, m.scaling or sp.material.scale,
                          dt, body=i) if m is not None else None
        cterms, off = coupling_terms(coupling, layout, fluid_dirichlet) if coupling else ([], np.zeros(0, np.int64))
        terms = tuple(t for t in (solid, inertia, contact, chord) if t is not None) + tuple(cterms)
        clamp = layout.dofs("us", self.mesh.boundary_nodes(sp.clamp), i).ravel()
        return LeafletTerms(solid, inertia, contact, chord, coupling, terms, np.concatenate([clamp, off]))


class LeafletTerms(NamedTuple):
    """A leaflet's share of one step's system: its terms by role (None where it has none),
    all of them in assembly order, and the dofs they fix at 0."""

    solid: SolidTerm
    inertia: Inertia | None
    contact: ContactTerm | None
    chord: ChordTerm | None
    coupling: Coupling | None
    terms: tuple
    fixed: np.ndarray


def place(spec: Leaflet, base: TriMesh, where: str) -> SolidMesh:
    """The Q2 mesh of one leaflet, checked to lie inside the fluid domain ``base``.

    Raises :class:`ConfigError` (prefixed with ``where``) for a shape that cannot be built
    (a self-intersecting centre-line, inverted cells, unknown parts) or lies outside.
    """
    try:
        if spec.shape == "straight":
            solid = straight(spec.attach, spec.tip, spec.thickness, spec.n_along, spec.n_across)
        elif spec.shape == "centreline":
            solid = along_centreline(spec.centreline, spec.thickness, spec.n_along, spec.n_across,
                                     wall_direction(base, spec.centreline[0]))
        else:
            solid = read_quads(spec.mesh, spec.clamp)
        for name in (spec.coupled, spec.clamp, *spec.contact_parts):
            solid.part(name)  # MeshError naming the parts
    except (MeshError, ValueError) as e:
        raise ConfigError(f"{where}: {e}") from None
    if spec.shape != "mesh":  # the material's angle is to the local centre-line
        solid = solid.replace(direction=solid.along())
    elif spec.material.families and solid.direction is None:
        raise ConfigError(f"{where}: the {spec.material.name} law of a gmsh leaflet needs the file's "
                          "direction field 'fibre' (docs/materials.md)")
    lo, hi = base.points.min(axis=0), base.points.max(axis=0)
    tol = 1e-9 * np.linalg.norm(hi - lo)
    out = np.flatnonzero(np.any((solid.X < lo - tol) | (solid.X > hi + tol), axis=1))
    if len(out):
        raise ConfigError(f"{where}: node at {solid.X[out[0]].tolist()} lies outside the fluid domain")
    return solid


def cell_fields(bodies: Sequence[Body], xs: np.ndarray) -> dict[str, np.ndarray]:
    """The leaflets' fibre fields per quad (:func:`valvepetsc.solid.fibre_fields`), the
    bodies' quads one after the other (NaN where a leaflet's law lacks that family)."""
    from valvepetsc.solid import fibre_fields

    each = [fibre_fields(b.mesh, b.spec.material, xs[b.nodes]) for b in bodies]
    out = {}
    for k in sorted({k for f in each for k in f}):
        width = next(f[k].shape[1:] for f in each if k in f)
        out[k] = np.concatenate([f.get(k, np.full((b.mesh.nc, *width), np.nan)) for f, b in zip(each, bodies)])
    return out


def straight(attach, tip, thickness: float, n_along: int, n_across: int) -> SolidMesh:
    """A parallelogram strip whose ``right`` side runs from ``attach`` to ``tip`` and whose
    attachment edge lies along the (horizontal) wall through ``attach``: the ``left`` side
    is ``right`` shifted along the wall so that the width is ``thickness``."""
    a, b = np.array(attach), np.array(tip)
    d = b - a
    if abs(d[1]) < 1e-12 * np.linalg.norm(d):
        raise MeshError("the leaflet must leave the wall (tip and attach on one level)")
    w = thickness * np.linalg.norm(d) / abs(d[1])
    shift = np.array([w * np.sign(-d[1]), 0.0])  # keeps the map orientation-preserving
    ref = strip((0.0, 0.0), (1.0, 0.0), 1.0, n_along, n_across, side="left")
    X = a + ref.X[:, :1] * d + ref.X[:, 1:] * shift
    return from_quads(X, ref.quads, {k: p.nodes for k, p in ref.parts.items()})


def spline(points: Sequence[Sequence[float]]):
    """The natural cubic spline through ``points`` (m, 2) in chord-length parameter, as
    vectorised functions s ∈ [0, 1] → (n, 2) of the point and of its derivative d/ds."""
    P = np.asarray(points, dtype=np.float64)
    u = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    u /= u[-1]
    h = np.diff(u)
    m = len(P)
    # second derivatives M (m, 2): natural ends, C² joins
    A = np.zeros((m, m))
    r = np.zeros((m, 2))
    A[0, 0] = A[-1, -1] = 1.0
    for i in range(1, m - 1):
        A[i, i - 1:i + 2] = h[i - 1], 2.0 * (h[i - 1] + h[i]), h[i]
        r[i] = 6.0 * ((P[i + 1] - P[i]) / h[i] - (P[i] - P[i - 1]) / h[i - 1])
    M = np.linalg.solve(A, r)

    def piece(s):
        s = np.asarray(s, dtype=np.float64)
        k = np.clip(np.searchsorted(u, s, side="right") - 1, 0, m - 2)
        return k, (s - u[k])[:, None], (u[k + 1] - s)[:, None], h[k][:, None]

    def value(s):
        k, a, b, hk = piece(s)
        return (M[k] * b**3 + M[k + 1] * a**3) / (6 * hk) + (P[k] / hk - M[k] * hk / 6) * b \
            + (P[k + 1] / hk - M[k + 1] * hk / 6) * a

    def derivative(s):
        k, a, b, hk = piece(s)
        return (M[k + 1] * a**2 - M[k] * b**2) / (2 * hk) + (P[k + 1] - P[k]) / hk - (M[k + 1] - M[k]) * hk / 6

    return value, derivative


def along_centreline(points, thickness: float, n_along: int, n_across: int,
                     wall: np.ndarray) -> SolidMesh:
    """A strip of width ``thickness`` (normal to the line) centred on the spline through
    ``points``, from the attachment (``points[0]``, on the wall of direction ``wall``) to
    the tip; cross-sections parallel to the wall, so the attachment edge lies on it, and
    ``right``/``left`` to the right/left of the direction of travel.  A straight line gives
    :func:`straight`'s parallelogram."""
    c, dc = spline(points)
    s = np.linspace(0.0, 1.0, SAMPLES * (len(points) - 1) + 1)
    _check_simple(c(s))
    t = dc(s)
    sine = (t[:, 0] * wall[1] - t[:, 1] * wall[0]) / np.linalg.norm(t, axis=1)
    if np.any(np.abs(sine) < MIN_SINE) or np.any(np.sign(sine) != np.sign(sine[0])):
        raise MeshError(f"the centre-line turns within asin({MIN_SINE}) of the wall direction "
                        "(its cross-sections are parallel to the wall)")

    def across(s):  # per unit width normal to the line, to the left of the travel
        t = dc(s)
        sine = (t[:, 0] * wall[1] - t[:, 1] * wall[0]) / np.linalg.norm(t, axis=1)
        return np.outer(1.0 / sine, wall)

    return strip_along(c, thickness, n_along, n_across, "centre", tangent=dc, across=across)


def wall_direction(base: TriMesh, point) -> np.ndarray:
    """Unit direction of the boundary edge of ``base`` nearest to ``point``, which must lie
    on the boundary (a leaflet's attachment)."""
    e = np.flatnonzero(base.edge_tags > 0)
    a, b = base.points[base.edges[e, 0]], base.points[base.edges[e, 1]]
    d = b - a
    x = np.asarray(point, dtype=np.float64)
    s = np.clip(np.einsum("ed,ed->e", x - a, d) / np.einsum("ed,ed->e", d, d), 0.0, 1.0)
    dist = np.linalg.norm(a + s[:, None] * d - x, axis=1)
    k = int(np.argmin(dist))
    if dist[k] > 1e-9 * np.ptp(base.points, axis=0).max():
        raise MeshError(f"the centre-line must start on a wall: {x.tolist()} is {dist[k]:.3g} m from one")
    return d[k] / np.linalg.norm(d[k])


def _check_simple(p: np.ndarray) -> None:
    """MeshError if the polyline ``p`` (n, 2) crosses itself."""
    a, b = p[:-1], p[1:]
    i, j = np.triu_indices(len(a), k=2)
    hit = _crossing(a[i], b[i], a[j], b[j])
    if hit.any():
        k = int(i[np.argmax(hit)])
        raise MeshError(f"the centre-line intersects itself near {a[k].tolist()}")


def _crossing(a, b, c, d) -> np.ndarray:
    """Whether segments a–b and c–d (k, 2 each) cross (properly or touching)."""
    def orient(p, q, r):
        return np.sign((q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0]))
    boxes = np.all((np.minimum(a, b) <= np.maximum(c, d)) & (np.minimum(c, d) <= np.maximum(a, b)), axis=1)
    return boxes & (orient(a, b, c) * orient(a, b, d) <= 0) & (orient(c, d, a) * orient(c, d, b) <= 0)


def read_quads(path: Path, clamp: str | None) -> SolidMesh:
    """A leaflet (or any solid) from a gmsh file of 9-node quadrilaterals (node order as
    :mod:`valvepetsc.fem.q2`, which is gmsh's); each named physical line (3-node lines) is a
    part, its chain starting at the end it shares with ``clamp`` (else as the file runs).  An
    element-data view named ``fibre`` (a vector per quadrilateral, docs/materials.md) is the
    mesh's direction field (:attr:`SolidMesh.direction`)."""
    import gmsh

    path = Path(path)
    if not path.is_file():
        raise MeshError(f"leaflet mesh not found: {path}")
    gmsh.initialize(["", "-v", "0"], readConfigFiles=False, interruptible=False)
    try:
        try:
            gmsh.open(str(path))
        except Exception as e:  # gmsh raises a bare Exception for an unreadable file
            raise MeshError(f"cannot read leaflet mesh {path}: {e}") from None
        tags, coords, _ = gmsh.model.mesh.getNodes()
        qtags, qnodes = gmsh.model.mesh.getElementsByType(10)  # 9-node quadrilaterals
        lines: dict[str, list] = {}
        for dim, tag in gmsh.model.getPhysicalGroups(1):
            name = gmsh.model.getPhysicalName(dim, tag)
            for entity in gmsh.model.getEntitiesForPhysicalGroup(dim, tag):
                for kind, _, nodes in zip(*gmsh.model.mesh.getElements(1, entity)):
                    if kind == 8:  # 3-node lines: start, end, middle
                        lines.setdefault(name, []).append(np.asarray(nodes).reshape(-1, 3))
        views = [v for v in gmsh.view.getTags() if gmsh.view.option.getString(v, "Name") == "fibre"]
        field = gmsh.view.getModelData(views[0], 0) if views else None
    finally:
        gmsh.finalize()
    if not len(qtags):
        raise MeshError(f"{path}: no 9-node quadrilaterals (gmsh: Mesh.ElementOrder = 2, recombined)")
    order = np.argsort(tags)
    tags, X = tags[order], coords.reshape(-1, 3)[order, :2]
    used = np.unique(qnodes)

    def renumber(nodes):
        return np.searchsorted(used, np.asarray(nodes))

    chains = {k: _chain(renumber(np.concatenate(v)), path, k) for k, v in lines.items()}
    if clamp in chains:
        ends = set(chains[clamp][[0, -1]].tolist())
        chains = {k: (c[::-1] if k != clamp and c[-1] in ends and c[0] not in ends else c)
                  for k, c in chains.items()}
    direction = None if field is None else _direction(field, qtags, path)
    return from_quads(X[np.searchsorted(tags, used)], renumber(qnodes).reshape(-1, 9), chains, direction)


def _direction(field, qtags: np.ndarray, path: Path) -> np.ndarray:
    """The ``fibre`` view's vectors (nc, 2) in the order of the quadrilaterals ``qtags``."""
    kind, tags, data, _, ncomp = field
    if kind != "ElementData" or ncomp < 2:
        raise MeshError(f"{path}: the direction field 'fibre' must be element data, a vector per "
                        f"quadrilateral (got {kind} with {ncomp} component(s))")
    tags = np.asarray(tags)
    if len(tags) != len(qtags) or not np.array_equal(np.sort(tags), np.sort(qtags)):
        raise MeshError(f"{path}: the direction field 'fibre' has {len(tags)} entries for "
                        f"{len(qtags)} quadrilaterals (one vector per quadrilateral)")
    values = np.asarray([np.asarray(d, dtype=np.float64)[:2] for d in data])
    out = np.empty_like(values)
    out[np.argsort(qtags)] = values[np.argsort(tags)]
    return out


def _chain(edges: np.ndarray, path: Path, name: str) -> np.ndarray:
    """Node chain (corner, mid, corner, …) of 3-node lines (start, end, mid) forming one
    open path, in the direction of the first line."""
    nxt = {int(a): (int(b), int(mid)) for a, b, mid in edges}
    prev = {int(b): (int(a), int(mid)) for a, b, mid in edges}
    if len(nxt) != len(edges) or len(prev) != len(edges):
        raise MeshError(f"{path}: the lines of part '{name}' do not form one consistently oriented chain")
    start = int(edges[0, 0])
    while start in prev and prev[start][0] != int(edges[0, 0]):
        start = prev[start][0]
    chain = [start]
    while chain[-1] in nxt and len(chain) < 2 * len(edges) + 1:
        b, mid = nxt[chain[-1]]
        chain += [mid, b]
    if len(chain) != 2 * len(edges) + 1:
        raise MeshError(f"{path}: the lines of part '{name}' do not form one open chain")
    return np.array(chain, dtype=np.int64)


def check_apart(solids: Sequence[SolidMesh], names: Sequence[str]) -> None:
    """ConfigError if two leaflets overlap (their boundaries cross or one holds a node of
    the other), quadratic edges taken as two chords."""
    for i in range(len(solids)):
        for j in range(i + 1, len(solids)):
            a, b = _chords(solids[i]), _chords(solids[j])
            I, J = np.meshgrid(np.arange(len(a)), np.arange(len(b)), indexing="ij")
            cross = _crossing(a[I.ravel(), 0], a[I.ravel(), 1], b[J.ravel(), 0], b[J.ravel(), 1])
            if cross.any() or inside(solids[i], solids[j].X[:1]) or inside(solids[j], solids[i].X[:1]):
                raise ConfigError(f"{names[i]} and {names[j]} overlap at t = 0")


def _chords(solid: SolidMesh) -> np.ndarray:
    """(2 nb, 2, 2) chords of the boundary edges (corner–mid, mid–corner)."""
    from valvepetsc.fem import q2

    e = solid.quads[:, q2.EDGES].reshape(-1, 3)  # (4 nc, 3)
    key = np.sort(e[:, [0, 2]], axis=1)
    _, inv, count = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    b = e[count[inv.ravel()] == 1]
    return np.concatenate([solid.X[b[:, [0, 1]]], solid.X[b[:, [1, 2]]]])


def inside(solid: SolidMesh, x: np.ndarray) -> bool:
    """Whether any point ``x`` (k, 2) lies in the straight-sided boundary polygon of
    ``solid`` (even–odd rule over its chords)."""
    c = _chords(solid)
    p, q = c[:, 0], c[:, 1]
    for y in x:
        up = (p[:, 1] > y[1]) != (q[:, 1] > y[1])
        xs = p[up, 0] + (y[1] - p[up, 1]) * (q[up, 0] - p[up, 0]) / (q[up, 1] - p[up, 1])
        if np.sum(xs > y[0]) % 2:
            return True
    return False
