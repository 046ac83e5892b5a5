"""The monolithic FSI time loop with contact (§4.5, §4.6; DESIGN "One time step").

Per step: (1) on the adapted mesh M* = base cut along γ^s(xⁿ) with the mapped velocity
and grid velocity, (2) Newton for all six fields (``uf pf us ps lf lc``), (3) xⁿ⁺¹ =
xⁿ + Δt u_s, (4) cut the base mesh along γ^s(xⁿ⁺¹) → M**, (5) ALE-map u to M** (which is
the next step's M*).  A step whose Newton fails is retried with Δt/2 (up to
``MAX_HALVINGS`` times); if it still fails the run stops cleanly, the last good state is
in the checkpoint.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from time import perf_counter
from types import MappingProxyType

from mpi4py import MPI
from petsc4py import PETSc

import h5py
import numpy as np

from valvepetsc import io, newton, post
from valvepetsc.ale import ale_map
from valvepetsc.assembly import Assembler, Dirichlet
from valvepetsc.config import ConfigError, Run
from valvepetsc.contact import HalfPlane
from valvepetsc.cutcell.adapt import AdaptedMesh, adapt
from valvepetsc.cutcell.curve import Curve, CutCellError
from valvepetsc.cutcell.locate import Locator
from valvepetsc.cutcell.smooth import SmoothingOptions
from valvepetsc.flow import load_mesh
from valvepetsc.fluid import (FluidTerm, VelocityConditions, fluid_sizes, natural_terms, residual_scales,
                              velocity_scale)
from valvepetsc.fsi import Coupling, coupling_terms
from valvepetsc.layout import Layout
from valvepetsc.mesh import MeshError, TriMesh
from valvepetsc.numbering import cell_ranks
from valvepetsc.petsc import EVENTS
from valvepetsc.muscle import ChordTerm
from valvepetsc.solid import ContactTerm, SolidTerm
from valvepetsc.solid import residual_scales as solid_scales
from valvepetsc.solidmesh import SolidMesh, from_quads, strip

MAX_HALVINGS = 3
HISTORY = ("step", "t", "dt", "tip_x", "tip_y", "contact_active", "contact_force", "gap_min",
           "dp", "F_x", "F_y", "p_tip_min", "q_in", "q_section", "q_swept", "leak", "A_x", "stop_gap", "stop_force",
           "rod_force", "rod_error", "triangles", "coupling_edges",
           "newton_its", "t_adapt", "t_map", "t_assemble", "t_factor", "t_solve", "t_step")
NO_MUSCLE = dict.fromkeys(("A_x", "stop_gap", "stop_force", "rod_force", "rod_error"), float("nan"))
#: Newton defaults of the FSI runs (over valvepetsc.petsc.DEFAULTS, under the run file's
#: [petsc] table and the command line).
NEWTON = MappingProxyType({
    # × each field's residual scale: 5.1's fluid rows to 4e-9 N/m (the leaflet carries
    # ~1 N/m), the solid rows to 3e-5 N/m (1e4 above their round-off floor, 1e-13 G L);
    # 1e-10 took 3.15 instead of 2.85 iterations per step (steps 4–43, measured)
    "snes_atol": 1e-9,
    "snes_divergence_tolerance": -1,  # contact rows (c δ) may start far above the first residual
    # modified Newton: one factorisation per step while each iteration shrinks the residual
    # by 1e-2 or more (5.1: 3 iterations, 1 factorisation instead of 2 and 2, measured)
    "newton_reuse_contraction": 0.2,
})
LU_EVENTS = {"t_factor": ("MatLUFactorSym", "MatLUFactorNum"), "t_solve": ("MatSolve",)}


def leaflet(cfg, base: TriMesh) -> SolidMesh:
    """The Q2 leaflet of a run: a parallelogram strip whose ``coupled`` long side runs from
    ``attach`` to ``tip`` and whose attachment edge lies along the wall through ``attach``
    (the other long side is shifted along the wall so that the width is ``thickness``)."""
    a, b = np.array(cfg.attach), np.array(cfg.tip)
    d = b - a
    if abs(d[1]) < 1e-12 * np.linalg.norm(d):
        raise ConfigError("solid: the leaflet must leave the wall (tip and attach on one level)")
    w = cfg.thickness * np.linalg.norm(d) / abs(d[1])
    shift = np.array([w * np.sign(-d[1]), 0.0])  # keeps the map orientation-preserving
    ref = strip((0.0, 0.0), (1.0, 0.0), 1.0, cfg.n_along, cfg.n_across, side="left")
    X = a + ref.X[:, :1] * d + ref.X[:, 1:] * shift
    solid = from_quads(X, ref.quads, {k: p.nodes for k, p in ref.parts.items()})
    for name in (cfg.coupled, cfg.clamp):
        solid.part(name)  # MeshError naming the parts
    lo, hi = base.points.min(axis=0), base.points.max(axis=0)
    tol = 1e-9 * np.linalg.norm(hi - lo)
    out = np.flatnonzero(np.any((X < lo - tol) | (X > hi + tol), axis=1))
    if len(out):
        raise ConfigError(f"solid: node at {X[out[0]].tolist()} lies outside the fluid domain")
    return solid


def wall_body(mesh: TriMesh, name: str) -> HalfPlane:
    """The straight fluid wall ``name`` as a rigid half-plane, admissible side = the fluid."""
    e = mesh.boundary_edges(name)
    p = mesh.points[mesh.edges[e]].reshape(-1, 2)
    t = p[1] - p[0]
    n = np.array([-t[1], t[0]]) / np.linalg.norm(t)
    off = np.abs((p - p[0]) @ n).max()
    if off > 1e-9 * np.linalg.norm(t):
        raise ConfigError(f"contact wall '{name}' is not a straight line")
    if (mesh.points.mean(axis=0) - p[0]) @ n < 0:
        n = -n
    return HalfPlane(tuple(p[0]), tuple(n))


@dataclass
class State:
    """Everything a step needs from the previous one (and a checkpoint stores)."""

    step: int
    t: float
    xs: np.ndarray  # (nn, 2) solid configuration xⁿ
    us: np.ndarray  # (2 nn [+ 1],) last solid velocity (Newton start) [and u_A]
    ps: np.ndarray  # (3 nc,) solid pressure
    lc: np.ndarray  # (m,) contact multipliers
    u: np.ndarray  # (n_p2plus(M*), 2) velocity mapped onto M*
    u_grid: np.ndarray  # (n_p2plus(M*), 2) grid velocity on M*
    a: float = float("nan")  # muscle point A's x at tⁿ
    # rates over the last step, the slopes of the Newton start's extrapolation (None: 0)
    dus: np.ndarray | None = None  # (u_sⁿ − u_sⁿ⁻¹)/Δt
    dlc: np.ndarray | None = None  # (λ^cⁿ − λ^cⁿ⁻¹)/Δt
    du: np.ndarray | None = None  # (uⁿ − uⁿ⁻¹)/Δt on M* (mapped with uⁿ)


RATES = ("dus", "dlc", "du")


class FSISimulation:
    """Experiment 5.1-type runs: a leaflet in a channel with contact on a wall.

    ``run()`` marches to ``t_end``, writing ``history.csv``, XDMF series of the fluid
    (adapted mesh), the solid and λ^fsi, snapshots at the requested times, and an HDF5
    checkpoint every ``checkpoint.every`` steps and at the end.  Collective.
    """

    def __init__(self, run: Run, comm: MPI.Comm = MPI.COMM_WORLD, verbose: bool = True):
        self.cfg, self.comm, self.verbose = run, comm, verbose
        self.base = load_mesh(run, comm)
        try:
            self.solid = leaflet(run.solid, self.base)
            self.body = wall_body(self.base, run.contact.wall) if run.contact.wall else None
            for bc in run.bcs:
                self.base.tag(bc.boundary)
        except MeshError as e:
            raise ConfigError(f"{run.path}: {e}") from None
        self.side = run.solid.coupled
        self.contact_nodes = self.solid.boundary_nodes(self.side) if self.body else np.zeros(0, int)
        self.tip = int(self.solid.part(self.side).nodes[-1])
        self.muscle = run.muscle
        if self.muscle is not None:
            self.ell = float(np.linalg.norm(self.solid.X[self.tip] - np.array(self.muscle.A)))
        self.smoothing = SmoothingOptions(layers=run.cutcell.smoothing_layers)
        self.boundary = Boundary(self.base)
        self.ranks = cell_ranks(self.base, comm.size)  # cut cells inherit their parent's
        self.out = Path(run.output)
        # Newton holds each field to its own residual scale (valvepetsc.newton)
        U = velocity_scale(run.bcs, run.fluid.rho)
        self.scales = {**residual_scales(self.base, run.fluid.rho, run.fluid.eta, U),
                       **solid_scales(self.solid, run.solid.G),
                       "lf": U * float(np.linalg.norm(np.ptp(self.solid.X, axis=0)))}
        self.reuse = newton.Reuse()  # while the cut keeps its topology, so does the pattern
        PETSc.Log.begin()
        if run.checkpoint.restart:
            self.state = self._read_checkpoint(run.checkpoint.restart)
        else:
            nn, nc, m = self.solid.nn, self.solid.nc, self.muscle is not None
            self.state = State(0, 0.0, self.solid.X.copy(), np.zeros(2 * nn + m), np.zeros(3 * nc),
                               np.zeros(len(self.contact_nodes) + 2 * m), None, None,
                               self.muscle.A[0] if m else float("nan"))
        self.adapted = self._adapt(self.state.xs, initial=self.state.step == 0)
        if self.state.u is None:
            self.state.u = np.zeros((self.adapted.mesh.n_p2plus, 2))
            self.state.u_grid = np.zeros_like(self.state.u)
        self.last: dict = {}

    # -- steps of the algorithm -----------------------------------------------------------
    def _adapt(self, xs: np.ndarray, initial: bool = False) -> AdaptedMesh:
        """Cut the base mesh along γ^s(xs) (§4.1).  A solid outside the fluid at the
        start is a user error; in contact the coupled side may poke through a wall by
        round-off, and that piece stays uncoupled."""
        curve = Curve(xs[self.solid.part(self.side).nodes])
        try:
            am = adapt(self.base, [curve], self.cfg.cutcell.eps_hat, self.smoothing,
                       allow_outside=not initial, ends=self.cfg.cutcell.ends)
            if am.n_chain_breaks:  # checked here, so the step that made it is retried
                raise CutCellError(f"γ^f has {am.n_chain_breaks} break(s): no fluid edge joins "
                                   "two consecutive γ^f vertices")
            return am
        except CutCellError as e:
            if initial:
                raise ConfigError(f"{self.cfg.path}: solid: {e}") from None
            raise

    def _system(self, am: AdaptedMesh, st: State, dt: float, t: float, predict: bool = True):
        """Layout, terms and conditions of one step on M* (§4.5)."""
        cfg, mesh = self.cfg, am.mesh
        cc = cfg.cutcell
        coupling = Coupling(am, self.solid, self.side, cc.free_end, cc.multiplier == "p1") if cc.coupling else None
        m = self.muscle is not None
        sizes = {**fluid_sizes(mesh), "us": 2 * self.solid.nn + m, "ps": 3 * self.solid.nc,
                 "lf": coupling.size if coupling else 0, "lc": len(self.contact_nodes) + 2 * m}
        layout = Layout(sizes, self.comm)
        fluid = FluidTerm(mesh, layout, cfg.fluid.rho, cfg.fluid.eta, dt)
        fluid.u_old, fluid.u_grid = st.u, st.u_grid
        vbc = VelocityConditions(mesh, layout, cfg.bcs)
        naturals = natural_terms(mesh, layout, cfg.bcs, cfg.fluid.rho)
        for term in naturals:
            term.t = t
        solid = SolidTerm(self.solid, cfg.solid.G, layout, st.xs, dt)
        terms = [fluid, *naturals, solid]
        contact = None
        if self.body is not None:
            c = cfg.contact.scaling or cfg.solid.G
            contact = ContactTerm(self.solid, self.side, self.body, layout, c, st.xs, dt)
            terms.append(contact)
        chord = None
        if m:
            mc = self.muscle
            chord = ChordTerm(layout, self.tip, st.xs, st.a, mc.A[1], self.ell, mc.stop,
                              mc.scaling or cfg.solid.G, dt)
            terms.append(chord)
        disabled = np.zeros(0, np.int64)
        if coupling:
            cterms, disabled = coupling_terms(coupling, layout, vbc.dofs)
            terms += cterms
        clamp = self.solid.boundary_nodes(cfg.solid.clamp)
        sdofs = (layout.offset["us"] + 2 * clamp[:, None] + np.arange(2)).ravel()
        dofs = np.concatenate([vbc.dofs, sdofs, disabled])
        vals = np.concatenate([vbc.values(t), np.zeros(len(sdofs) + len(disabled))])
        assembler = Assembler(layout, terms, Dirichlet(dofs, vals), ranks=[self.ranks[am.parent]])
        # Newton's start: the last values, extrapolated with their rates unless ``predict``
        # is false (a retried step); λ^fsi (on this step's γ^f) and the fluid pressure
        # start from zero: they enter the equations linearly with constant Jacobian
        # columns, so no start changes Newton's iterates
        x0 = np.zeros(layout.size)
        x0[layout.field_slice("uf")] = _extrapolate(st.u, st.du if predict else None, dt).ravel()
        x0[layout.field_slice("us")] = _extrapolate(st.us, st.dus if predict else None, dt)
        x0[layout.field_slice("ps")] = st.ps
        x0[layout.field_slice("lc")] = _extrapolate(st.lc, st.dlc if predict else None, dt)
        x0[dofs] = vals
        return layout, fluid, solid, contact, coupling, chord, assembler, x0

    def _try_step(self, dt: float, predict: bool = True) -> tuple[State, AdaptedMesh, dict]:
        """One step from the current state (Newton started from the extrapolated state if
        ``predict``); raises NewtonFailure / CutCellError."""
        st, am = self.state, self.adapted
        t = st.t + dt
        ev0 = {k: _event_time(v) for k, v in LU_EVENTS.items()}
        t0 = perf_counter()
        layout, fluid, solid, contact, coupling, chord, asm, x0 = self._system(am, st, dt, t, predict)
        res = newton.solve(asm, x0, {**NEWTON, **self.cfg.petsc}, scales=self.scales, reuse=self.reuse)
        x = res.x
        us = x[layout.field_slice("us")].copy()
        nn2 = 2 * self.solid.nn
        xs = st.xs + dt * us[:nn2].reshape(-1, 2)
        a = st.a + dt * us[nn2] if chord else st.a
        self._check_inside(xs, t)
        t1 = perf_counter()
        with _event("adapt"):
            new = self._adapt(xs)
        t2 = perf_counter()
        u = fluid.velocity(x)
        with _event("map"):  # uⁿ⁺¹ and its rate, both moved to M**
            mapped, u_grid = ale_map(am, np.hstack([u, (u - st.u) / dt]), dt, new, gamma_velocity=u)
        t3 = perf_counter()
        lc = x[layout.field_slice("lc")].copy()
        nxt = State(st.step + 1, t, xs, us, x[layout.field_slice("ps")].copy(), lc,
                    np.ascontiguousarray(mapped[:, :2]), u_grid, a, (us - st.us) / dt,
                    (lc - st.lc) / dt, np.ascontiguousarray(mapped[:, 2:]))
        q = self._quantities(am, x, layout, fluid, contact, coupling, st.xs, xs, t)
        q.update(chord.state(x) if chord else NO_MUSCLE)
        ev1 = {k: _event_time(v) for k, v in LU_EVENTS.items()}
        q.update(step=nxt.step, t=t, dt=dt, triangles=am.mesh.nt,
                 coupling_edges=coupling.n_edges if coupling else 0, newton_its=res.its,
                 t_adapt=t2 - t1, t_map=t3 - t2, t_assemble=res.timings["assemble"],
                 t_factor=ev1["t_factor"] - ev0["t_factor"], t_solve=ev1["t_solve"] - ev0["t_solve"],
                 t_step=perf_counter() - t0)
        self.last = {"x": x, "layout": layout, "assembler": asm, "fluid": fluid, "mesh": am.mesh,
                     "coupling": coupling, "contact": contact, "xs": xs, "res": res}
        return nxt, new, q

    def _check_inside(self, xs: np.ndarray, t: float) -> None:
        """Raise :class:`SolidEscaped` if a solid node left the fluid domain through a wall
        other than the contact wall (through that one, the nodes off γ^c may, §5.1)."""
        for i, wall in self.boundary.outside(xs):
            if wall != self.cfg.contact.wall:
                x, y = xs[i]
                have = self.cfg.contact.wall
                raise SolidEscaped(f"{self.cfg.path}: at t = {t:.6g} s the solid left the fluid domain "
                                   f"through '{wall}' (node at ({x:.6g}, {y:.6g}) m), which is not its "
                                   "contact wall " + (f"('{have}')" if have else "(the run has no [contact] wall)"))

    # -- derived quantities ----------------------------------------------------------------
    def _quantities(self, am, x, layout, fluid, contact, coupling, xs_old, xs, t) -> dict:
        mesh = am.mesh
        u, p = fluid.velocity(x), fluid.pressure(x)
        lo, hi = self.base.points.min(axis=0), self.base.points.max(axis=0)
        q = {"tip_x": float(xs[self.tip, 0]), "tip_y": float(xs[self.tip, 1])}
        if contact is not None:
            lam, delta, active = contact.state(x)
            q.update(contact_active=int(active.sum()), contact_force=float(lam[active].sum()),
                     gap_min=float(delta.min()))
        else:
            q.update(contact_active=0, contact_force=0.0, gap_min=float("nan"))
        pr = self.cfg.probes
        q["dp"] = float(np.subtract(*post.pressure_at(mesh, p, np.array([pr["upstream"], pr["downstream"]]))))\
            if "upstream" in pr and "downstream" in pr else float("nan")
        force = coupling.force(x[layout.field_slice("lf")]) if coupling else np.full(2, np.nan)
        q["F_x"], q["F_y"] = float(force[0]), float(force[1])
        centre = mesh.cell_coords()[:, :3].mean(axis=1)
        near = np.linalg.norm(centre - xs[self.tip], axis=1) < 0.1 * (hi[1] - lo[1])
        q["p_tip_min"] = float(p[near, 0].min()) if near.any() else float("nan")
        q["q_in"] = post.flux_x(mesh, u, lo[0] + 1e-9 * (hi[0] - lo[0]), lo[1], hi[1])
        fx = self.cfg.post.flux_x
        q["q_section"] = post.flux_x(mesh, u, fx, lo[1], hi[1]) if fx is not None else float("nan")
        q["q_swept"] = self._swept(x[layout.field_slice("us")][: 2 * self.solid.nn].reshape(-1, 2), xs_old)
        q["leak"] = q["q_section"] - q["q_swept"]
        return q

    def _swept(self, us: np.ndarray, xs: np.ndarray) -> float:
        """∫_γs u_s·n ds with n into the solid (the volume rate the coupled side pushes), on
        γ^s at tⁿ (``xs``): where the step's coupling ties u_f to u_s, since γ^f is cut
        there.  On γ^s at tⁿ⁺¹ the same integral differs by O(Δt); near the 5.1 release
        (fast rotation) by 1.7 % of the inflow while the fluid flux through γ^f matched the
        section flux to 1e-4 (measured): an artefact of the time level, not a leak."""
        from valvepetsc.fem import q2, quadrature

        part = self.solid.part(self.side)
        s, w = quadrature.gauss_line(3)
        N, dN = q2.edge_tabulate(s)
        X = xs[part.edges]  # (ne, 3, 2)
        tang = np.einsum("qa,ead->eqd", dN, X)
        left = np.stack([-tang[..., 1], tang[..., 0]], axis=-1)
        n_ds = np.where(part.ccw[:, None, None], left, -left)
        v = np.einsum("qa,ead->eqd", N, us[part.edges])
        return float(np.einsum("q,eqd,eqd->", w, v, n_ds))

    # -- output ----------------------------------------------------------------------------
    def _say(self, msg: str) -> None:
        if self.verbose and self.comm.rank == 0:
            print(msg, flush=True)

    def _write_fields(self, series, t) -> None:
        L = self.last
        pts, cells, pd, cd = io.fluid_fields(L["mesh"], L["fluid"].velocity(L["x"]), L["fluid"].pressure(L["x"]))
        series["fluid"].write(t, pts, cells, pd, cd)
        lay, x = L["layout"], L["x"]
        us = x[lay.field_slice("us")][: 2 * self.solid.nn].reshape(-1, 2)
        ps = x[lay.field_slice("ps")].reshape(-1, 3)
        series["solid"].write(t, L["xs"], self.solid.quads[:, [0, 1, 2, 3, 4, 5, 6, 7, 8]],
                              {"velocity": us}, {"pressure": ps[:, 0]})
        cp = L["coupling"]
        if cp is not None and cp.n_edges:
            lam = cp.edge_multipliers(x[lay.field_slice("lf")])
            pts = L["mesh"].points[cp.vertices]
            nodal = np.zeros((len(pts), 2))
            nodal[:-1] += 0.5 * lam[:, 0]
            nodal[1:] += 0.5 * lam[:, 1]
            nodal[0] *= 2
            nodal[-1] *= 2
            seg = np.column_stack([np.arange(len(pts) - 1), np.arange(1, len(pts))])
            series["lambda"].write(t, pts, seg, {"lambda_fsi": nodal, "sigma": cp.sigma})

    def _snapshot(self, t: float) -> None:
        """Full fields at a requested time, for the figures (rank 0)."""
        if self.comm.rank != 0:
            return
        L = self.last
        lay, x, mesh, cp = L["layout"], L["x"], L["mesh"], L["coupling"]
        path = self.out / "snapshots" / f"t{t:.4f}.h5"
        path.parent.mkdir(parents=True, exist_ok=True)
        with h5py.File(path, "w") as f:
            f.attrs["t"] = t
            for k in ("points", "triangles", "edges", "tri_edges", "midpoints", "edge_tags"):
                f[f"mesh/{k}"] = getattr(mesh, k)
            f["u"] = L["fluid"].velocity(x)
            f["p"] = L["fluid"].pressure(x)
            f["xs"] = L["xs"]
            f["quads"] = self.solid.quads
            f["side"] = self.solid.part(self.side).nodes
            if self.muscle is not None:
                f["A"] = [self.state.a, self.muscle.A[1]]
                f["pivot"] = L["xs"][self.tip]
            if cp is not None:
                f["gamma_f"] = cp.vertices
                f["sigma"] = cp.sigma
                f["lambda"] = cp.edge_multipliers(x[lay.field_slice("lf")])

    def _write_checkpoint(self) -> None:
        if self.comm.rank != 0:
            return
        st = self.state
        path = self.out / "checkpoint.h5"
        tmp = path.with_suffix(".h5.tmp")
        with h5py.File(tmp, "w") as f:
            f.attrs["step"], f.attrs["t"], f.attrs["a"] = st.step, st.t, st.a
            for k in ("xs", "us", "ps", "lc", "u", "u_grid", *RATES):
                if getattr(st, k) is not None:
                    f[k] = getattr(st, k)
        tmp.replace(path)

    def _read_checkpoint(self, path: Path) -> State:
        if not Path(path).is_file():
            raise ConfigError(f"{self.cfg.path}: checkpoint not found: {path}")
        with h5py.File(path, "r") as f:
            st = State(int(f.attrs["step"]), float(f.attrs["t"]), *(f[k][()] for k in
                       ("xs", "us", "ps", "lc", "u", "u_grid")), float(f.attrs["a"]),
                       *(f[k][()] if k in f else None for k in RATES))
        if st.xs.shape != self.solid.X.shape:
            raise ConfigError(f"{self.cfg.path}: checkpoint {path} is for another solid mesh")
        return st

    # -- the run ---------------------------------------------------------------------------
    def run(self, n_steps: int | None = None) -> list[dict]:
        """March from the current state to ``t_end`` (or ``n_steps`` steps); return the history."""
        cfg, rank = self.cfg, self.comm.rank
        dt0, t_end = cfg.time.dt, cfg.time.t_end
        total = int(round(t_end / dt0))
        last = None if n_steps is None else self.state.step + n_steps
        resumed = self.state.step > 0
        hist = io.History(self.out / "history.csv", HISTORY, rank, append=resumed)
        tag = f"_from{self.state.step}" if resumed else ""  # a resumed run starts new series
        series = {k: io.XDMFSeries(self.out / f"{k}{tag}.xdmf", rank) for k in ("fluid", "solid", "lambda")}
        snaps = sorted(cfg.snapshots)
        self._say(f"{cfg.name}: {self.base.nt} base triangles, solid {self.solid.nc} Q2, "
                  f"from step {self.state.step + 1} (t = {self.state.t:.6g}) to t = {t_end:.6g}, "
                  f"{self.comm.size} rank(s)")
        rows = []
        wall = perf_counter()
        while self.state.t < t_end - 1e-9 * dt0 and (last is None or self.state.step < last):
            rest = t_end - self.state.t  # after a halved step the grid is shifted: land on t_end
            dt = dt0 if rest > dt0 * (1 - 1e-9) else rest
            for attempt in range(MAX_HALVINGS + 1):
                try:
                    nxt, new, q = self._try_step(dt, predict=attempt == 0)  # a retry: no extrapolation
                    break
                except SolidEscaped as e:
                    self._write_checkpoint()
                    hist.close()
                    raise SolidEscaped(f"{e}; step {self.state.step + 1} rejected, last good state "
                                       f"(t = {self.state.t:.6g}) in {self.out / 'checkpoint.h5'}") from None
                except (newton.NewtonFailure, CutCellError) as e:
                    if attempt == MAX_HALVINGS:
                        self._write_checkpoint()
                        hist.close()
                        self.reuse.close()
                        raise StepFailure(f"step {self.state.step + 1} (t = {self.state.t + dt:.6g}) failed "
                                          f"with Δt = {dt:.3g}: {e}; stopped, last good state "
                                          f"(t = {self.state.t:.6g}) in {self.out / 'checkpoint.h5'}") from None
                    self._say(f"  step {self.state.step + 1}: {e}; retrying with Δt = {dt / 2:.3g}")
                    dt /= 2
            t_prev = self.state.t
            self.state, self.adapted = nxt, new
            hist.append(q)
            rows.append(q)
            n = nxt.step
            done = nxt.t >= t_end - 1e-9 * dt0 or n == last
            if n % cfg.time.save_every == 0 or done:
                self._write_fields(series, nxt.t)
            for ts in snaps:
                if t_prev < ts - 1e-12 <= nxt.t - 1e-12 or abs(nxt.t - ts) < 1e-12:
                    self._snapshot(ts)
            if n % cfg.checkpoint.every == 0 or done:
                self._write_checkpoint()
            self._say(f"step {n:5d}/{total} t={nxt.t:.4f} newton {q['newton_its']} "
                      f"tip=({q['tip_x'] * 100:.3f},{q['tip_y'] * 100:.3f}) cm contact {q['contact_active']} "
                      f"dp={q['dp']:.2f} Pa tri {q['triangles']} cpl {q['coupling_edges']} "
                      f"{q['t_step']:.2f} s")
        hist.close()
        self.reuse.close()
        if rows:
            summ = summary(rows, perf_counter() - wall)
            if rank == 0:
                io.write_json(self.out / "summary.json", summ)
            for k, v in summ.items():
                self._say(f"  {k:>20s} = {v}")
        return rows


class StepFailure(RuntimeError):
    """A time step failed even with the smallest Δt; the last good state is checkpointed."""


class SolidEscaped(ConfigError):
    """The solid left the fluid domain through a wall that is not its contact wall: the
    run lacks a contact surface there (a set-up mistake, reported as one line)."""


class Boundary:
    """Which wall of the base mesh a point outside the fluid domain left through."""

    def __init__(self, mesh: TriMesh):
        self.locator = Locator(mesh.cell_coords())
        bound = np.flatnonzero(mesh.edge_tags > 0)
        self.seg = mesh.points[mesh.edges[bound]]  # (nb, 2, 2)
        names = {v: k for k, v in mesh.tag_names.items()}
        self.names = [names.get(int(t), str(t)) for t in mesh.edge_tags[bound]]

    def outside(self, x: np.ndarray) -> list[tuple[int, str]]:
        """(index, wall name) of the points ``x`` (n, 2) outside the domain, the wall being
        the part of the boundary nearest to each."""
        _, _, found = self.locator.locate(x, tol=1e-9)
        out = []
        a, d = self.seg[:, 0], self.seg[:, 1] - self.seg[:, 0]
        for i in np.flatnonzero(~found):
            t = np.clip(np.einsum("bd,bd->b", x[i] - a, d) / np.einsum("bd,bd->b", d, d), 0.0, 1.0)
            dist = np.linalg.norm(a + t[:, None] * d - x[i], axis=1)
            out.append((int(i), self.names[int(np.argmin(dist))]))
        return out


def summary(rows: list[dict], wall: float) -> dict:
    """Contact times, peak Δp, element and coupling counts, time split of a run."""
    t = np.array([r["t"] for r in rows])
    active = np.array([r["contact_active"] for r in rows]) > 0
    out = {"steps": len(rows), "wall_time_s": wall,
           "triangles_min": int(min(r["triangles"] for r in rows)),
           "triangles_max": int(max(r["triangles"] for r in rows)),
           "coupling_min": int(min(r["coupling_edges"] for r in rows)),
           "coupling_max": int(max(r["coupling_edges"] for r in rows)),
           "dp_max": float(np.nanmax([r["dp"] for r in rows])),
           "newton_its_mean": float(np.mean([r["newton_its"] for r in rows])),
           # steps retried with a smaller Δt (the last one may be short to land on t_end)
           "halvings": int(np.sum(np.array([r["dt"] for r in rows[:-1]]) < 0.999 * max(r["dt"] for r in rows)))}
    if active.any():
        out["contact_first"] = float(t[active][0])
        out["contact_last"] = float(t[active][-1])
        on = np.flatnonzero(np.diff(active.astype(int)) == 1) + 1
        off = np.flatnonzero(np.diff(active.astype(int)) == -1) + 1
        out["contact_starts"] = t[on].tolist() if len(on) else [float(t[active][0])]
        out["contact_ends"] = t[off].tolist()
    stopped = np.array([r["stop_force"] > 0 for r in rows])
    if stopped.any():
        out["stop_first"], out["stop_last"] = float(t[stopped][0]), float(t[stopped][-1])
        out["stop_gap_min"] = float(np.nanmin([r["stop_gap"] for r in rows]))
        out["rod_error_max"] = float(np.nanmax(np.abs([r["rod_error"] for r in rows])))
    split = {k: float(np.sum([r[k] for r in rows])) for k in
             ("t_adapt", "t_map", "t_assemble", "t_factor", "t_solve", "t_step")}
    out["time_split_s"] = split
    out["factor_solve_share"] = (split["t_factor"] + split["t_solve"]) / max(split["t_step"], 1e-300)
    return out


@contextmanager
def _event(name: str):
    """Time a phase as a PETSc log event (shown by ``-log_view``)."""
    EVENTS[name].begin()
    try:
        yield
    finally:
        EVENTS[name].end()


def _extrapolate(v: np.ndarray, rate: np.ndarray | None, dt: float) -> np.ndarray:
    """The Newton start of a field: linear extrapolation from its last value and rate."""
    return v if rate is None else v + dt * rate


def _event_time(names) -> float:
    return sum(PETSc.Log.Event(n).getPerfInfo()["time"] for n in names)
