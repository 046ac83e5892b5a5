"""Runs that several test files read: 5.1's first contact (test_slab.py; its first 48 steps
are the half model of test_bileaflet.py), computed once per session."""

from dataclasses import replace

import pytest
from mpi4py import MPI

from valvepetsc import config
from valvepetsc.timestepping import FSISimulation


@pytest.fixture(scope="session")
def slab_first_contact(tmp_path_factory):
    """65 steps of ``runs/slab_contact.toml`` from rest (Δt = 1 ms, COMM_SELF; contact
    starts near t = 0.045 s and holds to the end, so its checkpoint is a closed valve):
    (its folder, the history rows), each row with ``contact`` = (λ, δ, active) of all γ^c
    nodes (``ContactTerm.state`` at the accepted step's Newton solution)."""
    folder = tmp_path_factory.mktemp("slab_first_contact")
    run = config.load("runs/slab_contact.toml")
    run = replace(run, mesh=config.MeshSpec(folder / "slab.msh", run.mesh.build, run.mesh.params),
                  output=folder / "out", snapshots=(), time=replace(run.time, t_end=0.065))
    states = []
    rows = FSISimulation(run, MPI.COMM_SELF, verbose=False).run(
        after_step=lambda solved, row: states.append(solved.step.contacts[0].state(solved.x)))
    assert len(states) == len(rows)
    return folder, [{**r, "contact": s} for r, s in zip(rows, states)]
