"""Order in Δt of the FSI step: backward Euler first, BDF2 (``[time] scheme = "bdf2"``)
second, on 5.1's approach (the leaflet swinging towards the axis, before contact)."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from valvepetsc import config
from valvepetsc.timestepping import FSISimulation

T = 0.02  # s: the leaflet mid-swing; contact comes at 0.045 s


def _tip(tmp: Path, scheme: str, dt: float) -> np.ndarray:
    run = config.load("runs/slab_contact.toml")
    mesh = config.MeshSpec(tmp / "slab.msh", run.mesh.build, run.mesh.params)
    run = replace(run, mesh=mesh, output=tmp / f"{scheme}_{dt:g}", snapshots=(),
                  time=replace(run.time, dt=dt, t_end=T, scheme=scheme, save_every=10**9))
    row = FSISimulation(run, MPI.COMM_SELF, verbose=False).run()[-1]
    return np.array([row["tip_x"], row["tip_y"]])


@pytest.mark.slow
def test_bdf2_is_second_order_and_euler_first(tmp_path):
    """The tip at T with Δt = 2, 1 and 0.5 ms, each scheme on its own: observed orders
    log2(|tip(2) − tip(1)| / |tip(1) − tip(0.5)|) (measured 0.990 and 1.969; at T = 0.03 s,
    the window before session 15, 0.943 and 1.710; there, against a 0.125 ms reference over
    Δt = 4 … 0.5 ms: backward Euler 0.93 / 1.07 / 1.21, BDF2 1.73 / 1.81 / 2.11).  The
    orders at T' < T from the same runs scatter with the cut's topology changes (BDF2 1.60
    at 0.018 s, 1.92 at 0.016 s; 1.46 at 0.028 s in the longer window).  With BDF2 falling
    back to backward Euler the second bound fails (its order is then the first's, 0.990);
    on Δt = 3, 1.5, 0.75 ms to 0.03 s BDF2 measures 1.55."""
    orders = {}
    for scheme in ("euler", "bdf2"):
        a, b, c = (_tip(tmp_path, scheme, dt) for dt in (2e-3, 1e-3, 5e-4))
        orders[scheme] = np.log2(np.abs(a - b).max() / np.abs(b - c).max())
    print("observed orders", orders)
    assert 0.8 <= orders["euler"] <= 1.3
    assert orders["bdf2"] >= 1.6
