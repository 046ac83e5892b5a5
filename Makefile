# valvepetsc — every install step lives here, so a clean Debian 12 clone needs only
# `make run` or `make test`.
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
PETSC_DIR := /usr/lib/petscdir/petsc3.18/x86_64-linux-gnu-real
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
APT_PKGS := python3-petsc4py-real python3-petsc4py python3-mpi4py python3-venv \
            python3-dev libopenblas0-pthread openmpi-bin
export PETSC_DIR
export OMPI_ALLOW_RUN_AS_ROOT := 1
export OMPI_ALLOW_RUN_AS_ROOT_CONFIRM := 1
export OMPI_MCA_rmaps_base_oversubscribe := 1
export OMP_NUM_THREADS := 1
export OPENBLAS_NUM_THREADS := 1
export NUMBA_CACHE_DIR := $(CURDIR)/.numba_cache
# the same hypothesis examples every run (tests/conftest.py; HYPOTHESIS_PROFILE=default draws anew)
export HYPOTHESIS_PROFILE ?= ci
MPIRUN := mpirun -n 2
PETSC_OPTIONS_ARG ?=
# the targets run their experiment again (an earlier run's output folder is replaced);
# RUN_FLAGS=--resume continues a stopped FSI run instead (docs/reliability.md)
RUN_FLAGS ?= --overwrite

.PHONY: help install run test test-serial test-mpi bench dfg-2d1 dfg-2d1-study dfg-2d2 dfg-2d2-tol slab-figures mitral
help:                       ## list the targets
	@grep -E '^[a-z0-9-]+:.*##' $(MAKEFILE_LIST) | sed 's/:.*##/\t/'

$(VENV)/.apt-done:
	@if ! dpkg -s $(APT_PKGS) >/dev/null 2>&1; then \
	  $(SUDO) apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq --no-install-recommends $(APT_PKGS); \
	fi
	/usr/bin/python3 -m venv --system-site-packages $(VENV)
	# Debian's petsc4py sits under PETSC_DIR; put it on the venv's path for good.
	echo "$(PETSC_DIR)/lib/python3/dist-packages" > \
	  $$($(VENV)/bin/python -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")/petsc-debian.pth
	touch $@

$(VENV)/.pip-done: $(VENV)/.apt-done pyproject.toml Makefile
	/usr/bin/python3 -c "import numpy; print('numpy==' + numpy.__version__)" > $(VENV)/constraints.txt
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c $(VENV)/constraints.txt numba gmsh meshio h5py pytest pytest-xdist matplotlib hypothesis
	$(PY) -m pip install -q -c $(VENV)/constraints.txt --no-deps --no-build-isolation -e . || \
	  $(PY) -m pip install -q -c $(VENV)/constraints.txt -e .
	$(PY) -c "import petsc4py, mpi4py, numba, gmsh, meshio, h5py, matplotlib; from petsc4py import PETSc"
	touch $@

install: $(VENV)/.pip-done  ## apt + venv + pip (skipped when done)

DEFAULT_RUN := runs/slab_contact.toml
run: install                ## the default experiment, 5.1 (make run RUN=runs/x.toml ARGS="-fsi_snes_monitor"; RUN_FLAGS=--resume continues it)
	$(PY) -m valvepetsc run $(RUN_FLAGS) $(or $(RUN),$(DEFAULT_RUN)) $(ARGS)
	@if [ -z "$(RUN)" ]; then $(PY) -m valvepetsc.figures runs/out/slab_contact; fi

slab-figures: install       ## Figs. 8-10 and the history of the last 5.1 run (runs/out/slab_contact/figures)
	$(PY) -m valvepetsc.figures runs/out/slab_contact

test: test-serial test-mpi  ## all tests: serial, then the mpi ones under mpirun -n 2, 3, 4

# the serial tests in two processes (pytest-xdist), each test file whole in one of them (its
# module fixtures computed once): a serial solve uses one core.  PYTEST_WORKERS=0 runs them
# in make's pytest itself (then -s shows a test's prints)
PYTEST_WORKERS ?= 2
test-serial: install
	$(PY) -m pytest -m "not mpi" -n $(PYTEST_WORKERS) --dist loadfile --durations=25 $(PYTEST_ARGS)

# What each rank count checks (recursive bisection of the base mesh, numbering.partition):
# 2 ranks, every mpi test: one rank boundary; 5.1's leaflet (solid, lambda^fsi, lambda^c rows)
#   all on rank 0, rank 1 has none.
# 3 ranks, all but the contact restart: a middle rank with two neighbours; 5.1's leaflet split
#   between ranks 0 and 1 (the one count that cuts it); vertices of the 3D duct
#   shared by three ranks.
# 4 ranks, all but test_slab.py: DFG 2D-1 cut across the channel too (ranks 0 and 1 above and
#   below the cylinder, rank 2 beside both and rank 3: three neighbours; 3 ranks cut it in
#   strips), vertices of the duct shared by four ranks.  test_slab.py is left out:
#   5.1's slab is cut in four strips with the leaflet wholly on rank 1, a case 2 and 3 ranks
#   cover between them (solid on one rank, on a rank starting past row 0, on none).
test-mpi: install           ## the mpi tests under 2 ranks, then (all but the contact restart) under 3, some under 4
	$(MPIRUN) $(PY) -m pytest -q -m mpi -p no:cacheprovider $(PYTEST_ARGS)
	mpirun -n 3 $(PY) -m pytest -q -m mpi -k "not in_contact" -p no:cacheprovider $(PYTEST_ARGS)
	mpirun -n 4 $(PY) -m pytest -q -m mpi --ignore tests/regression/test_slab.py -p no:cacheprovider $(PYTEST_ARGS)

dfg-2d1: install            ## DFG 2D-1 (steady, Re = 20) with errors against the reference
	$(PY) -m valvepetsc run $(RUN_FLAGS) runs/dfg_2d1.toml $(ARGS)

dfg-2d1-study: install      ## DFG 2D-1 errors on five mesh levels, three nearby meshes each (ARGS="--sizes h,h_cyl,grading")
	$(PY) bench/dfg_convergence.py $(ARGS)

dfg-2d2: install            ## DFG 2D-2 (Re = 100, periodic): Strouhal, max drag/lift
	$(PY) -m valvepetsc run $(RUN_FLAGS) runs/dfg_2d2.toml $(ARGS)

dfg-2d2-tol: install        ## DFG 2D-2 with error-controlled steps (runs/dfg_2d2_tol.toml, docs/time-steps.md)
	$(PY) -m valvepetsc run $(RUN_FLAGS) runs/dfg_2d2_tol.toml $(ARGS)

.PHONY: dfg-3d1z dfg-3d1z-study dfg-3d2z mms-3d
dfg-3d1z: install           ## DFG 3D-1Z (steady, Re = 20) on curved tetrahedra with errors against the reference (docs/3d.md)
	$(PY) -m valvepetsc run $(RUN_FLAGS) runs/dfg_3d1z.toml $(ARGS)

dfg-3d1z-study: install     ## DFG 3D-1Z errors, unknowns, time and peak memory on three mesh levels (docs/3d.md)
	$(PY) bench/dfg_convergence.py --run runs/dfg_3d1z.toml --sizes 0.15,0.04,0.3 --levels 1,0.794,0.63 --members 0 $(ARGS)

dfg-3d2z: install           ## DFG 3D-2Z's set-up (Re = 100, BDF2), a short window from rest, then its c_D, c_L histories (docs/3d.md)
	$(PY) -m valvepetsc run $(RUN_FLAGS) runs/dfg_3d2z.toml $(ARGS)
	$(PY) -m valvepetsc.figures runs/out/dfg_3d2z

mms-3d: install             ## manufactured Navier-Stokes solution on straight and curved tetrahedra: orders of u (L2, H1) and p (L2) (studies/mms_3d.py)
	$(PY) studies/mms_3d.py $(ARGS)

mitral: install             ## experiment 5.2 on the coarse, coarse+ and fine meshes, then Figs. 11-12 and the mesh study
	$(PY) -m valvepetsc run $(RUN_FLAGS) runs/mitral_coarse.toml $(ARGS)
	$(PY) -m valvepetsc run $(RUN_FLAGS) runs/mitral_coarse+.toml $(ARGS)
	$(PY) -m valvepetsc run $(RUN_FLAGS) runs/mitral_fine.toml $(ARGS)
	$(PY) -m valvepetsc.figures runs/out/mitral_coarse --mitral runs/out/mitral_coarse+ runs/out/mitral_fine

bench: install              ## where the time goes: fluid Newton iterations, FSI steps (serial, 2 ranks)
	$(PY) bench/bench_fluid.py
	$(PY) bench/bench_step.py
	$(MPIRUN) $(PY) bench/bench_step.py

.PHONY: bench-krylov
KRYLOV_SIZES ?= 69k 271k 550k 1.1M 1.85M
bench-krylov: install       ## issue 29: lu and al on DFG 2D-1 69k ... 1.85M, one process each (iterations, phases, peak MB)
	for s in $(KRYLOV_SIZES); do for v in al lu; do \
	  $(PY) bench/bench_fluid.py --sizes $$s --solvers $$v --meshes bench/meshes $(ARGS) || exit 1; done; done

.PHONY: two-leaflets curved-leaflet
two-leaflets: install       ## two leaflets in series in 5.1's channel, one cycle (issue 12)
	$(PY) -m valvepetsc run $(RUN_FLAGS) runs/two_leaflets.toml $(ARGS)

curved-leaflet: install     ## a pre-curved leaflet in 5.1's channel, one cycle (issue 12)
	$(PY) -m valvepetsc run $(RUN_FLAGS) runs/curved_leaflet.toml $(ARGS)

.PHONY: bileaflet bileaflet-symmetric mirror-adapt
bileaflet: install          ## asymmetric bileaflet mitral valve under 5.2's pulse, one cycle, then its figures (issue 13)
	$(PY) -m valvepetsc run $(RUN_FLAGS) runs/bileaflet_mitral.toml $(ARGS)
	$(PY) -m valvepetsc.figures runs/out/bileaflet_mitral --bileaflet runs/bileaflet_mitral.toml

bileaflet-symmetric: install ## 5.1 mirrored: two leaflets closing on each other, one cycle, then its figures (issue 13)
	$(PY) -m valvepetsc run $(RUN_FLAGS) runs/bileaflet_symmetric.toml $(ARGS)
	$(PY) -m valvepetsc.figures runs/out/bileaflet_symmetric --bileaflet runs/bileaflet_symmetric.toml

mirror-adapt: install       ## the adapter on 5.1's approach and contact, mirrored (studies/mirror_adapt.py)
	$(PY) studies/mirror_adapt.py $(ARGS)

.PHONY: pressure-wave
pressure-wave: install      ## pressure wave in a compliant half-channel (issue 27): h and dt sequences, physical viscosity, p0 = 1333 Pa, against the linear inviscid reference (studies/pressure_wave.py, docs/walls.md)
	$(PY) studies/pressure_wave.py $(ARGS)

.PHONY: step-error
step-error: install         ## the error-controlled steps' local error estimate on 5.1's approach against Δt/8 steps: order and ratio (issue 28, studies/step_error.py, docs/time-steps.md)
	$(PY) studies/step_error.py $(ARGS)

.PHONY: step-study
step-study: install         ## 5.1 to 0.13 s at two tolerances against fixed-step BDF2 (0.0625 ms): contact, peak dp, closed-phase rms (issue 28, studies/step_study.py, docs/time-steps.md)
	$(PY) studies/step_study.py $(ARGS)

.PHONY: time-order
time-order: install         ## which part of 5.1's coupled BDF2 step sets its order in Δt: the fluid alone, the coupled step on a frozen cut, the full step (issue 28, studies/time_order.py, docs/time-steps.md)
	$(PY) studies/time_order.py $(ARGS)

.PHONY: newton-floor
newton-floor: install       ## Newton at the round-off floor (issue 24): Cook's membrane N = 128 through the load stepping; the rigid leaflet at dt = 4 s (studies/newton_floor.py)
	$(PY) studies/newton_floor.py $(ARGS)

.PHONY: tutorial
tutorial: install           ## docs/tutorial.md as written: your own valve from a centre-line CSV and an inflow CSV, one beat, its metrics and figures (out/tutorial)
	$(PY) studies/tutorial.py --overwrite $(ARGS)

.PHONY: slab-compliant
slab-compliant: install     ## 5.1 with compliant wall segments at two stiffnesses against rigid walls, one cycle each, one figure (issue 27; studies/slab_compliant.py, docs/walls.md)
	$(PY) studies/slab_compliant.py $(ARGS)

.PHONY: accuracy
accuracy: install           ## rigid-leaflet benchmark (issue 9): position, convergence, body-fitted t -> 0 reference (ARGS="--quick")
	$(PY) studies/accuracy.py $(ARGS)

contact-study: install     ## 5.1 on 3 meshes and 3 leaflet places, 5.2 coarse+ on 3 places, both with the load x (1 ± 1e-6) and dt/2; 5.2's places with BDF2 and a 10 um contact clearance: contact times, peak dp (studies/contact.py)
	$(PY) studies/contact.py --dt-halvings 1 $(ARGS)
	$(PY) studies/contact.py --only 5.2 --scheme bdf2 --clearance 1e-5 --perturb 0 $(ARGS)

.PHONY: meshes
meshes: $(VENV)/.pip-done  ## base fluid meshes (gmsh) → meshes/*.msh
	$(PY) -m valvepetsc.geometry meshes dfg slab mitral_coarse mitral_coarse+ mitral_fine

.PHONY: solid-demo
solid-demo: install         ## standalone solid + rigid contact (leaflet tip onto the axis and back) → runs/out/solid_demo/solid.xdmf
	$(PY) -m valvepetsc run $(RUN_FLAGS) runs/solid_demo.toml $(ARGS)

.PHONY: adapt-figure bench-adapt
adapt-figure: install       ## §5.1 mesh cut along the leaflet (ε̂ 0.2 and 0.5) → out/figures/adapt_slab.png
	MPLBACKEND=Agg $(PY) -m valvepetsc.cutcell.figure out/figures/adapt_slab.png

bench-adapt: install        ## time adapt and ale_map on the §5.1 mesh (target ≤ 20 ms each)
	$(PY) bench/bench_adapt.py

.PHONY: cook mitral-fibre
cook: install               ## Cook's membrane (runs/cook.toml) on 8…64² meshes, neo-Hookean and fibre, both stress forms: u_y, orders, extrapolation (studies/cook.py)
	$(PY) studies/cook.py $(ARGS)

mitral-fibre: install       ## 5.2 with the fibre leaflet (runs/mitral_fibre.toml) and the neo-Hookean one on coarse+ and fine, one figure (studies/mitral_fibre.py)
	$(PY) studies/mitral_fibre.py $(ARGS)
