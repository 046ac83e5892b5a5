"""Resume continues the same run (issue 24, acceptance 1): a short 5.1 run stopped by SIGINT
or SIGTERM at a random step and resumed with ``--resume`` writes the uninterrupted run's
history.csv and summary.json, bit for bit in every column and key but the wall-clock
timings; a checkpoint that is not the run file's is refused with one line."""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import h5py
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from valvepetsc import cli
from valvepetsc.timestepping import FSISimulation

STEPS = 8
RUN = (Path("runs/slab_contact.toml").read_text()
       .replace('t_end = "1 s"', f't_end = "{STEPS} ms"').replace('save_every = "10 ms"', 'save_every = "3 ms"'))
#: wall-clock columns and keys: they differ between any two runs
TIMINGS = ("t_adapt", "t_map", "t_assemble", "t_factor", "t_solve", "t_step", "wall_time_s", "time_split_s",
           "factor_solve_share")


def case(folder: Path, text: str = RUN) -> Path:
    """The run file ``text`` as ``folder/slab.toml``."""
    folder.mkdir(parents=True, exist_ok=True)
    f = folder / "slab.toml"
    f.write_text(text)
    return f


def outputs(f: Path) -> tuple[list, dict, str]:
    """history.csv without the timing columns, summary.json without the timings, and the
    fluid series' index, of the run file ``f``."""
    out = f.parent / "out" / "slab_contact"
    rows = list(csv.reader((out / "history.csv").open()))
    keep = [i for i, c in enumerate(rows[0]) if c not in TIMINGS]
    summary = json.loads((out / "summary.json").read_text())
    return ([[r[i] for i in keep] for r in rows], {k: v for k, v in summary.items() if k not in TIMINGS},
            (out / "fluid.xdmf").read_text())


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    """The uninterrupted run."""
    f = case(tmp_path_factory.mktemp("whole"))
    assert cli.main(["run", str(f)]) == 0
    return f


def _signal_at(monkeypatch, step: int, signum: int, twice: bool) -> None:
    """Send ``signum`` to this process when step ``step`` ≥ 2 starts (twice: at once again),
    from the runner's public hook ``run(after_step=…)``, called between step − 1 and it."""
    run = FSISimulation.run

    def signal_after(solved, row):
        if row["step"] + 1 == step:
            os.kill(os.getpid(), signum)
            if twice:
                os.kill(os.getpid(), signum)

    monkeypatch.setattr(FSISimulation, "run", lambda sim, *a, **kw: run(sim, *a, after_step=signal_after, **kw))


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(step=st.integers(2, STEPS), signum=st.sampled_from([signal.SIGINT, signal.SIGTERM]),
       every=st.sampled_from([2, 50]), twice=st.booleans())
def test_resumed_run_equals_the_uninterrupted_one(whole, tmp_path_factory, monkeypatch, step, signum, every,
                                                  twice):
    """Stopped when step ``step`` starts (the step is finished and checkpointed; with a
    second signal it is abandoned and the first signal's checkpoint is the last step
    before), then resumed: the same history, summary and fluid series index."""
    f = case(tmp_path_factory.mktemp("stopped"), RUN.replace("every = 50", f"every = {every}"))
    shutil.copytree(whole.parent / "meshes", f.parent / "meshes")
    with monkeypatch.context() as m:
        _signal_at(m, step, signum, twice)
        code = cli.main(["run", str(f)])
    assert code == (130 if twice else 128 + signum)
    assert not (f.parent / "out" / "slab_contact" / ".lock").exists()
    assert cli.main(["run", "--resume", str(f)]) == 0
    assert outputs(f) == outputs(whole)


def test_sigterm_from_outside(whole, tmp_path):
    """A real SIGTERM to a running ``valvepetsc run``: one line with the checkpoint and the
    resume command, exit 143, no lock left; the resumed run equals the uninterrupted one."""
    f = case(tmp_path)
    shutil.copytree(whole.parent / "meshes", f.parent / "meshes")
    p = subprocess.Popen([sys.executable, "-m", "valvepetsc", "run", "slab.toml"], cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for line in p.stdout:
        if line.startswith("step     3/"):
            p.send_signal(signal.SIGTERM)
            break
    _, err = p.communicate(timeout=120)
    assert p.returncode == 143, err
    (line,) = err.strip().splitlines()
    assert line.startswith("valvepetsc: stopped by SIGTERM after step ")
    assert line.endswith("checkpoint out/slab_contact/checkpoint.h5; resume with: valvepetsc run --resume slab.toml")
    assert not (tmp_path / "out" / "slab_contact" / ".lock").exists()
    assert cli.main(["run", "--resume", str(f)]) == 0
    assert outputs(f) == outputs(whole)


@pytest.mark.parametrize("edit, message", [
    (('tip = ["9 cm", "0.1 cm"]', 'tip = ["9 cm", "0.11 cm"]'), "is for another mesh of leaflet 0"),
    (('dt = "1e-3 s"', 'dt = "0.5e-3 s"'), "was written by another run: its dt is 0.001, the run file's 0.0005"),
    (('G = "1.2 MPa"', 'G = "1.3 MPa"'), "its leaflets[0].material.G is 1200000.0, the run file's 1300000.0"),
    (('build = "slab"', 'build = "slab"\nparams = { h_far = 3.9e-3 }'), "is for another base mesh"),
])
def test_checkpoint_of_another_run_file_is_refused(whole, tmp_path, capsys, edit, message):
    """Another run file writing into the same folder (a leaflet of the same node count
    moved, another Δt, G or base mesh): ``--resume`` refuses the checkpoint in one line."""
    shutil.copytree(whole.parent / "out", tmp_path / "out")
    shutil.copytree(whole.parent / "meshes", tmp_path / "meshes")
    assert edit[0] in RUN
    other = case(tmp_path, RUN.replace(*edit))
    capsys.readouterr()
    assert cli.main(["run", "--resume", str(other)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"valvepetsc: error: {other}: --resume: checkpoint ") and message in line, line


def test_error_controlled_run_resumed_bit_for_bit(whole, tmp_path, monkeypatch):
    """An error-controlled run (issue 28: ``tolerance``, steps of unequal Δt) stopped by
    SIGINT when step 4 starts and resumed: the uninterrupted run's history (its ``dt`` and
    ``err`` columns: the same steps chosen) and summary, bit for bit."""
    adaptive = RUN.replace('dt = "1e-3 s"', 'dt = "0.5e-3 s"\nscheme = "bdf2"\ntolerance = 1e-4\ndt_max = "2 ms"')
    runs = {}
    for name, step in (("whole", None), ("stopped", 4)):
        f = case(tmp_path / name, adaptive)
        shutil.copytree(whole.parent / "meshes", f.parent / "meshes")
        if step:
            with monkeypatch.context() as m:
                _signal_at(m, step, signal.SIGINT, False)
                assert cli.main(["run", str(f)]) == 130
            assert cli.main(["run", "--resume", str(f)]) == 0
        else:
            assert cli.main(["run", str(f)]) == 0
        runs[name] = outputs(f)
    rows = runs["whole"][0]
    dts = {r[rows[0].index("dt")] for r in rows[1:]}
    print(len(rows) - 1, "steps, dt", sorted(dts))
    assert len(dts) >= 3 and rows[0][-1] == "err"
    assert runs["stopped"] == runs["whole"]


def test_checkpoint_of_another_version_is_refused(whole, tmp_path, capsys):
    """A checkpoint whose settings lack one this valvepetsc has (written before the setting
    existed): ``--resume`` refuses it in one line that names the setting and says why."""
    shutil.copytree(whole.parent / "out", tmp_path / "out")
    shutil.copytree(whole.parent / "meshes", tmp_path / "meshes")
    f = case(tmp_path)
    (h5,) = (tmp_path / "out").rglob("checkpoint.h5")
    with h5py.File(h5, "r+") as g:
        identity = json.loads(g.attrs["identity"])
        del identity["settings"]["cutcell"]
        g.attrs["identity"] = json.dumps(identity)
    capsys.readouterr()
    assert cli.main(["run", "--resume", str(f)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.endswith("was written by another version of valvepetsc: the checkpoint has no setting cutcell"), line
