"""The thin PETSc exit: matrices and vectors from a :class:`~valvepetsc.assembly.Pattern`,
the options database, and profiling events.

Precedence of solver options: :data:`DEFAULTS` < run file ``[petsc]`` table < command
line (and ``pytest --petsc-options``).  Options this module inserts are removed after
the solve, so nothing leaks into the next solver.
"""

from __future__ import annotations

import ctypes
from contextlib import contextmanager
from time import perf_counter
from types import MappingProxyType
from typing import Iterator, Mapping

from petsc4py import PETSc

import numpy as np
from numba import njit

DEFAULTS = MappingProxyType(
    {
        "snes_type": "newtonls",
        "snes_linesearch_type": "basic",
        "snes_rtol": 1e-10,
        "snes_atol": 1e-10,  # × each field's residual scale (valvepetsc.newton)
        "snes_stol": 1e-14,
        "snes_max_it": 25,
        "ksp_type": "preonly",
        "pc_type": "lu",
        "pc_factor_mat_solver_type": "mumps",
        "mat_mumps_icntl_14": 200,
        # AMD ordering: on a condensed DFG 2D-1 system of 358k unknowns its analysis took
        # 0.46 s against PORD's 1.24 s, the factorisation 1.50 s against 1.45 s
        # (measured); on the 5.1 systems the analysis is 4× cheaper, the factorisation
        # the same.  Debian's MUMPS has no METIS or SCOTCH: icntl_7 5 or 3 gives PORD
        "mat_mumps_icntl_7": 0,
    }
)

#: Named solver option sets: ``-<prefix>solver NAME`` (or ``solver = "NAME"`` in a run file's
#: ``[petsc]`` table) inserts one between :data:`DEFAULTS` and the run file's options, so each
#: of its options can still be overridden.  ``lu``: MUMPS (the defaults).  ``al``: FGMRES on
#: the augmented-Lagrangian Navier–Stokes system (``al_gamma`` = γ, Pa·s; Benzi & Olshanskii
#: 2006), preconditioned by the upper block factorisation of PCFIELDSPLIT: the velocity
#: block by GMRES + BoomerAMG to 1 %, the pressure Schur complement by −(η + γ) M_p⁻¹,
#: exact per cell, plus −(ρ/Δt) (B D⁻¹ Bᵀ)⁻¹ in a time step (one BoomerAMG cycle;
#: Cahouet & Chabard 1988): ``user`` (:func:`schur_preconditioner`) with
#: :class:`CahouetChabard`.  ``docs/krylov.md`` has the measurements behind each choice.
SOLVERS = MappingProxyType({
    "lu": MappingProxyType({}),
    "al": MappingProxyType({
        "al_gamma": 0.1,
        "snes_ksp_ew": True,
        "ksp_type": "fgmres",
        "ksp_rtol": 1e-10,
        "ksp_atol": 1e-50,
        "ksp_max_it": 200,
        "ksp_gmres_restart": 100,
        "pc_type": "fieldsplit",
        "pc_fieldsplit_type": "schur",
        "pc_fieldsplit_schur_fact_type": "upper",
        "pc_fieldsplit_schur_precondition": "user",
        "fieldsplit_uf_ksp_type": "gmres",
        "fieldsplit_uf_ksp_rtol": 0.01,  # 10 %: FGMRES its grow 20 % per doubling of the mesh
        "fieldsplit_uf_ksp_max_it": 100,
        "fieldsplit_uf_pc_type": "hypre",
        "fieldsplit_uf_pc_hypre_boomeramg_coarsen_type": "HMIS",
        "fieldsplit_uf_pc_hypre_boomeramg_interp_type": "ext+i",
        "fieldsplit_uf_pc_hypre_boomeramg_P_max": 4,
        "fieldsplit_uf_pc_hypre_boomeramg_strong_threshold": 0.5,
        "fieldsplit_pf_ksp_type": "preonly",
        "fieldsplit_pf_pc_type": "python",
        "fieldsplit_pf_pc_python_type": "valvepetsc.petsc.CahouetChabard",
    }),
})

#: our phases in ``-log_view`` (factorisation and solves are PETSc's MatLUFactor*, MatSolve)
EVENTS = {name: PETSc.Log.Event(name) for name in ("solve", "accept", "adapt", "map", "record", "motion",
                                                    "assemble")}


def _key(name: str) -> str:
    return name.lstrip("-")


#: PETSc's C library (through petsc4py's module, whose symbols include it): which options
#: have been read, which are left
_LIB = ctypes.CDLL(PETSc.__file__)
_INT = ctypes.c_int64 if np.dtype(PETSc.IntType).itemsize == 8 else ctypes.c_int32
#: the inserted options (without ``-``) that a solve has read, since the process started
USED: set[str] = set()


def _used(name: str) -> bool:
    flag = ctypes.c_int(0)
    _LIB.PetscOptionsUsed(None, name.encode(), ctypes.byref(flag))
    return bool(flag.value)


@contextmanager
def options(prefix: str, *layers: Mapping[str, object]) -> Iterator[PETSc.Options]:
    """Insert option ``layers`` (later wins) under ``prefix`` unless already set.

    Options already in the database (command line, ``--petsc-options``) win over all
    layers.  What was inserted is removed on exit; the names a solve read are kept in
    :data:`USED` (for :func:`unused_options`).
    """
    opts = PETSc.Options()
    merged: dict[str, object] = {}
    for layer in layers:
        merged.update({_key(k): v for k, v in layer.items()})
    inserted, present = [], set(opts.getAll())  # (hasName would mark an option as read)
    for k, v in merged.items():
        name = prefix + k
        if name not in present:
            opts.setValue(name, _value(v))
            inserted.append(name)
    try:
        yield opts
    finally:
        for name in inserted:
            if _used(name):
                USED.add(name)
            opts.delValue(name)


def unused_options(prefix: str, table: Mapping[str, object]) -> list[str]:
    """The options of a run that no solve has read, as the user wrote them: those left in
    the database (the command line's, ``-name``; misspelt, or without ``prefix``) and the
    keys of the run file's ``[petsc]`` table (``[petsc] name``), which take ``prefix``."""
    n = _INT(0)
    names = ctypes.POINTER(ctypes.c_char_p)()
    values = ctypes.POINTER(ctypes.c_char_p)()
    _LIB.PetscOptionsLeftGet(None, ctypes.byref(n), ctypes.byref(names), ctypes.byref(values))
    left = [f"-{names[i].decode()}" for i in range(n.value)]
    _LIB.PetscOptionsLeftRestore(None, ctypes.byref(n), ctypes.byref(names), ctypes.byref(values))
    present = set(PETSc.Options().getAll())  # a key also on the command line is in ``left``
    return left + [f"[petsc] {k}" for k in table if prefix + _key(k) not in USED | present]


#: Preconditioners that divide by the diagonal entries of the matrix they act on; the
#: block preconditioners whose default sub-solver (ILU) does (``-sub_pc_type`` decides)
DIAGONAL_PCS = ("jacobi", "pbjacobi", "vpbjacobi", "sor", "eisenstat", "ilu", "icc")
BLOCK_PCS = ("bjacobi", "asm", "gasm")


def check_options(prefix: str, table: Mapping[str, object]) -> None:
    """Refuse, before the first solve, options the solves under ``prefix`` cannot use
    (a :class:`~valvepetsc.config.ConfigError` naming the option).

    - A value PETSc cannot read (``-fsi_snes_max_it abc``, an unknown type): found by
      setting up a SNES and the condensed system's KSP from the options as
      :func:`valvepetsc.newton.solve` does, and then the one option without which the
      set-up succeeds.
    - A preconditioner that cannot work on the matrix the KSP under ``prefix`` solves (the
      condensed Newton system, or the full one with ``-newton_condense false``).  The rule
      is decided by the matrix, not by a list of good solvers: its pressure and multiplier
      rows (``pf``, ``ps``, ``lf``, ``lc``) have zero diagonal entries (a saddle point), so
      a preconditioner that divides by the diagonal (:data:`DIAGONAL_PCS`; the block ones
      of :data:`BLOCK_PCS` with such a sub-solver) breaks down on it — ``-fsi_pc_type
      jacobi`` sent 5.1's first Newton step to a state whose element bubble blocks are
      singular (ZeroDivisionError in the condensation, then a segmentation fault, issue
      24) — and ``-ksp_type preonly`` with ``-pc_type none`` solves nothing.  Everything
      else stays open: LU or Cholesky by any package, PCFIELDSPLIT (its sub-solvers act on
      blocks with their own diagonals), PCPYTHON, any Krylov method.  Collective (each
      rank checks alone).
    """
    from valvepetsc.config import ConfigError

    opts = PETSc.Options()
    command_line = {k for k in opts.getAll() if k.startswith(prefix)}

    def named(key: str) -> str:  # as the user gave it: -name value, or [petsc] key = value
        name = prefix + key
        if name in command_line:
            return f"-{name} {opts.getString(name, '')}".rstrip()
        return next((f"[petsc] {k} = {v!r}" for k, v in table.items() if _key(k) == key), f"-{name}")

    try:
        layers = solver_layers(prefix, table)
    except ValueError as e:
        raise ConfigError(f"PETSc option {named('solver')}: {e}") from None
    with options(prefix, *layers):
        PETSc.Sys.pushErrorHandler("ignore")
        try:
            kinds = _set_up(prefix)
            if kinds is None:
                given = [k for k in opts.getAll() if k.startswith(prefix)]
                culprit = next((k for k in given if _set_up(prefix, without=k) is not None), None)
                what = named(culprit[len(prefix):]) if culprit else f"the options of prefix '{prefix}'"
                raise ConfigError(f"PETSc option {what}: PETSc cannot use this value")
        finally:
            PETSc.Sys.popErrorHandler()
        ksp, pc = kinds
        sub = opts.getString(prefix + "sub_pc_type", "ilu") if pc in BLOCK_PCS else None
    if pc in DIAGONAL_PCS or sub in DIAGONAL_PCS:
        with_sub = f" (its sub_pc_type {sub})" if sub else ""
        raise ConfigError(f"PETSc option {named('pc_type')}{with_sub}: divides by the diagonal, which is zero "
                          "in the pressure and multiplier rows of the Newton systems (a saddle point); use "
                          "an exact solve (the default LU) or PCFIELDSPLIT")
    if ksp == "preonly" and pc == "none":
        raise ConfigError(f"PETSc option {named('pc_type')} with ksp_type preonly solves nothing")


def _set_up(prefix: str, without: str | None = None) -> tuple[str, str] | None:
    """(KSP type, PC type) of the condensed system's KSP set up from the options (the
    option ``without`` removed for the while), as :func:`valvepetsc.newton.solve` sets its
    solvers up; None if PETSc cannot read an option."""
    opts = PETSc.Options()
    value = opts.getString(without) if without else None
    if without:
        opts.delValue(without)
    snes, ksp = PETSc.SNES().create(comm=PETSc.COMM_SELF), PETSc.KSP().create(comm=PETSc.COMM_SELF)
    try:
        snes.setOptionsPrefix(prefix)
        snes.getKSP().setOptionsPrefix(prefix + "full_")
        ksp.setOptionsPrefix(prefix)
        snes.setFromOptions()
        ksp.setFromOptions()
        return ksp.getType(), ksp.getPC().getType()
    except PETSc.Error:
        return None
    finally:
        snes.destroy()
        ksp.destroy()
        if without:
            opts.setValue(without, value)


def solver_layers(prefix: str, options: Mapping[str, object]) -> tuple[Mapping[str, object], ...]:
    """The option layers of a solve: :data:`DEFAULTS`, the named set of :data:`SOLVERS`
    chosen by ``-<prefix>solver`` (command line first, then ``options``), ``options``.
    Raises ``ValueError`` for an unknown name."""
    opts = PETSc.Options()
    name = opts.getString(prefix + "solver", str(options.get("solver", "lu")))
    if name not in SOLVERS:
        raise ValueError(f"unknown solver set '{name}'; the sets are {', '.join(SOLVERS)}")
    USED.add(prefix + "solver")
    return DEFAULTS, SOLVERS[name], options


def lookup(prefix: str, name: str, layers, default: float) -> float:
    """The real option ``-<prefix><name>``: the command line's, else the last layer's that
    has it, else ``default``."""
    for layer in reversed(layers):
        if name in layer:
            default = float(layer[name])
            USED.add(prefix + name)
            break
    return PETSc.Options().getReal(prefix + name, default)


def _value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return "" if v is None else str(v)


class CSRMatrix:
    """An AIJ matrix on a fixed CSR pattern of the owned rows.  Collective.

    The matrix is created over numpy value arrays (no copy), so new values are array
    copies and an assembly: serial one array, in parallel the diagonal and off-diagonal
    blocks of the owned rows apart (PETSc's split arrays), copied row by row from the
    runs of each row's sorted columns before, inside and after the owned range (DFG 2D-1's
    460k unknowns under 2 ranks, the 4 Jacobians of a solve: 0.065 s in all, against 0.29 s
    gathered through index arrays; ``setValuesCSR`` took 0.20 s each, measured).
    """

    def __init__(self, pattern, comm):
        nloc = pattern.r1 - pattern.r0
        self.pattern = pattern
        sizes = ((nloc, pattern.n), (nloc, pattern.n))
        I = PETSc.IntType  # noqa: E741
        self._indptr = np.asarray(pattern.indptr, dtype=np.int64)
        if comm.size == 1:
            self._runs = None
            self._values = (np.zeros(len(pattern.indices)),)
            csr = (pattern.indptr, pattern.indices, self._values[0])
        else:
            cols = np.asarray(pattern.indices, dtype=np.int64)
            dptr, dcols, optr, ocols, self._runs = _split_rows(self._indptr, cols, pattern.r0, pattern.r1)
            self._values = (np.zeros(len(dcols)), np.zeros(len(ocols)))
            csr = ((dptr.astype(I), dcols.astype(I), self._values[0]),
                   (optr.astype(I), ocols.astype(I), self._values[1]))
        self._csr = csr  # PETSc keeps pointers into these arrays
        self.mat = PETSc.Mat().createAIJWithArrays(sizes, csr, comm=comm)
        self.mat.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, True)

    def set(self, data: np.ndarray) -> None:
        """New values for every pattern entry, then assemble (which marks the matrix changed)."""
        if self._runs is None:
            self._values[0][:] = data
        else:
            _split_values(data, self._indptr, self._runs, *self._values)
        self.mat.assemble()


@njit(cache=True)
def _split_rows(indptr, indices, r0, r1):
    """The owned rows' CSR (columns sorted per row) apart into the diagonal block (columns
    in ``[r0, r1)``, shifted by ``r0``) and the rest: (dptr, dcols, optr, ocols, runs),
    ``runs[i]`` the CSR positions where row i's owned columns start and end."""
    n = indptr.size - 1
    runs = np.empty((n, 2), dtype=np.int64)
    dptr = np.zeros(n + 1, dtype=np.int64)
    optr = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        a = indptr[i]
        while a < indptr[i + 1] and indices[a] < r0:
            a += 1
        b = a
        while b < indptr[i + 1] and indices[b] < r1:
            b += 1
        runs[i, 0], runs[i, 1] = a, b
        dptr[i + 1] = dptr[i] + b - a
        optr[i + 1] = optr[i] + (indptr[i + 1] - indptr[i]) - (b - a)
    dcols = np.empty(dptr[n], dtype=np.int64)
    ocols = np.empty(optr[n], dtype=np.int64)
    _split_values(indices, indptr, runs, dcols, ocols)
    dcols -= r0
    return dptr, dcols, optr, ocols, runs


@njit(cache=True)
def _split_values(data, indptr, runs, diag, off):
    """Row by row, the entries of ``data`` (CSR order) inside each row's owned run into
    ``diag`` and the others, in order, into ``off``."""
    d = o = 0
    for i in range(runs.shape[0]):
        for k in range(indptr[i], runs[i, 0]):
            off[o] = data[k]
            o += 1
        for k in range(runs[i, 0], runs[i, 1]):
            diag[d] = data[k]
            d += 1
        for k in range(runs[i, 1], indptr[i + 1]):
            off[o] = data[k]
            o += 1


class CondensedSolver:
    """J⁻¹ of a Newton system by static condensation, as PETSc objects.  Collective.

    ``op`` is the operator SNES is given (a MATPYTHON shell of the full size: it holds
    no entries; its ``mult``, :meth:`mult`, applies the full Jacobian from the condensed
    one and the element factors, for line searches and SNES's local-minimum check
    after a failed line search); :meth:`set` loads a
    :class:`~valvepetsc.assembly.Jacobian` (the condensed CSR values and the element
    factors) and marks ``op`` changed.  The instance is also the context of the outer
    PCPYTHON: ``setUp`` takes the current factors and factorises the condensed matrix
    with the inner ``ksp`` (options under ``prefix``: ``-ksp_type``, ``-pc_type``,
    ``-mat_mumps_*`` act on the condensed system), ``apply`` solves J y = r exactly:

        z = A_ll⁻¹ r_l,  S y_o = r_o − A_ol z,  y_l = A_ll⁻¹ (r_l − A_lo y_o)

    per condensed element (the rows of the element-interior dofs ``l`` couple only to
    their element), so Newton is unchanged while the direct solver sees the smaller
    Schur complement S.
    """

    def __init__(self, system, layout, numbering, prefix: str):
        from valvepetsc import assembly

        self._asm = assembly
        comm = layout.comm
        self.system, self.layout, self.numbering = system, layout, numbering
        self.matrix = CSRMatrix(system.pattern, comm)
        n, nloc = layout.size, numbering.n_owned
        self.op = PETSc.Mat().createPython(((nloc, n), (nloc, n)), context=_Operator(self), comm=comm)
        self.op.setUp()
        self.ksp = PETSc.KSP().create(comm=comm)
        self.ksp.setOptionsPrefix(prefix)
        self.rhs = PETSc.Vec().createMPI((system.r1 - system.r0, system.n), comm=comm)
        self.sol = self.rhs.duplicate()
        self._gather_y = Gather(self.sol)
        self._gather_r = None
        self._jac = self._factors = None
        self.outer = None  # the outer KSP whose tolerance (``-snes_ksp_ew``) the inner one takes
        self.named = False  # whether the fieldsplit fields are named on ``ksp``'s PC
        self.its: list[int] = []  # the inner solver's iterations, per solve
        self.time = {"setup": 0.0, "solve": 0.0}  # PC set-up (factorisation), solves (s)
        self.failure = ""  # why the last failed inner solve failed ("": none failed)

    def set(self, jac) -> None:
        """New Jacobian values; the next PC set-up factorises them."""
        self.matrix.set(jac.data)
        self._jac = jac
        self.op.assemble()

    # PCPYTHON
    def setUp(self, pc) -> None:
        t0 = perf_counter()
        self._factors = self._jac
        self.ksp.setOperators(self.matrix.mat)
        self.ksp.setUp()
        self.time["setup"] += perf_counter() - t0

    def apply(self, pc, r, y) -> None:
        t0 = perf_counter()
        s, f = self.system, self._factors
        if self._gather_r is None:
            self._gather_r = Gather(r, self.numbering.perm)
        rf = self._gather_r(r)
        rhs = rf[s.keep[s.r0:s.r1]]
        self._asm.condensed_rhs(rf, s.cdofs, s.local, f.Minv, f.Aol, s.crows, rhs)
        self.rhs.setArray(rhs)
        if self.outer is not None:  # Eisenstat–Walker: the tolerance SNES chose for its KSP
            self.ksp.setTolerances(rtol=self.outer.getTolerances()[0])
        self.ksp.solve(self.rhs, self.sol)
        self.its.append(self.ksp.getIterationNumber())
        # Newton's convergence test reports it (an exception raised here would abort)
        self.failure = self.failure or linear_failure(self.ksp)
        yf = np.zeros(self.layout.size)
        yf[s.keep] = self._gather_y(self.sol)
        out = yf[self.numbering.owned]
        self._asm.recover_local(rf, yf, s.cdofs, s.local, f.Minv, f.Alo, s.cfrows, out)
        y.setArray(out)
        self.time["solve"] += perf_counter() - t0

    def mult(self, x, y) -> None:
        """y = J x with J the full Jacobian of the last :meth:`set`:
        J_o x = S x_o + A_ol (A_ll⁻¹ A_lo x_o + x_l), J_l x = A_lo x_o + A_ll x_l per
        condensed element (the inverse of what :meth:`apply` does)."""
        s, f = self.system, self._jac
        if self._gather_r is None:
            self._gather_r = Gather(x, self.numbering.perm)
        xf = self._gather_r(x)
        self.rhs.setArray(xf[s.keep[s.r0:s.r1]])
        self.matrix.mat.mult(self.rhs, self.sol)
        out = np.zeros(self.numbering.n_owned)
        self._asm.condensed_mult(xf, s.cdofs, s.local, f.Minv, f.Alo, f.Aol, s.crows, s.cfrows,
                                 self.sol.getArray(), out)  # S x_o, completed in place
        yf = np.zeros(self.layout.size)
        yf[s.keep] = self._gather_y(self.sol)
        kept = s.index[self.numbering.owned] >= 0
        out[kept] = yf[self.numbering.owned][kept]
        y.setArray(out)

    def view(self, pc, viewer) -> None:
        viewer.printfASCII(f"static condensation: {self.system.n_condensed} element-interior dofs "
                           f"eliminated, {self.system.n} left; their solver:\n")
        self.ksp.view(viewer)

    def close(self) -> None:
        """Destroy the PETSc objects (after the SNES that used them)."""
        for obj in (self.ksp, self.op, self.matrix.mat, self.rhs, self.sol, self._gather_y,
                    *([self._gather_r] if self._gather_r is not None else [])):
            obj.destroy()


_KSP_REASONS = {v: k for k, v in vars(PETSc.KSP.ConvergedReason).items() if isinstance(v, int)}


def linear_failure(ksp: PETSc.KSP) -> str:
    """Why the last solve of ``ksp`` failed (e.g. "DIVERGED_ITS after 200 iterations"), or
    "" if it converged."""
    r = ksp.getConvergedReason()
    return f"{_KSP_REASONS.get(r, r)} after {ksp.getIterationNumber()} iterations" if r < 0 else ""


def schur_preconditioner(pc: PETSc.PC, layout, system, terms, fixed: np.ndarray) -> PETSc.Mat | None:
    """Give a Schur-complement PCFIELDSPLIT ``pc`` whose option
    ``pc_fieldsplit_schur_precondition`` is ``user`` the matrix of the ``terms``'
    ``schur_blocks()`` (:class:`~valvepetsc.assembly.SchurApproximation`) on its pressure
    split: P = −M_p/(η + γ), block-diagonal with the cells' blocks (block size m, so
    ``pbjacobi`` inverts it exactly), and, for a time step, L = −(Δt/ρ) B D⁻¹ Bᵀ
    composed on it as ``"cahouet_chabard"`` (velocity dofs ``fixed`` left out), which
    :class:`CahouetChabard` adds.  Returns P (the caller destroys it after the solve), or
    ``None`` when ``pc`` asks for none.  Collective."""
    from valvepetsc.assembly import pressure_laplacian

    opts = PETSc.Options()
    prefix = pc.getOptionsPrefix() or ""
    if pc.getType() != PETSc.PC.Type.FIELDSPLIT or \
            opts.getString(prefix + "pc_fieldsplit_schur_precondition", "") != "user":
        return None
    approximations = [t.schur_blocks() for t in terms if hasattr(t, "schur_blocks")]
    if len(approximations) != 1:
        raise ValueError(f"-{prefix}pc_fieldsplit_schur_precondition user needs one term with a Schur "
                         f"approximation, not {len(approximations)}")
    sa = approximations[0]
    comm = layout.comm
    pf = layout.field_slice("pf")
    column = np.full(layout.size, -1, dtype=np.int64)  # a pressure dof's row in the split
    column[pf] = np.argsort(np.argsort(system.index[pf]))
    own = (system.index[sa.pdofs[:, 0]] >= system.r0) & (system.index[sa.pdofs[:, 0]] < system.r1)
    cells = np.flatnonzero(own)
    cells = cells[np.argsort(column[sa.pdofs[cells, 0]])]
    k, m = len(cells), sa.pdofs.shape[1]
    n = (k * m, None)
    I = PETSc.IntType  # noqa: E741

    def aij(indptr, cols, vals) -> PETSc.Mat:
        A = PETSc.Mat().createAIJWithArrays((n, n), (indptr.astype(I), cols.astype(I), vals), comm=comm)
        A.assemble()
        return A

    cols = np.repeat(column[sa.pdofs[cells]], m, axis=0)
    P = aij(np.arange(0, k * m * m + 1, m), cols.ravel(), (sa.mass[cells] / -sa.viscosity).ravel())
    P.setBlockSize(m)
    if sa.rate > 0:
        indptr, lcols, lvals = pressure_laplacian(sa, fixed, column, cells)
        L = aij(indptr, lcols, lvals / -sa.rate)
        P.compose("cahouet_chabard", L)
        L.destroy()  # P holds it
    pc.setFieldSplitSchurPreType(PETSc.PC.SchurPreType.USER, P)
    return P


class CahouetChabard:
    """PCPYTHON of the pressure Schur complement: y = P⁻¹ r + L⁻¹ r with P the
    preconditioning matrix (block-diagonal: its blocks inverted exactly, ``pbjacobi``) and L
    the matrix composed on it as ``"cahouet_chabard"`` if any (solved by a KSP with this
    PC's prefix + ``cc_``, default one BoomerAMG cycle); see :func:`schur_preconditioner`.
    Select it by ``-<split>pc_type python -<split>pc_python_type
    valvepetsc.petsc.CahouetChabard``."""

    def __init__(self):
        self.block = self.cc = self.work = None

    def setUp(self, pc) -> None:
        _, P = pc.getOperators()
        if self.block is None:
            self.block = PETSc.PC().create(comm=pc.comm)
            self.block.setType(PETSc.PC.Type.PBJACOBI)
        self.block.setOperators(P, P)
        self.block.setUp()
        L = P.query("cahouet_chabard")
        if L is not None:
            if self.cc is None:
                self.cc = PETSc.KSP().create(comm=pc.comm)
                self.cc.setOptionsPrefix((pc.getOptionsPrefix() or "") + "cc_")
                self.cc.setType(PETSc.KSP.Type.PREONLY)
                self.cc.getPC().setType(PETSc.PC.Type.HYPRE)
                self.cc.setFromOptions()
            self.cc.setOperators(L, L)
            self.cc.setUp()
            self.work = L.createVecLeft()
        elif self.cc is not None:
            self.cc.destroy()
            self.cc = None

    def apply(self, pc, r, y) -> None:
        self.block.apply(r, y)
        if self.cc is not None:
            self.cc.solve(r, self.work)
            y.axpy(1.0, self.work)

    def view(self, pc, viewer) -> None:
        viewer.printfASCII("Cahouet–Chabard: P⁻¹ (block Jacobi)" + (" + L⁻¹ by:\n" if self.cc else "\n"))
        if self.cc is not None:
            self.cc.view(viewer)

    def destroy(self, pc) -> None:
        for obj in (self.block, self.cc, self.work):
            if obj is not None:
                obj.destroy()


class _Operator:
    """MATPYTHON context of :class:`CondensedSolver`'s operator: no entries, the full
    Jacobian's action by :meth:`CondensedSolver.mult`."""

    def __init__(self, solver: CondensedSolver):
        self.solver = solver

    def mult(self, mat, x, y) -> None:
        self.solver.mult(x, y)


#: defaults of :class:`LocalSolver` (under its prefix, the run file's ``[petsc]`` table and
#: the command line): a direct factorisation
#: a :class:`LocalSolver`'s defaults: PETSc's own sparse LU, whose triangular solves cost far less than
#: MUMPS's (the mesh motion of runs/slab_compliant.toml, 6648 unknowns, two right-hand sides: 1.6 ms
#: against 12.6 ms, the factorisation once per run; measured on a loaded machine)
LOCAL_DEFAULTS = MappingProxyType({"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "petsc",
                                   "pc_factor_mat_ordering_type": "nd"})


class LocalSolver:
    """x = A⁻¹ b for a fixed sparse matrix (CSR) held whole by this process, factorised once
    (options under ``prefix``, e.g. ``-motion_pc_type``): every rank solves the same system
    (the mesh motion) and gets the same bits.  Not collective."""

    def __init__(self, indptr: np.ndarray, indices: np.ndarray, data: np.ndarray, prefix: str,
                 settings: Mapping[str, object] | None = None):
        n = len(indptr) - 1
        I = PETSc.IntType  # noqa: E741
        self._csr = (np.asarray(indptr, dtype=I), np.asarray(indices, dtype=I), np.asarray(data, dtype=float))
        self.mat = PETSc.Mat().createAIJWithArrays((n, n), self._csr, comm=PETSc.COMM_SELF)
        self.ksp = PETSc.KSP().create(comm=PETSc.COMM_SELF)
        self.ksp.setOptionsPrefix(prefix)
        self.ksp.setOperators(self.mat)
        with options(prefix, LOCAL_DEFAULTS, settings or {}):
            self.ksp.setFromOptions()
            self.ksp.setUp()
        self.b, self.x = self.mat.createVecRight(), self.mat.createVecLeft()

    def solve(self, b: np.ndarray) -> np.ndarray:
        """A⁻¹ b for each column of ``b`` (n, k)."""
        out = np.empty_like(b, dtype=float)
        for j in range(b.shape[1]):
            self.b.setArray(b[:, j])
            self.ksp.solve(self.b, self.x)
            out[:, j] = self.x.getArray(readonly=True)
        return out

    def close(self) -> None:
        for obj in (self.ksp, self.mat, self.b, self.x):
            obj.destroy()


def create_vector(numbering, comm) -> PETSc.Vec:
    """Distributed vector with the rows of a :class:`~valvepetsc.numbering.Numbering`.
    Collective."""
    return PETSc.Vec().createMPI((numbering.n_owned, len(numbering.perm)), comm=comm)


class Gather:
    """Copy a distributed vector to a full numpy array on every rank (entry ``i`` from
    the vector's row ``perm[i]``, default ``i``: a numbering's layout order).  Collective."""

    def __init__(self, vec: PETSc.Vec, perm: np.ndarray | None = None):
        # one rank holds the whole vector: no scatter
        self._scatter, self._full = PETSc.Scatter.toAll(vec) if vec.comm.size > 1 else (None, None)
        self._perm = perm

    def __call__(self, vec: PETSc.Vec) -> np.ndarray:
        if self._scatter is None:
            full = vec.getArray(readonly=True)
        else:
            self._scatter.scatter(vec, self._full, addv=PETSc.InsertMode.INSERT_VALUES,
                                  mode=PETSc.ScatterMode.FORWARD)
            full = self._full.getArray(readonly=True)
        return full.copy() if self._perm is None else full[self._perm]

    def destroy(self) -> None:
        if self._scatter is not None:
            self._scatter.destroy()
            self._full.destroy()
