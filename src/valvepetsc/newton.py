"""Newton's method by PETSc SNES on an :class:`~valvepetsc.assembly.Assembler` (§4.5).

One assembly per Newton iteration: the residual callback computes residual and
Jacobian values together and the Jacobian callback reuses them when the state is the
same.  Every solver choice is a PETSc option (``-snes_*``, ``-ksp_*``, ``-pc_*``,
``-mat_mumps_*``); ``-snes_monitor`` prints the iterations.
"""

from __future__ import annotations

from dataclasses import dataclass
from time import perf_counter
from typing import Mapping

from petsc4py import PETSc

import numpy as np

from valvepetsc import petsc as vp


class NewtonFailure(RuntimeError):
    """SNES diverged: ``reason`` is PETSc's converged reason (< 0), ``its`` the iterations."""

    def __init__(self, reason: int, its: int):
        self.reason, self.its = reason, its
        names = {v: k for k, v in vars(PETSc.SNES.ConvergedReason).items() if isinstance(v, int)}
        super().__init__(f"Newton diverged ({names.get(reason, reason)}) after {its} iterations")


@dataclass
class NewtonResult:
    x: np.ndarray
    its: int
    history: np.ndarray
    timings: dict


class _Context:
    """SNES callbacks: ``residual(snes, X, F)`` and ``jacobian(snes, X, J, P)``."""

    def __init__(self, assembler, X, J):
        self.assembler = assembler
        self.J = J
        self.gather = vp.Gather(X)
        self.x_cached = None
        self.data = None
        self.timings = {"assemble": 0.0, "n_assemble": 0}

    def residual(self, snes, X, F):
        x = self.gather(X)
        t0 = perf_counter()
        vp.EVENTS["assemble"].begin()
        f, self.data = self.assembler.evaluate(x)
        vp.EVENTS["assemble"].end()
        self.timings["assemble"] += perf_counter() - t0
        self.timings["n_assemble"] += 1
        self.x_cached = x
        F.setArray(f)

    def jacobian(self, snes, X, J, P):
        x = self.gather(X)
        if self.x_cached is None or not np.array_equal(x, self.x_cached):
            self.residual(snes, X, P.createVecLeft())
        self.J.set(self.data)  # J is P: the matrix SNES was given


def solve(assembler, x0: np.ndarray, options: Mapping[str, object] | None = None,
          prefix: str = "") -> NewtonResult:
    """Solve F(x) = 0 from the full initial state ``x0``; raise :class:`NewtonFailure`.

    Collective.  ``options`` (e.g. a run file's ``[petsc]`` table) override
    :data:`valvepetsc.petsc.DEFAULTS`; the command line overrides both.
    """
    layout = assembler.layout
    comm = layout.comm
    J = vp.CSRMatrix(assembler.pattern, comm)
    X = vp.create_vector(layout)
    F = X.duplicate()
    X.setArray(x0[layout.r0:layout.r1])
    ctx = _Context(assembler, X, J)
    snes = PETSc.SNES().create(comm=comm)
    snes.setOptionsPrefix(prefix)
    snes.setFunction(ctx.residual, F)
    snes.setJacobian(ctx.jacobian, J.mat)
    history = []
    snes.setMonitor(lambda s, its, fnorm: history.append(fnorm))
    with vp.options(prefix, vp.DEFAULTS, options or {}):
        snes.setFromOptions()
        layout.set_fieldsplit(snes.getKSP().getPC())
        t0 = perf_counter()
        snes.solve(None, X)
        t_solve = perf_counter() - t0
    reason, its = snes.getConvergedReason(), snes.getIterationNumber()
    x = ctx.gather(X)
    timings = dict(ctx.timings, total=t_solve, linear=t_solve - ctx.timings["assemble"])
    snes.destroy(); J.mat.destroy(); X.destroy(); F.destroy()
    if reason < 0:
        raise NewtonFailure(reason, its)
    return NewtonResult(x, its, np.array(history), timings)
