"""Where an FSI time step's time goes (experiment 5.1): adapt, map, assemble, factorise,
solve, and the rest (set-up of the step's system and post-processing).

    .venv/bin/python bench/bench_step.py [--steps 40] [--start 0]
    mpirun -n 2 .venv/bin/python bench/bench_step.py

The first steps (JIT warm-up, numba cache load) are excluded from the averages.
"""

import argparse
import tempfile
from dataclasses import replace
from pathlib import Path
from time import perf_counter

import petsc4py

petsc4py.init()
from mpi4py import MPI  # noqa: E402

import numpy as np  # noqa: E402

from valvepetsc import config  # noqa: E402
from valvepetsc.timestepping import FSISimulation  # noqa: E402

PHASES = ("t_adapt", "t_map", "t_assemble", "t_factor", "t_solve")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--warmup", type=int, default=3)
    args = ap.parse_args()
    comm = MPI.COMM_WORLD
    with tempfile.TemporaryDirectory() as tmp:
        tmp = comm.bcast(tmp)
        run = config.load("runs/slab_contact.toml")
        run = replace(run, output=Path(tmp) / f"out{comm.rank}", snapshots=(),
                      time=replace(run.time, save_every=10**9))
        sim = FSISimulation(run, comm, verbose=False)
        sim.run(args.warmup)
        t0 = perf_counter()
        rows = sim.run(args.steps)
        wall = perf_counter() - t0
    if comm.rank:
        return
    mean = {k: np.mean([r[k] for r in rows]) for k in (*PHASES, "t_step", "newton_its")}
    other = mean["t_step"] - sum(mean[k] for k in PHASES)
    print(f"experiment 5.1, {comm.size} rank(s), steps {args.warmup + 1}..{args.warmup + args.steps}: "
          f"{np.mean([r['triangles'] for r in rows]):.0f} triangles, "
          f"{mean['newton_its']:.2f} Newton iterations per step")
    print(f"{'phase':>10} {'s/step':>8} {'share':>6}")
    for k in PHASES:
        print(f"{k[2:]:>10} {mean[k]:8.4f} {mean[k] / mean['t_step']:6.1%}")
    print(f"{'other':>10} {other:8.4f} {other / mean['t_step']:6.1%}")
    print(f"{'step':>10} {mean['t_step']:8.4f}   (wall {wall / args.steps:.4f} s/step; "
          f"factorise+solve {(mean['t_factor'] + mean['t_solve']) / mean['t_step']:.1%})")
    print(f"projected 1000-step cycle: {1000 * wall / args.steps / 60:.1f} min")


if __name__ == "__main__":
    main()
