"""Rows by rank (valvepetsc.numbering): the partition is balanced, the numbering keeps each
rank's rows contiguous and in layout order, and the rows each rank assembles from its own
elements add up to the serial system — checked without MPI, one rank at a time."""

from types import SimpleNamespace

import numpy as np
import pytest
from mpi4py import MPI

from valvepetsc.assembly import Assembler, Dirichlet
from valvepetsc.fluid import FluidTerm, fluid_sizes, velocity_dofs
from valvepetsc.layout import Layout
from valvepetsc.mesh import rectangle
from valvepetsc.numbering import cell_ranks, number, partition


@pytest.mark.parametrize("nparts", [1, 2, 3, 4, 5])
def test_partition_is_balanced_and_deterministic(nparts):
    X = np.random.default_rng(2).random((1001, 2)) * [3.0, 1.0]
    ranks = partition(X, nparts)
    counts = np.bincount(ranks, minlength=nparts)
    assert counts.max() - counts.min() <= 1
    assert np.array_equal(ranks, partition(X.copy(), nparts))


def test_two_parts_are_cut_across_the_long_side():
    m = rectangle(12, 4, x1=3.0)
    ranks = cell_ranks(m, 2)
    xc = m.points[m.triangles].mean(axis=1)[:, 0]
    assert xc[ranks == 0].max() <= xc[ranks == 1].min()


def test_numbering_by_rank():
    """Seeded elements give their dofs the lowest rank among them, an unseeded element
    the lowest rank of its placed dofs, and dofs no element reaches are split in blocks."""
    fluid = np.array([[0, 1, 2], [1, 2, 3], [3, 4, 5]])
    coupling = np.array([[5, 6, -1], [6, 7, 8]])  # reached through dof 5
    n, size = 12, 3  # dofs 9, 10, 11: no element
    nums = [number(n, [fluid, coupling], [np.array([1, 0, 2])], r, size) for r in range(size)]
    owner = nums[0].owner
    assert owner.tolist() == [1, 0, 0, 0, 2, 2, 2, 2, 2, 0, 1, 2]
    for r, num in enumerate(nums):
        assert np.array_equal(num.owner, owner) and np.array_equal(num.perm, nums[0].perm)
        rows = num.order[num.r0:num.r1]
        assert np.all(owner[rows] == r) and np.all(np.diff(rows) > 0)  # in layout order
        assert np.array_equal(num.perm[num.order], np.arange(n))
        expect = [num.perm[i] - num.r0 if owner[i] == r else -1 for i in (0, 4)] + [-1]
        assert num.rows(np.array([0, 4, -1])).tolist() == expect
    assert [nm.r0 for nm in nums] == [0, 4, 6] and nums[-1].r1 == n


class Pair:
    """A term outside the fluid mesh: residual (x_a − x_b)² + x_c on pairs of dofs, with one
    fluid velocity in each element (like the coupling), so its ranks come from the fluid."""

    def __init__(self, dofs):
        self.dofs = dofs

    def element_arrays(self, x, cells, jacobian=True):
        a, b, c = (x[self.dofs[cells, i]] for i in range(3))
        r = np.stack([(a - b) ** 2, -(a - b) ** 2, c + a], axis=1)
        A = np.zeros((len(cells), 3, 3))
        A[:, 0, 0], A[:, 0, 1] = 2 * (a - b), -2 * (a - b)
        A[:, 1] = -A[:, 0]
        A[:, 2, 0], A[:, 2, 2] = 1.0, 1.0
        return A, r


def _assembler(comm):
    m = rectangle(8, 6)
    m = m.replace(midpoints=m.midpoints + 0.01 * np.sin(5 * m.midpoints))
    layout = Layout({**fluid_sizes(m), "us": 10, "lf": 5}, comm)
    fluid = FluidTerm(m, layout, rho=1.0, eta=0.1)
    us, lf = layout.offset["us"], layout.offset["lf"]
    k = np.arange(5)
    pair = Pair(np.column_stack([velocity_dofs(layout, 3 * k + 7, 0), us + 2 * k, lf + k]))
    chain = Pair(np.column_stack([us + 2 * k, us + 2 * k + 1, us + (2 * k + 2) % 10]))
    walls = m.boundary_nodes("left")
    bc = Dirichlet(velocity_dofs(layout, walls, 0), np.linspace(0, 1, len(walls)))
    return Assembler(layout, [fluid, pair, chain], bc, ranks=[cell_ranks(m, comm.size)])


@pytest.mark.parametrize("size", [2, 3, 4])
@pytest.mark.parametrize("condense", [True, False])
def test_ranks_assemble_the_serial_system(size, condense):
    """Each rank's rows (residual and Jacobian, with or without condensation) are the
    serial system's rows of its dofs, assembled from its own cells and the ring of
    neighbours that share its rows."""
    ser = _assembler(MPI.COMM_SELF)
    x = np.random.default_rng(4).standard_normal(ser.layout.size)
    s_sys = ser.system(condense)
    F_ser, J_ser = ser.evaluate(x, s_sys)
    dense_ser = _dense(s_sys, J_ser.data)
    owner = None
    cells = []
    for rank in range(size):
        asm = _assembler(SimpleNamespace(rank=rank, size=size))
        num, sys_ = asm.numbering, asm.system(condense)
        owner = num.owner if owner is None else owner
        assert np.array_equal(num.owner, owner)
        F, J = asm.evaluate(x, sys_)
        assert np.allclose(F, F_ser[num.owned], rtol=1e-13, atol=1e-13)
        assert np.array_equal(asm.residual(x), F)
        dense = _dense(sys_, J.data)  # this rank's rows, in its system's columns
        rows, cols = s_sys.index[sys_.keep[sys_.r0:sys_.r1]], s_sys.index[sys_.keep]
        assert np.allclose(dense, dense_ser[rows][:, cols], rtol=1e-13, atol=1e-13)
        cells.append(asm.n_cells[0])
        assert cells[-1] >= np.sum(cell_ranks(ser.terms[0].mesh, size) == rank)
    assert len(np.unique(owner)) == size


@pytest.mark.parametrize("size", [2, 3, 4])
def test_cells_assembled_are_balanced(size):
    """The ring each rank computes besides its own cells is small: within 10 % of the mean
    on 4800 triangles (the acceptance of issue 11 asks it of the benches)."""
    m = rectangle(60, 40, x1=2.2, y1=0.41)
    layout = Layout(fluid_sizes(m), MPI.COMM_SELF)
    fluid = FluidTerm(m, layout, rho=1.0, eta=0.1)
    ranks = cell_ranks(m, size)
    cells = [Assembler(Layout(fluid_sizes(m), SimpleNamespace(rank=r, size=size)), [fluid],
                       ranks=[ranks]).n_cells[0] for r in range(size)]
    assert max(cells) <= 1.1 * np.mean(cells)


def _dense(system, data):
    p = system.pattern
    A = np.zeros((p.r1 - p.r0, p.n))
    for r in range(p.r1 - p.r0):
        A[r, p.indices[p.indptr[r]:p.indptr[r + 1]]] += data[p.indptr[r]:p.indptr[r + 1]]
    return A


@pytest.mark.mpi
@pytest.mark.parametrize("condense", [True, False])
def test_field_index_sets_cover_each_field_once(condense):
    """The index sets of §4.5 under MPI: each rank's rows of a field, together every
    (kept) row of that field once."""
    comm = MPI.COMM_WORLD
    asm = _assembler(comm)
    system = asm.system(condense)
    for f in ("uf", "pf", "us", "lf"):
        idx = asm.layout.field_is(f, system).getIndices()
        assert np.all((idx >= system.r0) & (idx < system.r1))
        rows = np.sort(np.concatenate(comm.allgather(idx)))
        want = system.index[asm.layout.field_slice(f)]
        assert np.array_equal(rows, np.sort(want[want >= 0]))
