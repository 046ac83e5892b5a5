"""The symmetric bileaflet, short (issue 13, acceptance 1 and 2 in brief): 5.1 on the
mirrored mesh with its leaflet's mirror image instead of the axis, against the 5.1 half
model run alongside, both at Δt = 1 ms to 0.048 s (past the first leaflet–leaflet
contact, 0.0445 s, and past the time the frictionless tip-on-tip contact has grown the
mirror asymmetry to 1 % H^f, 0.0475 s): up to then the tip paths of both leaflets, the
contact start and peak Δp; over the run no penetration and λ ≥ 0."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI
from output import both_leaflets_in_the_output

from valvepetsc import config, geometry
from valvepetsc.timestepping import FSISimulation

H_F = 0.02  # 5.1's channel height: the half-model's scale of positions
T_END = 0.048


def _history(path: str, tmp: Path):
    """The history of a short run of ``path`` on its mirrored mesh in ``tmp`` (output in
    ``tmp/out``)."""
    run = config.load(path)
    geometry.build(run.mesh.build, tmp / "slab.msh")
    mesh = config.MeshSpec(tmp / "slab.msh", mirror=run.mesh.mirror)
    run = replace(run, mesh=mesh, output=tmp / "out", snapshots=(),
                  time=replace(run.time, dt=1e-3, t_end=T_END))
    rows = FSISimulation(run, MPI.COMM_SELF, verbose=False).run()
    return {k: np.array([r[k] for r in rows], float) for k in rows[0]}


@pytest.fixture(scope="module")
def histories(tmp_path_factory, slab_first_contact):
    """(bileaflet, half model), the bileaflet cut where its mirror asymmetry passes 1 % H^f.
    The half model is 5.1's first contact (conftest.py: the same run file, mesh and Δt)
    to T_END."""
    where = tmp_path_factory.mktemp("bileaflet")
    bil = _history("runs/bileaflet_symmetric.toml", where)
    rows = [r for r in slab_first_contact[1] if r["t"] <= T_END + 1e-9]
    half = {k: np.array([r[k] for r in rows], float) for k in rows[0] if k != "contact"}
    asym = np.hypot(bil["tip_x"] - bil["tip_x_1"], bil["tip_y"] + bil["tip_y_1"]) / H_F
    broken = bil["t"][asym > 0.01][0] if (asym > 0.01).any() else np.inf
    print(f"mirror asymmetry of the tips {asym.max():.2e} H_f at most, beyond 1 % from t = {broken}")
    return bil, half, bil["t"] < broken - 1e-9, where / "out"  # the window: the steps before 1 %


def test_symmetric_window_reaches_the_stated_time(histories):
    """The window the other tests check runs to the time the docstring states: the mirror
    asymmetry stays within 1 % H^f until 0.0475 s (measured: first beyond it at 0.0475 s,
    a halved step), and it ends before T_END, so the run shows the break."""
    b, _, sym, _ = histories
    assert not sym.all(), "the asymmetry never passed 1 % H^f: the window is the whole run"
    assert b["t"][~sym][0] >= 0.0475 - 1e-9  # it passes 1 % no earlier than stated


def _pairs(h):
    """The suffixes of the history's pair columns ("", "_1", …)."""
    return [k[len("pair_active"):] for k in h if k.startswith("pair_active")]


def test_tips_follow_the_half_model(histories):
    """Acceptance 1: both tips within 1 % H^f of the half model's while mirror images."""
    b, half, sym, _ = histories
    for x, y in ((b["tip_x"], b["tip_y"]), (b["tip_x_1"], -b["tip_y_1"])):
        off = np.hypot(x - np.interp(b["t"], half["t"], half["tip_x"]), y - np.interp(b["t"], half["t"], half["tip_y"]))
        print(f"tip {off[sym].max() / H_F:.2%} H_f from the half model's")
        assert off[sym].max() <= 0.01 * H_F  # measured 0.41 % (top), 0.39 % (bottom)


def test_contact_and_peak_dp_with_the_half_models(histories):
    b, half, sym, _ = histories
    t_half = half["t"][half["contact_active"] > 0][0]
    t_bil = b["t"][sum(b["pair_active" + k] for k in _pairs(b)) > 0][0]
    dp, dp_half = b["dp"][sym].max(), half["dp"][half["t"] <= b["t"][sym][-1] + 1e-9].max()
    print(f"contact from {t_bil:.4f} s (half model {t_half:.4f} s), peak dp {dp:.2f} Pa (half model {dp_half:.2f})")
    assert abs(t_bil - t_half) <= 2e-3  # measured 0.5 ms
    assert abs(dp / dp_half - 1) <= 0.02  # measured +1.9 % (92.86 against 91.10 Pa; the single mortar pass: +6.6 %)


def test_both_leaflets_in_the_output(histories, tmp_path_factory):
    """The ParaView series hold both leaflets' stresses, λ^c and λ^fsi (acceptance 3 of
    issue 26), read back through the XDMF index."""
    both_leaflets_in_the_output(histories[3], closed=False)


def test_no_penetration_and_lambda_nonnegative(histories):
    b, _, _, _ = histories
    for k in _pairs(b):
        on = b["pair_active" + k] > 0
        assert np.nanmin(b["pair_gap_min" + k]) >= -1e-6 * H_F
        assert np.all(b["pair_lambda_min" + k][on] >= 0.0)
