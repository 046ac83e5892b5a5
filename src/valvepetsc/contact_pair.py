"""Contact between two deformable bodies (§2.3, Eq. 15, §4.3 generalised to a deformable
master): slave nodes against master segments, the traction carried across by integration.

The paper's contact (§2.3, §4.3) is between a solid and a rigid surface: one multiplier
λ_i per node of γ^c, the gap δ_i = (x_i − x^c)·n^c at that node, Eq. 15 decided at every
Newton iteration.  Here the rigid surface is the boundary of another deformable body (a
second block, the other leaflet).  The discretisation:

**Slave nodes, master segments (single pass).**  One surface is the *slave*: it carries
the multipliers, one per node, as λ^c does in §4.5's layout.  The other is the *master*:
its quadratic edges are the "contact surface" of §2.3, now moving; the gap is measured
along the master's outward normal n at the closest point π(x) on them.  Checking each
surface against the other (two passes) was not chosen: where the meshes match the two
sets of conditions coincide (a singular saddle-point matrix), where they do not they
over-constrain the interface.  A master *corner* between two slave nodes is held by no row,
though: where two bodies meet corner to corner (two leaflets' tips) a second term with only
the master's corner nodes as slave (its tip chain) holds them, the rows of the two terms
then constraining different points.

**The traction, not point forces.**  The multipliers are the nodal values of a contact
traction λ_h = Σ_i Φ_i λ_i on the slave (Φ_i piecewise linear on the two halves of each
quadratic edge, so λ_i ≥ 0 gives λ_h ≥ 0 everywhere and λ_h = const is representable).
It acts on the slave, λ_h n at each point p, and reversed on the master at π(p),
integrated over the slave in sub-segments cut where the slave crosses the master's
element borders (mortar segmentation), so the force on master node b is ∫ λ_h N_b(π(p)) n
ds exactly for a flat contact.  That is what makes the **contact patch test** pass with
non-matching meshes, either body as master: a uniform pressure p between two blocks is
reproduced (λ_i = p) because both bodies receive the consistent nodal forces of that
pressure.  Classical node-to-segment puts λ_i as a point force at π(x_i), i.e. integrates
the master's shape functions with the slave's nodes: exact only when the meshes match.
(Measured: integrating each half edge whole, without the cuts at the master's element
borders, puts the patch test's pressure off by 6 % and 20 %; with matching meshes it is
exact either way.)

**The gap of a node's row: at the node (default) or weighted.**  ``gap="node"`` collocates
it at the slave node exactly as §4.3 does, δ_i = (x_i − π(x_i))·n: an active slave node
lies on the master to round-off.  ``gap="mortar"`` uses the mortar method's weighted gap,
the mean ḡ_i = ∫ Φ_i g ds / ∫ Φ_i ds of the pointwise gap g over the node's support.
Both pass the patch test to round-off.  Measured in ``tests/unit/test_contact_pair.py``:
a cantilever's tip corner resting on a second beam stays on it to 1e-14 L with ``node``
and goes in by 5–7e-5 L (0.3 % of the thickness) with ``mortar``; along a long curved
contact (two stacked cantilevers, non-matching meshes) the pressure scatters about its
mean by ±47 % with ``node`` and ±10 % with ``mortar`` (±15 %, ±4 % on meshes twice as
fine), with the same deflections (to 1e-7 of the tip's).  The default is ``node``: leaflets
first touch at their tips, and what the FSI acceptance counts is nodes inside the other
leaflet; the mortar gap is there for contact pressure distributions.

**Which body is slave.**  The patch test holds either way (tested both ways).  The slave's
nodes are the ones kept out of the other body; the master's nodes may enter the slave
between slave nodes by a little (measured 2e-8 L for the stacked cantilevers), so take the
finer surface as slave.  For two leaflets of one mesh size either works; results differ at
discretisation level.

**Quadratic surfaces.**  The gap uses the master's quadratic edges (closest point by
Newton), the traction integral the slave's quadratic edges (Gauss points on every
sub-segment): curvature enters the forces and the gaps, unlike the rigid collocation of
§4.3, which takes the nodes alone and which the paper calls acceptable for fine meshes.

**Complementarity** per slave node (semismooth Eq. 15, as :mod:`valvepetsc.kernels.contact`)
with the nodal force w_i λ_i (w_i the node's tributary length at x^n) against c δ_i:
w_i λ_i − max(0, w_i λ_i − c δ_i) = 0.  A slave node whose closest master point would be
beyond the master's end (its support, for ``mortar``) sees no master and has λ_i = 0.  A
slave node whose dofs are all prescribed must not be on γ^c (its row would be empty).

**Candidates.**  The assembly pattern is fixed for a Newton solve, so each slave node gets
at the start of the step (x^n) a window of master edges, those whose bounding boxes come
within ``reach`` of its own edges' (sorted along one axis, not all pairs), plus one edge
either side.  A converged state that needs an edge outside a window raises
:class:`ContactReachError` rather than return a wrong answer.

Dofs: the term numbers u_s of both surfaces' nodes through the layout (``us``, each in
its body's block: the two surfaces may belong to one solid mesh or to two leaflets) and
its multipliers as ``lc[first + i]`` of the slave body's block for slave chain node i.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numba import njit

from valvepetsc.fem import q2
from valvepetsc.fem.quadrature import gauss_line
from valvepetsc.kernels.contact_pair import pair_nodes, signed_distances
from valvepetsc.mesh import MeshError
from valvepetsc.problem import Body, Share


#: The gap of each node's complementarity row (:class:`PairContactTerm`).
GAPS = ("node", "mortar")


class ContactReachError(RuntimeError):
    """A contact zone left the candidate window of master edges chosen at x^n."""


def ccw_chain(mesh, parts: str | Sequence[str]) -> np.ndarray:
    """Nodes of one part, or of parts joined end to end, in order counter-clockwise
    around the solid (the body on the left): a chain ``c`` with edges
    (c[2k], c[2k+1], c[2k+2]).

    Raises :class:`~valvepetsc.mesh.MeshError` for unknown names, a part whose edges do
    not all run the same way round, or parts that do not join into one open chain.
    """
    names = [parts] if isinstance(parts, str) else list(parts)
    pieces = []
    for name in names:
        bp = mesh.part(name)
        if np.all(bp.ccw):
            pieces.append(bp.nodes)
        elif not np.any(bp.ccw):
            pieces.append(bp.nodes[::-1])
        else:
            raise MeshError(f"solid boundary part '{name}' runs both ways round the solid")
    chain = pieces.pop(0)
    while pieces:
        for k, p in enumerate(pieces):
            if p[0] == chain[-1]:
                chain = np.concatenate([chain, p[1:]])
                break
            if p[-1] == chain[0]:
                chain = np.concatenate([p[:-1], chain])
                break
        else:
            raise MeshError(f"solid boundary parts {names} do not join into one chain")
        pieces.pop(k)
    if chain[0] == chain[-1] or len(np.unique(chain)) != len(chain):
        raise MeshError(f"solid boundary parts {names} form a closed or self-touching chain")
    return np.ascontiguousarray(chain, dtype=np.int64)


@njit(cache=True)
def _windows(qlo, qhi, elo, ehi, axis):
    """[k0, k1) of the boxes [elo, ehi] overlapping each query box [qlo, qhi] (k1 = k0 = 0
    for none): boxes sorted by their low end along ``axis``, each query scanning only the
    boxes whose low end lies within one box size below its own range."""
    n, m = qlo.shape[0], elo.shape[0]
    order = np.argsort(elo[:, axis])
    low = elo[order, axis]
    size = np.max(ehi[:, axis] - elo[:, axis])
    out = np.zeros((n, 2), dtype=np.int64)
    for i in range(n):
        a = np.searchsorted(low, qlo[i, axis] - size)
        z = np.searchsorted(low, qhi[i, axis], side="right")
        k0, k1 = m, -1
        for r in range(a, z):
            e = order[r]
            if (elo[e, 0] <= qhi[i, 0] and ehi[e, 0] >= qlo[i, 0]
                    and elo[e, 1] <= qhi[i, 1] and ehi[e, 1] >= qlo[i, 1]):
                k0 = min(k0, e)
                k1 = max(k1, e + 1)
        if k1 > k0:
            out[i, 0], out[i, 1] = k0, k1
    return out


def candidate_windows(slave: np.ndarray, master: np.ndarray, reach: float) -> np.ndarray:
    """Master edges [k0, k1) near each slave chain node (ms, 2), from positions.

    ``slave`` (ms, 2), ``master`` (mm, 2) are the chains' node positions.  A master edge
    is a candidate of node i when its nodes' bounding box, grown by ``reach``, meets that
    of the slave edges through i; the window spans the first to the last candidate.
    """
    ms = len(slave)
    i = np.arange(ms)
    lo = np.where(i % 2 == 0, np.maximum(i - 2, 0), i - 1)
    hi = np.where(i % 2 == 0, np.minimum(i + 2, ms - 1), i + 1)
    span = np.arange(5)
    idx = np.minimum(lo[:, None] + span, hi[:, None])  # (ms, 5) the nodes of i's edges
    qlo = slave[idx].min(axis=1) - reach
    qhi = slave[idx].max(axis=1) + reach
    ed = master[np.arange(0, len(master) - 2, 2)[:, None] + np.arange(3)]  # (ne, 3, 2)
    elo, ehi = ed.min(axis=1), ed.max(axis=1)
    axis = int(np.argmax(np.ptp(master, axis=0)))
    return _windows(np.ascontiguousarray(qlo), np.ascontiguousarray(qhi),
                    np.ascontiguousarray(elo), np.ascontiguousarray(ehi), axis)


def signed_distance(points: np.ndarray, master: np.ndarray) -> np.ndarray:
    """Signed distance (n,) of ``points`` to the master chain's quadratic edges (node
    positions ``master`` (mm, 2)), > 0 on the side of its outward normal (the tangent turned
    clockwise); +inf where the nearest point is a chain end (beyond the master, no side)."""
    return signed_distances(np.ascontiguousarray(points, dtype=np.float64),
                            np.ascontiguousarray(master, dtype=np.float64))


def tributary_lengths(slave: np.ndarray, quadrature: int = 3) -> np.ndarray:
    """w_i = ∫ Φ_i ds (ms,) of the piecewise-linear Φ_i on the slave chain at ``slave``."""
    s, w = gauss_line(quadrature)
    ne = (len(slave) - 1) // 2
    e = slave[2 * np.arange(ne)[:, None] + np.arange(3)]  # (ne, 3, 2)
    out = np.zeros(len(slave))
    for half in range(2):
        xi = 0.5 * (half + s)  # points of this half, (nq,)
        _, dN = q2.edge_tabulate(xi)
        J = np.linalg.norm(np.einsum("qa,ead->eqd", dN, e), axis=2)  # (ne, nq)
        up = 2 * xi - half  # Φ of the node at the half's far end (0 → 1)
        out[2 * np.arange(ne) + half] += 0.5 * J @ (w * (1 - up))
        out[2 * np.arange(ne) + half + 1] += 0.5 * J @ (w * up)
    return out


class PairContactTerm:
    """Frictionless contact of slave nodes against master segments (§2.3, Eq. 15).

    One element per slave chain node i: its u_s, the u_s of the master nodes in its
    window, and λ_i = ``lc[first + i]``.  Rows: the complementarity row of node i and its
    share of the contact traction on both bodies (:mod:`valvepetsc.kernels.contact_pair`).

    Parameters
    ----------
    slave, master : node numbers of the two chains (:func:`ccw_chain`), each
        counter-clockwise around its own body, disjoint if on one body.
    layout : a Layout with fields ``us`` and ``lc``.
    xn : (nn, 2) configuration x^n of the solid (indexed by node number), or a pair
        (slave body's, master body's) when the chains lie on two bodies.
    c : complementarity scaling > 0, force per length² (e.g. G); moves no converged
        solution, only Newton's path.
    dt : Δt; x^{n+1} = x^n + Δt u_s.
    first : index of the first multiplier inside ``lc``.
    reach : search distance for master candidates at x^n (default: twice the longest
        edge chord of either surface).  A body may approach the other by at most about
        this much within one step.
    gap : ``"node"``: each row's gap is δ_i at the slave node (collocation, §4.3);
        ``"mortar"``: its weighted mean ḡ_i = ∫Φ_i g ds / ∫Φ_i ds over the node's support.
    quadrature : Gauss points per sub-segment (3: exact for flat contact, degree 5).
    bodies : (slave body, master body): the layout blocks of their ``us`` (and the
        slave's ``lc``); default one body.
    """

    def __init__(self, slave: np.ndarray, master: np.ndarray, layout, xn,
                 c: float = 1.0, dt: float = 1.0, first: int = 0, reach: float | None = None,
                 gap: str = "node", quadrature: int = 3, bodies: tuple[int, int] = (0, 0)):
        slave = np.asarray(slave, dtype=np.int64)
        master = np.asarray(master, dtype=np.int64)
        for name, ch in (("slave", slave), ("master", master)):
            if ch.ndim != 1 or len(ch) < 3 or len(ch) % 2 == 0:
                raise MeshError(f"{name} chain needs 2k+1 >= 3 nodes, got {ch.shape}")
        if bodies[0] == bodies[1] and np.intersect1d(slave, master).size:
            raise MeshError("slave and master chains share nodes")
        if not (c > 0 and np.isfinite(c)) or not (dt > 0 and np.isfinite(dt)):
            raise ValueError(f"contact scaling c and dt must be > 0, got c={c}, dt={dt}")
        if gap not in GAPS:
            raise ValueError(f"contact gap must be one of {GAPS}, got '{gap}'")
        self.weighted = gap == "mortar"
        self.nodes, self.master, self.c, self.dt = slave, master, float(c), float(dt)
        self.points = np.concatenate([slave, master])
        self.ms = len(slave)
        xs, xm = (xn, xn) if bodies[0] == bodies[1] else xn
        self.xn = np.concatenate([np.asarray(xs, dtype=np.float64)[slave],
                                  np.asarray(xm, dtype=np.float64)[master]])
        sx, mx = self.xn[:self.ms], self.xn[self.ms:]
        if reach is None:
            chords = [np.linalg.norm(p[2::2] - p[:-2:2], axis=1).max() for p in (sx, mx)]
            reach = 2.0 * max(chords)
        self.reach = float(reach)
        self.window = candidate_windows(sx, mx, self.reach)
        self.weight = tributary_lengths(sx, quadrature)
        self.sq, self.wq = gauss_line(quadrature)
        lc = layout.block("lc", bodies[0])
        self.lc0 = lc.start + int(first)
        if first + self.ms > lc.stop - lc.start:
            raise ValueError(f"layout has {lc.stop - lc.start} contact multipliers, "
                             f"need {first + self.ms}")
        self.udofs = np.concatenate([layout.dofs("us", slave, bodies[0]),
                                     layout.dofs("us", master, bodies[1])])
        self.dofs = self._element_dofs()

    def _element_dofs(self) -> np.ndarray:
        ms, nem = self.ms, (len(self.master) - 1) // 2
        k0, k1 = self.window[:, 0], self.window[:, 1]
        has = k1 > k0
        lo = np.where(has, np.maximum(k0 - 1, 0), 0)
        hi = np.where(has, np.minimum(k1 + 1, nem), 0)
        nm = np.where(has, 2 * (hi - lo) + 1, 0)  # master nodes per element
        M = max(int(nm.max()), 1)
        i = np.arange(ms)
        s_lo = np.where(i % 2 == 0, np.maximum(i - 2, 0), i - 1)
        s_hi = np.where(i % 2 == 0, np.minimum(i + 2, ms - 1), i + 1)
        r = np.arange(5)
        sl = np.where(s_lo[:, None] + r <= s_hi[:, None], s_lo[:, None] + r, -1)
        r = np.arange(M)
        ml = np.where(r < nm[:, None], ms + 2 * lo[:, None] + r, -1)
        pts = np.hstack([sl, ml])  # (ms, 5 + M) indices into self.points, −1 unused
        d = np.where(pts[..., None] >= 0, self.udofs[np.maximum(pts, 0)], -1)
        return np.ascontiguousarray(np.column_stack(
            [d.reshape(ms, -1), self.lc0 + i]), dtype=np.int64)

    @property
    def n(self) -> int:
        """Number of slave nodes (multipliers)."""
        return self.ms

    def positions(self, x: np.ndarray) -> np.ndarray:
        """x^{n+1} (slave chain, then master chain) from the global state ``x``."""
        return self.xn + self.dt * x[self.udofs]

    def multipliers(self, x: np.ndarray) -> np.ndarray:
        """λ (ms,) in slave chain order, tractions (force per current length)."""
        return np.asarray(x[self.lc0:self.lc0 + self.ms], dtype=np.float64)

    def _evaluate(self, x: np.ndarray, cells: np.ndarray, jacobian: bool):
        cells = np.asarray(cells, dtype=np.int64)
        k, nd = len(cells), self.dofs.shape[1]
        A = np.empty((k, nd, nd) if jacobian else (0, nd, nd))
        b = np.empty((k, nd))
        delta, status, escaped = np.empty(k), np.empty(k, np.int64), np.empty(k, np.bool_)
        pair_nodes(A, b, delta, status, escaped, cells, np.ascontiguousarray(self.positions(x)),
                   self.ms, self.window, np.ascontiguousarray(x[self.lc0 + cells]),
                   self.weight[cells], self.c, self.dt, self.sq, self.wq, self.weighted,
                   jacobian)
        return A, b, delta, status, escaped

    def element_arrays(self, x: np.ndarray, cells: np.ndarray, jacobian: bool = True):
        A, b, *_ = self._evaluate(x, cells, jacobian)
        return (A if jacobian else None), b

    def state(self, x: np.ndarray):
        """(λ, δ, active) of all slave nodes at ``x``; δ = +inf where a node sees no
        master.  Raises :class:`ContactReachError` if the contact left a window: a node
        whose support lies partly in zones beyond its window and which is inside the
        master there (:func:`signed_distance` < 0).  Outside the master, λ_i = 0 is the
        node's right answer whatever edge it faces: a window is only a box search's choice
        at xⁿ (an inclined master's nearest edge may lie outside the boxes of the slave's
        edges), and the next step searches again from here."""
        _, _, delta, status, escaped = self._evaluate(x, np.arange(self.ms), False)
        bad = np.flatnonzero(escaped)
        if bad.size:
            p = self.positions(x)
            bad = bad[signed_distance(p[bad], p[self.ms:]) < 0.0]
        if bad.size:
            raise ContactReachError(
                f"slave node(s) {self.nodes[bad[:10]].tolist()} reach master edges beyond "
                f"those found within reach {self.reach:.3g} at the start of the step; "
                "give the contact a larger reach")
        return self.multipliers(x), delta, status == 1

    def switches(self, x: np.ndarray) -> np.ndarray:
        """The active set at ``x`` (Eq. 15)."""
        _, _, _, status, _ = self._evaluate(x, np.arange(self.ms), False)
        return status == 1

    def resultant(self, x: np.ndarray) -> np.ndarray:
        """Total contact force (2,) on the slave, ∫ λ_h n ds."""
        _, b, *_ = self._evaluate(x, np.arange(self.ms), False)
        return -b[:, :10].reshape(-1, 5, 2).sum(axis=(0, 1))


#: The history columns of each leaflet–leaflet contact (suffixed ``_k`` for pair k ≥ 1):
#: active slave nodes, their total and smallest λ, the smallest gap.
PAIR_COLUMNS = ("pair_active", "pair_force", "pair_gap_min", "pair_lambda_min")


@dataclass(frozen=True, eq=False)
class ContactPair(Body):
    """A leaflet–leaflet contact of a run (pair ``index``), a body of the step's problem
    (:mod:`valvepetsc.problem`) with no blocks of its own: the slave and master leaflets,
    their γ^c chains, where the slave's multipliers start in its ``lc`` block, both
    leaflets' nodes in the run's configuration, the scaling c and the gap rule."""

    slave: int
    master: int
    slave_chain: np.ndarray
    master_chain: np.ndarray
    first: int
    nodes: tuple[slice, slice]
    c: float
    gap: str
    index: int

    def share(self, level, own, blocks) -> Share:
        """Its term of the step (Eq. 15 between the leaflets at x̃)."""
        sc = level.scheme
        term = PairContactTerm(self.slave_chain, self.master_chain, level.layout,
                               (sc.xs[self.nodes[0]], sc.xs[self.nodes[1]]), self.c, sc.dt, self.first,
                               gap=self.gap, bodies=(self.slave, self.master))
        return Share((term,), roles={"pair": term})

    def columns(self) -> tuple[str, ...]:
        return tuple(c if self.index == 0 else f"{c}_{self.index}" for c in PAIR_COLUMNS)

    def row(self, sample) -> dict:
        """Active slave nodes, their λ and the smallest gap seen."""
        lam, delta, active = sample.problem.share(self).roles["pair"].state(sample.x)
        seen = np.isfinite(delta)
        vals = (int(active.sum()), float(lam[active].sum()), float(delta[seen].min()) if seen.any() else float("nan"),
                float(lam[active].min()) if active.any() else float("nan"))
        return dict(zip(self.columns(), vals))
