"""Experiment 5.1, short: the leaflet reaches the axis, contact holds without leakage;
restart, serial = parallel, Newton failure handling (issue 5)."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from valvepetsc import config
from valvepetsc.timestepping import FSISimulation, StepFailure

H_F = 0.02  # channel height (Table 1)


def slab_run(tmp, **changes):
    """runs/slab_contact.toml with its mesh and output in ``tmp`` and some fields changed."""
    run = config.load("runs/slab_contact.toml")
    mesh = config.MeshSpec(Path(tmp) / "slab.msh", run.mesh.build, run.mesh.params)
    return replace(run, mesh=mesh, output=Path(tmp) / "out", snapshots=(), **changes)


@pytest.fixture(scope="module")
def tmp(tmp_path_factory):
    comm = MPI.COMM_WORLD
    d = comm.bcast(str(tmp_path_factory.mktemp("slab")) if comm.rank == 0 else None)
    if comm.rank == 0:
        from valvepetsc import geometry

        geometry.build("slab", Path(d) / "slab.msh")
    comm.Barrier()
    return d


def time(run, t_end):
    return replace(run.time, t_end=t_end)


@pytest.fixture(scope="module")
def first_contact(tmp):
    """65 steps of the coupled run (contact starts near t = 0.047 s)."""
    run = slab_run(Path(tmp) / "c")
    run = replace(run, time=time(run, 0.065))
    return FSISimulation(run, MPI.COMM_SELF, verbose=False).run()


def test_tip_reaches_axis_without_penetration(first_contact):
    rows = first_contact
    active = np.array([r["contact_active"] for r in rows]) > 0
    assert active.any(), "the tip never touched the axis"
    assert all(r["dt"] == pytest.approx(1e-3) for r in rows), "Newton needed a smaller step"
    gap = np.array([r["gap_min"] for r in rows])
    print(f"first contact at t = {rows[int(np.argmax(active))]['t']:.3f} s, "
          f"min gap {gap.min():.3e} m, max Newton its {max(r['newton_its'] for r in rows)}")
    assert gap.min() >= -1e-6 * H_F
    assert all(r["contact_force"] >= 0 for r in rows)
    assert max(r["newton_its"] for r in rows) <= 8


def leak_ratio(rows, mask):
    return np.array([abs(r["leak"]) / abs(r["q_in"]) for r, m in zip(rows, mask) if m])


def test_no_leakage_while_closed(first_contact, tmp):
    rows = first_contact
    active = np.array([r["contact_active"] > 0 for r in rows])
    ratio = leak_ratio(rows, active)
    print(f"leakage / inflow while in contact: max {ratio.max():.2e}, mean {ratio.mean():.2e}")
    assert ratio.max() <= 0.01
    # the same measure on an uncoupled run over the same window must fail: the test can fail
    run = slab_run(Path(tmp) / "u", cutcell=config.CutCell(coupling=False))
    run = replace(run, time=time(run, 0.003))
    loose = FSISimulation(run, MPI.COMM_SELF, verbose=False).run()
    assert leak_ratio(loose, [True] * len(loose)).min() > 0.5


def _state(sim):
    s = sim.state
    return np.concatenate([s.xs.ravel(), s.us, s.ps, s.lc, s.u.ravel(), s.u_grid.ravel()])


def test_restart_reproduces_uninterrupted_run(tmp):
    k = 4
    run = slab_run(Path(tmp) / "r1", checkpoint=config.Checkpoint(every=k))
    run = replace(run, time=time(run, 2 * k * 1e-3))
    whole = FSISimulation(run, MPI.COMM_SELF, verbose=False)
    whole.run()
    half = slab_run(Path(tmp) / "r2", checkpoint=config.Checkpoint(every=k))
    half = replace(half, time=time(half, 2 * k * 1e-3))
    FSISimulation(half, MPI.COMM_SELF, verbose=False).run(k)
    resumed = replace(half, checkpoint=config.Checkpoint(every=k, restart=Path(tmp) / "r2" / "out" / "checkpoint.h5"))
    sim = FSISimulation(resumed, MPI.COMM_SELF, verbose=False)
    assert sim.state.step == k
    sim.run()
    a, b = _state(whole), _state(sim)
    assert a.shape == b.shape
    assert np.max(np.abs(a - b)) <= 1e-10 * np.max(np.abs(a))


def test_serial_reruns_are_identical(tmp):
    """The same run twice gives the same history and state, bit for bit (issue 9)."""
    hist, states = [], []
    for k in range(2):
        run = slab_run(Path(tmp) / f"same{k}")
        sim = FSISimulation(replace(run, time=time(run, 0.004)), MPI.COMM_SELF, verbose=False)
        rows = sim.run()
        hist.append([{c: v for c, v in r.items() if not c.startswith("t_")} for r in rows])
        states.append(_state(sim))
    assert hist[0] == hist[1]
    assert np.array_equal(states[0], states[1])


def test_newton_failure_stops_cleanly(tmp):
    run = slab_run(Path(tmp) / "f")
    run = replace(run, time=time(run, 0.002), petsc={"snes_max_it": 1, "snes_atol": 1e-30})
    sim = FSISimulation(run, MPI.COMM_SELF, verbose=False)
    with pytest.raises(StepFailure, match="last good state"):
        sim.run()
    assert (Path(tmp) / "f" / "out" / "checkpoint.h5").is_file()


def test_step_retried_with_smaller_dt(tmp):
    run = slab_run(Path(tmp) / "h")
    run = replace(run, time=replace(run.time, dt=0.02, t_end=0.02), petsc={"snes_max_it": 3})
    rows = FSISimulation(run, MPI.COMM_SELF, verbose=False).run()
    assert rows[0]["dt"] < 0.02  # the first attempt failed, a halved step went through


@pytest.mark.mpi
def test_parallel_equals_serial(tmp):
    run = slab_run(Path(tmp) / "p")
    run = replace(run, time=time(run, 0.004))
    par = FSISimulation(run, MPI.COMM_WORLD, verbose=False)
    par.run()
    ser_run = replace(run, output=Path(tmp) / f"s{MPI.COMM_WORLD.rank}")
    ser = FSISimulation(ser_run, MPI.COMM_SELF, verbose=False)
    ser.run()
    a, b = _state(par), _state(ser)
    print(f"serial vs parallel after 4 steps: max |difference| / max |state| = {np.max(np.abs(a - b)) / np.max(np.abs(b)):.2e}")
    assert np.max(np.abs(a - b)) <= 1e-8 * np.max(np.abs(b))
