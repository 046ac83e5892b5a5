"""The per-step quantities of an FSI run (§5): the rows of ``history.csv`` and the run's
``summary.json`` — per leaflet its tip, contact, the force of the fluid on it, the flux
through a section downstream of it and the leakage, its geometric orifice, peak stress and
wall shear (the valve metrics' inputs, :mod:`valvepetsc.metrics`); Δp across the valve, the
inflow, the probes, the element counts and the time split.  A row is the inflow, Δp and the
columns of its items (:func:`step_row`): the :class:`Valve` (the leaflets'), every body of the
step's problem that has columns (:class:`valvepetsc.problem.Body`: a leaflet–leaflet contact,
a compliant wall, any new kind) and the :class:`Probes`, each from the step's
:class:`Sample`."""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np

from valvepetsc import metrics, post
from valvepetsc.config import Run
from valvepetsc.fem import q2
from valvepetsc.fem.quadrature import square
from valvepetsc.leaflets import Body
from valvepetsc.materials import Material
from valvepetsc.mesh import TriMesh
from valvepetsc.solid import cauchy_stress
from valvepetsc.solidmesh import SolidMesh

HISTORY = ("step", "t", "dt", "tip_x", "tip_y", "contact_active", "contact_force", "gap_min",
           "dp", "F_x", "F_y", "p_tip_min", "q_in", "q_section", "q_swept", "leak", "A_x", "stop_gap", "stop_force",
           "rod_force", "rod_error", "orifice", "stress_max", "stress_x", "stress_y", "wss_upstream",
           "wss_downstream", "triangles", "coupling_edges",
           "newton_its", "t_adapt", "t_map", "t_assemble", "t_factor", "t_solve", "t_step")
#: The columns of each leaflet (suffixed ``_i`` for leaflet i ≥ 1).
BODY_COLUMNS = ("tip_x", "tip_y", "contact_active", "contact_force", "gap_min", "F_x", "F_y", "p_tip_min",
                "q_section", "q_swept", "leak", "A_x", "stop_gap", "stop_force", "rod_force", "rod_error",
                "orifice", "stress_max", "stress_x", "stress_y", "wss_upstream", "wss_downstream")
#: The columns of each probe ``name`` of ``[probes]``: the fluid's pressure and velocity there,
#: and the leaflet it lies in (−1: none; then the others are nan).
PROBE_COLUMNS = ("p_{}", "ux_{}", "uy_{}", "in_leaflet_{}")
NO_MUSCLE = dict.fromkeys(("A_x", "stop_gap", "stop_force", "rod_force", "rod_error"), float("nan"))


def columns(items: Sequence) -> tuple[str, ...]:
    """The history's columns: :data:`HISTORY` (the run's, the first leaflet's among them as
    they always were), then the columns of every item (:class:`Valve`, the bodies of the
    step's problem, :class:`Probes`: anything with ``columns()``) not already there, in
    item order."""
    out = list(HISTORY)
    for it in items:
        out += [c for c in it.columns() if c not in HISTORY]
    return tuple(out)


class Sample(NamedTuple):
    """One step as solved, for its history row: the run's settings, the base mesh, the
    step's mesh M* and system ``problem``, Newton's solution ``x``, the fluid's velocity and
    pressure there, the solid at tⁿ ``xs_old`` and tⁿ⁺¹ ``xs``, and every body's own state at
    tⁿ⁺¹ (``owns``, in the problem's body order)."""

    cfg: Run
    base: TriMesh
    mesh: TriMesh
    problem: object  # valvepetsc.problem.Problem
    x: np.ndarray
    u: np.ndarray
    p: np.ndarray
    xs_old: np.ndarray
    xs: np.ndarray
    owns: tuple

    @classmethod
    def of(cls, cfg: Run, base: TriMesh, mesh: TriMesh, problem, x: np.ndarray, xs_old: np.ndarray,
           xs: np.ndarray, owns: Sequence[np.ndarray]) -> "Sample":
        return cls(cfg, base, mesh, problem, x, problem.fluid.velocity(x), problem.fluid.pressure(x), xs_old, xs,
                   tuple(owns))

    def own(self, body) -> np.ndarray:
        """The own state at tⁿ⁺¹ of ``body`` (one of the problem's bodies)."""
        return self.owns[self.problem.index(body)]


def sections_served(cfg: Run, n_bodies: int) -> list[int]:
    """The section (index into ``[post] flux_x``) each leaflet's flux is measured at: its
    own, else the last one (several leaflets across one section: a bileaflet valve)."""
    return [min(i, len(cfg.post.flux_x) - 1) for i in range(n_bodies)] if cfg.post.flux_x else []


def forward_direction(cfg: Run, bodies: Sequence[Body]) -> int:
    """The valve's forward direction along x (±1): ``[post] forward``, else the way the
    leaflets' tips point from their attachments at t = 0."""
    if cfg.post.forward is not None:
        return cfg.post.forward
    lean = sum(b.mesh.X[b.tip, 0] - b.mesh.X[b.mesh.boundary_nodes(b.spec.clamp), 0].mean() for b in bodies)
    return 1 if lean >= 0 else -1


class Valve:
    """The leaflets as one valve, for the history: their columns (:data:`BODY_COLUMNS`, per
    leaflet) and what the valve metrics' per-step columns need beyond the step: per
    leaflet the walls facing its attachment (:func:`opposite_walls`) and the leaflets it
    closes against (its contact pairs); the forward direction.  One item for all the
    leaflets, since a section's leakage is shared by the leaflets it serves."""

    def __init__(self, base: TriMesh, bodies: Sequence[Body], pairs: Sequence[tuple[int, int]], forward: int):
        self.bodies, self.forward = tuple(bodies), forward
        self.walls = [opposite_walls(base, b) for b in bodies]
        self.partners: dict[int, set[int]] = {}
        for s, m in pairs:
            self.partners.setdefault(s, set()).add(m)
            self.partners.setdefault(m, set()).add(s)

    def columns(self) -> tuple[str, ...]:
        return tuple(k if i == 0 else f"{k}_{i}" for i in range(len(self.bodies)) for k in BODY_COLUMNS)

    def row(self, sample: Sample) -> dict:
        """Per leaflet (suffix ``_i`` for leaflet i ≥ 1) its tip, contact, force, section
        flux and leakage (the section ``post.flux_x[i]`` downstream of it, or the last one,
        shared: the leakage is the section's flux minus the flux swept by all the leaflets
        it serves), muscle, geometric orifice, peak stress and wall shear."""
        cfg, mesh, x, u, p, xs = sample.cfg, sample.mesh, sample.x, sample.u, sample.p, sample.xs
        bodies, lay = self.bodies, sample.problem.layout
        lo, hi = sample.base.points.min(axis=0), sample.base.points.max(axis=0)
        outlines = [post.solid_outlines(xs[b.nodes], b.mesh.quads, samples=2)[0] for b in bodies]
        centre = mesh.cell_coords()[:, :3].mean(axis=1)
        sections = cfg.post.flux_x
        serves = sections_served(cfg, len(bodies))
        swept_by = [swept(b, b.velocity(lay, x), sample.xs_old[b.nodes]) for b in bodies]
        q = {}
        for i, b in enumerate(bodies):
            roles = sample.problem.share(b).roles
            contact, coupling, chord = roles["contact"], roles["coupling"], roles["chord"]
            r = {"tip_x": float(xs[b.nodes][b.tip, 0]), "tip_y": float(xs[b.nodes][b.tip, 1])}
            if contact is not None:
                lam, delta, active = contact.state(x)
                r.update(contact_active=int(active.sum()), contact_force=float(lam[active].sum()),
                         gap_min=float(delta.min()) + cfg.contact.clearance)  # to the wall itself
            else:
                r.update(contact_active=0, contact_force=0.0, gap_min=float("nan"))
            force = coupling.force(x[lay.block("lf", i)]) if coupling is not None else np.full(2, np.nan)
            r["F_x"], r["F_y"] = float(force[0]), float(force[1])
            near = np.linalg.norm(centre - xs[b.nodes][b.tip], axis=1) < 0.1 * (hi[1] - lo[1])
            r["p_tip_min"] = float(p[near, 0].min()) if near.any() else float("nan")
            r["q_section"] = post.flux_x(mesh, u, sections[serves[i]], lo[1], hi[1]) if sections else float("nan")
            r["q_swept"] = swept_by[i]
            r["leak"] = r["q_section"] - sum(w for w, k in zip(swept_by, serves) if k == serves[i])
            r.update(chord.state(x) if chord is not None else NO_MUSCLE)
            r["orifice"] = orifice(outlines[i], self.walls[i], [outlines[j] for j in sorted(self.partners.get(i, ()))])
            r["stress_max"], (r["stress_x"], r["stress_y"]) = peak_stress(b.mesh, b.spec.material, xs[b.nodes],
                                                                           x[lay.block("ps", i)])
            r["wss_upstream"], r["wss_downstream"] = (wall_shear(mesh, u, p, coupling.vertices, cfg.fluid.eta,
                                                                 self.forward)
                                                      if coupling is not None and coupling.n_edges else (np.nan, np.nan))
            q.update({k if i == 0 else f"{k}_{i}": v for k, v in r.items()})
        return q


class Probes:
    """The ``[probes]`` of a run as a history item (:data:`PROBE_COLUMNS` per probe, by
    :func:`probes`), each reported inside a leaflet where its outline holds it."""

    def __init__(self, points: dict, bodies: Sequence[Body]):
        self.points, self.bodies = points, tuple(bodies)

    def columns(self) -> tuple[str, ...]:
        return tuple(c.format(n) for n in self.points for c in PROBE_COLUMNS)

    def row(self, sample: Sample) -> dict:
        outlines = [post.solid_outlines(sample.xs_old[b.nodes], b.mesh.quads)[0] for b in self.bodies]
        return probes(self.points, sample.mesh, sample.u, sample.p, outlines)


def opposite_walls(base: TriMesh, body: Body) -> np.ndarray:
    """The boundary edges (m, 2, 2) of the base mesh that face the wall a leaflet is
    attached to: those whose outward normal is within 25° of the opposite of that wall's
    (the edge nearest the clamp at t = 0)."""
    bound = np.flatnonzero(base.edge_tags > 0)
    seg = base.points[base.edges[bound]]  # (nb, 2, 2)
    cell, k = np.nonzero(np.isin(base.tri_edges, bound))  # each boundary edge's triangle
    inner = base.points[base.triangles[cell, (k + 2) % 3]]  # its vertex off the edge
    where = np.searchsorted(bound, base.tri_edges[cell, k])
    d = seg[:, 1] - seg[:, 0]
    n = np.column_stack([d[:, 1], -d[:, 0]]) / np.linalg.norm(d, axis=1)[:, None]
    n[where] *= np.sign(np.einsum("bd,bd->b", n[where], seg[where, 0] - inner))[:, None]
    clamp = body.mesh.X[body.mesh.boundary_nodes(body.spec.clamp)].mean(axis=0)
    attached = n[np.argmin(_segment_distance(clamp[None], seg)[0])]
    return seg[n @ attached < -np.cos(np.radians(25))]


def _segment_distance(points: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """Distances (n, m) of points (n, 2) to segments (m, 2, 2)."""
    a, d = seg[:, 0], seg[:, 1] - seg[:, 0]
    r = points[:, None, :] - a[None]
    s = np.clip(np.einsum("nmd,md->nm", r, d) / np.einsum("md,md->m", d, d), 0.0, 1.0)
    return np.linalg.norm(r - s[..., None] * d, axis=2)


def step_row(sample: Sample, items: Sequence) -> dict:
    """The history row of one step (``sample``): the inflow, every item's columns (the
    valve's, each body's, the probes'; anything with ``row(sample)``) and Δp between the
    probes ``upstream`` and ``downstream``."""
    lo, hi = sample.base.points.min(axis=0), sample.base.points.max(axis=0)
    q = {"q_in": post.flux_x(sample.mesh, sample.u, lo[0] + 1e-9 * (hi[0] - lo[0]), lo[1], hi[1])}
    for it in items:
        q.update(it.row(sample))
    pr = sample.cfg.probes
    q["dp"] = q["p_upstream"] - q["p_downstream"] if "upstream" in pr and "downstream" in pr else float("nan")
    return q


def probes(points: dict, mesh: TriMesh, u: np.ndarray, p: np.ndarray, outlines: Sequence[np.ndarray]) -> dict:
    """The columns of each probe (:data:`PROBE_COLUMNS`): the fluid's pressure and velocity
    at it, or nan and the leaflet whose outline (at the time the step's mesh was cut) holds
    it: the fluid under a leaflet is fictitious."""
    if not points:
        return {}
    names, pts = list(points), np.array(list(points.values()), float)
    depth = np.array([post.depth_inside(pts, o) for o in outlines]).reshape(-1, len(pts))
    inside = np.where(depth.max(axis=0, initial=0.0) > 0, depth.argmax(axis=0), -1)
    fluid = inside < 0
    vals = np.full((len(pts), 3), np.nan)
    if fluid.any():  # all at once: a point on a cell border takes the same cell as before
        vals[fluid, 0] = post.pressure_at(mesh, p, pts[fluid])
        vals[fluid, 1:] = post.velocity_at(mesh, u, pts[fluid])
    out = {}
    for k, name in enumerate(names):
        out.update({c.format(name): float(v) for c, v in zip(PROBE_COLUMNS, vals[k])})
        out[PROBE_COLUMNS[-1].format(name)] = int(inside[k])
    return out


def orifice(outline: np.ndarray, walls: np.ndarray, others: Sequence[np.ndarray]) -> float:
    """The geometric orifice of one leaflet: the smallest distance from its ``outline`` to
    the ``walls`` facing its attachment (segments) and to the ``others`` (the outlines of
    the leaflets it closes against); nan if there are none."""
    gaps = [post.polyline_distance(outline, o).min() for o in others]
    if len(walls):
        gaps.append(_segment_distance(outline, walls).min())
    return float(min(gaps)) if gaps else float("nan")


def peak_stress(mesh: SolidMesh, material: Material | float, x: np.ndarray,
                p: np.ndarray) -> tuple[float, tuple[float, float]]:
    """The largest principal Cauchy stress σ1 of the leaflet's ``material`` (its law's
    stress, :func:`valvepetsc.solid.cauchy_stress`; Eq. 6 for G alone) over the 3 × 3 Gauss
    points of every cell in the configuration ``x`` with pressures ``p``, and where it is."""
    sig = cauchy_stress(mesh, material, x, p)
    s1 = principal(sig)
    c, k = np.unravel_index(int(np.argmax(s1)), s1.shape)
    phi, _ = q2.tabulate(square(3)[0])
    return float(s1[c, k]), tuple(float(v) for v in phi[k] @ np.asarray(x)[mesh.quads[c]])


def principal(sig: np.ndarray) -> np.ndarray:
    """The largest eigenvalue of each symmetric 2 × 2 tensor (…, 2, 2)."""
    m = 0.5 * (sig[..., 0, 0] + sig[..., 1, 1])
    return m + np.hypot(0.5 * (sig[..., 0, 0] - sig[..., 1, 1]), sig[..., 0, 1])


def wall_shear(mesh: TriMesh, u: np.ndarray, p: np.ndarray, chain: np.ndarray, eta: float,
               forward: int) -> tuple[float, float]:
    """The largest |τ| on the upstream and the downstream side of the γ^f ``chain``
    (:func:`valvepetsc.post.interface_stress`), the sides named by the forward direction:
    the downstream side is the one whose normal points along it."""
    r = post.interface_stress(mesh, u, p, chain, eta)
    tangent = mesh.points[chain[1:]] - mesh.points[chain[:-1]]  # its left normal: (−t_y, t_x)
    left_down = forward * float(np.sum(-tangent[:, 1])) > 0
    up, down = ("tau_right", "tau_left") if left_down else ("tau_left", "tau_right")
    return float(np.abs(r[up]).max()), float(np.abs(r[down]).max())


def swept(body: Body, us: np.ndarray, xs: np.ndarray) -> float:
    """∫_γs u_s·ν ds, ν the normal of γ^s toward +x (the volume rate the coupled side pushes
    toward a section downstream, whichever side of the leaflet is coupled), on γ^s at tⁿ
    (``xs``): where the step's coupling ties u_f to u_s, since γ^f is cut there.  On γ^s at
    tⁿ⁺¹ the same integral differs by O(Δt); near the 5.1 release (fast rotation) by 1.7 %
    of the inflow while the fluid flux through γ^f matched the section flux to 1e-4
    (measured): an artefact of the time level, not a leak."""
    part = body.mesh.part(body.spec.coupled)
    return float(post.swept_edges(xs[part.edges], us[part.edges], part.ccw).sum())


def summary(rows: list[dict], wall: float, dt: float | None, cfg: Run | None = None, n_bodies: int = 1,
            forward: int = 1) -> dict:
    """Contact times (per leaflet: suffix ``_i`` for leaflet i ≥ 1), peak Δp, element and
    coupling counts, time split of a run whose steps are ``dt`` unless halved (None: steps
    chosen by the error estimate, whose halvings the runner counts), and the valve metrics
    (``valve``, :func:`valvepetsc.metrics.valve`) of the run ``cfg`` with ``n_bodies``
    leaflets whose valve opens along ``forward``."""
    t = np.array([r["t"] for r in rows])
    out = {"steps": len(rows), "wall_time_s": wall,
           "triangles_min": int(min(r["triangles"] for r in rows)),
           "triangles_max": int(max(r["triangles"] for r in rows)),
           "coupling_min": int(min(r["coupling_edges"] for r in rows)),
           "coupling_max": int(max(r["coupling_edges"] for r in rows)),
           "dp_max": float(np.nanmax([r["dp"] for r in rows])),
           "newton_its_mean": float(np.mean([r["newton_its"] for r in rows]))}
    if dt is not None:  # steps retried with a smaller Δt (the last one may be short to land on t_end)
        out["halvings"] = int(np.sum(np.array([r["dt"] for r in rows[:-1]]) < 0.999 * dt))
    for sfx in [""] + sorted(k[len("contact_active"):] for k in rows[0] if k.startswith("contact_active_")):
        active = np.array([r["contact_active" + sfx] for r in rows]) > 0
        if active.any():
            out["contact_first" + sfx] = float(t[active][0])
            out["contact_last" + sfx] = float(t[active][-1])
            on = np.flatnonzero(np.diff(active.astype(int)) == 1) + 1
            off = np.flatnonzero(np.diff(active.astype(int)) == -1) + 1
            out["contact_starts" + sfx] = t[on].tolist() if len(on) else [float(t[active][0])]
            out["contact_ends" + sfx] = t[off].tolist()
    stopped = np.array([r["stop_force"] > 0 for r in rows])
    if stopped.any():
        out["stop_first"], out["stop_last"] = float(t[stopped][0]), float(t[stopped][-1])
        out["stop_gap_min"] = float(np.nanmin([r["stop_gap"] for r in rows]))
        out["rod_error_max"] = float(np.nanmax(np.abs([r["rod_error"] for r in rows])))
    split = {k: float(np.sum([r[k] for r in rows])) for k in
             ("t_adapt", "t_map", "t_assemble", "t_factor", "t_solve", "t_step")}
    out["time_split_s"] = split
    out["factor_solve_share"] = (split["t_factor"] + split["t_solve"]) / max(split["t_step"], 1e-300)
    if cfg is not None and cfg.post.flux_x:
        h = {k: np.array([r[k] for r in rows], float) for k in rows[0]}
        out["valve"] = metrics.valve(h, n_bodies, [pr[:2] for pr in cfg.contact.pairs],
                                     sections_served(cfg, n_bodies), forward, cfg.fluid.rho)
    return out
