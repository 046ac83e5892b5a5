"""A flow-only run (no solid): steady or time-dependent Navier–Stokes with the
conditions of a run file, drag/lift/Δp as the DFG benchmark defines them, in a channel
whose compliant walls move with the flow (issue 27); with ``[time] tolerance`` the steps are
chosen by BDF2's local error estimate of the velocity (:mod:`valvepetsc.stepsize`,
:meth:`FlowSimulation._controlled`)."""

from __future__ import annotations

import math
from pathlib import Path
from time import perf_counter
from types import MappingProxyType
from typing import NamedTuple

from mpi4py import MPI

import numpy as np

from valvepetsc import io, newton, post, retry, stepsize
from valvepetsc.assembly import Assembler, Dirichlet
from valvepetsc.collective import on_root
from valvepetsc.config import ConfigError, Run
from valvepetsc.fluid import (FluidTerm, VelocityConditions, fluid_sizes, natural_terms, residual_scales,
                              velocity_dofs, velocity_scale)
from valvepetsc.mesh import MeshError, TriMesh, mirrored, read_msh
from valvepetsc.motion import MeshFolded, MeshMotion, area, volume_balance
from valvepetsc.numbering import cell_ranks
from valvepetsc.outlets import outlets_of
from valvepetsc.problem import Own, layout_of, shifted
from valvepetsc.walls import walls_of


def load_mesh(run: Run, comm: MPI.Comm) -> TriMesh:
    """Read the run's mesh, building it first (rank 0, its errors raised on every rank) if
    the run says how.  Collective.

    A built mesh has a sidecar ``<file>.build.json`` with its builder and parameters; the
    mesh is built again when they differ from the run's (no stale mesh after a change of
    ``[mesh] params``) or when the geometry code changed.
    """
    path = run.mesh.file
    if run.mesh.build:
        from valvepetsc.geometry import build_current

        try:
            on_root(comm, build_current, run.mesh.build, path, run.mesh.params)
        except MeshError as e:
            raise ConfigError(f"{run.path}: mesh: {e}") from None
    if not path.is_file():
        raise ConfigError(f"{run.path}: mesh file not found: {path}")
    try:
        mesh = read_msh(path)
    except MeshError as e:
        raise ConfigError(f"{run.path}: {e}") from None
    if run.mesh.mirror:  # a half-channel mesh and its mirror image (issue 13)
        try:
            mesh = mirrored(mesh, run.mesh.mirror)
        except MeshError as e:
            raise ConfigError(f"{run.path}: mesh.mirror: {e}") from None
    return mesh


#: Newton defaults of flow runs (over valvepetsc.petsc.DEFAULTS, under the run file's
#: [petsc] table and the command line): the factorisation is kept once Newton's steps are
#: below 1 % of the velocity (DFG 2D-1 at 460k unknowns: 6 iterations and 4 factorisations
#: instead of 5 and 5, measured).
NEWTON = MappingProxyType({"newton_reuse_contraction": 0.2, "newton_reuse_step": 0.01})
#: PETSc options prefix of the flow solves (``-flow_snes_monitor``); the run file's
#: ``[petsc]`` table is given without it.
PREFIX = "flow_"


class FlowState(NamedTuple):
    """A flow run at tⁿ: the velocity ``u`` on the mesh Mⁿ (the base mesh moved by its
    compliant walls, its P2+ nodes displaced by ``d``) with its grid velocity, the walls, the
    Windkessels' pressures p_c and the scheme's time integral of the inflow less the outflow
    (the channel's volume change, if the scheme keeps the geometric conservation law);
    ``prev`` the state one step earlier (BDF2; its own ``prev`` dropped), ``dt`` the step
    from it, ``du`` the scheme's rate of ``u`` over that step (backward Euler's or BDF2's
    derivative at tⁿ: the slope of the error estimate's predictor)."""

    step: int
    t: float
    u: np.ndarray
    mesh: TriMesh
    d: np.ndarray
    u_grid: np.ndarray
    walls: tuple
    pc: tuple[float, ...]
    inflow: float
    prev: "FlowState | None" = None
    dt: float | None = None  # the step that led here (BDF2's Δtⁿ⁻¹)
    du: np.ndarray | None = None  # (uⁿ − ũ)/Δt_eff of that step


class FlowStep(NamedTuple):
    """The system of one step (or of a steady solve): its terms, built with the step's data,
    and their assembler."""

    mesh: TriMesh
    fluid: FluidTerm
    naturals: list
    outlets: list
    dirichlet: Dirichlet
    assembler: Assembler


class FlowSimulation:
    """Navier–Stokes (Eqs. 1–3) on a fixed mesh, or on one that follows its compliant walls
    (ALE, Eq. 19; :mod:`valvepetsc.walls`, :mod:`valvepetsc.motion`): ``run()`` solves and
    reports.

    Each step is solved where it began (on Mⁿ, as the paper's γ^f, §4.6) with the grid
    velocity of Mⁿ's nodes; the walls' new displacement then moves the mesh to Mⁿ⁺¹ and the
    nodal velocities go with their nodes.  Collective on ``comm``.
    """

    prefix = PREFIX

    def __init__(self, run: Run, comm: MPI.Comm = MPI.COMM_WORLD, verbose: bool = True):
        self.cfg, self.comm, self.verbose = run, comm, verbose
        self.mesh = load_mesh(run, comm)
        _check_dimension(run, self.mesh.dim)
        self.walls = walls_of(run, self.mesh)
        self.layout = layout_of(fluid_sizes(self.mesh), [w.blocks(None, None) for w in self.walls], comm,
                                self.mesh.dim)
        try:
            self.bcs = VelocityConditions(self.mesh, self.layout, run.bcs)
            self.outlets = outlets_of(run, self.mesh, self.walls)
        except (MeshError, ValueError) as e:
            raise ConfigError(f"{run.path}: {e}") from None
        self.ranks = cell_ranks(self.mesh, comm.size)
        self.motion = MeshMotion(self.mesh, np.concatenate([w.nodes for w in self.walls]),
                                 run.motion.stiffening) if self.walls else None
        self.reuse = newton.Reuse()  # the mesh's topology never changes: one pattern, one analysis
        self.U = velocity_scale(run.bcs, run.fluid.rho)  # also the velocity error estimate's unit
        s = residual_scales(self.mesh, run.fluid.rho, run.fluid.eta, self.U)
        self.scales = {**s, **{k: v for w in self.walls for k, v in w.scales(s).items()}}  # Newton's stopping test
        tm = run.time
        self.controller = stepsize.Controller(tm.tolerance, tm.dt_min, tm.dt_max) if tm.adaptive else None
        dt = None if run.time.steady else run.time.dt
        first = self._system(self.start(), 0.0, dt, None)
        self.fluid, self.naturals, self.dirichlet, self.assembler = first.fluid, first.naturals, first.dirichlet, \
            first.assembler
        if run.time.steady:
            self.assembler.system()  # the pattern, once per mesh, at set-up (a march keeps its first)
        self.out = Path(run.output)
        if run.post.forces:
            try:
                nodes = self.mesh.boundary_nodes(run.post.forces)
            except MeshError as e:
                raise ConfigError(f"{run.path}: post.forces: {e}") from None
            self._drag = velocity_dofs(self.layout, nodes, 0)
            self._lift = velocity_dofs(self.layout, nodes, 1)
        if run.post.pressure_points:
            try:
                post.cells_at(self.mesh, np.array(run.post.pressure_points))
            except ValueError as e:
                raise ConfigError(f"{run.path}: post.pressure_points: {e}") from None

    def start(self) -> FlowState:
        """The state at t = 0: fluid and walls at rest on the base mesh."""
        zero = np.zeros((self.mesh.n_p2plus, self.mesh.dim))
        return FlowState(0, 0.0, zero, self.mesh, zero, zero, tuple(w.rest() for w in self.walls),
                         tuple(0.0 for _ in self.outlets), 0.0)

    def _system(self, st: FlowState, t: float, dt: float | None, w: float | None) -> FlowStep:
        """The terms of the step of size ``dt`` from ``st`` to ``t`` (backward Euler, or with
        ``w`` = ω = Δt/Δtⁿ⁻¹ variable-step BDF2 as backward Euler from shifted values,
        :class:`valvepetsc.problem.Scheme`; ``dt`` None: the steady equations) on Mⁿ, and
        their assembler."""
        cfg, lay, mesh = self.cfg, self.layout, st.mesh
        dte = None if dt is None else _effective(dt, w)
        fluid = FluidTerm(mesh, lay, cfg.fluid.rho, cfg.fluid.eta, dte, u_old=_shifted(st, "u", w),
                          u_grid=st.u_grid)
        naturals = natural_terms(mesh, lay, cfg.bcs, cfg.fluid.rho, t)
        pc = _shifted(st, "pc", w)
        outlets = [o.term(mesh, lay, dte, p) for o, p in zip(self.outlets, pc)]
        terms, fixed = [fluid, *naturals, *outlets], [self.bcs.dofs]
        for wall, z in zip(self.walls, self.wall_shifts(st, w)):
            wt, wd = wall.terms(lay, wall.scheme(dte, z), self.bcs.dofs)
            terms += wt
            fixed.append(wd)
        dofs = np.concatenate(fixed)
        vals = np.concatenate([self.bcs.values(t), np.zeros(len(dofs) - len(self.bcs.dofs))])
        dirichlet = Dirichlet(dofs, vals)
        return FlowStep(mesh, fluid, naturals, outlets, dirichlet,
                        Assembler(lay, terms, dirichlet, ranks=[self.ranks]))

    def wall_shifts(self, st: FlowState, w: float | None) -> list[np.ndarray]:
        """Each wall's own state (η, v) shifted for the step from ``st``."""
        before = st.walls if w is None else st.prev.walls
        return [_shift(ws, wb, w) for ws, wb in zip(st.walls, before)]

    # -- derived quantities ------------------------------------------------------------
    def quantities(self, x: np.ndarray, step: FlowStep | None = None) -> dict[str, float]:
        """c_D, c_L (volume-integral form: F = −R(v) with v = e_x, e_y on the body) and Δp,
        of the system ``step`` (default: the first one)."""
        q: dict[str, float] = {}
        p = self.cfg.post
        assembler, fluid, mesh = (self.assembler, self.fluid, self.mesh) if step is None else \
            (step.assembler, step.fluid, step.mesh)
        if p.forces:
            F = assembler.raw(x)
            rows = assembler.numbering.rows
            loc = lambda d: float(np.sum(F[rows(d)[rows(d) >= 0]]))  # noqa: E731
            fd = self.comm.allreduce(loc(self._drag))
            fl = self.comm.allreduce(loc(self._lift))
            scale = 2.0 / (self.cfg.fluid.rho * p.U_mean ** 2 * p.D * p.H)
            q["c_D"], q["c_L"] = -fd * scale, -fl * scale
        if p.pressure_points:
            pa, pb = post.pressure_at(mesh, fluid.pressure(x), np.array(p.pressure_points))
            q["dp"] = float(pa - pb)
        return q

    def _say(self, msg: str) -> None:
        if self.verbose and self.comm.rank == 0:
            print(msg, flush=True)

    def _write(self, series: io.XDMFSeries, t: float, x: np.ndarray, mesh: TriMesh) -> None:
        pts, cells, pd, cd = io.fluid_fields(mesh, self.fluid.velocity(x), self.fluid.pressure(x))
        series.write(t, pts, cells, pd, cd)

    # -- the run -----------------------------------------------------------------------
    def run(self) -> dict:
        """Solve (steady) or march in time; write outputs under the run's folder."""
        cfg = self.cfg
        rank = self.comm.rank
        series = io.XDMFSeries(self.out / "flow.xdmf", rank)
        self._say(f"{cfg.name}: {self.mesh.nt} {_CELLS[self.mesh.dim]}, {self.layout.size} unknowns, "
                  f"{self.comm.size} rank(s)")
        x = np.zeros(self.layout.size)
        t0 = perf_counter()
        if cfg.time.steady:
            try:  # a failure (a Krylov solve that did not converge included) ends the run
                res = newton.solve(self.assembler, x, {**NEWTON, **cfg.petsc}, PREFIX, scales=self.scales)
            except newton.NewtonFailure as e:
                raise FlowFailure(f"{cfg.path}: the steady solve failed: {e}") from None
            x = res.x
            if res.floor:
                self._say(f"Newton converged in {res.its} iterations{res.note}")
            results = {"newton_its": res.its, **_linear(res.linear_its), **self.quantities(x)}
            self._write(series, 0.0, x, self.mesh)
        else:
            try:
                results = self._march(x, series)
            finally:
                self.reuse.close()
                if self.motion is not None:
                    self.motion.close()
        results["wall_time_s"] = perf_counter() - t0
        results.update(_errors(results, cfg.post.reference))
        if rank == 0:
            io.write_json(self.out / "results.json", {"name": cfg.name, _CELLS[self.mesh.dim]: self.mesh.nt,
                                                      "unknowns": self.layout.size, **results})
        for k, v in results.items():
            if not isinstance(v, (list, dict)):
                self._say(f"  {k:>16s} = {v:.10g}" if isinstance(v, float) else f"  {k:>16s} = {v}")
        return results

    def columns(self) -> list[str]:
        """The history's columns: the flow's, each wall's, and (with walls) the channel's
        volume and the time integral of its inflow less its outflow."""
        cols = ["step", "t", "dt", "c_D", "c_L", "dp", "newton_its", "linear_its", "step_s"]
        if self.walls:
            cols += [c for w in self.walls for c in w.columns()] + ["volume", "inflow_volume"]
        if self.controller:
            cols.append("err")  # the step's estimate over the tolerance (nan: not judged)
        return cols

    def _march(self, x: np.ndarray, series: io.XDMFSeries) -> dict:
        """March to t_end: each step solved (:meth:`_attempt`) under the runners' retry policy
        (:mod:`valvepetsc.retry`: the fallback line search, then Δt/2), of the run's Δt, the last
        step shortened to land on t_end, or of the controller's (:meth:`_controlled`); a step that
        fails at the smallest Δt stops the run."""
        cfg, tm = self.cfg, self.cfg.time
        hist = io.History(self.out / "history.csv", self.columns(), self.comm.rank)
        st, rows, linear = self.start(), [], []
        volume0 = area(self.mesh) if self.walls else None  # the walls' volume balance
        free = not newton.option_given("snes_linesearch_type", PREFIX, cfg.petsc)
        policy = retry.Policy(retry.FALLBACK if free else {}, retry.MAX_HALVINGS)
        dt_next, err, rejected = tm.dt, None, 0  # the controller's memory

        def retrying(e, nxt):
            how = f"the {retry.FALLBACK['snes_linesearch_type']} line search" if nxt.options else f"Δt = {nxt.size:.3g}"
            self._say(f"  step {st.step + 1}: {e}; retrying with {how}")

        def solve(dt: float) -> tuple[FlowStep, newton.NewtonResult, FlowState]:
            """The step of ``dt`` from ``st``, retried by the policy."""
            low = dt / 2 ** retry.MAX_HALVINGS
            try:
                return policy.run(lambda a: self._attempt(st, x, a), dt, retrying)[0]
            except newton.NewtonFailure as e:
                raise FlowFailure(f"{cfg.path}: step {st.step + 1} (t = {st.t:.6g} s + Δt) failed down to Δt = "
                                  f"{low:.3g}: {e}; the run stops (its history so far is written)") from None
            except MeshFolded as e:
                raise ConfigError(f"{cfg.path}: after t = {st.t:.6g} s {e} even with Δt = {low:.3g}: the walls are "
                                  "too soft for this load; the run stops (its history so far is written)") from None

        while st.t < tm.t_end - 1e-9 * tm.dt:
            ts = perf_counter()
            if self.controller:
                (sy, res, nxt), err, dt_next, r = self._controlled(st, solve, dt_next, err)
                rejected += r
            else:
                rest = tm.t_end - st.t
                sy, res, nxt = solve(tm.dt if rest > tm.dt * (1 - 1e-9) else rest)
            x, t, n = res.x, nxt.t, nxt.step
            q = self.quantities(x, sy)
            row = {"step": n, "t": t, "dt": nxt.dt, "c_D": q.get("c_D", math.nan), "c_L": q.get("c_L", math.nan),
                   "dp": q.get("dp", math.nan), "newton_its": res.its, "linear_its": int(res.linear_its.max())}
            if self.controller:
                row["err"] = math.nan if err is None else err
            linear.extend(res.linear_its)
            done = t >= tm.t_end - 1e-9 * tm.dt
            if io.due(st.t, t, tm.save_every, 1e-9 * tm.dt) or done:
                self._write(series, t, x, sy.mesh)
            st = nxt
            if self.walls:
                for w, ws in zip(self.walls, st.walls):
                    row.update(w.values(ws))
                row.update(volume=area(st.mesh), inflow_volume=st.inflow)
            row["step_s"] = perf_counter() - ts
            hist.append(row)
            rows.append(row)
            of = "" if self.controller else f"/{int(round(tm.t_end / tm.dt))}"
            self._say(f"step {n:6d}{of} t={t:.5f} dt={nxt.dt:.3g} newton {res.its} "
                      f"(linear ≤ {row['linear_its']}) |F|={res.history[-1]:.2e} c_D={row['c_D']:.5f} "
                      f"c_L={row['c_L']:+.5f} {row['step_s']:.2f} s/step{res.note}")
        hist.close()
        out = {"steps": len(rows), **({"rejected": rejected} if self.controller else {}),
               **_linear(np.array(linear)), **periodic_summary(
            np.array([r["t"] for r in rows]), np.array([r["c_D"] for r in rows]), np.array([r["c_L"] for r in rows]),
            cfg.post)}
        if self.walls:
            out["volume_balance"] = volume_balance(rows, volume0)
        return out

    def _controlled(self, st: FlowState, solve, dt: float, err_prev: float | None):
        """One accepted step from ``st`` of an error-controlled run (:func:`valvepetsc.stepsize.controlled`,
        landed on t_end): each step by ``solve`` judged by :meth:`estimate`; the first step
        (backward Euler) is not judged.  ``err_prev`` the last accepted step's estimate over the
        tolerance (None: it was not judged).  Returns the step, its estimate over the tolerance
        (None: not judged), the next Δt to try and the number of steps rejected."""
        ctrl = self.controller

        def attempt(dt):
            step = solve(dt)
            return step, step[2].dt

        def judge(step, dt):
            if st.prev is None:  # backward Euler: no estimate; the next step as long
                return stepsize.Verdict(True, dt), None
            err = self.estimate(st, step[2]) / ctrl.tol
            return ctrl.judge(err, dt, err_prev), err

        step, _, verdict, err, rejected = stepsize.controlled(st.t, dt, [self.cfg.time.t_end], attempt, judge,
                                                              lambda m: self._say(f"  step {st.step + 1}: {m}"))
        return step, err, verdict.dt, rejected

    def estimate(self, st: FlowState, nxt: FlowState) -> float:
        """The estimated local error of the BDF2 step from ``st`` (which has the step before) to
        ``nxt``: Milne's device on the velocity's nodal values (vertices and edge midpoints;
        :func:`~valvepetsc.stepsize.estimate`: uⁿ⁺¹ against the predictor from uⁿ⁻¹, uⁿ and the
        scheme's rate u̇ⁿ), the rms over them in units of the run's velocity scale U."""
        k = self.mesh.nv + self.mesh.ne
        w_old = None if st.prev.dt is None else st.dt / st.prev.dt  # None: st was reached by backward Euler
        pred = stepsize.predict(st.u[:k], st.prev.u[:k], st.du[:k], nxt.dt, st.dt)
        factor = stepsize.milne_factor(nxt.dt / st.dt, w_old)
        return stepsize.estimate({"u": nxt.u[:k]}, {"u": pred}, {"u": self.U}, factor)["u"]

    def _attempt(self, st: FlowState, x: np.ndarray, a) -> tuple[FlowStep, newton.NewtonResult, FlowState]:
        """One try (:class:`valvepetsc.retry.Attempt`) of the step from ``st`` (Newton started
        from the last solution ``x``): its system, Newton's result and the next state."""
        dt = a.size
        t = _clock(st.t + dt, self.cfg.time.dt)
        w = dt / st.dt if self.cfg.time.scheme == "bdf2" and st.prev is not None else None
        sy = self._system(st, t, dt, w)
        res = newton.solve(sy.assembler, x, {**NEWTON, **self.cfg.petsc, **a.options}, PREFIX, scales=self.scales,
                           reuse=self.reuse)
        return sy, res, self._accept(st, sy, res.x, t, dt, w)

    def _accept(self, st: FlowState, sy: FlowStep, x: np.ndarray, t: float, dt: float, w: float | None) -> FlowState:
        """The state at tⁿ⁺¹ from the step's solution: the walls' η and v, the Windkessels'
        p_c, the inflow's integral, and the mesh moved by the walls (its grid velocity the
        scheme's rate of the node positions); :class:`~valvepetsc.motion.MeshFolded` if the
        walls turn a cell over."""
        dte = _effective(dt, w)
        u = sy.fluid.velocity(x).copy()
        walls = tuple(wl.advance(self.layout, x, dte, Own(ws, z))
                      for wl, ws, z in zip(self.walls, st.walls, self.wall_shifts(st, w)))
        pc = tuple(o.advance(term.flux(x), dte, p) for o, term, p in zip(self.outlets, sy.outlets,
                                                                         _shifted(st, "pc", w)))
        mesh, d, u_grid, inflow = self.mesh, st.d, st.u_grid, st.inflow
        if self.walls:
            walled = {wl.spec.part for wl in self.walls}
            q = -sum(post.boundary_flux(st.mesh, u, part) for part in st.mesh.tag_names if part not in walled)
            inflow = _shifted(st, "inflow", w) + dte * q
            mesh = self.motion.moved(np.concatenate([wl.displacement(ws) for wl, ws in zip(self.walls, walls)]))
            d = mesh.node_coords() - self.mesh.node_coords()
            u_grid = (d - _shifted(st, "d", w)) / dte
        du = (u - _shifted(st, "u", w)) / dte
        return FlowState(st.step + 1, t, u, mesh, d, u_grid, walls, pc, inflow, st._replace(prev=None), dt, du)


#: what a mesh's cells are called in the log and in results.json
_CELLS = {2: "triangles", 3: "tetrahedra"}


def _check_dimension(run: Run, dim: int) -> None:
    """What a run's conditions need of the mesh's dimension (one line: :class:`ConfigError`):
    on tetrahedra velocity, slip and free conditions only (walls, pressure, backflow and
    outlet terms are the 2D mesh's); pressure points of d coordinates."""
    cells = _CELLS[dim]
    if dim == 3 and run.walls:
        raise ConfigError(f"{run.path}: [[wall]] needs a 2D mesh (the mesh has {cells})")
    for i, bc in enumerate(run.bcs):
        if dim == 3 and bc.kind not in ("velocity", "slip", "free"):
            raise ConfigError(f"{run.path}: bc[{i}]: type '{bc.kind}' needs a 2D mesh (the mesh has {cells})")
    pts = run.post.pressure_points
    if pts and len(pts[0]) != dim:
        raise ConfigError(f"{run.path}: post.pressure_points: points of {len(pts[0])} coordinates on a mesh of "
                          f"{cells} (give {dim})")


class FlowFailure(RuntimeError):
    """A flow run's Newton solve (the steady solve or a step) failed: the run stops."""


def _clock(t: float, dt: float) -> float:
    """The time ``t`` reached by a step, on the run's grid k Δt when within 1e-9 Δt of it (so
    that steps of the run's Δt land exactly where k Δt is)."""
    k = round(t / dt)
    return k * dt if abs(t - k * dt) <= 1e-9 * dt else t


def _effective(dt: float, w: float | None) -> float:
    """Δt_eff of a step: Δt (backward Euler, ``w`` None) or Δt (1 + ω)/(1 + 2ω) (BDF2)."""
    return dt if w is None else dt * (1.0 + w) / (1.0 + 2.0 * w)


def _shift(now, before, w: float | None):
    """BDF2's shifted value ((1 + ω)² yⁿ − ω² yⁿ⁻¹)/(1 + 2ω), or yⁿ (backward Euler, ``w``
    None)."""
    if w is None:
        return now
    if isinstance(now, tuple):
        return tuple(shifted(a, b, w) for a, b in zip(now, before))
    return shifted(now, before, w)


def _shifted(st: FlowState, name: str, w: float | None):
    """The shifted value of the state's field ``name`` for the step from ``st``."""
    return _shift(getattr(st, name), None if w is None else getattr(st.prev, name), w)


def _linear(its: np.ndarray) -> dict:
    """Mean and max of the linear solver's iterations per Newton iteration (1 for LU)."""
    return {"linear_its_mean": float(np.mean(its)), "linear_its_max": int(np.max(its))}


def periodic_summary(t: np.ndarray, cd: np.ndarray, cl: np.ndarray, p) -> dict:
    """Strouhal number from the lift period and max c_D, c_L over the last third."""
    keep = t >= t[0] + (t[-1] - t[0]) * 2.0 / 3.0
    t, cd, cl = t[keep], cd[keep], cl[keep]
    out = {"c_D_max": float(cd.max()), "c_L_max": float(cl.max())}
    s = cl - cl.mean()
    up = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
    if len(up) >= 2:
        tc = t[up] - s[up] * (t[up + 1] - t[up]) / (s[up + 1] - s[up])  # interpolated crossings
        period = float(np.mean(np.diff(tc)))
        out["St"] = p.D / (period * p.U_mean)
    return out


def _errors(results: dict, reference) -> dict:
    return {f"{k}_rel_err": abs(results[k] / v - 1.0) for k, v in reference.items() if k in results}
