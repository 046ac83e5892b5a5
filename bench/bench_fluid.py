"""Where a Newton iteration's time goes on DFG 2D-1 meshes: assembly vs MUMPS
factorisation vs triangular solves (PETSc log events), at three mesh sizes, and the
triangles each rank assembled.

    .venv/bin/python bench/bench_fluid.py [--sizes coarse,medium,fine] [PETSc options]
    mpirun -n 2 .venv/bin/python bench/bench_fluid.py --sizes 460k   # issue 11's case
"""

import argparse
import sys
import tempfile
from pathlib import Path
from time import perf_counter

import petsc4py

ap = argparse.ArgumentParser()
ap.add_argument("--sizes", default="coarse,medium,fine")
ARGS, PETSC_ARGS = ap.parse_known_args()  # the rest: PETSc options
petsc4py.init([sys.argv[0], *PETSC_ARGS])
from mpi4py import MPI  # noqa: E402
from petsc4py import PETSc  # noqa: E402

import numpy as np  # noqa: E402

from valvepetsc import config, geometry, newton  # noqa: E402
from valvepetsc.assembly import Assembler  # noqa: E402
from valvepetsc.flow import FlowSimulation  # noqa: E402
from valvepetsc.numbering import cell_ranks  # noqa: E402

SIZES = {"coarse": dict(h=0.04, h_cyl=0.005), "medium": dict(h=0.02, h_cyl=0.0025),
         "fine": dict(h=0.01, h_cyl=0.0015), "460k": dict(h=0.012, h_cyl=0.0006)}
EVENTS = {"factorise": ("MatLUFactorSym", "MatLUFactorNum"), "solve": ("MatSolve",)}


def event_time(names):
    return sum(PETSc.Log.Event(n).getPerfInfo()["time"] for n in names)


def main():
    PETSc.Log.begin()
    comm = MPI.COMM_WORLD
    run = config.load("runs/dfg_2d1.toml")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = comm.bcast(tmp)  # rank 0's folder: it writes the meshes
        for size in ARGS.sizes.split(","):
            path = Path(tmp) / f"{size}.msh"
            if comm.rank == 0:
                geometry.dfg(path, **SIZES[size])
            comm.Barrier()
            from dataclasses import replace

            r = replace(run, mesh=config.MeshSpec(path), output=Path(tmp) / "out")
            t0 = perf_counter()
            sim = FlowSimulation(r, comm, verbose=False)
            t_setup = perf_counter() - t0
            t0 = perf_counter()
            Assembler(sim.layout, [sim.fluid], sim.dirichlet,
                      ranks=[cell_ranks(sim.mesh, comm.size)]).system()  # the condensed pattern
            t_pattern = perf_counter() - t0
            before = {k: event_time(v) for k, v in EVENTS.items()}
            res = newton.solve(sim.assembler, np.zeros(sim.layout.size), r.petsc, scales=sim.scales)
            after = {k: event_time(v) for k, v in EVENTS.items()}
            its = res.its
            per = {"assemble": res.timings["assemble"] / res.timings["n_assemble"],
                   "factorise": (after["factorise"] - before["factorise"]) / its,
                   "solve": (after["solve"] - before["solve"]) / its}
            cells = comm.gather(sim.assembler.n_cells[0])
            rows.append((size, sim.mesh.nt, sim.layout.size, t_setup, t_pattern, its, per,
                         res.timings["total"], sim.quantities(res.x)["c_D"], cells))
    if comm.rank == 0:
        print(f"DFG 2D-1, {comm.size} rank(s); times per Newton iteration (s)")
        print(f"{'mesh':>7} {'cells':>7} {'unknowns':>9} {'setup':>6} {'pattern':>7} {'its':>3} "
              f"{'assemble':>8} {'factor':>7} {'solve':>6} {'asm/(f+s)':>9} {'newton':>7} {'c_D':>14}  "
              "triangles assembled per rank")
        for size, nt, n, ts, tp, its, per, tot, cd, cells in rows:
            direct = per["factorise"] + per["solve"]  # 0 with an iterative -ksp_type/-pc_type
            ratio = f"{per['assemble'] / direct:9.1%}" if direct > 0 else f"{'no LU':>9}"
            print(f"{size:>7} {nt:7d} {n:9d} {ts:6.2f} {tp:7.2f} {its:3d} {per['assemble']:8.3f} "
                  f"{per['factorise']:7.3f} {per['solve']:6.3f} {ratio} {tot:7.2f} {cd:14.10f}  "
                  f"{cells} (max/mean {max(cells) / np.mean(cells):.3f})")


if __name__ == "__main__":
    main()
