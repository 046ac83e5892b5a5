"""The symmetric bileaflet, short (issue 13): 5.1 on the mirrored mesh with its leaflet's
mirror image instead of the axis, Δt = 4 ms (halved by the time loop where Newton fails at
the contact onset) to the first leaflet–leaflet contact and past it, against the 5.1
half-model's reference history (tests/data/reference_slab.npz, the same Δt): the tip path
of both leaflets, the contact start, no penetration, λ ≥ 0."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from valvepetsc import config, geometry
from valvepetsc.timestepping import FSISimulation

DATA = Path(__file__).resolve().parents[1] / "data"
H_F = 0.02  # 5.1's channel height: the half-model's scale of positions


@pytest.fixture(scope="module")
def history(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bileaflet")
    run = config.load("runs/bileaflet_symmetric.toml")
    geometry.build(run.mesh.build, tmp / "slab.msh")
    run = replace(run, mesh=config.MeshSpec(tmp / "slab.msh", mirror=run.mesh.mirror),
                  output=tmp / "out", snapshots=(), time=replace(run.time, dt=4e-3, t_end=0.05))
    rows = FSISimulation(run, MPI.COMM_SELF, verbose=False).run()
    return {k: np.array([r[k] for r in rows], float) for k in rows[0]}


def test_mirrored_mesh_and_leaflets(history):
    """Before contact both leaflets follow the half-model's leaflet, mirror images."""
    ref = np.load(DATA / "reference_slab.npz")
    b = history
    for x, y in ((b["tip_x"], b["tip_y"]), (b["tip_x_1"], -b["tip_y_1"])):
        dx = np.interp(ref["t"], b["t"], x) - ref["tip_x"]
        dy = np.interp(ref["t"], b["t"], y) - ref["tip_y"]
        # measured 2.5e-3 (top), 2.7e-3 (bottom) H_f up to t = 0.048
        assert np.hypot(dx, dy).max() <= 0.01 * H_F


def test_contact_starts_with_the_half_models(history):
    ref = np.load(DATA / "reference_slab.npz")
    b = history
    t_ref = ref["t"][ref["contact_active"] > 0][0]
    t_bil = b["t"][b["pair_active"] > 0][0]
    assert abs(t_bil - t_ref) <= 2e-3  # the same step here (0.044 s)
    assert b["pair_active"][-1] > 0  # and still in contact at 0.05 s


def test_no_penetration_and_lambda_nonnegative(history):
    b = history
    on = b["pair_active"] > 0
    assert np.nanmin(b["pair_gap_min"]) >= -1e-6 * H_F
    assert np.all(b["pair_lambda_min"][on] >= 0.0)
