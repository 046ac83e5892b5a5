"""Experiment 5.2, short (coarse mesh): the papillary muscle's point A reaches the stop and
holds there, the pivot stays attached (issue 6, acceptance 4)."""

from dataclasses import replace
from pathlib import Path

import numpy as np
from mpi4py import MPI

from valvepetsc import config, geometry
from valvepetsc.timestepping import FSISimulation

H_F = 0.01  # channel height of 5.2 (Table 1)


def test_muscle_stops_at_the_wall(tmp_path):
    run = config.load("runs/mitral_coarse.toml")
    geometry.build(run.mesh.build, tmp_path / "m.msh")
    # the stop moved 0.05 mm downstream of A's start so that A reaches it within 70 steps
    (leaflet,) = run.leaflets
    leaflet = replace(leaflet, muscle=replace(leaflet.muscle, stop=leaflet.muscle.A[0] + 5e-5))
    run = replace(run, mesh=config.MeshSpec(tmp_path / "m.msh"), output=tmp_path / "out", snapshots=(),
                  time=replace(run.time, t_end=0.07), leaflets=(leaflet,))
    rows = FSISimulation(run, MPI.COMM_SELF, verbose=False).run()
    gap = np.array([r["stop_gap"] for r in rows])
    force = np.array([r["stop_force"] for r in rows])
    err = np.array([r["rod_error"] for r in rows])
    on = force > 0
    print(f"A on the stop from t = {rows[int(np.argmax(on))]['t']:.3f} s; min stop gap {gap.min():.2e} m, "
          f"max |rod length error| {np.abs(err).max():.2e} m")
    assert on.sum() >= 5, "A never reached the stop"
    assert gap.min() >= -1e-6 * H_F
    assert np.abs(err).max() <= 1e-6 * H_F
    assert np.all(gap[on] <= 1e-9 * H_F)  # on the stop means at it
    assert all(r["dt"] == run.time.dt for r in rows)


def test_second_closure_independent_of_place_with_clearance(tmp_path):
    """Issue 9, acceptance 4 on 5.2's coarse+ mesh, in brief: with ``[contact] clearance`` =
    10 µm the second closure (the face settling on the axis) starts at the same step for
    the leaflet at its place and moved by +0.3 and +0.6 mm.  The run takes Δt = 1 ms to
    0.15 s (the first closure and release, 0.087 and 0.14 s) and restarts from that
    checkpoint with Δt = 0.5 ms to 0.172 s: measured 0.1690 s in all three (with Δt = 0.5 ms
    throughout 0.1695 s in all three).  Without the clearance the squeeze film under the face
    decides it: 0.1775 / 0.1775 / 0.1805 s at Δt = 0.5 ms throughout, after this test's end,
    and no second closure by 0.172 s with this test's steps either."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "studies"))
    import contact as study

    run = config.load("runs/mitral_coarse+.toml")
    geometry.build(run.mesh.build, tmp_path / "m.msh")
    starts = []
    for dx in study.SHIFTS:
        rows = []
        for part, t_end, dt_scale, restart in (("a", 0.15, 1.0, None),
                                               ("b", 0.172, 0.5, tmp_path / f"a{dx}" / "checkpoint.h5")):
            r = study.case("runs/mitral_coarse+.toml", f"m{dx}", dx, t_end=t_end, dt_scale=dt_scale, clearance=1e-5)
            r = replace(r, mesh=config.MeshSpec(tmp_path / "m.msh"), output=tmp_path / f"{part}{dx}",
                        checkpoint=replace(r.checkpoint, restart=restart))
            rows += FSISimulation(r, MPI.COMM_SELF, verbose=False).run()
        on = np.array([row["contact_active"] > 0 for row in rows])
        t = np.array([row["t"] for row in rows])
        second = t[1:][on[1:] & ~on[:-1] & (t[1:] > 0.15)]  # contact switching on after the first release
        assert len(second), f"no second closure by 0.172 s at +{dx * 1e3:g} mm"
        starts.append(second[0])
    print("second closure at", starts)
    assert max(starts) - min(starts) <= 1e-3
