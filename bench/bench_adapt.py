"""Time the cut-cell adapter and the ALE mapping on the §5.1 slab mesh (issue 4, acceptance 5).

Usage: ``python bench/bench_adapt.py [repeats]``.  Builds the gmsh slab base mesh, cuts in
the straight leaflet (0.10, 0.02)–(0.09, 0.001) and a bent copy (tip moved 0.5 mm
downstream, as after one step of a swinging leaflet), then prints the median wall time
of ``adapt`` and of ``ale_map`` after JIT warm-up, with the counts.  Target: ≤ 20 ms each.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from valvepetsc.ale import ale_map
from valvepetsc.cutcell import Curve, adapt
from valvepetsc.cutcell.figure import leaflet_curve, min_angles, slab_base


def _median_ms(fn, repeats):
    fn()  # warm-up (JIT, caches)
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return 1e3 * float(np.median(ts)), 1e3 * float(np.min(ts))


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    repeats = int(argv[0]) if argv else 50
    t = time.perf_counter()
    base = slab_base()
    t_mesh = time.perf_counter() - t
    c0 = leaflet_curve()
    # bent leaflet: rotate about the attachment by a quadratic angle along the length
    s = np.linspace(0.0, 1.0, 41)[:, None]
    x0 = np.array([0.10, 0.02])
    d = np.array([0.09, 0.001]) - x0
    ang = 0.026 * s**2
    rot = np.stack([np.cos(ang) * d[0] - np.sin(ang) * d[1], np.sin(ang) * d[0] + np.cos(ang) * d[1]], -1)
    c1 = Curve(x0 + s * rot[:, 0, :])
    dt = 1e-3
    print(f"base mesh (gmsh slab): {base.nt} triangles, built in {t_mesh:.2f} s")
    for eps in (0.2, 0.5):
        a = adapt(base, c0, eps)
        ang_min = min_angles(a.mesh)
        print(f"eps_hat={eps}: {a.n_triangles} triangles, {a.n_coupling_edges} coupling edges, "
              f"min angle {ang_min.min():.1f} deg (base {min_angles(base).min():.1f}), "
              f"free ends {len(a.free_ends)}, chain breaks {a.n_chain_breaks}")
    a0 = adapt(base, c0, 0.2)
    a1 = adapt(base, c1, 0.2)
    print(f"bent leaflet: {a1.n_triangles} triangles, {a1.n_coupling_edges} coupling edges, "
          f"tip moved {1e3 * np.linalg.norm(c1.nodes[-1] - c0.nodes[-1]):.2f} mm")
    t_adapt = _median_ms(lambda: adapt(base, c1, 0.2), repeats)
    x = a0.mesh.node_coords()
    u = np.column_stack([np.sin(50 * x[:, 0]) * x[:, 1], x[:, 0] * x[:, 1]])
    vel = np.zeros_like(u)
    gv = np.concatenate(a0.gamma_f_vertices)
    # γ^f moves towards the new curve: closest points of the new curve / Δt
    _, _, p = c1.closest_point(a0.mesh.points[gv])
    vel[gv] = (p - a0.mesh.points[gv]) / dt
    t_map = _median_ms(lambda: ale_map(a0, u, dt, a1, gamma_velocity=vel), repeats)
    u_new, u_grid = ale_map(a0, u, dt, a1, gamma_velocity=vel)
    moving = int(np.sum(np.any(u_grid != 0, axis=1)))
    print(f"adapt   : median {t_adapt[0]:6.2f} ms  (min {t_adapt[1]:.2f} ms, {repeats} runs)")
    print(f"ale_map : median {t_map[0]:6.2f} ms  (min {t_map[1]:.2f} ms, {repeats} runs; "
          f"{len(u_new)} nodes, {moving} with nonzero grid velocity)")
    ok = t_adapt[0] <= 20 and t_map[0] <= 20
    print("target <= 20 ms each:", "met" if ok else "NOT met")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
