"""Test configuration: ``--petsc-options`` feeds PETSc's options database; ``mpi`` tests
run only under ``mpirun -n N`` (``make test`` does both: N = 2, then 3 and 4)."""

import gc
import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import pytest  # noqa: E402
from mpi4py import MPI
from petsc4py import PETSc


def pytest_addoption(parser):
    parser.addoption("--petsc-options", default="",
                     help='PETSc options for every solve, e.g. "-snes_monitor -ksp_view"')


def pytest_configure(config):
    opts = config.getoption("--petsc-options")
    if opts:
        PETSc.Options().insertString(opts)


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
