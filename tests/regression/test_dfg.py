"""DFG 2D-1 (Re = 20) against the published values; serial equals parallel."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from valvepetsc import config, newton
from valvepetsc.flow import FlowSimulation

REF = {"c_D": 5.57953523384, "c_L": 0.010618948146, "dp": 0.11752016697}
TOL = {"c_D": 1e-3, "c_L": 1e-2, "dp": 5e-3}  # issue 2, acceptance 2


@pytest.fixture(scope="module")
def dfg_run(tmp_path_factory):
    """The shipped run file, with the mesh and output moved into a temporary folder."""
    comm = MPI.COMM_WORLD
    tmp = comm.bcast(str(tmp_path_factory.mktemp("dfg")) if comm.rank == 0 else None)
    run = config.load("runs/dfg_2d1.toml")
    mesh = config.MeshSpec(Path(tmp) / "dfg.msh", run.mesh.build, run.mesh.params)
    run = replace(run, mesh=mesh, output=Path(tmp) / "out")
    if comm.rank == 0:
        from valvepetsc import geometry

        geometry.build(mesh.build, mesh.file, **dict(mesh.params))
    comm.Barrier()
    return run


def test_dfg_2d1(dfg_run):
    res = FlowSimulation(dfg_run, MPI.COMM_SELF, verbose=False).run()
    errs = {k: abs(res[k] / v - 1) for k, v in REF.items()}
    print("DFG 2D-1", {k: res[k] for k in REF}, "rel. errors", errs)
    for k in REF:
        assert errs[k] <= TOL[k], (k, res[k], errs[k])


@pytest.mark.mpi
def test_dfg_2d1_parallel_equals_serial(dfg_run):
    sim = FlowSimulation(dfg_run, MPI.COMM_WORLD, verbose=False)
    xp = newton.solve(sim.assembler, np.zeros(sim.layout.size), dfg_run.petsc).x
    qp = sim.quantities(xp)
    ser = FlowSimulation(dfg_run, MPI.COMM_SELF, verbose=False)
    xs = newton.solve(ser.assembler, np.zeros(ser.layout.size), dfg_run.petsc).x
    qs = ser.quantities(xs)
    print("serial vs parallel relative difference:", {k: abs(qp[k] / qs[k] - 1) for k in ("c_D", "c_L")})
    for k in ("c_D", "c_L"):
        assert abs(qp[k] - qs[k]) <= 1e-8 * abs(qs[k]), (k, qp[k], qs[k])
