"""Acceptance 1 of issue 12: short 5.1 and 5.2 runs reproduce the histories committed with
the restructure (``tests/data/reference_*.npz``) to 1e-10 of each quantity's scale.

Both runs take the real run files with a coarser Δt (5.1: contact starts within the run;
5.2: the muscle's stop 0.01 mm from A's start, so A reaches it) and go through the same
code as the full runs.  The columns both the reference and the run have are compared; a
column the reference lacks (added since) is reported as a warning, not a failure, and a
column the run no longer writes fails.  Regenerate (only when a change of results is
intended and explained, here and in the commit): ``python
tests/regression/test_reference_history.py``.

When and why the references were regenerated (newest first):

- issue 28: ``[cutcell] chords = "keep"`` made the default (a base edge with both ends on
  γ^s that γ^s follows stays whole instead of being cut where round-off puts the crossing):
  5.1's cut at its second step (t = 8 ms) has 25 coupling edges instead of 26 (2 triangles
  fewer), every other step the same topology; the short 5.1 run moved by at most 5.4e-5 of
  a column's scale (F_x, F_y 5.4e-5, tip_y 5.2e-5, dp 2.5e-5, tip_x 9.4e-7), contact from
  the same step.  5.2 (reference_mitral) unchanged to 1e-10: not regenerated.
- issue 26: the section fluxes integrated cell by cell (``post.flux_x``: exact for the P2
  trace on straight cells; one 64-point rule across the cells' kinks was 3e-4 off on a
  developed flow): ``q_in``, ``q_section`` and ``leak`` moved (5.1: 1.0e-4, 2.7e-6 and
  2.7e-6 of q_in's scale; 5.2: 2.5e-4, 2.8e-5, 2.8e-5), every other column within 1e-10;
  the valve metrics' and the probes' columns added.
- 636e2df, e83077b (issue 9): the attachment edge's coupling: short 5.1 moved by F_y 3.2 %,
  F_x 1.5 %, dp 0.22 %, tip_y 0.12 % of scale and one coupling edge; 5.2 coarse by F
  0.7–0.9 %, dp < 0.06 %, tip_y 0.05 %.
- 7599681: one reciprocal of det J and of h per point in the fluid kernel: round-off, which
  a cut decision at t = 0.028 s amplifies to 1e-5 in dp.
- 786cf07: the 12-point quadrature (5.1: tip path 1e-7, dp 6e-5 relative; 5.2 coarse 2e-9,
  1e-6).
- c68e3df (issue 12): generated from the code before issue 12's restructure.
"""

import os
import sys
import warnings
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


def compare(ref, new: dict, case: str) -> list[str]:
    """The failures of ``new`` against the reference ``ref`` (column → array): a column the
    run lacks, or one beyond 1e-10 of its scale; warns of the columns the reference lacks."""
    added = sorted(set(new) - set(ref.files))
    if added:
        warnings.warn(f"{case}: columns not in the reference (not compared): {', '.join(added)}")
    failures = [f"{case} {k}: the run no longer writes it" for k in ref.files if k not in new]
    for k in (k for k in ref.files if k in new):
        a, b = ref[k], new[k]
        if a.shape != b.shape or not np.array_equal(np.isnan(a), np.isnan(b)):
            failures.append(f"{case} {k}: shape {b.shape} or nan pattern differs from the reference's {a.shape}")
            continue
        a, b = a[~np.isnan(a)], b[~np.isnan(b)]
        if not a.size:
            continue
        scale = max(np.abs(a).max(), np.nanmax(np.abs(ref[SCALE_OF[k]])) if k in SCALE_OF else 0.0)
        err = np.abs(a - b).max()
        if not err <= RTOL * scale:
            failures.append(f"{case} {k}: {err:.3e} > {RTOL:.0e} × {scale:.3e}")
    return failures


@pytest.mark.parametrize("case", sorted(CASES))
def test_history_unchanged(case, tmp_path):
    ref = np.load(DATA / f"reference_{case}.npz")
    failures = compare(ref, short_run(case, tmp_path), case)
    assert not failures, "\n".join(failures)
    if case == "slab":
        assert ref["contact_active"].max() > 0  # the reference covers contact
    else:
        assert ref["stop_force"].max() > 0  # and the muscle on its stop


def test_a_new_column_is_reported_and_a_lost_or_moved_one_fails():
    """The comparison itself: an added column warns, a missing one and one moved by more
    than 1e-10 of its scale fail, a move within it passes."""
    t = np.arange(1.0, 5.0)

    class Ref(dict):
        files = property(lambda self: list(self))

    ref = Ref(t=t, dp=10 * t)
    with pytest.warns(UserWarning, match="columns not in the reference .*: orifice"):
        assert compare(ref, {"t": t, "dp": 10 * t + 1e-10, "orifice": t}, "toy") == []
    assert compare(ref, {"t": t}, "toy") == ["toy dp: the run no longer writes it"]
    assert compare(ref, {"t": t, "dp": 10 * t + 1e-8}, "toy")[0].startswith("toy dp: 1.000e-08 > 1e-10")


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        for case in sys.argv[1:] or sorted(CASES):
            h = short_run(case, Path(d))
            np.savez(DATA / f"reference_{case}.npz", **h)
            print(case, {k: h[k][-1] for k in ("t", "tip_x", "tip_y", "contact_active", "stop_force")})
