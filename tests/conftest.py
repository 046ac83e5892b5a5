"""Test configuration: ``--petsc-options`` feeds PETSc's options database; ``mpi`` tests
run only under ``mpirun -n N`` (``make test`` does both: N = 2, then 3 and 4).  Under
``mpirun`` the ranks agree on every test's outcome (:func:`pytest_runtest_logreport`): a
test that fails on some ranks only ends the job instead of leaving the others in a
collective call."""

import gc
import os
import sys
import time

#: What an MPI singleton (Open MPI 4) puts in its environment: a child that inherits it takes
#: the parent's PMIx server for its own launcher (a child mpirun then exits at once)
_SINGLETON = ("PMIX_", "ORTE_", "OMPI_APP_CTX_", "OMPI_MCA_ess", "OMPI_MCA_orte_", "OMPI_MCA_pmix")

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
if "PYTEST_XDIST_WORKER" in os.environ:  # a worker of ``pytest -n``: its own MPI singleton,
    for _var in [v for v in os.environ if v.startswith(_SINGLETON)]:  # not the one whose
        del os.environ[_var]  # variables it inherited from the controlling pytest

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402
from mpi4py import MPI
from petsc4py import PETSc

#: Hypothesis profiles, chosen by ``HYPOTHESIS_PROFILE``: ``ci`` (what ``make test`` runs)
#: draws the same examples every run, so a failing CI is the change's, never a rare draw's;
#: a plain ``pytest`` run draws new ones each time (and replays what failed from
#: ``.hypothesis/``); ``search`` draws 30 times as many, to hunt counterexamples, which then
#: become deterministic tests (``test_cutcell.CORNERS``).
settings.register_profile("ci", derandomize=True, database=None)
settings.register_profile("search", max_examples=3000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

#: Seconds a rank whose test phase failed waits for the other ranks' outcomes before it
#: takes them to be stuck in a collective call of that test, and ends the job
AGREE_WAIT = 10.0
_OUTCOMES = ("passed", "failed", "skipped")
#: The outcome votes' own communicator (a test's collective calls never match a vote)
_VOTES = MPI.COMM_WORLD.Dup() if MPI.COMM_WORLD.size > 1 else None


def pytest_addoption(parser):
    parser.addoption("--petsc-options", default="",
                     help='PETSc options for every solve, e.g. "-snes_monitor -ksp_view"')


def pytest_configure(config):
    opts = config.getoption("--petsc-options")
    if opts:
        PETSc.Options().insertString(opts)


def pytest_runtest_logreport(report):
    """Under ``mpirun -n N``: every rank's outcome of each test phase (set-up, call,
    tear-down) to every rank.  Ranks that disagree, or a failed rank that has not heard
    from all within :data:`AGREE_WAIT` s, print their report and abort the job (status 1).
    A phase that fails on every rank goes on as in a serial run."""
    if _VOTES is None:
        return
    mine, votes = np.array([_OUTCOMES.index(report.outcome)], dtype=np.intc), np.empty(_VOTES.size, dtype=np.intc)
    request, end = _VOTES.Iallgather(mine, votes), time.monotonic() + AGREE_WAIT
    while not request.Test():
        if report.failed and time.monotonic() > end:
            _abort(report, f"the other ranks did not reach its end within {AGREE_WAIT:g} s")
        time.sleep(0.005)
    if len(set(votes)) > 1:
        _abort(report, "the ranks disagree: " + ", ".join(f"rank {r} {_OUTCOMES[v]}" for r, v in enumerate(votes)))


def _abort(report, why: str) -> None:
    rank = MPI.COMM_WORLD.rank
    text = report.longreprtext if report.failed else ""
    print(f"\n[rank {rank}] {report.nodeid} ({report.when}) {report.outcome} here; {why}: aborting the job\n{text}",
          file=sys.stderr, flush=True)
    MPI.COMM_WORLD.Abort(1)


def pytest_collection_modifyitems(config, items):
    if MPI.COMM_WORLD.size == 1:
        skip = pytest.mark.skip(reason="mpi test: run with mpirun -n 2 (or 3, 4) python -m pytest -m mpi")
        for item in items:
            if "mpi" in item.keywords:
                item.add_marker(skip)


@pytest.fixture
def comm():
    return MPI.COMM_WORLD


@pytest.fixture(autouse=True)
def _petsc_cleanup():
    yield
    gc.collect()
    PETSc.garbage_cleanup()


#: Test files that read one session fixture (regression/conftest.py: 5.1's first contact)
#: and so run in one worker of ``pytest -n N --dist loadfile``, which computes it once
ONE_WORKER = {"tests/regression/test_bileaflet.py": "tests/regression/test_slab.py"}


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_make_scheduler(config, log):
    """``--dist loadfile`` (``make test-serial``) with the files of :data:`ONE_WORKER` as one."""
    if config.getvalue("dist") != "loadfile":
        return None
    from xdist.scheduler import LoadFileScheduling

    class Files(LoadFileScheduling):
        def _split_scope(self, nodeid: str) -> str:
            path = super()._split_scope(nodeid)
            return ONE_WORKER.get(path, path)

    return Files(config, log)
