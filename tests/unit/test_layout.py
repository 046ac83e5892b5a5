"""Layout with one block per body in the solid fields (§4.5 with several leaflets)."""

from types import SimpleNamespace

import numpy as np
import pytest
from mpi4py import MPI

from valvepetsc.layout import FIELDS, Layout


def test_blocks_tile_their_fields_in_body_order():
    lay = Layout({"uf": 10, "pf": 6, "us": [8, 5], "ps": [3, 6], "lf": [4, 0], "lc": [2, 3]}, MPI.COMM_SELF)
    assert lay.size == 10 + 6 + 13 + 9 + 4 + 5
    for f in ("us", "ps", "lf", "lc"):
        blocks = [lay.block(f, b) for b in range(2)]
        assert blocks[0].start == lay.offset[f] and blocks[1].stop == lay.offset[f] + lay.sizes[f]
        assert blocks[0].stop == blocks[1].start
    # node a, component i of body 1 → its block's start + 2 a + i; cells get 3 dofs
    np.testing.assert_array_equal(lay.dofs("us", [0, 2], 1), [[24, 25], [28, 29]])
    np.testing.assert_array_equal(lay.dofs("ps", [1], 1), [[35, 36, 37]])  # ps at 29, body 1 at 32
    np.testing.assert_array_equal(lay.dofs("lc", [0, 2], 1), [lay.offset["lc"] + 2, lay.offset["lc"] + 4])
    assert lay.block("lf", 1) == slice(lay.offset["lf"] + 4, lay.offset["lf"] + 4)


def test_one_body_is_the_plain_field_numbering():
    sizes = {f: 3 * (k + 1) for k, f in enumerate(FIELDS)}
    lay = Layout(sizes, MPI.COMM_SELF)
    nodes = np.array([[0, 1], [2, 0]])
    np.testing.assert_array_equal(lay.dofs("us", nodes), lay.offset["us"] + 2 * nodes[..., None] + np.arange(2))
    np.testing.assert_array_equal(lay.dofs("uf", nodes), lay.offset["uf"] + 2 * nodes[..., None] + np.arange(2))
    assert lay.block("us") == lay.field_slice("us")


def test_blocks_only_in_body_fields():
    with pytest.raises(KeyError, match="blocks per body"):
        Layout({"uf": [4, 4]}, MPI.COMM_SELF)


@pytest.mark.parametrize("dim", [2, 3])
def test_field_index_sets_group_a_nodes_components(dim):
    """The fieldsplit index sets' block sizes are the fields' widths in the layout's
    dimension (AMG coarsens a node's velocity components, a cell's pressures, together):
    3 velocity components and 4 pressures per cell in 3D, not the 2D widths."""
    n = 12 * 2 * 3 * 4  # divisible by every width
    layout = Layout({"uf": n, "pf": n}, MPI.COMM_SELF, dim=dim)
    system = SimpleNamespace(index=np.arange(layout.size), r0=0, r1=layout.size)
    assert layout.field_is("uf", system).getBlockSize() == dim
    assert layout.field_is("pf", system).getBlockSize() == dim + 1
