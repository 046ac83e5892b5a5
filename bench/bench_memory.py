"""What every rank holds whatever the number of ranks: the arrays of a fluid mesh, its
fluid term, the numbering by rank and one full state vector, per million triangles.

    .venv/bin/python bench/bench_memory.py [--nx 1000 --ny 500]

(The rank-local parts — the rows of the pattern, MUMPS's share of the factors — shrink
with the ranks and are not counted.)
"""

import argparse
import dataclasses
from types import SimpleNamespace

import numpy as np

from valvepetsc.assembly import Assembler
from valvepetsc.fluid import FluidTerm, fluid_sizes
from valvepetsc.layout import Layout
from valvepetsc.mesh import rectangle
from valvepetsc.numbering import cell_ranks


def nbytes(obj, seen: set) -> int:
    """Bytes of the numpy arrays reachable from ``obj`` not counted before (``seen``)."""
    if id(obj) in seen:
        return 0
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        base = obj if obj.base is None else obj.base
        return nbytes(base, seen) if base is not obj else obj.nbytes
    if isinstance(obj, (list, tuple)):
        return sum(nbytes(o, seen) for o in obj)
    if isinstance(obj, dict):
        return sum(nbytes(o, seen) for o in obj.values())
    if dataclasses.is_dataclass(obj):
        return sum(nbytes(getattr(obj, f.name), seen) for f in dataclasses.fields(obj))
    if hasattr(obj, "__dict__"):
        return sum(nbytes(v, seen) for v in vars(obj).values())
    return 0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--nx", type=int, default=1000)
    ap.add_argument("--ny", type=int, default=500)
    args = ap.parse_args()
    mesh = rectangle(args.nx, args.ny)
    layout = Layout(fluid_sizes(mesh), SimpleNamespace(rank=0, size=2))  # rank 0 of 2
    fluid = FluidTerm(mesh, layout, 1.0, 1e-3)
    asm = Assembler(layout, [fluid], ranks=[cell_ranks(mesh, 2)])
    seen: set = set()
    parts = {"mesh": nbytes(mesh, seen), "fluid term": nbytes(fluid, seen),
             "numbering": nbytes(asm.numbering, seen), "full state": 8 * layout.size}
    per = 1e6 / mesh.nt / 2**20
    print(f"{mesh.nt} triangles, {layout.size} unknowns; MB per million triangles on every rank:")
    for k, v in parts.items():
        print(f"{k:>12} {v * per:8.0f}")


if __name__ == "__main__":
    main()
