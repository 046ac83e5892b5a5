"""Newton (valvepetsc.newton): static condensation changes nothing but the linear solver,
the residual-only evaluation equals the full one, the per-field stopping test holds every
field to its own scale."""

import warnings
from types import SimpleNamespace

import numpy as np
import pytest
from mpi4py import MPI

from valvepetsc import newton
from valvepetsc.assembly import Assembler, Dirichlet
from valvepetsc.fluid import FluidTerm, fluid_sizes, velocity_dofs
from valvepetsc.layout import Layout
from valvepetsc.mesh import rectangle


class Stiff:
    """A stiff "solid" beside the fluid: residual G (x − 1) on two dofs of field ``us``."""

    def __init__(self, layout, G):
        self.dofs = layout.offset["us"] + np.arange(2)[None, :]
        self.G = G

    def element_arrays(self, x, cells, jacobian=True):
        return self.G * np.eye(2)[None], self.G * (x[self.dofs] - 1.0)


def cavity(n=6, stiff=None):
    """A lid-driven cavity (Re ≈ 10, curved cells): a small nonlinear fluid problem,
    with a decoupled stiff block (:class:`Stiff`) if ``stiff`` gives its modulus."""
    m = rectangle(n, n)
    m = m.replace(midpoints=m.midpoints + 0.01 * np.sin(5 * m.midpoints))
    layout = Layout({**fluid_sizes(m), "us": 2 if stiff else 0}, MPI.COMM_SELF)
    term = FluidTerm(m, layout, rho=1.0, eta=0.1)
    walls = np.unique(np.concatenate([m.boundary_nodes(b) for b in ("left", "right", "bottom")]))
    lid = np.setdiff1d(m.boundary_nodes("top"), walls)
    dofs = np.concatenate([velocity_dofs(layout, walls, 0), velocity_dofs(layout, walls, 1),
                           velocity_dofs(layout, lid, 0), velocity_dofs(layout, lid, 1),
                           [layout.offset["pf"]]])
    vals = np.concatenate([np.zeros(2 * len(walls)), np.ones(len(lid)), np.zeros(len(lid) + 1)])
    terms = [term, Stiff(layout, stiff)] if stiff else [term]
    return Assembler(layout, terms, Dirichlet(dofs, vals)), term


def test_condensation_is_exact_newton():
    asm, term = cavity()
    full = newton.solve(asm, np.zeros(asm.layout.size), {"newton_condense": False})
    cond = newton.solve(asm, np.zeros(asm.layout.size))
    assert asm.system(True).n_condensed == 2 * term.mesh.nt  # every bubble
    assert cond.its == full.its
    assert np.allclose(cond.history, full.history, rtol=1e-8, atol=1e-14)
    assert np.max(np.abs(cond.x - full.x)) <= 1e-12 * np.max(np.abs(full.x))


def test_residual_alone_equals_the_full_evaluation():
    asm, _ = cavity()
    x = np.random.default_rng(0).standard_normal(asm.layout.size)
    for condense in (True, False):
        F, _ = asm.evaluate(x, asm.system(condense))
        assert np.array_equal(asm.residual(x), F)


def test_condensed_operator_applies_the_full_jacobian():
    """The condensed solver's operator (what SNES holds) multiplies as the uncondensed
    Jacobian does, to round-off: line searches and SNES's local-minimum check use it."""
    from valvepetsc import petsc as vp

    asm, _ = cavity()
    rng = np.random.default_rng(1)
    x, v = rng.standard_normal((2, asm.layout.size))
    num = asm.numbering
    full, cond = asm.system(False), asm.system(True)
    A = vp.CSRMatrix(full.pattern, MPI.COMM_SELF)
    A.set(asm.evaluate(x, full)[1].data)
    solver = vp.CondensedSolver(cond, asm.layout, num, "")
    solver.set(asm.evaluate(x, cond)[1])
    V, W, Y = (vp.create_vector(num, MPI.COMM_SELF) for _ in range(3))
    V.setArray(v[num.owned])
    A.mat.mult(V, W)
    solver.op.mult(V, Y)
    w, y = W.getArray(), Y.getArray()
    assert np.max(np.abs(y - w)) <= 1e-12 * np.max(np.abs(w))
    for obj in (A.mat, V, W, Y):
        obj.destroy()
    solver.close()


@pytest.mark.parametrize("line_search", ["bt", "cp"])
def test_line_searches_that_apply_the_jacobian_run_condensed(line_search):
    """``bt`` and ``cp`` use the operator's action (``bt`` segfaulted in MatMult when the
    condensed operator had none): condensed, they take the uncondensed run's steps."""
    asm, _ = cavity()
    opts = {"snes_linesearch_type": line_search}
    full = newton.solve(asm, np.zeros(asm.layout.size), {**opts, "newton_condense": False})
    cond = newton.solve(asm, np.zeros(asm.layout.size), opts)
    assert cond.its == full.its
    assert np.allclose(cond.history, full.history, rtol=1e-6, atol=1e-14)
    assert np.max(np.abs(cond.x - full.x)) <= 1e-12 * np.max(np.abs(full.x))


def test_field_scales_set_each_field_tolerance():
    """A field stops at ``snes_atol`` × its own scale, whatever the others do."""
    asm, _ = cavity()
    x0 = np.zeros(asm.layout.size)
    tight = newton.solve(asm, x0, {"snes_rtol": 0, "snes_atol": 1e-10})
    loose = newton.solve(asm, x0, {"snes_rtol": 0, "snes_atol": 1e-10}, scales={"uf": 1e6})
    assert max(tight.fields.values()) <= 1e-10
    assert 1e-10 < loose.fields["uf"] <= 1e-4 and loose.fields["pf"] <= 1e-10
    assert loose.its < tight.its
    over = newton.solve(asm, x0, {"snes_rtol": 0, "snes_atol": 1e-10, "newton_scale_uf": 1.0},
                        scales={"uf": 1e6})  # the option overrides the scale
    assert over.its == tight.its


@pytest.mark.parametrize("theta", [0.2])
def test_kept_factorisation_reaches_the_same_solution(theta):
    asm, _ = cavity()
    x0 = np.zeros(asm.layout.size)
    plain = newton.solve(asm, x0, {"snes_rtol": 0, "snes_atol": 1e-12})
    lagged = newton.solve(asm, x0, {"snes_rtol": 0, "snes_atol": 1e-12, "newton_reuse_contraction": theta,
                                    "newton_reuse_step": 1.0})
    assert lagged.timings["n_jacobian"] < plain.timings["n_jacobian"]
    assert lagged.its > plain.its
    assert np.max(np.abs(lagged.x - plain.x)) <= 1e-10 * np.max(np.abs(plain.x))


def test_an_iterate_that_grew_on_a_kept_factorisation_is_dropped():
    """``-newton_reuse_growth``: at Re ≈ 200 the kept factorisation's second step makes the
    residual grow (3.4e-2 → 4.2e-2, measured); that iterate is dropped and Newton factorises
    at the one before: one factorisation fewer, the same solution; with 0 it is taken."""
    asm, term = cavity()
    term.eta = 0.005
    x0 = np.zeros(asm.layout.size)
    opts = {"snes_rtol": 0, "snes_atol": 1e-12, "newton_reuse_contraction": 0.5, "newton_reuse_step": 10.0}
    plain = newton.solve(asm, x0, {"snes_rtol": 0, "snes_atol": 1e-12})
    taken = newton.solve(asm, x0, {**opts, "newton_reuse_growth": 0})
    dropped = newton.solve(asm, x0, {**opts, "newton_reuse_growth": 1})
    assert taken.timings["n_dropped"] == 0 and taken.history[2] > taken.history[1]
    assert dropped.timings["n_dropped"] == 1
    assert dropped.history[2] == taken.history[2] and dropped.history[3] < dropped.history[1]  # from x1 again
    assert dropped.timings["n_jacobian"] < taken.timings["n_jacobian"]
    for r in (taken, dropped):
        assert np.max(np.abs(r.x - plain.x)) <= 1e-10 * np.max(np.abs(plain.x))


def test_stiff_field_does_not_leave_the_fluid_loose():
    """Issue 9: one absolute tolerance on the whole residual, sized for a stiff block
    (1e-12 G), stops while the fluid rows are still far from converged; the per-field
    test holds them to their own tolerance."""
    G = 1e9
    asm, _ = cavity(stiff=G)
    x0 = np.zeros(asm.layout.size)
    whole = newton.solve(asm, x0, {"snes_convergence_test": "default", "snes_rtol": 0, "snes_atol": 1e-12 * G})
    per_field = newton.solve(asm, x0, {"snes_rtol": 0, "snes_atol": 1e-10}, scales={"us": G})
    assert whole.fields["uf"] > 1e-6
    assert per_field.fields["uf"] <= 1e-10 and per_field.fields["us"] <= 1e-10 * G


def test_a_non_finite_iterate_is_an_infinite_step():
    """The reuse safeguard's relative step of an iterate with inf entries is inf, without
    a floating-point warning (inf/inf gave NaN, which max() dropped: a step of 0)."""
    ctx = SimpleNamespace(x_iterate=np.ones(4), state=[slice(0, 2), slice(2, 4)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert newton._Context._relative_step(ctx, np.array([np.inf, 1.0, 1.0, 1.0])) == np.inf
        assert newton._Context._relative_step(ctx, np.array([1.0, 1.0, 1.0, 1.5])) == 0.5 / np.hypot(1.0, 1.5)


def test_a_residual_cycle_is_found():
    """The period of a repeating residual history (5.2 coarse+ at 0.624 s, measured:
    period 4, the contact's active set flipping), and none in a converging, a stagnating
    but changing, or a too short one."""
    cycle = [19.3, 282.2, 35.4, 18.3, 7.63, 3.0129, 2.437072, 5.323253, 7.637745,
             3.002513, 2.437010, 5.323259, 7.637745, 3.002513]
    period = newton._FieldTest._period
    assert period(SimpleNamespace(norms=[np.array([v]) for v in cycle])) == 4
    assert period(SimpleNamespace(norms=[np.array([v, 1e-14 * (-1) ** i]) for i, v in enumerate(cycle)])) == 4
    assert period(SimpleNamespace(norms=[np.array([v]) for v in cycle[:9]])) == 0
    assert period(SimpleNamespace(norms=[np.array([10.0 ** -k]) for k in range(12)])) == 0
    assert period(SimpleNamespace(norms=[np.array([1.0 - 0.01 * k]) for k in range(12)])) == 0
