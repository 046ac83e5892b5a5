"""The ``solid`` experiment (``runs/solid_demo.toml``, ``make solid-demo``): the run file
loads through :func:`valvepetsc.config.load`, a short run writes XDMF + HDF5 and
results.json, and bad input is one line on stderr with exit status 2."""

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest

from valvepetsc import config
from valvepetsc.experiments import simulation
from valvepetsc.solid import build_problem, load_factors

RUN = Path(__file__).resolve().parents[2] / "runs" / "solid_demo.toml"
BASE = RUN.read_text()


def test_demo_run_file_loads_to_the_paper_mesh():
    run = config.load(RUN)
    case = run.solid_case
    assert run.experiment == "solid" and run.mesh is None and run.fluid is None
    assert case.G == 1.2e6 and case.strip.thickness == pytest.approx(5e-4, rel=1e-15)
    assert case.strip.p1 == pytest.approx((-0.01, 0.001), rel=1e-15)
    assert [ld.kind for ld in case.loads] == ["pressure"] and case.loads[0].value == 20.0
    assert build_problem(case).mesh.nc == 40
    factors = load_factors(case.up, case.down)
    assert len(factors) == 40 and max(factors) == 1.0 and factors[-1] == 0.0
    assert config.load(RUN.parent / "dfg_2d1.toml").solid_case is None  # other experiments: as before


def test_check_accepts_the_demo():
    p = subprocess.run([sys.executable, "-m", "valvepetsc", "check", str(RUN)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0 and "ok (solid)" in p.stdout, p.stderr


def test_short_run_writes_xdmf_and_results(tmp_path, capsys):
    run = config.load(RUN)
    run = replace(run, output=tmp_path / "out", solid_case=replace(run.solid_case, up=5, down=5))
    results = simulation(run).run()
    out = capsys.readouterr().out
    assert out.count("Newton its") == 10
    xdmf = tmp_path / "out" / "solid.xdmf"
    assert xdmf.read_text().count('TopologyType="Quadrilateral_9"') == 10
    with h5py.File(xdmf.with_suffix(".h5")) as f:
        steps = sorted(f)
        lam = [f[s]["point/lambda_c"][()] for s in steps]
        d = f[steps[-1]]["point/displacement"][()]
    assert len(steps) == 10
    assert max(l.max() for l in lam) > 0  # the tip reached the axis ...
    assert np.abs(lam[-1]).max() < 1e-10 * max(l.max() for l in lam)
    assert np.abs(d).max() < 1e-12  # ... and came back when unloaded
    saved = json.loads((tmp_path / "out" / "results.json").read_text())
    assert saved["load_steps"] == 10 and saved["bisections"] == 0
    # contact force per depth on the axis at full load (N/m); 40 load steps give the same
    assert saved["steps"][4]["max_lambda"] == pytest.approx(0.3552474535, rel=1e-6)
    assert results["max_lambda"] == saved["max_lambda"]


def run_cli(tmp_path, text, *command):
    f = tmp_path / "case.toml"
    f.write_text(text)
    return subprocess.run([sys.executable, "-m", *(command or ("valvepetsc", "run")), str(f)],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path)


CASES = {
    "unknown key": (BASE.replace('G = "1.2 MPa"', 'G = "1.2 MPa"\nnu = 0.5'), "unknown key 'nu'"),
    "unknown top-level table": (BASE + "\n[fluid]\nrho = 1000\n", "unknown key 'fluid'"),
    "unknown unit": (BASE.replace('thickness = "0.05 cm"', 'thickness = "0.05 in"'),
                     "unknown unit 'in' for a length"),
    "wrong dimension": (BASE.replace('value = "20 Pa"', 'value = "20 cm"'), "unknown unit 'cm' for a pressure"),
    "zero G": (BASE.replace('G = "1.2 MPa"', 'G = "0 MPa"'), "material.G: must be > 0"),
    "negative G": (BASE.replace('G = "1.2 MPa"', "G = -1.2e6"), "material.G: must be > 0"),
    "unknown contact part": (BASE.replace('parts = ["left", "right", "tip"]', 'parts = ["bottom"]'),
                             "unknown solid boundary part 'bottom'"),
    "unknown clamp part": (BASE.replace('parts = ["attachment"]', 'parts = ["top"]'),
                           "unknown solid boundary part 'top'"),
    "unknown body": (BASE.replace('type = "line"', 'type = "parabola"'), "unknown rigid body 'parabola'"),
    "zero steps": (BASE.replace("up = 20", "up = 0"), "steps.up: must be an integer ≥ 1"),
    "output outside": (BASE.replace('dir = "out/solid_demo"', 'dir = "/tmp/elsewhere"'),
                       "output dir must be a relative path"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input(tmp_path, case):
    text, message = CASES[case]
    p = run_cli(tmp_path, text)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2, p.stderr
    assert len(lines) == 1 and message in lines[0], p.stderr
    assert "Traceback" not in p.stderr
    assert not (tmp_path / "out").exists()


def test_module_entry_is_the_same_path(tmp_path):
    """``python -m valvepetsc.solid RUN`` is ``valvepetsc run RUN`` (no second parser)."""
    text, message = CASES["unknown key"]
    p = run_cli(tmp_path, text, "valvepetsc.solid")
    assert p.returncode == 2 and message in p.stderr and p.stderr.count("\n") == 1, p.stderr
