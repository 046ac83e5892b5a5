"""A body of a new kind joins an FSI run with no edit to the runner, the step's problem or
the history (issue 27, DESIGN "Bodies, walls and the step's problem"): it names its layout
block, builds its term, carries its own state (through the checkpoint too) and gives its
history column, all through :class:`valvepetsc.problem.Body`."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from valvepetsc import config, geometry
from valvepetsc.problem import Blocks, Body, Share
from valvepetsc.timestepping import FSISimulation

RATE = 0.25  # the reservoir's fill rate


class Fill:
    """The reservoir's equation (z − z̃)/Δt = r on its one dof."""

    def __init__(self, dof: int, shifted: float, dt: float):
        self.dofs = np.array([[dof]])
        self.z0, self.dt = shifted, dt

    def element_arrays(self, x, cells, jacobian=True):
        A = np.full((len(cells), 1, 1), 1.0 / self.dt)
        return (A if jacobian else None), (x[self.dofs[cells]] - self.z0) / self.dt - RATE


class Reservoir(Body):
    """A toy kind: one scalar z filled at the rate r, its own field ``z``; z = r t exactly
    under backward Euler and BDF2 alike."""

    def rest(self):
        return np.zeros(1)

    def scales(self, scales):
        return {"z": RATE}

    def blocks(self, level, own):
        return Blocks({"z": 1}, {"z": 1})

    def share(self, level, own, blocks):
        block = level.layout.block("z")
        return Share((Fill(block.start, own.shifted[0], level.scheme.dt),), start=((block, own.now),))

    def advance(self, layout, x, dt, own):
        return x[layout.block("z")].copy()

    def columns(self):
        return ("reservoir_z",)

    def row(self, sample):
        return {"reservoir_z": float(sample.own(self)[0])}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bodies")
    geometry.build("slab", tmp / "slab.msh")
    run = config.load("runs/slab_contact.toml")
    return replace(run, mesh=config.MeshSpec(tmp / "slab.msh"), output=tmp / "plain", snapshots=(),
                   time=replace(run.time, dt=4e-3, t_end=12e-3, scheme="bdf2"))


def test_a_new_kind_of_body_runs_through_the_runner(run):
    """3 steps (BDF2 from the second) with the reservoir: its column is r t to round-off,
    every other column equals the run without it to 1e-10 of the column's scale (its block
    is uncoupled), its column comes after the others, and a restart from the checkpoint at
    t = 12 ms carries z on to 16 ms."""
    plain = FSISimulation(run, MPI.COMM_SELF, verbose=False).run()
    with_body = replace(run, output=run.output.parent / "body")
    sim = FSISimulation(with_body, MPI.COMM_SELF, verbose=False, bodies=(Reservoir(),))
    rows = sim.run()
    assert sim.state.own.shape == (1,)
    for r in rows:
        assert r["reservoir_z"] == pytest.approx(RATE * r["t"], rel=1e-12)
    for k in plain[0]:
        if not k.startswith("t_"):
            a, b = np.array([r[k] for r in plain], float), np.array([r[k] for r in rows], float)
            assert np.allclose(a, b, rtol=0, atol=1e-10 * (np.abs(a[np.isfinite(a)]).max(initial=0.0) or 1.0),
                               equal_nan=True), k

    def head(r):
        return (Path(r.output) / "history.csv").read_text().splitlines()[0].split(",")

    assert head(with_body) == head(run) + ["reservoir_z"]
    later = replace(with_body, output=run.output.parent / "later", time=replace(run.time, t_end=16e-3),
                    checkpoint=config.Checkpoint(restart=Path(with_body.output) / "checkpoint.h5"))
    more = FSISimulation(later, MPI.COMM_SELF, verbose=False, bodies=(Reservoir(),)).run()
    assert [r["reservoir_z"] for r in more] == pytest.approx([RATE * 16e-3], rel=1e-12)
