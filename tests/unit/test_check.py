"""``valvepetsc check`` catches every bad file that ``run`` refuses before its first step
(issue 24, acceptance 5): over a corpus of bad inputs — each a shipped run file with one
mistake, many of them the cases of issue 24 — ``check`` and ``run`` both end with status 2
and the same one line, and neither writes anything but the mesh cache beside the run file."""

import re
from pathlib import Path

import numpy as np
import pytest

from valvepetsc import checkpoint, cli

SLAB = Path("runs/slab_contact.toml").read_text().replace('t_end = "1 s"', 't_end = "2 ms"')
TWO = Path("runs/two_leaflets.toml").read_text().replace('t_end = "1 s"', 't_end = "2 ms"')
DFG = Path("runs/dfg_2d1.toml").read_text()
SOLID = Path("runs/solid_demo.toml").read_text()
STRAIGHT = 'attach = ["10 cm", "2 cm"]      # reading: 10 cm downstream of the inlet (long inlet part)\ntip = ["9 cm", "0.1 cm"]'
TABLE = 'u1 = { amplitude = "0.2 m/s", time = "table", table = "inflow.csv", periodic = true }'
SIN = 'u1 = { amplitude = "0.2 m/s", time = "sin", period = "1 s" }'


def edit(text: str, old: str, new: str, regex: bool = False) -> str:
    """``text`` with ``old`` replaced (it must be there: the corpus follows the shipped runs)."""
    out = re.sub(old, new, text, flags=re.M) if regex else text.replace(old, new)
    assert out != text, old
    return out


def leaflet_mesh(name: str) -> str:
    """5.1 with its straight leaflet replaced by the gmsh file ``name``."""
    return edit(edit(SLAB, STRAIGHT, f'mesh = "{name}"'), r"^(thickness|n_along|n_across) = .*$", "", regex=True)


#: name → (run file text, extra files {name: bytes}, the message the line holds)
CORPUS = {
    # the leaflets
    "nan tip": (edit(SLAB, 'tip = ["9 cm", "0.1 cm"]', 'tip = [nan, 0.001]'), {}, "solid.tip: must be finite, got nan"),
    "leaflet along the wall": (edit(SLAB, 'tip = ["9 cm", "0.1 cm"]', 'tip = ["9 cm", "2 cm"]'), {},
                               "the leaflet must leave the wall"),
    "leaflet outside": (edit(SLAB, 'tip = ["9 cm", "0.1 cm"]', 'tip = ["9 cm", "-0.1 cm"]'), {},
                        "lies outside the fluid domain"),
    "leaflets overlap": (edit(TWO, 'attach = ["15 cm", "2 cm"]\ntip = ["14 cm", "0.1 cm"]',
                              'attach = ["10.02 cm", "2 cm"]\ntip = ["9.02 cm", "0.1 cm"]'), {}, "overlap at t = 0"),
    "unknown coupled part": (edit(SLAB, 'coupled = "right"', 'coupled = "upper"'), {},
                             "unknown solid boundary part 'upper'"),
    "corrupt leaflet mesh": (leaflet_mesh("leaflet.msh"), {"leaflet.msh": b"\x00garbage\x01\n"},
                             "cannot read leaflet mesh"),
    "missing leaflet mesh": (leaflet_mesh("none.msh"), {}, "leaflet mesh not found"),
    # the mesh and its parts
    "unknown boundary": (edit(SLAB, 'boundary = "inlet"', 'boundary = "inlett"'), {}, "unknown boundary 'inlett'"),
    "unknown contact wall": (edit(SLAB, 'wall = "axis"', 'wall = "floor"'), {}, "unknown boundary 'floor'"),
    "clearance too large": (edit(SLAB, 'wall = "axis"', 'wall = "axis"\nclearance = "1 mm"'), {},
                            "must be below cutcell.film"),
    "unknown builder": (edit(SLAB, 'build = "slab"', 'build = "slabb"'), {}, "unknown mesh 'slabb'"),
    "negative size": (edit(SLAB, 'build = "slab"', 'build = "slab"\nparams = { h_zone = -1 }'), {},
                      "element sizes must be > 0, got h_zone = -1"),
    "nan size": (edit(SLAB, 'build = "slab"', 'build = "slab"\nparams = { h_zone = nan }'), {},
                 "parameter 'h_zone' must be a finite SI number"),
    "mesh outside the folder": (edit(SLAB, 'file = "meshes/slab.msh"', 'file = "../slab.msh"'), {},
                                "mesh.file must lie next to the run file"),
    "missing mesh": (edit(edit(SLAB, 'build = "slab"', ""), 'file = "meshes/slab.msh"', 'file = "none.msh"'), {},
                     "mesh file not found"),
    "truncated mesh": (edit(edit(SLAB, 'build = "slab"', ""), 'file = "meshes/slab.msh"', 'file = "cut.msh"'),
                       {"cut.msh": b"$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 3 1 3\n2 1 0 3\n1\n2\n"},
                       "cannot read mesh file"),
    # probes and sections
    "probe outside": (edit(SLAB, 'upstream = ["8 cm", "1 cm"]', 'upstream = ["8 cm", "3 cm"]'), {},
                      "probes.upstream at (0.08, 0.03) m lies outside the fluid domain"),
    "misspelt probe": (edit(SLAB, 'upstream = ["8 cm"', 'upstrem = ["8 cm"'), {},
                       "upstream and downstream give Δp, both or none (Δp), got downstream, upstrem"),
    "one probe": (edit(SLAB, 'upstream = ["8 cm", "1 cm"]', ""), {}, "both or none (Δp), got downstream"),
    "section outside": (edit(SLAB, 'flux_x = "13 cm"', 'flux_x = "50 cm"'), {}, "post.flux_x = 0.5 m lies outside"),
    "a second section": (edit(SLAB, 'flux_x = "13 cm"', 'flux_x = ["13 cm", "15 cm"]'), {},
                         "post.flux_x: 2 sections for 1 leaflet(s)"),
    # restart files
    "restart not HDF5": (edit(SLAB, "every = 50", 'every = 50\nrestart = "start.h5"'), {"start.h5": b"text\n"},
                         "cannot read the checkpoint"),
    "restart of another mesh": (edit(SLAB, "every = 50", 'every = 50\nrestart = "other.h5"'), {"other.h5": None},
                                "is for another base mesh"),
    "restart missing": (edit(SLAB, "every = 50", 'every = 50\nrestart = "none.h5"'), {}, "checkpoint not found"),
    "restart outside the folder": (edit(SLAB, "every = 50", 'every = 50\nrestart = "/tmp/x.h5"'), {},
                                   "checkpoint.restart must lie next to the run file"),
    # tables and text
    "typo in a table's first row": (edit(SLAB, SIN, TABLE), {"inflow.csv": b"0,O\n0.3,1\n1,0\n"},
                                    "inflow.csv:1: expected two numbers 't, factor', got '0,O'"),
    "Latin-1 table": (edit(SLAB, SIN, TABLE), {"inflow.csv": "# débit\n0,0\n1,1\n".encode("latin-1")},
                      "inflow.csv:1: not UTF-8 (byte 0xe9)"),
    "table outside the folder": (edit(SLAB, SIN, TABLE.replace("inflow.csv", "../inflow.csv")), {},
                                 "a table file must lie next to the run file"),
    "Latin-1 run file": ("# débit\n" + SLAB, {}, ":1: not UTF-8 (byte 0xe9); save it as UTF-8"),
    "UTF-16 run file": (SLAB, {}, "UTF-16 text; save it as UTF-8"),
    "not TOML": (SLAB + "\n[[bc]\n", {}, "not valid TOML"),
    # time and schema
    "t_end below dt": (edit(SLAB, 't_end = "2 ms"', 't_end = "0.5 ms"'), {}, "t_end: must be a whole number of steps"),
    "tolerance 0": (edit(SLAB, 't_end = "2 ms"', 't_end = "2 ms"\nscheme = "bdf2"\ntolerance = 0'), {},
                    "time.tolerance: must be > 0, got 0"),
    "negative tolerance": (edit(SLAB, 't_end = "2 ms"', 't_end = "2 ms"\nscheme = "bdf2"\ntolerance = -1e-4'), {},
                           "time.tolerance: must be > 0, got -0.0001"),
    "dt_min above dt_max": (edit(SLAB, 't_end = "2 ms"', 't_end = "2 ms"\nscheme = "bdf2"\ntolerance = 1e-4\n'
                                 'dt_min = "0.5 ms"\ndt_max = "0.1 ms"'), {},
                            "dt_min = 0.0005 s exceeds dt_max = 0.0001 s"),
    "adaptive backward Euler": (edit(SLAB, 't_end = "2 ms"', 't_end = "2 ms"\ntolerance = 1e-4'), {},
                                "tolerance: error-controlled steps need scheme = \"bdf2\""),
    "dt_min without tolerance": (edit(SLAB, 't_end = "2 ms"', 't_end = "2 ms"\ndt_min = "0.01 ms"'), {},
                                 "time.dt_min: only with `tolerance`"),
    "save_every in steps": (edit(SLAB, 'save_every = "10 ms"', "save_every = 10"), {},
                            "save_every: a time, e.g. \"10 ms\" (a bare 10 was a number of steps)"),
    "steady fsi": (edit(SLAB, r"^\[time\][^\[]*", "[time]\nsteady = true\n\n", regex=True), {},
                   "an fsi run is time-dependent"),
    "eps_hat 0.5": (edit(SLAB, "eps_hat = 0.2", "eps_hat = 0.5"), {}, "eps_hat: must lie in (0, 0.5)"),
    "negative G": (edit(SLAB, 'G = "1.2 MPa"', 'G = "-1.2 MPa"'), {}, "G: must be > 0"),
    "output outside the folder": (SLAB + '\n[output]\ndir = "../out"\n', {},
                                  "the output folder must lie next to the run file"),
    # solver options
    "jacobi": (edit(SLAB, "[checkpoint]", '[petsc]\npc_type = "jacobi"\n\n[checkpoint]'), {},
               "[petsc] pc_type = 'jacobi': divides by the diagonal"),
    "unreadable option": (edit(SLAB, "[checkpoint]", '[petsc]\nsnes_max_it = "abc"\n\n[checkpoint]'), {},
                          "[petsc] snes_max_it = 'abc': PETSc cannot use this value"),
    # a flow run
    "flow: t_end not a whole number of steps": (
        edit(DFG, "steady = true", 'steady = false\ndt = "0.01 s"\nt_end = "0.025 s"'), {},
        "t_end: must be a whole number of steps dt (t_end / dt = 2.5)"),
    "flow: tolerance 0": (edit(DFG, "steady = true", 'steady = false\ndt = "0.01 s"\nt_end = "0.02 s"\n'
                               'scheme = "bdf2"\ntolerance = 0'), {}, "time.tolerance: must be > 0, got 0"),
    "flow: dt_min above dt_max": (edit(DFG, "steady = true", 'steady = false\ndt = "0.01 s"\nt_end = "0.02 s"\n'
                                       'scheme = "bdf2"\ntolerance = 1e-4\ndt_min = "5 ms"\ndt_max = "1 ms"'), {},
                                  "dt_min = 0.005 s exceeds dt_max = 0.001 s"),
    "flow: adaptive backward Euler": (edit(DFG, "steady = true", 'steady = false\ndt = "0.01 s"\nt_end = "0.02 s"\n'
                                           'tolerance = 1e-4'), {},
                                      "tolerance: error-controlled steps need scheme = \"bdf2\""),
    "flow: pressure point outside": (edit(DFG, '["0.25 m", "0.2 m"]', '["2.5 m", "0.2 m"]'), {},
                                     "post.pressure_points: point [2.5, 0.2] is not inside the mesh"),
    "flow: unknown force part": (edit(DFG, 'forces = "cylinder"', 'forces = "cilinder"'), {},
                                 "post.forces: unknown boundary 'cilinder'"),
    "flow: sor": (edit(DFG, "[petsc]\n", '[petsc]\npc_type = "sor"\n'), {},
                  "[petsc] pc_type = 'sor': divides by the diagonal"),
    # the solid experiment
    "solid: unknown part": (edit(SOLID, 'parts = ["attachment"]', 'parts = ["top"]'), {},
                            "unknown solid boundary part 'top'"),
    "solid: output outside": (edit(SOLID, 'dir = "out/solid_demo"', 'dir = "/tmp/solid"'), {},
                              "the output folder must lie next to the run file"),
}


def _other_checkpoint(path: Path) -> None:
    """A checkpoint of this format for another base mesh."""
    checkpoint.write(path, {"xs": np.zeros((3, 2))}, {"step": 1, "t": 1e-3, "a": [np.nan]}, [],
                     checkpoint.Identity("another mesh", ("x",), {}))


def _write(folder: Path, name: str) -> Path:
    text, extra, _ = CORPUS[name]
    f = folder / (re.sub(r"\W+", "_", name) + ".toml")
    f.write_bytes(text.encode("utf-16") if name == "UTF-16 run file" else
                  text.encode("latin-1") if name == "Latin-1 run file" else text.encode())
    for k, v in extra.items():
        _other_checkpoint(folder / k) if v is None else (folder / k).write_bytes(v)
    return f


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """One folder for the whole corpus (its mesh cache built once)."""
    return tmp_path_factory.mktemp("corpus")


@pytest.mark.parametrize("name", list(CORPUS))
def test_check_refuses_what_run_refuses(folder, capsys, name):
    f = _write(folder, name)
    before = {p for p in folder.rglob("*")}
    lines = {}
    for cmd in ("check", "run"):
        capsys.readouterr()
        assert cli.main([cmd, str(f)]) == 2, cmd
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1, (cmd, err)
        lines[cmd] = err[0]
    print(lines["check"])
    assert lines["check"] == lines["run"]
    assert CORPUS[name][2] in lines["check"], lines["check"]
    made = {p for p in folder.rglob("*")} - before
    assert all(p.relative_to(folder).parts[0] == "meshes" for p in made), made
