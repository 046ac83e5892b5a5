"""The experiment a run file names → the simulation class that runs it."""

from __future__ import annotations

from valvepetsc.config import Run


def simulation(run: Run):
    """Build the simulation of ``run.experiment`` (collective)."""
    if run.experiment == "fluid":
        from valvepetsc.flow import FlowSimulation

        return FlowSimulation(run)
    if run.experiment == "fsi":
        from valvepetsc.timestepping import FSISimulation

        return FSISimulation(run)
    if run.experiment == "solid":
        from valvepetsc.solid_run import SolidSimulation

        return SolidSimulation(run)
    raise AssertionError(run.experiment)  # config.load rejects unknown experiments
