"""Experiment 5.1 with compliant wall segments (issue 27, runs/slab_compliant.toml), short:
the walls move and the channel keeps its volume balance with the leaflet in it (the
geometric conservation law of the moving base mesh), a very stiff wall is the rigid wall,
a restart is bit-identical, serial equals 2 ranks, a wall that folds the mesh is retried
smaller and then stops the run with one line and a checkpoint."""

import json
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest
from mpi4py import MPI

from valvepetsc import config, motion
from valvepetsc.mesh import read_msh
from valvepetsc.motion import MeshFolded
from valvepetsc.problem import split
from valvepetsc.timestepping import FSISimulation, WallsFolded
from valvepetsc.walls import CompliantWall

H_F, U_MAX = 0.02, 0.2  # 5.1's channel height and inflow amplitude: the scales of positions, velocities


@pytest.fixture(scope="module")
def tmp(tmp_path_factory):
    comm = MPI.COMM_WORLD
    d = comm.bcast(str(tmp_path_factory.mktemp("compliant")) if comm.rank == 0 else None)
    if comm.rank == 0:
        from valvepetsc import geometry

        run = config.load("runs/slab_compliant.toml")
        geometry.build("slab", Path(d) / "slab.msh", **run.mesh.params)
    comm.Barrier()
    return Path(d)


def compliant_run(tmp: Path, name: str, steps: int, **changes):
    """runs/slab_compliant.toml for ``steps`` steps, its mesh in ``tmp`` and its output in
    ``tmp/name``, some fields changed."""
    run = config.load("runs/slab_compliant.toml")
    run = replace(run, mesh=config.MeshSpec(tmp / "slab.msh"), output=tmp / name, snapshots=(),
                  time=replace(run.time, t_end=steps * run.time.dt))
    return replace(run, **changes)


def rigid(run):
    """``run`` with its compliant walls rigid (no-slip), on the same mesh."""
    bcs = run.bcs + tuple(config.BC(w.part, "velocity", u1=config.Profile(0.0), u2=config.Profile(0.0))
                          for w in run.walls)
    return replace(run, walls=(), bcs=bcs)


def test_walls_move_and_the_volume_balances(tmp):
    """5 steps: the upstream wall bulges (the inflow's acceleration pressure), and the
    channel's area changes by the time integral of inflow less outflow to round-off, with
    the leaflet cut into every step's mesh (measured 3.7e-12)."""
    run = compliant_run(tmp, "gcl", 5)
    rows = FSISimulation(run, MPI.COMM_SELF, verbose=False).run()
    change = np.array([r["volume"] for r in rows]) - motion.area(read_msh(tmp / "slab.msh"))
    balance = np.abs(change - [r["inflow_volume"] for r in rows]).max() / np.abs(change).max()
    print(f"volume balance {balance:.2e}, eta_max_wall_2 {rows[-1]['eta_max_wall_2']:.6e} m")
    assert balance <= 1e-10
    assert json.loads((run.output / "summary.json").read_text())["volume_balance"] == pytest.approx(balance)
    assert rows[-1]["eta_max_wall_2"] == pytest.approx(2.883433e-05, rel=1e-5)  # measured


def test_stiffer_walls_approach_the_rigid_wall(tmp):
    """The walls ×1e5 and ×1e7 stiffer than the run's: over 3 steps the difference from the
    same mesh with rigid walls falls ×100 as well (the walls store that much less of the
    inflow: at ×1e5 still 1 % of the first steps' Δp, measured), in Δp, the tip and the
    force on the leaflet: the walls' terms, the moved base mesh and its map add nothing
    else.  (×1e3 is beyond the linear response: Δp 41 % off.)"""
    run = compliant_run(tmp, "stiff", 3)
    b = FSISimulation(rigid(replace(run, output=tmp / "rigid")), MPI.COMM_SELF, verbose=False).run()
    scale = {"tip_x": H_F, "tip_y": H_F, "dp": max(abs(r["dp"]) for r in b), "F_x": max(abs(r["F_x"]) for r in b)}
    err = []
    for f in (1e5, 1e7):
        stiff = replace(run, walls=tuple(replace(w, E=w.E * f) for w in run.walls), output=tmp / f"stiff{f:g}")
        a = FSISimulation(stiff, MPI.COMM_SELF, verbose=False).run()
        err.append({k: max(abs(p[k] - q[k]) for p, q in zip(a, b)) / s for k, s in scale.items()})
        print(f"E x {f:g} against rigid:", {k: f"{v:.2e}" for k, v in err[-1].items()},
              f"eta_max {a[-1]['eta_max_wall_2']:.2e} m")
    for k in scale:
        assert 70 <= err[0][k] / err[1][k] <= 140, k
    assert err[1]["dp"] <= 2e-4 and err[1]["tip_x"] <= 1e-7


def _state(sim) -> dict:
    """The state's arrays, the walls' own states (η, v) as η and v at tⁿ and tⁿ⁻¹."""
    s = sim.state
    out = {k: np.asarray(getattr(s, k), dtype=np.float64).ravel() for k in ("xs", "us", "ps", "lc", "u", "u_grid",
                                                                          "inflow")}
    walls = [(b, k) for k, b in enumerate(sim.parts) if isinstance(b, CompliantWall)]
    for name, own in (("", s.own), ("_old", s.own_old)):
        pieces = split(own, sim.sizes)
        for key, i in (("eta", 0), ("v", 1)):
            out[key + name] = np.concatenate([b.state(pieces[k])[i] for b, k in walls])
    return out


def test_restart_is_bit_identical(tmp):
    """2 steps, then 2 more from the checkpoint, equal 4 steps in one go bit for bit (the
    walls' η, v and the step before them are in the checkpoint; the moved base mesh is made
    again from η)."""
    whole = FSISimulation(compliant_run(tmp, "whole", 4), MPI.COMM_SELF, verbose=False)
    whole.run()
    first = compliant_run(tmp, "first", 2)
    FSISimulation(first, MPI.COMM_SELF, verbose=False).run()
    again = compliant_run(tmp, "again", 4, checkpoint=config.Checkpoint(restart=first.output / "checkpoint.h5"))
    resumed = FSISimulation(again, MPI.COMM_SELF, verbose=False)
    resumed.run()
    a, b = _state(whole), _state(resumed)
    for k in a:
        assert np.array_equal(a[k], b[k]), k


@pytest.mark.mpi
def test_parallel_equals_serial(tmp):
    """3 steps under ``mpirun -n 2`` equal a COMM_SELF run to 1e-8 of each field's scale
    (positions H^f, velocities u_max, the walls' η H^f and v u_max, the solid pressure its
    material's G, the rest their range; measured: 6e-13 at most, the solid pressure 4e-13 of
    G, which is 4e-8 of its range after 3 steps, 12 Pa: Newton holds the solid rows to
    their own scale, G L, not to that range)."""
    comm = MPI.COMM_WORLD
    run = compliant_run(tmp, "par", 3)
    par = FSISimulation(run, comm, verbose=False)
    par.run()
    ser = FSISimulation(replace(run, output=tmp / f"ser{comm.rank}"), MPI.COMM_SELF, verbose=False)
    ser.run()
    a, b = _state(ser), _state(par)
    scales = {"xs": H_F, "us": U_MAX, "u": U_MAX, "u_grid": U_MAX, "eta": H_F, "eta_old": H_F, "v": U_MAX,
              "v_old": U_MAX, "ps": run.leaflets[0].material.scale}
    err = {k: np.abs(a[k] - b[k]).max() / scales.get(k, float(np.ptp(a[k])) or 1.0) for k in a}
    print("parallel against serial:", {k: f"{v:.1e}" for k, v in err.items()})
    for k, e in err.items():
        assert e <= 1e-8, k


def test_a_fold_is_retried_smaller_then_stops_with_a_checkpoint(tmp, monkeypatch):
    """A wall motion that folds the mesh at every Δt: the step is tried at Δt, Δt/2, Δt/4,
    Δt/8, then the run stops with one line (a ConfigError: exit 2) and the last good state
    (here t = 0) in the checkpoint."""
    tries, moved = [], motion.MeshMotion.moved

    def folding(self, d_moving):
        if np.any(d_moving != 0):
            tries.append(1)
            raise MeshFolded("the wall motion folds 1 cell(s) of the mesh (the first near (0.05, 0.02) m)")
        return moved(self, d_moving)

    monkeypatch.setattr(motion.MeshMotion, "moved", folding)
    run = compliant_run(tmp, "fold", 2)
    with pytest.raises(WallsFolded, match=r"folds 1 cell.* even with Δt = 0\.000125: the compliant walls are too "
                                          r"soft for this load; stopped, last good state \(t = 0\)"):
        FSISimulation(run, MPI.COMM_SELF, verbose=False).run()
    assert len(tries) == 4
    with h5py.File(run.output / "checkpoint.h5") as f:
        assert f.attrs["step"] == 0 and "own" in f
