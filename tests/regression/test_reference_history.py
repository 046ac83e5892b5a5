"""Acceptance 1 of issue 12: short 5.1 and 5.2 runs reproduce the histories committed with
the restructure (``tests/data/reference_*.npz``, generated from the code before it) to
1e-10 of each quantity's scale.

Both runs take the real run files with a coarser Δt (5.1: contact starts within the run;
5.2: the muscle's stop 0.01 mm from A's start, so A reaches it) and go through the same
code as the full runs.  Regenerate (only when a change of results is intended and
explained): ``python tests/regression/test_reference_history.py``.
"""

import os
import sys
from dataclasses import replace
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):  # as conftest.py: the references
    os.environ.setdefault(_var, "1")  # are one BLAS thread's round-off

import numpy as np
import pytest
from mpi4py import MPI

from valvepetsc import config, geometry
from valvepetsc.timestepping import FSISimulation

DATA = Path(__file__).parents[1] / "data"
TIMINGS = ("t_adapt", "t_map", "t_assemble", "t_factor", "t_solve", "t_step")
RTOL = 1e-10
#: Columns that are differences of larger quantities take those quantities' scale (the rod's
#: length error and the gaps are round-off-sized next to the positions, the leakage next to
#: the fluxes).
SCALE_OF = {"rod_error": "A_x", "stop_gap": "A_x", "gap_min": "tip_y", "leak": "q_in", "q_swept": "q_in",
            "q_section": "q_in"}
CASES = {
    # 5.1: Δt = 4 ms, contact from step 11 (t = 0.044 s); not further: on steps 13-14
    # (7 Newton iterations) round-off grows ×1e3 per step (BLAS threads: 5e-13 → 2e-11 → 3e-8
    # in tip_x, measured)
    "slab": ("runs/slab_contact.toml", {"dt": 4e-3, "t_end": 0.048}),
    # 5.2 coarse: Δt = 5 ms, A on the stop from step 7 (t = 0.035 s)
    "mitral": ("runs/mitral_coarse.toml", {"dt": 5e-3, "t_end": 0.05, "stop": 1e-5}),
}


def short_run(case: str, tmp: Path) -> dict:
    """The history of a short run of ``case`` (columns as arrays) and its final solid."""
    path, ch = CASES[case]
    run = config.load(path)
    mesh = Path(tmp) / f"{case}.msh"
    if not mesh.is_file():
        geometry.build(run.mesh.build, mesh)
    run = replace(run, mesh=config.MeshSpec(mesh), output=Path(tmp) / f"out_{case}", snapshots=(),
                  time=replace(run.time, dt=ch["dt"], t_end=ch["t_end"]))
    if "stop" in ch:
        (leaflet,) = run.leaflets
        muscle = replace(leaflet.muscle, stop=leaflet.muscle.A[0] + ch["stop"])
        run = replace(run, leaflets=(replace(leaflet, muscle=muscle),))
    sim = FSISimulation(run, MPI.COMM_SELF, verbose=False)
    rows = sim.run()
    out = {k: np.array([r[k] for r in rows], float) for k in rows[0] if k not in TIMINGS}
    out["xs"] = sim.state.xs
    return out


@pytest.mark.parametrize("case", sorted(CASES))
def test_history_unchanged(case, tmp_path):
    ref = np.load(DATA / f"reference_{case}.npz")
    new = short_run(case, tmp_path)
    assert sorted(new) == sorted(ref.files)
    for k in ref.files:
        a, b = ref[k], new[k]
        assert a.shape == b.shape, k
        assert np.array_equal(np.isnan(a), np.isnan(b)), k
        a, b = a[~np.isnan(a)], b[~np.isnan(b)]
        if not a.size:
            continue
        scale = max(np.abs(a).max(), np.nanmax(np.abs(ref[SCALE_OF[k]])) if k in SCALE_OF else 0.0)
        err = np.abs(a - b).max()
        assert err <= RTOL * scale, f"{case} {k}: {err:.3e} > {RTOL:.0e} × {scale:.3e}"
    if case == "slab":
        assert ref["contact_active"].max() > 0  # the reference covers contact
    else:
        assert ref["stop_force"].max() > 0  # and the muscle on its stop


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        for case in sys.argv[1:] or sorted(CASES):
            h = short_run(case, Path(d))
            np.savez(DATA / f"reference_{case}.npz", **h)
            print(case, {k: h[k][-1] for k in ("t", "tip_x", "tip_y", "contact_active", "stop_force")})
