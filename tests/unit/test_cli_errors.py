"""Bad input: one clear line on stderr, exit status 2, no traceback, nothing written.
The bad run files go through :func:`valvepetsc.cli.main` in this process (a traceback
would be an exception out of it); the command itself, with its exit status, runs in a
subprocess where PETSc options or the process's end matter."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

BASE = Path("runs/dfg_2d1.toml").read_text()


def run_in_process(tmp_path, capsys, text) -> tuple[int, list[str]]:
    """``valvepetsc run tmp_path/case.toml`` in this process: (status, stderr's lines)."""
    from valvepetsc import cli

    f = tmp_path / "case.toml"
    f.write_text(text)
    capsys.readouterr()
    code = cli.main(["run", str(f)])
    return code, capsys.readouterr().err.strip().splitlines()


def run_cli(tmp_path, text, *extra):
    f = tmp_path / "case.toml"
    f.write_text(text)
    return subprocess.run([sys.executable, "-m", "valvepetsc", *extra, str(f)],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)


CASES = {
    "unknown key": (BASE.replace("[fluid]\n", "[fluid]\nviscosity = 1\n"), "unknown key 'viscosity'"),
    "unknown unit": (BASE.replace('eta = "1e-3 Pa s"', 'eta = "1e-3 poise"'), "unknown unit 'poise'"),
    "negative viscosity": (BASE.replace('eta = "1e-3 Pa s"', 'eta = "-1e-3 Pa s"'), "eta: must be > 0"),
    "zero dt": (BASE.replace("steady = true", 'steady = false\ndt = "0 s"\nt_end = "1 s"'), "dt: must be > 0"),
    "negative dt": (BASE.replace("steady = true", 'steady = false\ndt = -1e-3\nt_end = 1'), "dt: must be > 0"),
    "unknown boundary": (BASE.replace('boundary = "walls"', 'boundary = "wal"'), "unknown boundary 'wal'"),
    "missing mesh": (re.sub(r"^build = .*$", "", BASE, flags=re.M), "mesh file not found"),
    "output outside": (BASE + '\n[output]\ndir = "../elsewhere"\n', "the output folder must lie next to the run file"),
    "unknown profile": (BASE.replace('space = "parabolic"', 'space = "sin(x)"'),
                        "space: 'sin(x)' is not one of uniform, parabolic"),
    "unknown solver set": (BASE.replace("[petsc]\n", '[petsc]\nsolver = "krylov"\n'),
                           "[petsc] solver = 'krylov': unknown solver set 'krylov'; the sets are lu, al"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input(tmp_path, capsys, case):
    text, message = CASES[case]
    code, lines = run_in_process(tmp_path, capsys, text)
    assert code == 2 and len(lines) == 1 and message in lines[0], lines
    assert not (tmp_path / "out").exists()


def test_a_failed_krylov_solve_stops_the_run(tmp_path):
    """Acceptance 7 of issue 29: a Krylov solve that does not converge ends the flow run
    with one line saying which solve failed and why (exit 3), never a silent answer."""
    f = tmp_path / "case.toml"
    f.write_text(BASE.replace('file = "meshes/dfg_2d1.msh"', 'file = "m.msh"')
                 .replace("h = 0.04, h_cyl = 0.0025", "h = 0.08, h_cyl = 0.01"))
    p = subprocess.run([sys.executable, "-m", "valvepetsc", "run", str(f), "-flow_solver", "al",
                        "-flow_ksp_max_it", "1"], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 3, p.stderr
    assert len(lines) == 1 and "the steady solve failed: Newton diverged (DIVERGED_LINEAR_SOLVE: the linear " \
        "solver DIVERGED_" in lines[0] and "after 1 iterations" in lines[0], p.stderr
    assert not (tmp_path / "out" / "dfg_2d1" / "results.json").exists()


def test_missing_run_file(tmp_path):
    p = subprocess.run([sys.executable, "-m", "valvepetsc", "run", str(tmp_path / "nope.toml")],
                       capture_output=True, text=True)
    assert p.returncode == 2 and "run file not found" in p.stderr


def test_check_accepts_shipped_runs(capsys):
    """Every shipped run file checks: its one ``ok`` line, status 0, nothing on stderr (in
    this process; ``test_check_exits_0_from_the_command_line`` runs the command itself)."""
    from valvepetsc import cli

    for f in sorted(Path("runs").glob("*.toml")):
        capsys.readouterr()
        assert cli.main(["check", str(f)]) == 0, f
        out, err = capsys.readouterr()
        assert out.startswith(f"{f}: ok (") and not err, (f, out, err)


def test_check_exits_0_from_the_command_line():
    p = subprocess.run([sys.executable, "-m", "valvepetsc", "check", "runs/slab_contact.toml"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0 and p.stdout == "runs/slab_contact.toml: ok (fsi)\n" and not p.stderr, p


SLAB = Path("runs/slab_contact.toml").read_text()
FSI_CASES = {
    "solid outside": (SLAB.replace('tip = ["9 cm", "0.1 cm"]', 'tip = ["9 cm", "-0.1 cm"]'), "lies outside the fluid domain"),
    "eps_hat 0.5": (SLAB.replace("eps_hat = 0.2", "eps_hat = 0.5"), "eps_hat: must lie in (0, 0.5)"),
    "eps_hat 0": (SLAB.replace("eps_hat = 0.2", "eps_hat = 0"), "eps_hat: must lie in (0, 0.5)"),
    "film -0.1": (SLAB.replace("eps_hat = 0.2", "eps_hat = 0.2\nfilm = -0.1"), "film: must lie in [0, 0.5)"),
    "negative G": (SLAB.replace('G = "1.2 MPa"', 'G = "-1.2 MPa"'), "G: must be > 0"),
    "unknown solid side": (SLAB.replace('coupled = "right"', 'coupled = "upper"'), "unknown"),
    "unknown contact wall": (SLAB.replace('wall = "axis"', 'wall = "floor"'), "unknown boundary 'floor'"),
    "steady fsi": (re.sub(r"\[time\][^\[]*", "[time]\nsteady = true\n\n", SLAB), "time-dependent"),
}


def run_one_line(tmp_path, capsys, text: str, message: str) -> None:
    """Run ``text`` as ``tmp_path/case.toml`` (its mesh built beside it): exit 2, one line
    with ``message`` on stderr, no traceback."""
    code, lines = run_in_process(tmp_path, capsys, text)
    assert code == 2 and len(lines) == 1 and message in lines[0], lines


@pytest.mark.parametrize("case", sorted(FSI_CASES))
def test_bad_fsi_input(tmp_path, capsys, case):
    text, message = FSI_CASES[case]
    run_one_line(tmp_path, capsys, text, message)
    assert not (tmp_path / "out").exists()


def test_output_folder_in_use_is_refused(tmp_path):
    out = tmp_path / "out" / "dfg_2d1"
    out.mkdir(parents=True)
    (out / ".lock").write_text(str(os.getpid()))  # a live process holds it
    (out / "results.json").write_text("keep")
    p = run_cli(tmp_path, BASE, "run")
    assert p.returncode == 2 and "in use by process" in p.stderr, p.stderr
    assert (out / "results.json").read_text() == "keep"


def test_solid_leaving_through_a_wall_without_contact(tmp_path):
    """A leaflet swinging through the axis with no contact wall there: the step is rejected
    with one line naming the wall, exit 2, the last good state checkpointed."""
    text = (SLAB.replace('G = "1.2 MPa"', 'G = "1e7 Pa"').replace('tip = ["9 cm", "0.1 cm"]', 'tip = ["9 cm", "0.02 cm"]')
            .replace('wall = "axis"', "").replace('t_end = "1 s"', 't_end = "30 ms"'))
    f = tmp_path / "case.toml"
    f.write_text(text)
    p = subprocess.run([sys.executable, "-m", "valvepetsc", "run", str(f)],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2, p.stderr
    assert len(lines) == 1 and "left the fluid domain through 'axis'" in lines[0], p.stderr
    assert "Traceback" not in p.stderr
    assert (tmp_path / "out" / "slab_contact" / "checkpoint.h5").is_file()


WAVE = (Path("runs/pressure_wave.toml").read_text().replace("h = 2.5e-4", "h = 1e-3")
        .replace('t_end = "24 ms"', 't_end = "1 ms"'))
WAVE_CASES = {
    "wall part missing": (WAVE.replace('part = "wall"', 'part = "roof"'), "unknown boundary 'roof'"),
    "E zero": (WAVE.replace('E = "0.75e5 Pa"', 'E = "0 Pa"'), "wall[0].E: must be > 0"),
    "nu 0.7": (WAVE.replace("nu = 0.5", "nu = 0.7"), "nu: must lie in (-1, 0.5]"),
    "bc on the wall": (WAVE + '\n[[bc]]\nboundary = "wall"\nu = 0\n', "is a compliant wall"),
    "matched without wall": (re.sub(r"\[\[wall\]\].*", "", WAVE, flags=re.S), "'matched' needs a compliant wall"),
    "steady wall": (re.sub(r"\[time\][^\[]*", "[time]\nsteady = true\n\n", WAVE), "move in time"),
    "unknown outlet key": (WAVE.replace('R = "matched"', 'R = "matched"\nC = "1 m^2/Pa"'), "unknown key 'C'"),
    # a wall this soft (k = 53 Pa/m) sucked in by a −300 Pa pulse reaches the axis: it folds the mesh
    "folding wall": (WAVE.replace('E = "0.75e5 Pa"', 'E = "1 Pa"').replace('amplitude = "10 Pa"', 'amplitude = "-300 Pa"')
                     .replace('t_end = "1 ms"', 't_end = "24 ms"').replace('dt = "0.1 ms"', 'dt = "0.5 ms"'), "folds"),
}


@pytest.mark.parametrize("case", sorted(WAVE_CASES))
def test_bad_wall_input(tmp_path, capsys, case):
    text, message = WAVE_CASES[case]
    run_one_line(tmp_path, capsys, text, message)
    if case != "folding wall":
        assert not (tmp_path / "out").exists()


SHORT = SLAB.replace('t_end = "1 s"', 't_end = "2 ms"')


def run_short(tmp_path, *args, text=SHORT):
    (tmp_path / "case.toml").write_text(text)
    return subprocess.run([sys.executable, "-m", "valvepetsc", "run", "case.toml", *args],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)


def test_unused_options_are_named_at_the_end(tmp_path):
    """Misspelt options, one without the prefix and a misspelt ``[petsc]`` key: the run goes
    through and ends with one line naming them (the used ones not)."""
    text = SHORT.replace("[checkpoint]", "[petsc]\nksp_monitr = true\n\n[checkpoint]")
    p = run_short(tmp_path, "-fsi_snes_monitr", "-snes_monitor", "-fsi_snes_converged_reason", text=text)
    assert p.returncode == 0, p.stderr
    assert p.stderr.strip().splitlines() == [
        "valvepetsc: warning: PETSc options not used by this run (misspelt, or without the prefix 'fsi_'?): "
        "-fsi_snes_monitr, -snes_monitor, [petsc] ksp_monitr"]
    assert "converged due to" in p.stdout.lower() or "CONVERGED" in p.stdout  # the used option did act


@pytest.mark.parametrize("args, text, message", [
    (("-fsi_snes_max_it", "abc"), SHORT, "PETSc option -fsi_snes_max_it abc: PETSc cannot use this value"),
    (("-fsi_pc_type", "jacobi"), SHORT, "PETSc option -fsi_pc_type jacobi: divides by the diagonal"),
    ((), SHORT.replace("[checkpoint]", '[petsc]\npc_type = "sor"\n\n[checkpoint]'),
     "PETSc option [petsc] pc_type = 'sor': divides by the diagonal"),
    (("-fsi_pc_type", "bjacobi"), SHORT, "PETSc option -fsi_pc_type bjacobi (its sub_pc_type ilu): divides"),
    (("-fsi_pc_type", "none"), SHORT, "PETSc option -fsi_pc_type none with ksp_type preonly solves nothing"),
    (("-flow_pc_type", "ilu"), BASE, "PETSc option -flow_pc_type ilu: divides by the diagonal"),
])
def test_options_that_cannot_work_are_refused_up_front(tmp_path, args, text, message):
    """Malformed values and preconditioners that cannot work on the condensed saddle-point
    systems: one line before the first step, nothing written."""
    p = run_short(tmp_path, *args, text=text)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1 and message in lines[0], p.stderr
    assert not (tmp_path / "out").exists()


def test_solver_choices_that_can_work_stay_open():
    """The rule refuses by what breaks on a zero diagonal, not by a list of good solvers:
    LU by other packages, block Jacobi with exact blocks, PCFIELDSPLIT, Krylov methods."""
    from valvepetsc import petsc as vp

    for table in ({}, {"pc_factor_mat_solver_type": "petsc"}, {"pc_type": "bjacobi", "sub_pc_type": "lu"},
                  {"ksp_type": "fgmres", "pc_type": "fieldsplit"}, {"ksp_type": "gmres", "pc_type": "lu"},
                  {"pc_type": "cholesky"}):
        vp.check_options("fsi_", table)


def test_an_earlier_run_is_kept_unless_overwritten(tmp_path):
    """A second run into the same folder is refused (one line); ``--overwrite`` replaces the
    earlier run's files (none left mixed in); a folder that is not a run's output is never
    emptied."""
    assert run_short(tmp_path).returncode == 0
    out = tmp_path / "out" / "slab_contact"
    (out / "snapshots").mkdir()
    (out / "snapshots" / "t0.5000.h5").write_text("an earlier run's snapshot")
    p = run_short(tmp_path)
    assert p.returncode == 2 and p.stderr.strip().splitlines() == [
        "valvepetsc: error: output folder out/slab_contact holds an earlier run (checkpoint.h5, fluid.h5, "
        "fluid.xdmf, …); run with --overwrite to replace it or --resume to continue it"], p.stderr
    p = run_short(tmp_path, "--overwrite")
    assert p.returncode == 0, p.stderr
    assert not (out / "snapshots").exists() and (out / "summary.json").is_file()
    (out / ".valvepetsc").unlink()
    p = run_short(tmp_path, "--overwrite")
    assert p.returncode == 2 and "is not a run's output (no .valvepetsc in it): not overwritten" in p.stderr
    assert (out / "summary.json").is_file()


@pytest.mark.parametrize("args, message", [
    (("--resume", "--overwrite"), "give --overwrite or --resume, not both"),
    (("--force",), "'run': unknown flag '--force' (use --overwrite, --resume)"),
    (("--resume",), "--resume: checkpoint not found"),
])
def test_bad_flags(tmp_path, args, message):
    (tmp_path / "case.toml").write_text(SHORT)
    p = subprocess.run([sys.executable, "-m", "valvepetsc", "run", *args, "case.toml"],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1 and message in lines[0], p.stderr


def test_output_folder_that_cannot_be_written(tmp_path):
    """An output folder that cannot be made (its parent a file; as root a read-only folder
    would not stop us): one line, exit 2, not a traceback."""
    (tmp_path / "out").write_text("a file where the output folder's parent should be\n")
    p = run_short(tmp_path)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1, p.stderr
    assert "cannot write the output folder out/slab_contact (Not a directory)" in lines[0], p.stderr
