"""Where an FSI time step's time goes (experiment 5.1): adapt, map, the mesh motion
(compliant walls: the walls' motion extended into the base mesh and its fold check),
assemble, the MUMPS analysis (MatLUFactorSym) and numeric factorisation (MatLUFactorNum),
the triangular solves, and the rest (set-up of the step's system and post-processing); and
the elements each rank assembled in the last step.

    .venv/bin/python bench/bench_step.py [--steps 40] [--warmup 3] [--run FILE] [--refine L]
                                         [--law neo-hookean|fibre|both] [--pairs P]
                                         [--against FILE] [PETSc options]
    mpirun -n 2 .venv/bin/python bench/bench_step.py

``--refine L`` halves 5.1's base mesh sizes (h_zone, h_far of ``geometry.slab``) L times,
as ``studies/contact.py`` does (L = 1: 4× the triangles, issue 11's second case).
``--law fibre`` gives the leaflets the fibre law with the fibres along them (angle 0 to the
centre-line, k1 = G, k2 = 1, the law's default δ; issue 25); ``--law both`` alternates
``--pairs`` pairs of runs (neo-Hookean, then fibre, each its own simulation measured over the
same steps) and prints each pair's step-time ratio fibre / neo-Hookean and their median.  ``--against FILE``
alternates ``--pairs`` pairs of ``--run`` and ``FILE`` the same way and prints the ratio
run / FILE (5.1 with compliant walls against the rigid 5.1, issue 27:
``--run runs/slab_compliant.toml --against runs/slab_contact.toml``).

The first steps (JIT warm-up, numba cache load) are excluded from the averages.
"""

import argparse
import sys
import tempfile
from dataclasses import replace
from pathlib import Path
from time import perf_counter, process_time

import petsc4py

ap = argparse.ArgumentParser()
ap.add_argument("--steps", type=int, default=40)
ap.add_argument("--warmup", type=int, default=3)
ap.add_argument("--run", default="runs/slab_contact.toml")
ap.add_argument("--refine", type=int, default=0)
ap.add_argument("--law", choices=("neo-hookean", "fibre", "both"), default="neo-hookean")
ap.add_argument("--pairs", type=int, default=3)
ap.add_argument("--against", default=None)
ARGS, PETSC_ARGS = ap.parse_known_args()
petsc4py.init([sys.argv[0], *PETSC_ARGS])
from mpi4py import MPI  # noqa: E402
from petsc4py import PETSc  # noqa: E402

import numpy as np  # noqa: E402

from valvepetsc import config  # noqa: E402
from valvepetsc.materials import Fibre  # noqa: E402
from valvepetsc.timestepping import FSISimulation  # noqa: E402

PHASES = ("t_adapt", "t_map", "t_motion", "t_assemble")
LU = {"analysis": "MatLUFactorSym", "factor": "MatLUFactorNum", "solve": "MatSolve"}


def lu_events():
    return {k: PETSc.Log.Event(v).getPerfInfo() for k, v in LU.items()}


def with_law(run, law: str):
    """``run`` with every leaflet's law ``law`` (fibre: along the leaflet, k1 = G, k2 = 1)."""
    if law == "neo-hookean":
        return run
    return replace(run, leaflets=tuple(replace(b, material=Fibre(b.material.G, b.material.G, 1.0))
                                       for b in run.leaflets))


def main():
    if ARGS.against:
        pairs([("against", lambda: measure("neo-hookean", ARGS.against)), ("run", lambda: measure("neo-hookean"))],
              f"{ARGS.run} / {ARGS.against}")
    elif ARGS.law == "both":
        pairs([(law, lambda law=law: measure(law)) for law in ("neo-hookean", "fibre")], "fibre / neo-Hookean")
    else:
        measure(ARGS.law)


def pairs(cases, what: str) -> None:
    """Alternate ``--pairs`` pairs of the two ``cases`` (name, measure); print each pair's
    step-time ratio (second / first) and their median."""
    times = {name: [] for name, _ in cases}
    for _ in range(ARGS.pairs):
        for name, run in cases:
            times[name].append(run())
    if MPI.COMM_WORLD.rank == 0:
        (a, ta), (b, tb) = times.items()
        ratios = [y / x for x, y in zip(ta, tb)]
        print(f"step time (wall) {a} " + " ".join(f"{t:.4f}" for t in ta) + f" s, {b} "
              + " ".join(f"{t:.4f}" for t in tb) + " s")
        print(f"ratio {what} per pair " + " ".join(f"{r:.3f}" for r in ratios) + f", median {np.median(ratios):.3f}")


def measure(law: str, path: str | None = None) -> float:
    """Run and report one measured segment with ``law``; return its wall time per step."""
    comm = MPI.COMM_WORLD
    with tempfile.TemporaryDirectory() as tmp:
        tmp = comm.bcast(tmp)
        run = config.load(path or ARGS.run)
        if ARGS.refine:
            f = 0.5 ** ARGS.refine
            run = replace(run, mesh=replace(run.mesh, file=Path("out/bench_meshes") / f"{run.name}_l{ARGS.refine}.msh",
                                            params={**run.mesh.params, "h_zone": 1.25e-3 * f, "h_far": 4.0e-3 * f}))
        run = replace(with_law(run, law), output=Path(tmp) / f"out{comm.rank}", snapshots=(),
                      time=replace(run.time, save_every=10**9))
        sim = FSISimulation(run, comm, verbose=False)
        sim.run(ARGS.warmup)
        ev0 = lu_events()
        t0, c0 = perf_counter(), process_time()
        rows = sim.run(ARGS.steps)
        wall, cpu = perf_counter() - t0, process_time() - c0
        ev1 = lu_events()
        cells = comm.gather(sim.last.step.assembler.n_cells)
    n = len(rows)
    if comm.rank:
        return wall / n
    mean = {k: np.mean([r.get(k, 0.0) for r in rows]) for k in (*PHASES, "t_step", "newton_its")}
    lu = {k: (ev1[k]["time"] - ev0[k]["time"]) / n for k in LU}
    count = {k: (ev1[k]["count"] - ev0[k]["count"]) / n for k in LU}
    other = mean["t_step"] - sum(mean[k] for k in PHASES) - sum(lu.values())
    print(f"{run.name} ({law}), {comm.size} rank(s), steps {ARGS.warmup + 1}..{ARGS.warmup + n}: "
          f"{np.mean([r['triangles'] for r in rows]):.0f} triangles, "
          f"{mean['newton_its']:.2f} Newton iterations, {count['factor']:.2f} factorisations, "
          f"{count['analysis']:.2f} analyses per step")
    print(f"{'phase':>10} {'s/step':>8} {'share':>6}")
    for k in PHASES:
        print(f"{k[2:]:>10} {mean[k]:8.4f} {mean[k] / mean['t_step']:6.1%}")
    for k in LU:
        print(f"{k:>10} {lu[k]:8.4f} {lu[k] / mean['t_step']:6.1%}")
    print(f"{'other':>10} {other:8.4f} {other / mean['t_step']:6.1%}")
    direct = sum(lu.values())
    print(f"{'step':>10} {mean['t_step']:8.4f}   (wall {wall / n:.4f} s/step; "
          f"direct solve (analysis+factor+solve) {direct / mean['t_step']:.1%})")
    fluid = [c[0] for c in cells]
    print(f"triangles assembled per rank {fluid} (max/mean {max(fluid) / np.mean(fluid):.3f}); "
          f"all elements (fluid, boundary, solid, coupling, contact terms) {[sum(c) for c in cells]}")
    steps = int(round(run.time.t_end / run.time.dt))
    print(f"projected {steps}-step cycle: {steps * wall / n / 60:.2f} min "
          f"(CPU time of this process: {steps * cpu / n / 60:.2f} min; the two differ on a loaded machine)")
    return wall / n


if __name__ == "__main__":
    main()
