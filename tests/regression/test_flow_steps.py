"""Error-controlled steps in a flow run (issue 28, ``[time] tolerance``): DFG 2D-2's inflow
ramp on a coarse mesh (401 triangles) to 0.3 s at tol and tol/8.  The estimate is of third
order (steps grow as tol^(−1/3)), every judged step meets the tolerance, rejected steps are
retried shorter, the history keeps every accepted step with its Δt, and the run's velocity
is within its accumulated estimated local error of the tol/8 run's."""

from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest
from mpi4py import MPI

from valvepetsc import config, geometry
from valvepetsc.figures import read_history
from valvepetsc.fluid import velocity_scale
from valvepetsc.flow import FlowSimulation

T = 0.3
TOLS = (1e-5, 1.25e-6)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Both runs: (history, results, velocity at T over U) per tolerance."""
    tmp = tmp_path_factory.mktemp("flow_steps")
    base = config.load("runs/dfg_2d2.toml")
    mesh = config.MeshSpec(tmp / "coarse.msh", "dfg", {"h": 0.1, "h_cyl": 0.02})
    geometry.build(mesh.build, mesh.file, **dict(mesh.params))
    out = {}
    for tol in TOLS:
        tm = replace(base.time, t_end=T, save_every=T, tolerance=tol, dt_min=5e-6, dt_max=T / 10)
        run = replace(base, mesh=mesh, time=tm, output=Path(tmp) / f"tol{tol:g}",
                      post=replace(base.post, reference={}))
        res = FlowSimulation(run, MPI.COMM_SELF, verbose=False).run()
        with h5py.File(run.output / "flow.h5") as f:
            u = f[sorted(f)[-1]]["point/velocity"][()] / velocity_scale(base.bcs, base.fluid.rho)
        out[tol] = (read_history(run.output / "history.csv"), res, u)
    return out


def test_history_keeps_every_accepted_step(runs):
    """Each row's Δt is its step; the last lands on T; the first (backward Euler) is not
    judged, every other meets the tolerance (err ≤ 1); some steps were rejected and retried.
    Measured: 21 and 38 steps, 3 and 6 rejected, largest err 0.92 and 0.90."""
    for tol, (h, res, _) in runs.items():
        print(tol, res["steps"], res["rejected"], np.nanmax(h["err"]))
        assert len(h["t"]) == res["steps"]
        assert np.allclose(np.diff(h["t"]), h["dt"][1:], rtol=1e-12) and h["t"][0] == h["dt"][0]
        assert h["t"][-1] == pytest.approx(T, abs=1e-12)
        assert np.isnan(h["err"][0]) and np.all(h["err"][1:] <= 1.0)
        assert res["rejected"] > 0


def test_steps_grow_as_tol_to_minus_one_third(runs):
    """A local error ∝ Δt³ held at tol: 8× tol/8 takes 2× the steps (2.5 for Δt², 8 for Δt;
    measured: 21 → 38, ×1.81); the tol run's velocity at T differs from the tol/8 run's by less
    than the sum of its steps' estimated local errors (measured 3.2e-5 ≤ 9.1e-5, over U)."""
    (h1, r1, u1), (h2, r2, u2) = runs[TOLS[0]], runs[TOLS[1]]
    ratio = r2["steps"] / r1["steps"]
    diff = np.sqrt(np.mean((u1 - u2) ** 2))
    bound = TOLS[0] * np.nansum(h1["err"])
    print(f"steps {r1['steps']} → {r2['steps']} (×{ratio:.2f}); velocity {diff:.3g} ≤ {bound:.3g}")
    assert 1.6 < ratio < 2.4
    assert diff <= bound
