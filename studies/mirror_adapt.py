"""The adapter on two mirror-image leaflets over experiment 5.1's approach and contact.

    .venv/bin/python studies/mirror_adapt.py [--t-end 0.12] [--out out/mirror_adapt]
                                             [--save tests/data/slab_coupled_side.npz]

Runs the 5.1 half-model (``runs/slab_contact.toml``) to ``--t-end``, keeps the coupled
side γ^s of every step, and cuts the mirrored base mesh (5.1's half mesh and its mirror
image across the axis, :func:`valvepetsc.mesh.mirrored`) along γ^s and its mirror image,
as the symmetric bileaflet of issue 13 would at the same configurations.  Per step
(``<out>/steps.csv``): the gap between the two leaflets (2 × the lowest point of γ^s),
the adapted triangles, the smallest cell area over its base parent's, γ^f breaks, free
ends, shared vertices and edges, the time of the two-curve cut against the half-model's
one-curve cut (noisy when other work shares the machine).  ``--save`` writes the γ^s
nodes of a few steps (the last three before contact, the first in contact, every tenth
after) for ``tests/unit/test_cutcell_pair.py``.
"""

from __future__ import annotations

import argparse
import csv
import tempfile
from dataclasses import replace
from pathlib import Path
from time import perf_counter

import numpy as np

from valvepetsc import config, geometry
from valvepetsc.cutcell import Curve, adapt
from valvepetsc.mesh import mirrored
from valvepetsc.timestepping import FSISimulation


def _approach(t_end: float, work: Path):
    """(t, contact_active, γ^s nodes) of every step of 5.1 up to ``t_end``."""
    run = config.load("runs/slab_contact.toml")
    mesh = config.MeshSpec(work / "slab.msh", run.mesh.build, run.mesh.params)
    run = replace(run, mesh=mesh, output=work / "out", snapshots=(),
                  time=replace(run.time, t_end=t_end))
    geometry.build("slab", work / "slab.msh")
    sim = FSISimulation(run, verbose=False)
    b = sim.bodies[0]
    chain = np.arange(b.nodes.start, b.nodes.stop)[b.mesh.part(b.spec.coupled).nodes]
    steps = [(0.0, 0, sim.state.xs[chain].copy())]
    sim.run(after_step=lambda solved, row: steps.append((row["t"], row["contact_active"],
                                                          solved.xs[chain].copy())))
    return sim, steps


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=0.12)
    ap.add_argument("--out", type=Path, default=Path("out/mirror_adapt"))
    ap.add_argument("--save", type=Path, default=None)
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        sim, steps = _approach(a.t_end, Path(d))
    half = sim.base
    full = mirrored(half, "axis")
    cc = sim.cfg.cutcell
    rows = []
    for t, active, nodes in steps:
        top = Curve(nodes)
        t0 = perf_counter()
        adapt(half, [top], cc.eps_hat, sim.smoothing, allow_outside=True, ends=cc.ends, chords=cc.chords)
        t1 = perf_counter()
        am = adapt(full, [top, Curve(nodes * [1.0, -1.0])], cc.eps_hat, sim.smoothing,
                   allow_outside=True, ends=cc.ends, chords=cc.chords)
        t2 = perf_counter()
        p = am.mesh.points[am.mesh.triangles]
        d1, d2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
        a2 = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
        q = full.points[full.triangles]
        e1, e2 = q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]
        b2 = (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])[am.parent]
        rows.append({
            "t": t, "contact_active": active, "gap": 2 * float(nodes[:, 1].min()),
            "triangles": am.mesh.nt, "min_area_ratio": float((a2 / b2).min()),
            "breaks": am.n_chain_breaks, "free_ends": len(am.free_ends),
            "shared_vertices": len(np.intersect1d(*am.gamma_f_vertices)),
            "shared_edges": int(am.gamma_f_shared[1].sum()),
            "t_adapt_one": t1 - t0, "t_adapt_two": t2 - t1})
    a.out.mkdir(parents=True, exist_ok=True)
    with open(a.out / "steps.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    on = [i for i, r in enumerate(rows) if r["contact_active"] > 0]
    print(f"{len(rows)} configurations, t = 0 … {rows[-1]['t']:.4g} s; in contact: {len(on)}")
    print(f"  smallest area ratio {min(r['min_area_ratio'] for r in rows):.3g}, "
          f"breaks {sum(r['breaks'] for r in rows)}, free ends {sum(r['free_ends'] for r in rows)}")
    if on:
        print(f"  in contact: shared vertices {min(rows[i]['shared_vertices'] for i in on)}–"
              f"{max(rows[i]['shared_vertices'] for i in on)}, shared edges "
              f"{min(rows[i]['shared_edges'] for i in on)}–{max(rows[i]['shared_edges'] for i in on)}")
    one = np.median([r["t_adapt_one"] for r in rows]) * 1e3
    two = np.median([r["t_adapt_two"] for r in rows]) * 1e3
    print(f"  adapt (median): one curve on the half mesh {one:.1f} ms, two on the full {two:.1f} ms")
    if a.save is not None and on:
        k = on[0]
        pick = sorted(set(range(max(k - 3, 0), k + 1)) | set(range(k, len(rows), 10)))
        np.savez_compressed(a.save, t=np.array([steps[i][0] for i in pick]),
                            active=np.array([steps[i][1] for i in pick]),
                            nodes=np.array([steps[i][2] for i in pick]))
        print(f"  saved {len(pick)} curves to {a.save}")


if __name__ == "__main__":
    main()
