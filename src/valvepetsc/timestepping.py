"""The monolithic FSI time loop with contact (§4.5, §4.6; DESIGN "One time step").

Per step: (1) on the adapted mesh M* = base cut along every leaflet's γ^s(xⁿ) with the
mapped velocity and grid velocity, the system of the step (:mod:`valvepetsc.problem`, built
from the bodies: leaflets, their contacts, compliant walls, any other
:class:`valvepetsc.problem.Body`), (2) solve: Newton for all its fields, (3) accept: xⁿ⁺¹ =
x̃ + Δt u_s, every body's own state (the walls' ηⁿ⁺¹), the base mesh moved by the bodies
that move it (:mod:`valvepetsc.motion`), (4) adapt: cut the (moved) base mesh along γ^s(xⁿ⁺¹) → M**,
(5) map: u to M** (§4.6; the next step's M*), (6) record: the history row; each a PETSc log
event.  A failed attempt is retried by :mod:`valvepetsc.retry`'s policy (the fallback line
search, then from the last values instead of the extrapolated ones, then Δt/2 up to
``MAX_HALVINGS`` times); if it still fails the run stops cleanly, the last good state is in
the checkpoint.  With ``[time] tolerance`` the steps are chosen by BDF2's local error
estimate (:mod:`valvepetsc.stepsize`, :meth:`FSISimulation._controlled`).
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from time import perf_counter
from types import MappingProxyType
from typing import Callable, NamedTuple, Sequence

from mpi4py import MPI
from petsc4py import PETSc

import h5py
import numpy as np

from valvepetsc import checkpoint, io, metrics, newton, post, problem, quantities, retry, stepsize
from valvepetsc.ale import ale_map, carried
from valvepetsc.config import ConfigError, Run
from valvepetsc.contact_pair import ContactPair, ccw_chain
from valvepetsc.cutcell.adapt import AdaptedMesh, adapt
from valvepetsc.cutcell.curve import Curve, CutCellError
from valvepetsc.cutcell.locate import Locator
from valvepetsc.cutcell.smooth import SmoothingOptions
from valvepetsc.flow import load_mesh
from valvepetsc.fluid import residual_scales, velocity_scale
from valvepetsc.leaflets import Body, cell_fields, check_apart, place
from valvepetsc.mesh import MeshError, TriMesh
from valvepetsc.motion import MeshFolded, MeshMotion, area, volume_balance
from valvepetsc.numbering import cell_ranks
from valvepetsc.petsc import EVENTS
from valvepetsc.problem import Problem, Start, split
from valvepetsc.retry import FALLBACK, MAX_HALVINGS
from valvepetsc.solid import cauchy_stress
from valvepetsc.solid import residual_scales as solid_scales
from valvepetsc.walls import RigidWall, walls_of

#: PETSc options prefix of the FSI solves (``-fsi_snes_monitor``); the run file's
#: ``[petsc]`` table is given without it.
PREFIX = "fsi_"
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
#: the history columns whose change between two steps makes the later an event step
ACTIVE = ("contact_active", "pair_active")
LU_EVENTS = {"t_factor": ("MatLUFactorSym", "MatLUFactorNum"), "t_solve": ("MatSolve",)}


@dataclass
class State:
    """Everything a step needs from the previous one (and a checkpoint stores)."""

    step: int
    t: float
    xs: np.ndarray  # (nn, 2) solid configuration xⁿ, the bodies' nodes one after the other
    us: np.ndarray  # the ``us`` field: per body its last velocity (Newton start) [and u_A]
    ps: np.ndarray  # the ``ps`` field: solid pressures
    lc: np.ndarray  # the ``lc`` field: contact multipliers
    u: np.ndarray  # (n_p2plus(M*), 2) velocity mapped onto M*
    u_grid: np.ndarray  # (n_p2plus(M*), 2) grid velocity on M*
    a: np.ndarray = None  # (n_bodies,) each muscle's point A's x at tⁿ (nan: no muscle)
    # rates over the last step, the slopes of the Newton start's extrapolation (None: 0)
    dus: np.ndarray | None = None  # (u_sⁿ − u_sⁿ⁻¹)/Δt
    dlc: np.ndarray | None = None  # (λ^cⁿ − λ^cⁿ⁻¹)/Δt
    du: np.ndarray | None = None  # (uⁿ − uⁿ⁻¹)/Δt on M* (mapped with uⁿ)
    # the step before, for BDF2 (None: the next step is backward Euler)
    xs_old: np.ndarray | None = None  # xⁿ⁻¹
    a_old: np.ndarray | None = None  # each muscle's A at tⁿ⁻¹
    dt_old: float | None = None  # tⁿ − tⁿ⁻¹
    # every body's own state (a compliant wall's η and v; :meth:`valvepetsc.problem.Body.rest`),
    # one after the other in body order, at tⁿ and tⁿ⁻¹
    own: np.ndarray | None = None
    own_old: np.ndarray | None = None
    # with a moving mesh: the scheme's time integral of the inflow less the outflow (the
    # channel's volume change, if the scheme keeps the geometric conservation law), at tⁿ, tⁿ⁻¹
    inflow: float = 0.0
    inflow_old: float | None = None


@dataclass
class Control:
    """What the step-size controller carries from one accepted step to the next (a
    checkpoint stores it): the next Δt to try, the last step's estimate over the tolerance
    and its ω = Δt/Δtⁿ⁻¹ (both None after a backward Euler step: a start or an event's
    restart)."""

    dt: float
    err: float | None = None
    w: float | None = None


RATES = ("dus", "dlc", "du")
PREVIOUS = ("xs_old", "a_old", "own_old")
#: the arrays of a State a checkpoint stores (the first six always there)
CHECKPOINTED = ("xs", "us", "ps", "lc", "u", "u_grid", *RATES, *PREVIOUS, "own")


class FSISimulation:
    """Experiment 5.1/5.2-type runs: leaflets (one or several) in a channel with contact on
    a wall.

    ``run()`` marches to ``t_end``, writing ``history.csv``, XDMF series of the fluid
    (adapted mesh), the solid and λ^fsi, snapshots at the requested times, and an HDF5
    checkpoint (:mod:`valvepetsc.checkpoint`) every ``checkpoint.every`` steps, at the end
    and when SIGINT or SIGTERM stops it.  ``resume`` continues the run from the checkpoint
    in its output folder, as if it had not stopped; ``[checkpoint] restart`` starts a new
    run from another run's state.  Compliant walls (``[[wall]]``, :mod:`valvepetsc.walls`)
    are bodies of the step's problem too; the base mesh then follows them
    (:mod:`valvepetsc.motion`) and every step is cut from the base moved to its start.
    ``bodies`` adds bodies of other kinds (:class:`valvepetsc.problem.Body`) after the run
    file's: the runner asks them only what that protocol says.  Collective.
    """

    prefix = PREFIX

    def __init__(self, run: Run, comm: MPI.Comm = MPI.COMM_WORLD, verbose: bool = True, resume: bool = False,
                 bodies: Sequence = ()):
        self.cfg, self.comm, self.verbose, self.resume = run, comm, verbose, resume
        self.base = load_mesh(run, comm)
        try:
            self.wall = RigidWall.on(self.base, run.contact.wall, run.contact.clearance, run.cutcell.film,
                                     f"{run.path}: contact") if run.contact.wall else None
            for bc in run.bcs:
                self.base.tag(bc.boundary)
        except MeshError as e:
            raise ConfigError(f"{run.path}: {e}") from None
        self.bodies, self.pairs = self._contact_pairs(self._place(run.leaflets), run.contact.pairs)
        others = (*walls_of(run, self.base), *bodies)
        self.parts = (*self.bodies, *self.pairs, *others)  # the bodies of the step's problem
        self.sizes = [len(b.rest()) for b in self.parts]  # of their own states
        for b in self.parts:
            b.check(run, self.base, self.bodies)
        self.forward = quantities.forward_direction(run, self.bodies)
        self.valve = quantities.Valve(self.base, self.bodies, [p[:2] for p in run.contact.pairs], self.forward)
        self.items = (self.valve, *self.pairs, quantities.Probes(run.probes, self.bodies), *others)  # the history's
        self.movers = [b for b in self.parts if len(b.moving)]
        self.motion = MeshMotion(self.base, np.concatenate([b.moving for b in self.movers]),
                                 run.motion.stiffening) if self.movers else None
        self.smoothing = SmoothingOptions(layers=run.cutcell.smoothing_layers)
        self.boundary = Boundary(self.base)
        self._check_post()
        self.ranks = cell_ranks(self.base, comm.size)  # cut cells inherit their parent's
        self.out = Path(run.output)
        # Newton holds each field to its own residual scale (valvepetsc.newton): the
        # largest over the leaflets
        U = velocity_scale(run.bcs, run.fluid.rho)
        solid = [solid_scales(b.mesh, b.spec.material.scale) for b in self.bodies]
        self.scales = {**residual_scales(self.base, run.fluid.rho, run.fluid.eta, U),
                       **{k: max(sc[k] for sc in solid) for k in solid[0]},
                       "lf": U * max(float(np.linalg.norm(np.ptp(b.mesh.X, axis=0))) for b in self.bodies)}
        for b in self.parts:
            self.scales.update(b.scales(self.scales))
        self.reuse = newton.Reuse()  # while the cut keeps its topology, so does the pattern
        self.retries = 0  # steps retried with the FALLBACK line search
        self.restarts = 0  # steps retried from the last values instead of extrapolated ones
        tm = run.time  # error-controlled steps: the controller, its memory, the steps it rejected
        self.controller = stepsize.Controller(tm.tolerance, tm.dt_min, tm.dt_max) if tm.adaptive else None
        self.control, self.rejected, self.halvings = Control(tm.dt), 0, 0
        self.size = max(float(np.linalg.norm(np.ptp(b.mesh.X, axis=0))) for b in self.bodies)
        self.history: list[dict] = []  # the rows of every step of the run (a resumed one: from its start)
        self.wall_time = 0.0  # wall time of the run's earlier sessions (a resumed run)
        self.identity = checkpoint.Identity(
            checkpoint.digest(self.base.points, self.base.triangles),
            tuple(checkpoint.digest(b.mesh.X, b.mesh.quads) for b in self.bodies),
            checkpoint.settings(run))
        self._writing = False  # a checkpoint is being written (a signal then writes none)
        self._started = perf_counter()  # this session's start (the checkpoint's wall time)
        PETSc.Log.begin()
        if resume or run.checkpoint.restart:
            self.state = self._read_checkpoint(self.out / "checkpoint.h5" if resume else run.checkpoint.restart)
        else:
            B = self.bodies
            self.state = State(0, 0.0, np.concatenate([b.mesh.X for b in B]), np.zeros(sum(b.n_us for b in B)),
                               np.zeros(sum(3 * b.mesh.nc for b in B)), np.zeros(sum(b.n_lc for b in B)),
                               None, None, np.array([b.spec.muscle.A[0] if b.spec.muscle else np.nan for b in B]),
                               own=np.concatenate([np.zeros(0), *(b.rest() for b in self.parts)]))
        self.adapted = self._adapt(self.state.xs, self._moved(self.state), initial=self.state.step == 0)
        if self.state.u is None:
            self.state.u = np.zeros((self.adapted.mesh.n_p2plus, 2))
            self.state.u_grid = np.zeros_like(self.state.u)
        elif self.state.u.shape != (self.adapted.mesh.n_p2plus, 2):
            raise ConfigError(f"{run.path}: the checkpoint's velocity is for another fluid mesh "
                              f"({len(self.state.u)} nodes, this cut {self.adapted.mesh.n_p2plus})")
        if run.checkpoint.restart and not resume and self.state.t >= run.time.t_end - 1e-9 * run.time.dt:
            raise ConfigError(f"{run.path}: checkpoint.restart: its state is at t = {self.state.t:.6g} s, "
                              f"not before t_end: nothing to run")
        self.last: Solved | None = None  # the last step solved, for the output

    def _contact_pairs(self, bodies, pairs) -> tuple[tuple[Body, ...], tuple[ContactPair, ...]]:
        """The leaflet–leaflet contacts: each slave's γ^c chain against its master's, the
        slave's multipliers after its wall contact's in its ``lc`` block."""
        bodies, out, cfg = list(bodies), [], self.cfg.contact
        for s, m, parts in pairs:
            bs, bm = bodies[s], bodies[m]
            sc, mc = ccw_chain(bs.mesh, parts or bs.spec.contact_parts), ccw_chain(bm.mesh, bm.spec.contact_parts)
            out.append(ContactPair(s, m, sc, mc, len(bs.contact_nodes) + bs.pair_lc, (bs.nodes, bm.nodes),
                                   cfg.scaling or bs.spec.material.scale, cfg.gap, len(out)))
            bodies[s] = replace(bs, pair_lc=bs.pair_lc + len(sc))
        return tuple(bodies), tuple(out)

    def _place(self, specs) -> tuple[Body, ...]:
        """The leaflets in the channel (:mod:`valvepetsc.leaflets`), checked apart."""
        names = ["solid"] if len(specs) == 1 else [f"solid[{i}]" for i in range(len(specs))]
        bodies, n0 = [], 0
        for spec, name in zip(specs, names):
            mesh = place(spec, self.base, f"{self.cfg.path}: {name}")  # checks the parts too
            cn = mesh.boundary_nodes(spec.contact_parts) if self.wall else np.zeros(0, int)
            tip = int(mesh.part(spec.coupled).nodes[-1])
            ell = float(np.linalg.norm(mesh.X[tip] - np.array(spec.muscle.A))) if spec.muscle else float("nan")
            bodies.append(Body(spec, mesh, len(bodies), slice(n0, n0 + mesh.nn), cn, tip, ell,
                               wall=self.wall, scaling=self.cfg.contact.scaling))
            n0 += mesh.nn
        check_apart([b.mesh for b in bodies], [f"{self.cfg.path}: {n}" for n in names])
        return tuple(bodies)

    def _check_post(self) -> None:
        """Refuse probes outside the fluid domain, flux sections outside the channel, and
        more sections than leaflets (section i serves leaflet i).  A probe inside a leaflet
        (its fluid is fictitious, §4.1) is reported so in the history, step by step: the
        leaflet moves."""
        cfg = self.cfg
        for name, p in cfg.probes.items():
            if self.boundary.outside(np.array([p])):
                raise ConfigError(f"{cfg.path}: probes.{name} at ({p[0]:.6g}, {p[1]:.6g}) m lies outside the fluid "
                                  "domain")
        lo, hi = self.base.points[:, 0].min(), self.base.points[:, 0].max()
        for x in cfg.post.flux_x:
            if not lo < x < hi:
                raise ConfigError(f"{cfg.path}: post.flux_x = {x:.6g} m lies outside the channel ({lo:.6g}, {hi:.6g})")
        if len(cfg.post.flux_x) > len(self.bodies):
            raise ConfigError(f"{cfg.path}: post.flux_x: {len(cfg.post.flux_x)} sections for {len(self.bodies)} "
                              "leaflet(s); section i serves leaflet i (the last one, the rest)")
    # -- steps of the algorithm -----------------------------------------------------------
    def _adapt(self, xs: np.ndarray, base: TriMesh, initial: bool = False) -> AdaptedMesh:
        """Cut the base mesh ``base`` (moved by the walls) along every leaflet's γ^s(xs)
        (§4.1; curve i is body i's coupled side).  A solid outside the fluid at the start is
        a user error; in contact the coupled side may poke through a wall by round-off, and
        that piece stays uncoupled."""
        curves = [Curve(self._closed_film(xs[b.nodes][b.mesh.part(b.spec.coupled).nodes])) for b in self.bodies]
        try:
            am = adapt(base, curves, self.cfg.cutcell.eps_hat, self.smoothing,
                       allow_outside=not initial, ends=self.cfg.cutcell.ends, chords=self.cfg.cutcell.chords)
            if am.n_chain_breaks:  # checked here, so the step that made it is retried
                raise CutCellError(f"γ^f has {am.n_chain_breaks} break(s): no fluid edge joins "
                                   "two consecutive γ^f vertices")
            return am
        except CutCellError as e:
            if initial:
                raise ConfigError(f"{self.cfg.path}: solid: {e}") from None
            raise

    def _closed_film(self, P: np.ndarray) -> np.ndarray:
        """γ^s's points ``P`` with the film between its free end and the contact wall closed
        (:meth:`valvepetsc.walls.RigidWall.closed_film`)."""
        return P if self.wall is None else self.wall.closed_film(P)

    def _system(self, am: AdaptedMesh, st: State, dt: float, t: float, predict: bool = True) -> Problem:
        """The system of one step on M* (:func:`valvepetsc.problem.build`), Newton started
        from the last values, extrapolated with their rates unless ``predict`` is false (a
        retried step)."""
        sc = problem.scheme(st, dt, self.cfg.time.scheme == "bdf2", self.sizes)
        start = Start(_extrapolate(st.u, st.du if predict else None, dt),
                      _extrapolate(st.us, st.dus if predict else None, dt), st.ps,
                      _extrapolate(st.lc, st.dlc if predict else None, dt), split(st.own, self.sizes))
        return problem.build(self.cfg, am, self.parts, sc, st.u_grid, t, start, self.comm, self.ranks)

    def _step(self, dt: float, predict: bool, options) -> "Solved":
        """One attempt at the step of size ``dt`` from the current state (DESIGN "One time
        step"): :meth:`_solve`, :meth:`_accept`, :meth:`_adapt` and :meth:`_map`, each a PETSc
        log event; Newton started from the extrapolated state if ``predict``, with the
        ``options`` added.  Raises what the policy retries (NewtonFailure, CutCellError) and
        :class:`SolidEscaped`."""
        st, am = self.state, self.adapted
        t = st.t + dt
        lu = {k: _event_time(v) for k, v in LU_EVENTS.items()}
        t0 = perf_counter()
        sy = self._system(am, st, dt, t, predict)
        with _event("solve"):
            res = self._solve(sy, options)
        with _event("accept"):
            new = self._accept(sy, res.x, t, dt)
        t1 = perf_counter()
        with _event("motion"):
            base = self._moved(new)
        t2 = perf_counter()
        with _event("adapt"):
            adapted = self._adapt(new.xs, base)
        t3 = perf_counter()
        with _event("map"):
            new = self._map(sy, res.x, new, adapted, dt)
        times = {"t_adapt": t3 - t2, "t_map": perf_counter() - t3, "t_assemble": res.timings["assemble"]}
        if self.motion:
            times["t_motion"] = t2 - t1
        return Solved(sy, am.mesh, res.x, new.xs, res, new, adapted, t0, lu, times)

    def _solve(self, sy: Problem, options) -> newton.NewtonResult:
        """Newton on the step's system (§4.5), the run's options and ``options`` added."""
        res = newton.solve(sy.assembler, sy.x0, {**NEWTON, **self.cfg.petsc, **options}, PREFIX,
                           scales=self.scales, reuse=self.reuse)
        if res.floor:
            self._say(f"  step {self.state.step + 1}: Newton converged in {res.its} iterations{res.note}")
        return res

    def _accept(self, sy: Problem, x: np.ndarray, t: float, dt: float) -> State:
        """The state at tⁿ⁺¹ from Newton's solution ``x`` (the fluid still on M*, mapped by
        :meth:`_map`): xⁿ⁺¹ = x̃ + Δt_eff u_s, the muscles' A, the solid fields and their
        rates; :class:`SolidEscaped` if a solid node left through a wall that is not its
        contact wall."""
        st, layout = self.state, sy.layout
        us = x[layout.field_slice("us")].copy()
        xs = sy.scheme.xs + sy.scheme.dt * np.concatenate([b.velocity(layout, x) for b in self.bodies])
        a = st.a.copy()
        for ch in sy.chords:
            a[ch.body] = ch.positions(x)[1]
        self._check_inside(xs, t)
        lc = x[layout.field_slice("lc")].copy()
        sc = sy.scheme
        own = np.concatenate([np.zeros(0), *(b.advance(layout, x, sc.dt, o) for b, o in zip(sy.bodies, sy.owns))])
        new = State(st.step + 1, t, xs, us, x[layout.field_slice("ps")].copy(), lc, None, None, a,
                    (us - st.us) / dt, (lc - st.lc) / dt, None, st.xs, st.a, dt, own=own, own_old=st.own)
        if not self.motion:
            return new
        moving = {b.part for b in self.movers}
        mesh, u = sy.fluid.mesh, sy.fluid.velocity(x)
        q = -sum(post.boundary_flux(mesh, u, part) for part in mesh.tag_names if part not in moving)
        before = st.inflow if sc.w is None else problem.shifted(st.inflow, st.inflow_old, sc.w)
        return replace(new, inflow=before + sc.dt * q, inflow_old=st.inflow)

    def _moved(self, st: State) -> TriMesh:
        """The base mesh moved by the bodies that move it, in the state ``st``
        (:mod:`valvepetsc.motion`; the base itself if none does);
        :class:`~valvepetsc.motion.MeshFolded` if a cell turns over."""
        if not self.motion:
            return self.base
        own = split(st.own, self.sizes)
        return self.motion.moved(np.concatenate([b.displacement(o) for b, o in zip(self.parts, own)
                                                 if len(b.moving)]))

    def _map(self, sy: Problem, x: np.ndarray, new: State, adapted: AdaptedMesh, dt: float) -> State:
        """The accepted state ``new`` with the fluid velocity uⁿ⁺¹ and its rate moved from M*
        to the new adapted mesh M** (§4.6), and the grid velocity there."""
        u = sy.fluid.velocity(x)
        moved = carried(self.adapted, adapted.base) if self.motion else None
        mapped, u_grid = ale_map(self.adapted, np.hstack([u, (u - self.state.u) / dt]), dt, adapted,
                                 gamma_velocity=u, carried=moved)
        return replace(new, u=np.ascontiguousarray(mapped[:, :2]), u_grid=u_grid,
                       du=np.ascontiguousarray(mapped[:, 2:]))

    def _record(self, solved: "Solved") -> dict:
        """The history row of an accepted step (:func:`valvepetsc.quantities.step_row`, the
        counts and the time split)."""
        sy, x, st = solved.step, solved.x, solved.state
        sample = quantities.Sample.of(self.cfg, self.base, solved.mesh, sy, x, self.state.xs, st.xs,
                                      split(st.own, self.sizes))
        q = quantities.step_row(sample, self.items)
        lu = {k: _event_time(v) - solved.lu[k] for k, v in LU_EVENTS.items()}
        q.update(step=st.step, t=st.t, dt=st.dt_old, triangles=solved.mesh.nt,
                 coupling_edges=sum(c.n_edges for c in sy.couplings), newton_its=solved.newton.its,
                 **solved.times, **lu)
        if self.motion:
            q.update(volume=area(solved.adapted.base), inflow_volume=st.inflow)
        q["t_step"] = perf_counter() - solved.t0
        return q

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

    # -- output ----------------------------------------------------------------------------
    def _say(self, msg: str) -> None:
        if self.verbose and self.comm.rank == 0:
            print(msg, flush=True)

    def _quads(self) -> np.ndarray:
        """(nc, 9) quads of all leaflets, numbered in the run's configuration ``xs``."""
        return np.concatenate([b.mesh.quads + b.nodes.start for b in self.bodies])

    def _write_fields(self, series, t) -> None:
        """The step's fields in the XDMF series: the fluid on M*; every leaflet's velocity,
        contact multiplier λ^c (its wall contact and the pairs it is the slave of), pressure,
        Cauchy stress (cell means), largest principal stress (the cell's largest at its
        Gauss points), fibre fields and index; every leaflet's γ^f with λ^fsi."""
        L = self.last
        lay, x, fluid = L.step.layout, L.x, L.step.fluid
        pts, cells, pd, cd = io.fluid_fields(L.mesh, fluid.velocity(x), fluid.pressure(x))
        series["fluid"].write(t, pts, cells, pd, cd)
        us = np.concatenate([b.velocity(lay, x) for b in self.bodies])
        ps = x[lay.field_slice("ps")].reshape(-1, 3)
        lam_c = np.zeros(len(L.xs))
        for i, ct in enumerate(L.step.contacts):
            lam_c[self.bodies[i].nodes.start + ct.nodes] += ct.multipliers(x)
        for pair, pt in zip(self.pairs, L.step.pairs):
            lam_c[self.bodies[pair.slave].nodes.start + pt.nodes] += pt.state(x)[0]
        sig = np.concatenate([cauchy_stress(b.mesh, b.spec.material, L.xs[b.nodes], x[lay.block("ps", i)])
                              for i, b in enumerate(self.bodies)])  # (nc, nq, 2, 2)
        mean = sig.mean(axis=1)
        series["solid"].write(t, L.xs, self._quads(), {"velocity": us, "lambda_c": lam_c},
                              {"pressure": ps[:, 0], "stress": np.column_stack([mean[:, 0, 0], mean[:, 1, 1],
                                                                                mean[:, 0, 1]]),
                               "sigma_1": quantities.principal(sig).max(axis=1),
                               "leaflet": np.concatenate([np.full(b.mesh.nc, i) for i, b in enumerate(self.bodies)]),
                               **cell_fields(self.bodies, L.xs)})
        pts, segs, lams, taus, which = [], [], [], [], []
        for i, cp in enumerate(L.step.couplings):
            if not cp.n_edges:
                continue
            lam = cp.edge_multipliers(x[lay.block("lf", i)])
            p = L.mesh.points[cp.vertices]
            nodal = np.zeros((len(p), 2))
            nodal[:-1] += 0.5 * lam[:, 0]
            nodal[1:] += 0.5 * lam[:, 1]
            nodal[0] *= 2
            nodal[-1] *= 2
            n0 = sum(len(v) for v in pts)
            segs.append(n0 + np.column_stack([np.arange(len(p) - 1), np.arange(1, len(p))]))
            pts.append(p)
            lams.append(nodal)
            taus.append(cp.tau)
            which.append(np.full(len(p) - 1, i))
        if pts:
            series["lambda"].write(t, np.concatenate(pts), np.concatenate(segs),
                                   {"lambda_fsi": np.concatenate(lams), "tau": np.concatenate(taus)},
                                   {"leaflet": np.concatenate(which)})

    def _snapshot(self, t: float) -> None:
        """Full fields at a requested time, for the figures (rank 0): per leaflet (suffix
        ``_i`` for leaflet i ≥ 1) its coupled side's nodes (in ``xs``), γ^f, λ^fsi and its
        muscle's A and pivot."""
        if self.comm.rank != 0:
            return
        L = self.last
        lay, x, mesh = L.step.layout, L.x, L.mesh
        path = self.out / "snapshots" / f"t{t:.4f}.h5"
        path.parent.mkdir(parents=True, exist_ok=True)
        with h5py.File(path, "w") as f:
            f.attrs["t"] = t
            for k in ("points", "triangles", "edges", "tri_edges", "midpoints", "edge_tags"):
                f[f"mesh/{k}"] = getattr(mesh, k)
            f["u"] = L.step.fluid.velocity(x)
            f["p"] = L.step.fluid.pressure(x)
            f["xs"] = L.xs
            f["quads"] = self._quads()
            for i, b in enumerate(self.bodies):
                sfx = metrics.suffix(i)
                f["side" + sfx] = b.nodes.start + b.mesh.part(b.spec.coupled).nodes
                if b.spec.muscle is not None:
                    f["A" + sfx] = [self.state.a[i], b.spec.muscle.A[1]]
                    f["pivot" + sfx] = L.xs[b.nodes][b.tip]
                cp = L.step.couplings[i] if L.step.couplings else None
                if cp is not None and cp.n_edges:
                    f["gamma_f" + sfx] = cp.vertices
                    f["tau" + sfx] = cp.tau
                    f["lambda" + sfx] = cp.edge_multipliers(x[lay.block("lf", i)])

    def _write_checkpoint(self) -> None:
        """The state, the history up to it and the run's identity (rank 0; skipped while
        another write is under way, which a signal may interrupt)."""
        if self.comm.rank != 0 or self._writing:
            return
        self._writing = True
        try:
            st = self.state
            checkpoint.write(self.out / "checkpoint.h5", {k: getattr(st, k) for k in CHECKPOINTED},
                             {"step": st.step, "t": st.t, "a": st.a, "dt_old": st.dt_old, "inflow": st.inflow,
                              "inflow_old": st.inflow_old, "retries": self.retries, "restarts": self.restarts,
                              "wall": self.wall_time + perf_counter() - self._started,
                              **({"control_dt": self.control.dt, "control_err": self.control.err,
                                  "control_w": self.control.w, "rejected": self.rejected,
                                  "halvings": self.halvings} if self.controller else {})},
                             [r for r in self.history if r["step"] <= st.step], self.identity)
        finally:
            self._writing = False

    def _read_checkpoint(self, path: Path) -> State:
        """The state of the checkpoint ``path``, refused (one line) unless it belongs to
        this run (:func:`valvepetsc.checkpoint.check`); a resumed run also takes its
        history, retries and wall time."""
        where = f"{self.cfg.path}: " + ("--resume" if self.resume else "checkpoint.restart")
        arrays, attrs, history, ident = checkpoint.read(path, where)
        checkpoint.check(ident, self.identity, path, where, self.resume)
        try:
            st = State(int(attrs["step"]), float(attrs["t"]), *(arrays[k] for k in CHECKPOINTED[:6]),
                       np.atleast_1d(attrs["a"]).astype(float), inflow=float(attrs.get("inflow", 0.0)),
                       **{k: arrays.get(k) for k in CHECKPOINTED[6:]},
                       **{k: float(attrs[k]) if k in attrs else None for k in ("dt_old", "inflow_old")})
        except KeyError as e:
            raise ConfigError(f"{where}: checkpoint {path} lacks '{e.args[0]}'") from None
        if st.xs.shape != (sum(b.mesh.nn for b in self.bodies), 2) or len(st.a) != len(self.bodies):
            raise ConfigError(f"{where}: checkpoint {path} is for another solid mesh")
        if (0 if st.own is None else len(st.own)) != sum(self.sizes):
            raise ConfigError(f"{where}: checkpoint {path} is for other bodies (compliant walls)")
        if self.resume:
            self.history = [r for r in history if r["step"] <= st.step]
            self.retries, self.restarts = int(attrs.get("retries", 0)), int(attrs.get("restarts", 0))
            self.wall_time = float(attrs.get("wall", 0.0))
            if self.controller:
                self.control = Control(float(attrs["control_dt"]), *(float(attrs[k]) if k in attrs else None
                                                                     for k in ("control_err", "control_w")))
                self.rejected, self.halvings = int(attrs["rejected"]), int(attrs["halvings"])
        return st

    # -- the run ---------------------------------------------------------------------------
    def run(self, n_steps: int | None = None,
            after_step: Callable[["Solved", dict], None] | None = None) -> list[dict]:
        """March from the current state to ``t_end`` (or ``n_steps`` steps); return the
        rows of these steps.  Per step: solve → accept → motion → adapt → map (:meth:`_step`,
        one attempt, retried by :meth:`_advance`), then record (:meth:`_record`, the history
        row) and :meth:`_output`.  The step size is the run's Δt, the last one shortened to
        land on t_end.  SIGINT or SIGTERM (:class:`_Stop`) ends the run after the step under
        way, its checkpoint written, with :class:`Stopped`.

        ``after_step(solved, row)``, if given, is called after every accepted step (its output
        written, the next not begun) with the step as solved (its system on M*, the mesh,
        Newton's solution, xⁿ⁺¹, the new state) and its history row: the public hook for
        tests and studies that look inside a step (the contact state, γ^s, the layout) or act
        between steps, instead of reaching into the loop's private methods."""
        dt0, t_end = self.cfg.time.dt, self.cfg.time.t_end
        last = None if n_steps is None else self.state.step + n_steps
        self._started = perf_counter()
        out = self._open_output()
        rows = []
        with _Stop(self) as stop:
            try:
                while self.state.t < t_end - 1e-9 * dt0 and (last is None or self.state.step < last):
                    rest = t_end - self.state.t  # after a halved step the grid is shifted: land on t_end
                    t_prev = self.state.t
                    if self.controller:
                        solved, q = self._controlled()
                    else:
                        solved = self._advance(dt0 if rest > dt0 * (1 - 1e-9) else rest)
                        with _event("record"):
                            q = self._record(solved)
                    rows.append(q)
                    self.history.append(q)  # before the state: a checkpoint holds the rows up to its state
                    self.state, self.adapted, self.last = solved.state, solved.adapted, solved
                    stopping = stop.agreed()
                    self._output(out, q, t_prev, self.state.t >= t_end - 1e-9 * dt0 or self.state.step == last,
                                 stopping)
                    if after_step is not None:
                        after_step(self.last, q)
                    if stopping:
                        break
            finally:
                out.history.close()
                self.reuse.close()
        if self.history:
            summ = {**quantities.summary(self.history, self.wall_time + perf_counter() - self._started,
                                         None if self.controller else dt0, self.cfg, len(self.bodies), self.forward),
                    "line_search_retries": self.retries, "restarts": self.restarts,
                    **({"rejected": self.rejected, "halvings": self.halvings} if self.controller else {})}
            if self.motion:  # the geometric conservation law: the volume change is the net inflow's integral
                summ["volume_balance"] = volume_balance(self.history, area(self.base))
            if self.comm.rank == 0:
                io.write_json(self.out / "summary.json", summ)
            for k, v in summ.items():
                if k != "valve":
                    self._say(f"  {k:>20s} = {v}")
            if "valve" in summ:
                self._say(f"valve metrics (forward {summ['valve']['forward']}; docs/metrics.md):\n"
                          + metrics.table(summ["valve"]))
        if stop.signal:
            raise Stopped(stop.signal, f"stopped by {signal.Signals(stop.signal).name} after step {self.state.step} "
                                       f"(t = {self.state.t:.6g} s), checkpoint {self.out / 'checkpoint.h5'}; "
                                       f"resume with: valvepetsc run --resume {self.cfg.path}")
        return rows

    def _advance(self, dt: float) -> "Solved":
        """One step from the current state, retried by the run's :class:`~valvepetsc.retry.Policy`
        (:data:`~valvepetsc.retry.FALLBACK` line search after a Newton failure, unless the run
        chooses its own; then from the last values instead of the extrapolated ones; Δt/2 up to
        ``MAX_HALVINGS`` times, a shorter step starting from the last values); the last good
        state is checkpointed before :class:`StepFailure`, :class:`WallsFolded` or
        :class:`SolidEscaped` is raised."""
        where = f"last good state (t = {self.state.t:.6g}) in {self.out / 'checkpoint.h5'}"
        free = not newton.option_given("snes_linesearch_type", PREFIX, self.cfg.petsc)
        policy = retry.Policy(FALLBACK if free else {}, MAX_HALVINGS, predict=self.state.dus is not None)

        def retrying(e: Exception, nxt: retry.Attempt) -> None:
            if nxt.options:
                self._say(f"  step {self.state.step + 1}: {e}; retrying with the "
                          f"{FALLBACK['snes_linesearch_type']} line search")
                self.retries += 1
            elif nxt.restarted:
                self._say(f"  step {self.state.step + 1}: {e}; retrying from the last values, not extrapolated")
                self.restarts += 1
            else:
                self._say(f"  step {self.state.step + 1}: {e}; retrying with Δt = {nxt.size:.3g}")
                self.halvings += 1

        try:
            solved, _ = policy.run(lambda a: self._step(a.size, a.predict, a.options), dt, retrying)
            return solved
        except SolidEscaped as e:
            self._write_checkpoint()
            raise SolidEscaped(f"{e}; step {self.state.step + 1} rejected, {where}") from None
        except MeshFolded as e:
            self._write_checkpoint()
            raise WallsFolded(f"{self.cfg.path}: step {self.state.step + 1}: {e} even with Δt = "
                              f"{dt / 2 ** MAX_HALVINGS:.3g}: the compliant walls are too soft for this load; "
                              f"stopped, {where}") from None
        except policy.retryable as e:
            self._write_checkpoint()
            raise StepFailure(f"step {self.state.step + 1} (t = {self.state.t + dt / 2 ** MAX_HALVINGS:.6g}) "
                              f"failed with Δt = {dt / 2 ** MAX_HALVINGS:.3g}: {e}; stopped, {where}") from None

    def _controlled(self) -> tuple["Solved", dict]:
        """One accepted step of an error-controlled run (:mod:`valvepetsc.stepsize`) and its
        history row: steps of the controller's Δt (landed on the snapshot times and
        ``t_end``) by :meth:`_advance`, each judged and, if rejected, retried with a shorter
        Δt.  The estimate is the solid configuration's (:meth:`estimate`): it is Lagrangian,
        and the fluid follows it through the coupling.  A step after which a leaflet's
        number of active contact nodes (wall or pair) differs is an event step
        (:func:`~valvepetsc.stepsize.event_step`, cut by halves down to ``dt_min``), and
        BDF2 restarts after it with a backward Euler step of that length.  Backward Euler
        steps (the first, and after an event) are not judged."""
        st, ctrl, c = self.state, self.controller, self.control
        t_end = self.cfg.time.t_end
        marks = [*(ts for ts in sorted(self.cfg.snapshots) if st.t < ts < t_end), t_end]

        def attempt(dt):
            solved = self._advance(dt)
            with _event("record"):
                q = self._record(solved)
            event = bool(self.history) and any(q[k] != self.history[-1][k] for k in q if k.startswith(ACTIVE))
            return (solved, q, event), solved.state.t - st.t  # halved if Newton failed

        def judge(out, dt):
            if st.xs_old is None:  # backward Euler: no estimate; the next step as long
                return stepsize.Verdict(True, dt), None
            if out[2]:
                return stepsize.event_step(ctrl, dt, 1.0), None
            err = self.estimate(st, out[0].state.xs, dt, c.w) / ctrl.tol
            return ctrl.judge(err, dt, c.err), err

        (solved, q, event), dt, verdict, err, rejected = stepsize.controlled(
            st.t, c.dt, marks, attempt, judge, lambda m: self._say(f"  step {st.step + 1}: {m}"))
        self.rejected += rejected
        self.control = Control(verdict.dt, err, None if st.xs_old is None or event else dt / st.dt_old)
        if event:  # BDF2 restarts: no step or prediction spans the switch
            solved = solved._replace(state=replace(solved.state, xs_old=None, a_old=None))
        return solved, {**q, "err": float("nan") if err is None else err}

    def estimate(self, st: State, xs: np.ndarray, dt: float, w_old: float | None) -> float:
        """The estimated local error of the BDF2 step of ``dt`` from ``st`` (which has the
        step before) to the configuration ``xs``: Milne's device on the leaflets' nodes
        (:func:`~valvepetsc.stepsize.estimate`: xⁿ⁺¹ against the predictor from xⁿ⁻¹, xⁿ and
        the velocity u_sⁿ, the BDF2 derivative of x at tⁿ), the rms over them in units of
        the largest leaflet's size; ``w_old`` the ω of the step that ended at ``st`` (None:
        it was backward Euler)."""
        first = np.cumsum([0, *(b.n_us for b in self.bodies)])
        v = np.concatenate([st.us[f:f + 2 * b.mesh.nn] for f, b in zip(first, self.bodies)]).reshape(-1, 2)
        pred = stepsize.predict(st.xs, st.xs_old, v, dt, st.dt_old)
        k = stepsize.milne_factor(dt / st.dt_old, w_old)
        return stepsize.estimate({"x": xs}, {"x": pred}, {"x": self.size}, k)["x"]

    def _open_output(self) -> "_Output":
        """The history and XDMF series of this run (a resumed run's as they were at its
        checkpoint, continued); prints the run's first line."""
        cfg, rank, st = self.cfg, self.comm.rank, self.state
        columns = quantities.columns(self.items)
        if self.motion:
            columns += ("volume", "inflow_volume", "t_motion")
        if self.controller:
            columns += ("err",)
        self._say(f"{cfg.name}: {self.base.nt} base triangles, solid {' + '.join(str(b.mesh.nc) for b in self.bodies)}"
                  f" Q2, from step {st.step + 1} (t = {st.t:.6g}) to t = {cfg.time.t_end:.6g}, "
                  f"{self.comm.size} rank(s)")
        until = st.t if self.resume else None
        return _Output(io.History(self.out / "history.csv", columns, rank, self.history),
                       {k: io.XDMFSeries(self.out / f"{k}.xdmf", rank, until) for k in ("fluid", "solid", "lambda")},
                       sorted(cfg.snapshots))

    def _output(self, out: "_Output", q: dict, t_prev: float, done: bool, stopping: bool = False) -> None:
        """Write an accepted step: its history row, the fields when it passed a multiple of
        ``save_every``, the snapshots it passed, the checkpoint every ``checkpoint.every``
        steps (and when ``stopping``)."""
        cfg, st = self.cfg, self.state
        out.history.append(q)
        if io.due(t_prev, st.t, cfg.time.save_every, 1e-9 * cfg.time.dt) or done:
            self._write_fields(out.series, st.t)
        for ts in out.snapshots:
            if t_prev < ts - 1e-12 <= st.t - 1e-12 or abs(st.t - ts) < 1e-12:
                self._snapshot(ts)
        if st.step % cfg.checkpoint.every == 0 or done or stopping:
            self._write_checkpoint()
        at = f" t={st.t:.6f} dt={q['dt']:.3g} err={q['err']:.2g}" if self.controller else \
            f"/{int(round(cfg.time.t_end / cfg.time.dt))} t={st.t:.4f}"
        self._say(f"step {st.step:5d}{at} newton "
                  f"{q['newton_its']} tip=({q['tip_x'] * 100:.3f},{q['tip_y'] * 100:.3f}) cm contact "
                  f"{q['contact_active']} dp={q['dp']:.2f} Pa tri {q['triangles']} cpl {q['coupling_edges']} "
                  f"{q['t_step']:.2f} s")


class _Stop:
    """SIGINT and SIGTERM during :meth:`FSISimulation.run`: the first asks the run to stop
    after the step under way and writes the checkpoint at once (in case the process is
    killed first: mpirun kills its ranks about a second after forwarding a signal); a
    second stops at once (KeyboardInterrupt).  The ranks agree at every step (one
    reduction) so that all stop after the same one."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, sim: FSISimulation):
        self.sim, self.signal, self.saved = sim, 0, {}

    def __enter__(self) -> "_Stop":
        if threading.current_thread() is threading.main_thread():
            self.saved = {s: signal.signal(s, self._handle) for s in self.SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self.saved.items():
            signal.signal(s, handler)

    def _handle(self, signum, frame) -> None:
        if self.signal:
            raise KeyboardInterrupt
        self.signal = signum
        self.sim._write_checkpoint()
        self.sim._say(f"{signal.Signals(signum).name}: stopping after this step (step {self.sim.state.step} "
                      f"checkpointed; a second signal stops at once)")

    def agreed(self) -> bool:
        """Whether a rank has been asked to stop (collective)."""
        self.signal = self.sim.comm.allreduce(self.signal, op=MPI.MAX)
        return bool(self.signal)


class Solved(NamedTuple):
    """A step as solved: its system on M*, the mesh, Newton's solution ``x`` and the solid
    configuration xⁿ⁺¹ ``xs``; Newton's result, the state at tⁿ⁺¹ and its adapted mesh M**,
    and the step's start time, LU event times and phase times (for the record)."""

    step: Problem
    mesh: TriMesh
    x: np.ndarray
    xs: np.ndarray
    newton: newton.NewtonResult
    state: State
    adapted: AdaptedMesh
    t0: float
    lu: dict
    times: dict


class _Output(NamedTuple):
    """Where a run writes: ``history.csv``, the XDMF series, the snapshot times."""

    history: io.History
    series: dict
    snapshots: list


class StepFailure(RuntimeError):
    """A time step failed even with the smallest Δt; the last good state is checkpointed."""


class Stopped(KeyboardInterrupt):
    """A run stopped by SIGINT or SIGTERM after a step, its checkpoint written; ``signal``
    the signal's number."""

    def __init__(self, signum: int, message: str):
        super().__init__(message)
        self.signal = signum


class WallsFolded(ConfigError):
    """The compliant walls fold the mesh even at the smallest Δt (a set-up that asks too much
    of them, reported as one line); the last good state is checkpointed."""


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
