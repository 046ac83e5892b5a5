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
