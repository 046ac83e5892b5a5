"""Newton's method by PETSc SNES on an :class:`~valvepetsc.assembly.Assembler` (§4.5).

Every solver choice is a PETSc option under the solver's prefix (``-snes_*``, ``-ksp_*``,
``-pc_*``, ``-mat_mumps_*``; ``-snes_monitor`` prints the iterations), plus these of ours:

``-newton_condense`` (bool, default true)
    Statically condense the element-interior dofs (the P2+ bubbles) out of the Newton
    systems: the ``-ksp_*``/``-pc_*``/``-mat_mumps_*`` options then act on the smaller
    Schur complement, and the bubbles are recovered exactly after each solve
    (:class:`~valvepetsc.petsc.CondensedSolver`; the full system's KSP takes the prefix
    ``full_``).  With ``false`` the full Jacobian is an AIJ matrix as usual.
``-newton_reuse_contraction`` θ (default 0), ``-newton_reuse_step`` σ (default 0.1)
    Modified Newton within one solve: the factorisation of the last Jacobian is kept
    while (1) every field's residual that is not yet converged shrinks at least by the
    factor θ per iteration, (2) the last step changed the fields the Jacobian depends on
    (:data:`STATE_FIELDS`: the fluid velocity through convection, the solid velocity
    through the configuration xⁿ⁺¹; pressures and multipliers enter linearly) by at most
    σ relative, and (3) the semismooth branches (the contact active set) are those of
    that Jacobian; otherwise a new Jacobian is assembled and factorised.  θ = 0
    refactorises every iteration (plain Newton).  A kept factorisation costs no
    Jacobian: the residual is then evaluated alone.
``-newton_reuse_growth`` g (default :data:`GROWTH`)
    An iterate that a kept factorisation gave is dropped when a field that is not yet
    converged grew by more than the factor g: Newton returns to the iterate before and
    factorises there (the dropped iterate still counts as an iteration).  0: every iterate
    is taken.  With the ``basic`` line search only (the others would judge the next step
    by the dropped iterate's norm).
``-newton_scale_<field>`` (one per field of the layout, :attr:`~valvepetsc.layout.Layout.fields`)
    Override a field's residual scale (below).
``-solver NAME`` (default ``lu``), ``-al_gamma`` γ (default 0)
    A named set of solver options (:data:`valvepetsc.petsc.SOLVERS`: ``al`` is the Krylov
    solver of ``docs/krylov.md``), and the augmented-Lagrangian coefficient given to the
    terms that have one (the fluid's: it changes the Jacobian, not the solution).  The
    ``user`` Schur preconditioner of a PCFIELDSPLIT is made of the terms'
    ``schur_blocks()`` (:func:`valvepetsc.petsc.schur_preconditioner`).  A linear solve
    that does not converge stops Newton (``DIVERGED_LINEAR_SOLVE``, whose
    :class:`NewtonFailure` says why), so a step is retried, never accepted on it.

Stopping test, per field (fluid velocity ``uf`` and pressure ``pf`` rows, solid ``us``
``ps``, multipliers ``lf`` ``lc``): field f has converged when
‖F_f‖ ≤ max(``snes_atol`` · s_f, ``snes_rtol`` · ‖F_f⁰‖) with s_f the field's residual
scale from the physics (the caller's ``scales``, 1 where none is given), so rows of
different units are each held to their own size — a stiff solid no longer leaves the
fluid rows loose.  A field has also converged when its residual has reached its round-off
floor: ‖F_f‖ ≤ :data:`FLOOR` · ε · s_f · √n_f (machine precision ε times the field's scale
for each of its n_f rows) and the last iteration did not halve it (it stagnates there, where
further iterations only stir round-off; :attr:`NewtonResult.floor` names such fields, and the
runners say so).  Newton stops when all fields have converged (or the step is below
``snes_stol`` · ‖x‖); ``-snes_convergence_test`` given by the user replaces the test.
"""

from __future__ import annotations

from dataclasses import dataclass
from time import perf_counter
from typing import Mapping

from petsc4py import PETSc

import numpy as np

from valvepetsc import petsc as vp

Reason = PETSc.SNES.ConvergedReason
#: Newton has entered a cycle when each of the last p residual norms repeats the one p
#: iterations before to ``CYCLE_RTOL`` (p ≤ ``CYCLE_PERIOD``): the semismooth
#: contact's active set flipping (5.2 coarse+ at 0.624 s: period 4 from iteration 5,
#: ‖F‖ 3.00, 2.44, 5.32, 7.64, …, measured).  The solve then stops as diverged at once
#: (there after 13 iterations instead of 25), so the caller's retry does not wait for
#: ``snes_max_it``.
CYCLE_PERIOD, CYCLE_RTOL = 4, 1e-3
#: the fields whose change moves the Jacobian (the factorisation-reuse safeguard)
STATE_FIELDS = ("uf", "us")
#: ``-newton_reuse_growth``'s default: drop an iterate whose residual grew at all.  On 5.1
#: (steps 4–203) it fires twice with a fibre leaflet (step 120: 7 iterations instead of 10,
#: a kept factorisation's iterate ×6.7) and never with the neo-Hookean one (measured).
GROWTH = 1.0
#: A field's round-off floor, in units of ε s_f √n_f: the residual a rounded state leaves.
#: Measured: 2.1 on Cook's membrane at N = 128 (solid rows, G L = 76.8: ‖F_us‖ stagnates at
#: 1.3e-11 above snes_atol · G L = 7.7e-12), 6 on the rigid leaflet's solid rows (G = 1e9:
#: 6e-7); the fluid rows of 5.1 and DFG converge far below it.  100 leaves a margin while the
#: bound stays below 1e-9 s_f for up to 1e10 rows.
FLOOR = 100.0


class NewtonFailure(RuntimeError):
    """SNES diverged: ``reason`` is PETSc's converged reason (< 0), ``its`` the iterations,
    ``cycle`` the period of the residual cycle that stopped it (0: none)."""

    def __init__(self, reason: int, its: int, cycle: int = 0, linear: str = ""):
        self.reason, self.its, self.cycle = reason, its, cycle
        names = {v: k for k, v in vars(Reason).items() if isinstance(v, int)}
        why = f"a cycle of period {cycle}" if cycle else names.get(reason, reason)
        if linear:
            why = f"{why}: the linear solver {linear}"
        super().__init__(f"Newton diverged ({why}) after {its} iterations")


@dataclass
class NewtonResult:
    x: np.ndarray
    its: int
    history: np.ndarray  # ‖F‖ per iteration
    timings: dict  # assemble (s), n_assemble (evaluations), n_jacobian (Jacobians factorised), n_dropped
    # (iterates dropped, -newton_reuse_growth), total, linear;
    # (condensed: setup, the factorisations or preconditioner set-ups; solve, their solves)
    fields: dict  # field → ‖F_f‖ at the end (the per-field stopping test)
    linear_its: np.ndarray  # the linear solver's iterations, per Newton iteration
    floor: tuple[str, ...] = ()  # the fields that stopped at their round-off floor (module docstring)

    @property
    def note(self) -> str:
        """What the log says of a solve that stopped at a field's round-off floor."""
        return f" (at the round-off floor: {', '.join(self.floor)})" if self.floor else ""


class _FieldTest:
    """The per-field stopping test (module docstring) and the contraction it observes."""

    def __init__(self, layout, numbering, scales: Mapping[str, float], opts: PETSc.Options, prefix: str):
        self.comm = layout.comm
        self.scale, self.names = [], []
        field = np.empty(layout.size, dtype=np.int64)  # the field (of ``names``) of each dof
        for f in layout.fields:
            s = layout.field_slice(f)
            if s.stop > s.start:
                field[s] = len(self.names)
                self.names.append(f)
                self.scale.append(opts.getReal(f"{prefix}newton_scale_{f}", float(scales.get(f, 1.0))))
        self.field = field[numbering.owned]  # of each owned row
        self.scale = np.array(self.scale)
        rows = np.array([layout.field_slice(f).stop - layout.field_slice(f).start for f in self.names])
        self.floor_bound = FLOOR * np.finfo(float).eps * self.scale * np.sqrt(rows)
        self.floor = np.zeros(len(self.scale), dtype=bool)  # fields at their floor (the last test)
        self.divtol = opts.getReal(prefix + "snes_divergence_tolerance", 1e4)  # PETSc's default
        self.norms: list[np.ndarray] = []
        self.converged = np.zeros(len(self.scale), dtype=bool)
        self.cycle = 0  # the period of the cycle that stopped the solve

    def field_norms(self, F: np.ndarray) -> np.ndarray:
        local = np.bincount(self.field, F * F, minlength=len(self.names))
        return np.sqrt(self.comm.allreduce(local))

    def __call__(self, snes, its, norms):
        xnorm, ynorm, fnorm = norms
        nf = self.field_norms(snes.getFunction()[0].getArray(readonly=True))
        if its == 0:
            self.norms.clear()
            self.cycle = 0
        self.norms.append(nf)
        if not np.all(np.isfinite(nf)):
            return Reason.DIVERGED_FNORM_NAN
        rtol, atol, stol, _ = snes.getTolerances()
        absolute = nf <= atol * self.scale
        self.converged = absolute | (nf <= rtol * self.norms[0])
        stagnant = nf > 0.5 * self.norms[-2] if its else np.zeros_like(self.converged)
        self.floor = ~self.converged & (nf <= self.floor_bound) & stagnant
        self.converged |= self.floor
        if absolute.all():
            return Reason.CONVERGED_FNORM_ABS
        if its == 0:
            return Reason.ITERATING
        if self.converged.all():
            return Reason.CONVERGED_FNORM_RELATIVE
        if ynorm < stol * xnorm:
            return Reason.CONVERGED_SNORM_RELATIVE
        if self.divtol > 0 and fnorm > self.divtol * np.sqrt(np.sum(self.norms[0] ** 2)):
            return Reason.DIVERGED_DTOL
        self.cycle = self._period()
        return Reason.DIVERGED_MAX_IT if self.cycle else Reason.ITERATING

    def _period(self) -> int:
        """The period p ≤ CYCLE_PERIOD with which the last p norms repeat the p before
        (module's ``CYCLE_RTOL``), 0 if none."""
        n = np.sqrt(np.sum(np.array(self.norms) ** 2, axis=1))  # ‖F‖ (converged fields: round-off)
        for p in range(2, CYCLE_PERIOD + 1):
            if len(n) > 2 * p and np.all(np.abs(n[-p:] - n[-2 * p:-p]) <= CYCLE_RTOL * n[-p:]):
                return p
        return 0

    def contraction(self) -> float:
        """max over the unconverged fields of ‖F_f‖ / ‖F_f‖ one iteration earlier."""
        if len(self.norms) < 2:
            return np.inf
        now, before = self.norms[-1], self.norms[-2]
        open_ = ~self.converged
        if not open_.any():
            return 0.0
        return float(np.max(now[open_] / np.maximum(before[open_], 1e-300)))


class _Context:
    """SNES callbacks: ``residual(snes, X, F)``, ``jacobian(snes, X, J, P)`` and the
    convergence test ``converged`` (the :class:`_FieldTest`, plus what the safeguard of
    modified Newton watches)."""

    def __init__(self, assembler, system, X, set_jacobian, test: _FieldTest, theta: float,
                 sigma: float, growth: float, solver=None):
        self.assembler, self.system, self.solver = assembler, system, solver
        self.set_jacobian = set_jacobian
        self.gather = vp.Gather(X, assembler.numbering.perm)
        self.test, self.theta, self.sigma, self.growth = test, theta, sigma, growth
        self.before = None  # (X, F, x) of the iterate a kept factorisation stepped from
        self.state = [assembler.layout.field_slice(f) for f in STATE_FIELDS]
        self.x_cached = self.jac = None
        self.x_factor = self.switches = None
        self.x_iterate = None  # the last iterate
        self.step = self.trial_step = np.inf  # relative change of the state fields
        self.timings = {"assemble": 0.0, "n_assemble": 0, "n_jacobian": 0, "n_dropped": 0}

    def _relative_step(self, x: np.ndarray) -> float:
        """max over the state fields of ‖x_f − x_f(last iterate)‖ / ‖x_f‖ (inf for a
        non-finite iterate, which the field test then rejects)."""
        if self.x_iterate is None:
            return np.inf
        out = 0.0
        for s in self.state:
            d, v = np.linalg.norm(x[s] - self.x_iterate[s]), np.linalg.norm(x[s])
            if not np.isfinite(d):
                return np.inf
            if d > 0:
                out = max(out, d / v if v > 0 else np.inf)
        return out

    def converged(self, snes, its, norms):
        if self.solver is not None and self.solver.failure:
            return Reason.DIVERGED_LINEAR_SOLVE  # the last step came from a failed linear solve
        reason = self.test(snes, its, norms)
        if self.before is not None and reason <= 0 and self._grew():
            return self._drop(snes)
        self.step = self.trial_step if its else np.inf
        self.x_iterate = self.x_cached
        return reason

    def _grew(self) -> bool:
        """Whether the iterate a kept factorisation gave grew beyond ``growth``."""
        return self.test.contraction() > self.growth

    def _drop(self, snes):
        """Return to the iterate before the last step and factorise there."""
        X, F, self.x_iterate = self.before
        snes.getSolution().setArray(X)
        snes.getFunction()[0].setArray(F)
        self.test.norms.pop()
        self.before = self.x_factor = None
        self.step = np.inf
        self.timings["n_dropped"] += 1
        return Reason.ITERATING

    def _evaluate(self, x: np.ndarray, jacobian: bool) -> np.ndarray:
        t0 = perf_counter()
        vp.EVENTS["assemble"].begin()
        try:
            if jacobian:
                f, self.jac = self.assembler.evaluate(x, self.system)
            else:
                f, self.jac = self.assembler.residual(x), None
        finally:
            vp.EVENTS["assemble"].end()
        self.timings["assemble"] += perf_counter() - t0
        self.timings["n_assemble"] += 1
        self.x_cached = x
        return f

    def residual(self, snes, X, F):
        x = self.gather(X)
        self.trial_step = self._relative_step(x)
        # the Jacobian comes with the residual where the next iteration will need it: in
        # plain Newton, at the first evaluation, after a step too long to keep the
        # factorisation
        try:
            F.setArray(self._evaluate(x, self.theta <= 0 or self.x_factor is None or self.trial_step > self.sigma))
        except ZeroDivisionError:  # an iterate where an element is singular: Newton diverged
            F.set(np.nan)
            self.jac = None

    def _keep(self, x: np.ndarray) -> bool:
        """The safeguard of modified Newton: keep the factorisation while it contracts."""
        if self.theta <= 0 or self.x_factor is None:
            return False
        if self.test.contraction() > self.theta or self.step > self.sigma:
            return False
        return np.array_equal(self.assembler.switches(x), self.switches)

    def jacobian(self, snes, X, J, P):
        x = self.gather(X)
        self.before = None
        if self._keep(x):
            if self.growth > 0:
                self.before = (X.getArray(readonly=True).copy(), snes.getFunction()[0].getArray(readonly=True).copy(), x)
            return  # P unchanged: PETSc keeps its factorisation
        if self.jac is None or not np.array_equal(x, self.x_cached):
            self._evaluate(x, True)
        self.set_jacobian(self.jac)
        self.timings["n_jacobian"] += 1
        self.x_factor = x
        if self.theta > 0:
            self.switches = self.assembler.switches(x)


class Reuse:
    """The condensed system and its analysed factorisation, kept between solves: a solve
    whose assembler has the same structure (the same mesh topology and conditions, e.g.
    the next time step when the cut did not change) takes them over and skips the
    pattern and MUMPS's analysis (``MatLUFactorSym``).  Collective."""

    def __init__(self):
        self.system = None
        self.solver = None

    def solver_for(self, system, layout, numbering, prefix: str):
        """The :class:`~valvepetsc.petsc.CondensedSolver` of ``system``: the kept one, or a
        new one that replaces it."""
        if self.system is not system:
            self.close()
            self.system, self.solver = system, vp.CondensedSolver(system, layout, numbering, prefix)
        return self.solver

    def close(self) -> None:
        """Free the kept solver (before PETSc finalises)."""
        if self.solver is not None:
            self.solver.close()
        self.system = self.solver = None


def solve(assembler, x0: np.ndarray, options: Mapping[str, object] | None = None,
          prefix: str = "", scales: Mapping[str, float] | None = None,
          reuse: Reuse | None = None) -> NewtonResult:
    """Solve F(x) = 0 from the full initial state ``x0``; raise :class:`NewtonFailure`.

    Collective.  ``options`` (e.g. a run file's ``[petsc]`` table) override
    :data:`valvepetsc.petsc.DEFAULTS`; the command line overrides both.  ``scales`` are
    the residual scales s_f of the fields (module docstring); ``reuse`` keeps the
    condensed system and its factorisation for the next solve (:class:`Reuse`).
    """
    layout, numbering = assembler.layout, assembler.numbering
    comm = layout.comm
    X = vp.create_vector(numbering, comm)
    F = X.duplicate()
    X.setArray(x0[numbering.owned])
    layers = vp.solver_layers(prefix, options or {})
    gamma = vp.lookup(prefix, "al_gamma", layers, 0.0)
    for term in assembler.terms:
        if hasattr(term, "gamma"):
            term.gamma = gamma
    fixed = np.zeros(layout.size, dtype=bool)
    fixed[assembler.dirichlet.dofs] = True
    with vp.options(prefix, *layers) as opts:
        condense = opts.getBool(prefix + "newton_condense", True)
        system = assembler.system(condense, like=reuse.system if reuse is not None else None)
        theta = opts.getReal(prefix + "newton_reuse_contraction", 0.0)
        sigma = opts.getReal(prefix + "newton_reuse_step", 0.1)
        basic = opts.getString(prefix + "snes_linesearch_type", "basic") == "basic"
        growth = opts.getReal(prefix + "newton_reuse_growth", GROWTH) if basic else 0.0
        test = _FieldTest(layout, numbering, scales or {}, opts, prefix)
        snes = PETSc.SNES().create(comm=comm)
        snes.setOptionsPrefix(prefix)
        ksp = snes.getKSP()
        if system.n_condensed:
            solver = (reuse or Reuse()).solver_for(system, layout, numbering, prefix)
            J, set_jacobian = solver.op, solver.set
            ksp.setOptionsPrefix(prefix + "full_")
            ksp.setType(PETSc.KSP.Type.PREONLY)
            ksp.getPC().setType(PETSc.PC.Type.PYTHON)
            ksp.getPC().setPythonContext(solver)
            solver.ksp.setFromOptions()
            solver.failure, solver.its, solver.time = "", [], dict.fromkeys(solver.time, 0.0)
            solver.outer = ksp if opts.getBool(prefix + "snes_ksp_ew", False) else None
            if not solver.named:  # a kept solver has its fields (named again, they would be added)
                layout.set_fieldsplit(solver.ksp.getPC(), system)
                solver.named = True
            schur = vp.schur_preconditioner(solver.ksp.getPC(), layout, system, assembler.terms, fixed)
        else:
            solver = vp.CSRMatrix(system.pattern, comm)
            J, set_jacobian = solver.mat, lambda jac: solver.set(jac.data)
        ctx = _Context(assembler, system, X, set_jacobian, test, theta, sigma, growth,
                       solver if system.n_condensed else None)
        snes.setFunction(ctx.residual, F)
        snes.setJacobian(ctx.jacobian, J)
        history = []
        snes.setMonitor(lambda s, its, fnorm: history.append(fnorm))
        snes.setFromOptions()
        if not opts.hasName(prefix + "snes_convergence_test"):
            snes.setConvergenceTest(ctx.converged)
        if not system.n_condensed:
            layout.set_fieldsplit(ksp.getPC(), system)
            schur = vp.schur_preconditioner(ksp.getPC(), layout, system, assembler.terms, fixed)
        linear_its: list[int] = []
        snes.setUpdate(lambda s, step: linear_its.append(s.getLinearSolveIterations()))
        t0 = perf_counter()
        snes.solve(None, X)
        t_solve = perf_counter() - t0
    reason, its = snes.getConvergedReason(), snes.getIterationNumber()
    if system.n_condensed:
        linear_its, linear = solver.its, solver.failure
    else:
        linear_its = np.diff([*linear_its, snes.getLinearSolveIterations()])  # from cumulative counts
        linear = vp.linear_failure(ksp)
    x = ctx.gather(X)
    fields = dict(zip(test.names, map(float, test.field_norms(F.getArray(readonly=True)))))
    floor = tuple(n for n, f in zip(test.names, test.floor) if f)
    timings = dict(ctx.timings, total=t_solve, linear=t_solve - ctx.timings["assemble"],
                   **(solver.time if system.n_condensed else {}))
    snes.destroy()
    if schur is not None:
        schur.destroy()
    if system.n_condensed:
        if reuse is None:
            solver.close()
    else:
        solver.mat.destroy()
    X.destroy()
    F.destroy()
    ctx.gather.destroy()
    PETSc.garbage_cleanup(comm)  # what petsc4py defers (the Python-owned PETSc objects of this solve)
    if reason < 0:
        if reuse is not None:  # a failed factorisation would stay failed in the kept analysis
            reuse.close()
        raise NewtonFailure(reason, its, test.cycle, linear)
    return NewtonResult(x, its, np.array(history), timings, fields, np.array(linear_its, dtype=int), floor)


def option_given(key: str, prefix: str, table: Mapping[str, object]) -> bool:
    """Whether the run file's ``[petsc]`` ``table`` (without prefix) or the options database
    (command line, with ``prefix``) sets the option ``key``."""
    return key in table or PETSc.Options().hasName(prefix + key)
