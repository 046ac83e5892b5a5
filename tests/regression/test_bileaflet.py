"""The symmetric bileaflet, short (issue 13): 5.1 on the mirrored mesh with its leaflet's
mirror image instead of the axis, Δt = 4 ms (halved by the time loop where Newton fails at
the contact onset) to the first leaflet–leaflet contact and past it, against the 5.1
half-model's reference history (tests/data/reference_slab.npz, the same Δt): the tip path
of both leaflets while they are mirror images, the contact start, no penetration, λ ≥ 0
(both passes of the run file).  At this Δt neither pass has an active node at 0.05 s any
more (measured; at the run file's 1 ms they stay in contact to 0.07 s, as far as measured:
README)."""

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
    """Both leaflets follow the half-model's leaflet, mirror images, while they are mirror
    images to 1 % H_f (acceptance 1: the tips' corner-to-corner contact is unstable, the
    asymmetry grows after it); that lasts past the contact onset."""
    ref = np.load(DATA / "reference_slab.npz")
    b = history
    asym = np.hypot(b["tip_x"] - b["tip_x_1"], b["tip_y"] + b["tip_y_1"])
    t_sym = b["t"][np.argmax(asym > 0.01 * H_F)] if np.any(asym > 0.01 * H_F) else np.inf
    assert t_sym > ref["t"][ref["contact_active"] > 0][0]
    assert asym[b["t"] < 0.044].max() <= 1e-3 * H_F  # measured 5.6e-4 H_f (Δt 1 ms)
    on = ref["t"] < t_sym
    for x, y in ((b["tip_x"], b["tip_y"]), (b["tip_x_1"], -b["tip_y_1"])):
        dx = np.interp(ref["t"][on], b["t"], x) - ref["tip_x"][on]
        dy = np.interp(ref["t"][on], b["t"], y) - ref["tip_y"][on]
        print(f"symmetric to t = {t_sym:.4f}: tip path within {np.hypot(dx, dy).max() / H_F:.2e} H_f")
        assert np.hypot(dx, dy).max() <= 0.01 * H_F


def test_contact_starts_with_the_half_models(history):
    ref = np.load(DATA / "reference_slab.npz")
    b = history
    t_ref = ref["t"][ref["contact_active"] > 0][0]
    t_bil = b["t"][b["pair_active"] > 0][0]
    assert abs(t_bil - t_ref) <= 2e-3  # the same step here (0.044 s)


def test_no_penetration_and_lambda_nonnegative(history):
    b = history
    for k in ("", "_1"):  # both passes: the bottom leaflet's nodes, the top one's tip nodes
        on = b["pair_active" + k] > 0
        assert np.nanmin(b["pair_gap_min" + k]) >= -1e-6 * H_F
        assert np.all(b["pair_lambda_min" + k][on] >= 0.0)
