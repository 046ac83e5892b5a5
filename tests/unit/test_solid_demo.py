"""The standalone solid/contact run file (``make solid-demo``) writes XDMF + HDF5 output
(issue 3, acceptance 7); bad run-file input exits with a one-line error."""

import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest

from valvepetsc.solid import main, problem_from_toml

RUN = Path(__file__).resolve().parents[2] / "runs" / "solid_demo.toml"


def _write(path, cfg):
    def val(v):
        if isinstance(v, str):
            return f'"{v}"'
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {val(x)}" for k, x in v.items()) + " }"
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return repr(v)

    lines = []
    for name, table in cfg.items():
        for t in (table if isinstance(table, list) else [table]):
            lines.append(f"[[{name}]]" if isinstance(table, list) else f"[{name}]")
            lines += [f"{k} = {val(v)}" for k, v in t.items()]
    path.write_text("\n".join(lines) + "\n")


def test_solid_demo_writes_xdmf(tmp_path, capsys):
    cfg = tomllib.loads(RUN.read_text())
    cfg["steps"] = {"up": 5, "down": 5}
    cfg["output"] = {"dir": str(tmp_path / "out")}
    run = tmp_path / "demo.toml"
    _write(run, cfg)
    assert main([str(run)]) == 0
    out = capsys.readouterr().out
    print(out)
    xdmf = tmp_path / "out" / "solid.xdmf"
    text = xdmf.read_text()
    assert text.count('TopologyType="Quadrilateral_9"') == 10
    with h5py.File(xdmf.with_suffix(".h5")) as f:
        steps = sorted(f)
        assert len(steps) == 10
        lam = [f[s]["point/lambda_c"][()] for s in steps]
        d = f[steps[-1]]["point/displacement"][()]
    assert max(l.max() for l in lam) > 0  # the tip reached the axis ...
    assert np.abs(lam[-1]).max() == 0 or np.abs(lam[-1]).max() < 1e-10 * max(l.max() for l in lam)
    assert np.abs(d).max() < 1e-12  # ... and came back when unloaded


def test_demo_run_file_parses_to_the_paper_mesh():
    problem, factors = problem_from_toml(tomllib.loads(RUN.read_text()))
    assert problem.mesh.nc == 40 and problem.G == 1.2e6
    assert factors[-1] == 0.0 and max(factors) == 1.0


@pytest.mark.parametrize("change, message", [
    (("material", "G", -1.0), "shear modulus G must be > 0"),
    (("contact", "parts", ["bottom"]), "unknown solid boundary part 'bottom'"),
])
def test_demo_bad_input_is_a_one_line_error(tmp_path, capsys, change, message):
    cfg = tomllib.loads(RUN.read_text())
    table, key, value = change
    (cfg[table][0] if isinstance(cfg[table], list) else cfg[table])[key] = value
    run = tmp_path / "bad.toml"
    _write(run, cfg)
    assert main([str(run)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
