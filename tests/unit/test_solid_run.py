"""The ``solid`` experiment (``runs/solid_demo.toml``, ``make solid-demo``): the run file
loads through :func:`valvepetsc.config.load`, a short run writes XDMF + HDF5 and a
results.json whose numbers match independent references (the same problem along another
load path; a propped cantilever against Euler–Bernoulli), and bad input is one line on
stderr with exit status 2."""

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
from valvepetsc.solid import quasi_static
from valvepetsc.solid_run import build_problem, load_factors

RUN = Path(__file__).resolve().parents[2] / "runs" / "solid_demo.toml"
BASE = RUN.read_text()


def test_demo_run_file_loads_to_the_paper_mesh():
    run = config.load(RUN)
    case = run.solid_case
    assert run.experiment == "solid" and run.mesh is None and run.fluid is None
    assert case.material.G == 1.2e6 and case.shape.thickness == pytest.approx(5e-4, rel=1e-15)
    assert case.shape.p1 == pytest.approx((-0.01, 0.001), rel=1e-15)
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
    """5 load steps up and 5 down: the XDMF series, the contact force and the return to
    the reference shape, and results.json's full-load contact force and tip displacement
    against the same problem solved along another load path (40 steps up, straight
    through :func:`quasi_static`): a hyperelastic solid with frictionless contact has one
    equilibrium per load, whatever the path.  Bounds: 1e-8 of λ, the Newton stop
    (snes_atol = 1e-13 G diam ≈ 2.6e-9 N/m) over λ ≈ 0.36 N/m; 1e-10 of the leaflet
    length for the tip (measured: 6e-14 of λ, 1e-16 m)."""
    run = config.load(RUN)
    run = replace(run, output=tmp_path / "out", solid_case=replace(run.solid_case, up=5, down=5))
    simulation(run).run()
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
    assert saved["steps"][4]["factor"] == 1.0
    # the reference: full load reached in 40 steps
    problem = build_problem(run.solid_case)
    ref = quasi_static(problem, load_factors(40))[-1]
    tip = problem.mesh.boundary_nodes("tip")
    ref_tip = float(np.linalg.norm(ref.x[tip] - problem.mesh.X[tip], axis=1).max())
    ref_lam = float(max(lm.max() for lm in ref.lam))
    length = float(np.linalg.norm(np.ptp(problem.mesh.X, axis=0)))
    print(f"\nfull load: max λ {saved['steps'][4]['max_lambda']:.10g} N/m in 5 steps, "
          f"{ref_lam:.10g} in 40; tip displacement {saved['steps'][4]['max_tip_displacement']:.10g} m, "
          f"{ref_tip:.10g}")
    assert saved["steps"][4]["max_lambda"] == pytest.approx(ref_lam, rel=1e-8)
    assert saved["max_lambda"] == pytest.approx(ref_lam, rel=1e-8)  # the peak is at full load
    assert abs(saved["steps"][4]["max_tip_displacement"] - ref_tip) <= 1e-10 * length


# A propped cantilever through a run file: a horizontal strip with the demo's section and
# mesh (L = 2 cm, t = 0.05 cm, G = 1.2 MPa, E'I = 4 G t³/12 = 5e-5 N m, 2 × 20 Q2),
# clamped at x = 0, a uniform pressure q on its top whose free tip deflection
# q L⁴/(8 E'I) is w = 1e-3 L (small deflections), a rigid line a gap g = w/4 under its
# lower side.  Euler–Bernoulli: only
# the tip touches (g > w/9) and carries R = 3qL/8 − 3E'I g/L³ = 9qL/32.
PROPPED_L, PROPPED_T, PROPPED_G = 0.02, 5e-4, 1.2e6
PROPPED_EI = 4 * PROPPED_G * PROPPED_T**3 / 12
PROPPED_W = 1e-3 * PROPPED_L
PROPPED_Q = 8 * PROPPED_EI * PROPPED_W / PROPPED_L**4
PROPPED = f"""
experiment = "solid"
[mesh]
p0 = [0.0, 0.0]
p1 = [{PROPPED_L}, 0.0]
thickness = {PROPPED_T}
n_along = 20
n_across = 2
side = "left"
[material]
G = {PROPPED_G}
[[clamp]]
parts = ["attachment"]
[[pressure]]
part = "left"
value = {PROPPED_Q}
[[contact]]
parts = ["right"]
body = {{ type = "line", p0 = [0.0, {-PROPPED_W / 4}], p1 = [1.0, {-PROPPED_W / 4}], side = "left" }}
[steps]
up = 1
down = 1
[output]
dir = "out"
"""


def test_propped_cantilever_contact_force_is_euler_bernoulli(tmp_path):
    """results.json of the propped cantilever above: at full load one active node (the
    tip) carrying R = 9qL/32 within 2 % (the bound test_solid's 20 × 2 cantilevers hold
    against Euler–Bernoulli, which neglects shear and the clamped face; measured −1.0 %),
    and no contact once unloaded."""
    f = tmp_path / "propped.toml"
    f.write_text(PROPPED)
    run = replace(config.load(f), output=tmp_path / "out")
    simulation(run).run()
    saved = json.loads((tmp_path / "out" / "results.json").read_text())
    full, unloaded = saved["steps"]
    R = 9 * PROPPED_Q * PROPPED_L / 32
    print(f"\npropped cantilever: λ_tip / R_EB - 1 = {full['max_lambda'] / R - 1:+.4f}, "
          f"active {full['active']}")
    assert full["factor"] == 1.0 and full["active"] == [1]
    assert full["max_lambda"] == pytest.approx(R, rel=0.02)
    assert unloaded["active"] == [0] and unloaded["max_lambda"] <= 1e-10 * R


FIBRE = 'law = "fibre"\nG = "1.2 MPa"\nk1 = "1 MPa"\nk2 = 2.0\nangle = "20 deg"\nfamilies = 2'
#: the solid experiment on a gmsh file (written by :func:`write_block`)
FILE_RUN = """
experiment = "solid"
[mesh]
file = "leaflet.msh"
[material]
G = 1.0
[[clamp]]
parts = ["left"]
[[traction]]
part = "right"
value = [0.0, 0.01]
[output]
dir = "out"
"""


def write_block(path, vectors, count=None):
    """A 4 × 2 block [0, 2] × [0, 0.5] of 9-node quads (gmsh, parts left/right/bottom/top) with
    the direction view 'fibre': ``vectors(centres)`` per quad, on the first ``count`` quads
    only if given.  Returns the quads' centres in the file's order."""
    import gmsh

    gmsh.initialize(["", "-v", "0"], readConfigFiles=False)
    try:
        gmsh.model.add("block")
        pts = [gmsh.model.geo.addPoint(x, y, 0) for x, y in ((0, 0), (2, 0), (2, 0.5), (0, 0.5))]
        lines = [gmsh.model.geo.addLine(pts[i], pts[(i + 1) % 4]) for i in range(4)]
        surface = gmsh.model.geo.addPlaneSurface([gmsh.model.geo.addCurveLoop(lines)])
        gmsh.model.geo.synchronize()
        for line, n in zip(lines, (5, 3, 5, 3)):
            gmsh.model.mesh.setTransfiniteCurve(line, n)
        gmsh.model.mesh.setTransfiniteSurface(surface)
        gmsh.model.mesh.setRecombine(2, surface)
        for name, line in zip(("bottom", "right", "top", "left"), lines):
            gmsh.model.addPhysicalGroup(1, [line], name=name)
        gmsh.model.addPhysicalGroup(2, [surface], name="solid")
        gmsh.option.setNumber("Mesh.SecondOrderIncomplete", 0)
        gmsh.model.mesh.generate(2)
        gmsh.model.mesh.setOrder(2)
        gmsh.write(str(path))
        tags, nodes = gmsh.model.mesh.getElementsByType(10)
        centres = np.array([gmsh.model.mesh.getNode(n)[0][:2] for n in nodes.reshape(-1, 9)[:, 8]])
        v = gmsh.view.add("fibre")
        keep = slice(None) if count is None else slice(count)
        data = [[a, b, 0.0] for a, b in vectors(centres)[keep]]
        gmsh.view.addModelData(v, 0, "block", "ElementData", list(tags[keep]), data)
        gmsh.option.setNumber("PostProcessing.SaveMesh", 0)  # append the view alone
        gmsh.view.write(v, str(path), append=True)
    finally:
        gmsh.finalize()
    return centres


def run_in_process(tmp_path, capsys, text) -> tuple[int, list[str]]:
    """``valvepetsc run tmp_path/case.toml`` through :func:`valvepetsc.cli.main` in this
    process (a traceback would be an exception out of it): (status, stderr's lines)."""
    from valvepetsc import cli

    f = tmp_path / "case.toml"
    f.write_text(text)
    capsys.readouterr()
    code = cli.main(["run", str(f)])
    return code, capsys.readouterr().err.strip().splitlines()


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
    "unknown body": (BASE.replace('type = "line"', 'type = "parabola"'),
                     "type: 'parabola' is not one of line, half_plane, circle"),
    "zero steps": (BASE.replace("up = 20", "up = 0"), "steps.up: must be an integer ≥ 1"),
    "output outside": (BASE.replace('dir = "out/solid_demo"', 'dir = "/tmp/elsewhere"'),
                       "the output folder must lie next to the run file"),
    # issue 25, acceptance 8
    "unknown law": (BASE.replace('G = "1.2 MPa"', 'law = "mooney"\nG = "1.2 MPa"'),
                    "material.law: 'mooney' is not one of neo-hookean, fibre"),
    "negative k1": (BASE.replace('G = "1.2 MPa"', FIBRE.replace('k1 = "1 MPa"', 'k1 = "-1 MPa"')),
                    "material.k1: must be ≥ 0, got -1000000.0"),
    "negative k2": (BASE.replace('G = "1.2 MPa"', FIBRE.replace("k2 = 2.0", "k2 = -2.0")),
                    "material.k2: must be ≥ 0, got -2.0"),
    "negative delta": (BASE.replace('G = "1.2 MPa"', FIBRE + "\ndelta = -1e-3"),
                       "material.delta: must be ≥ 0, got -0.001"),
    "three families": (BASE.replace('G = "1.2 MPa"', FIBRE.replace("families = 2", "families = 3")),
                       "material.families: must be 1 or 2, got 3"),
    "angle without unit": (BASE.replace('G = "1.2 MPa"', FIBRE.replace('angle = "20 deg"', "angle = 20")),
                           "material.angle: give the angle with its unit"),
    "probe outside the solid": (BASE + '\n[probes]\nfar = ["5 cm", "5 cm"]\n',
                                "probes.far: [0.05, 0.05] lies outside the solid"),
    "direction field of the wrong size": (FILE_RUN.replace("leaflet.msh", "short_field.msh"),
                                          "the direction field 'fibre' has 7 entries for 8 quadrilaterals"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input(tmp_path, capsys, case):
    text, message = CASES[case]
    if "short_field.msh" in text:
        write_block(tmp_path / "short_field.msh", lambda c: np.tile([1.0, 0.0], (len(c), 1)), count=7)
    code, lines = run_in_process(tmp_path, capsys, text)
    assert code == 2 and len(lines) == 1 and message in lines[0], lines
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------- any shape, probes (issue 25)
def test_cook_run_file_probe(tmp_path):
    """runs/cook.toml (a built gmsh file, named parts, a probe) on a 4 × 4 mesh in 2 load
    steps: results.json has the probe's reference point and one [ux, uy] per load step, and
    the probe, on the corner node, moves as that node does (in the XDMF series)."""
    (tmp_path / "cook.toml").write_text((RUN.parent / "cook.toml").read_text())  # its files beside it (issue 24)
    run = config.load(tmp_path / "cook.toml", {"mesh": {"file": "cook.msh", "build": "cook", "params": {"n": 4}},
                                               "steps": {"up": 2}})
    run = replace(run, output=tmp_path / "out")
    simulation(run).run()
    saved = json.loads((tmp_path / "out" / "results.json").read_text())
    corner = saved["probes"]["corner"]
    assert corner["X"] == pytest.approx([0.048, 0.06], rel=1e-15) and len(corner["u"]) == 2
    mesh = build_problem(run.solid_case).mesh
    node = int(np.argmin(np.linalg.norm(mesh.X - [0.048, 0.06], axis=1)))
    with h5py.File(tmp_path / "out" / "solid.h5") as f:
        d = [f[s]["point/displacement"][()][node, :2] for s in sorted(f)]
    assert np.abs(np.array(corner["u"]) - d).max() <= 1e-14 * np.abs(d).max()
    assert corner["u"][-1][1] > 0.004  # sheared up by the traction (4.6 mm at N = 16)


def _cantilever(angle: float, turn: float) -> str:
    """A fibre cantilever (30° to its axis) with a tip shear and a probe at its top right
    corner, the whole problem turned by ``turn`` degrees about the origin."""
    c, s = np.cos(np.radians(turn)), np.sin(np.radians(turn))

    def rot(x, y):
        return f"[{c * x - s * y!r}, {s * x + c * y!r}]"

    return f"""
experiment = "solid"
[mesh]
p0 = [0.0, 0.0]
p1 = {rot(0.05, 0.0)}
thickness = 0.01
n_along = 8
n_across = 2
[material]
law = "fibre"
G = 1e4
k1 = 2e4
k2 = 5.0
angle = "{angle + turn!r} deg"
[[clamp]]
parts = ["attachment"]
[[traction]]
part = "tip"
value = {rot(0.0, 300.0)}
[probes]
corner = {rot(0.05, 0.01)}
[steps]
up = 3
[output]
dir = "out"
"""


def test_frame_invariance(tmp_path):
    """Acceptance 3: the fibre cantilever turned by 37° (geometry, load, fibre angle, probe)
    gives the same displacement magnitude at the probe to 1e-10 (a large deflection: the
    tip moves by about a third of the length)."""
    u = {}
    for turn in (0.0, 37.0):
        f = tmp_path / f"c{turn:g}.toml"
        f.write_text(_cantilever(30.0, turn))
        run = replace(config.load(f), output=tmp_path / f"out{turn:g}")
        u[turn] = np.array(simulation(run).run()["probes"]["corner"]["u"][-1])
    a, b = (np.linalg.norm(v) for v in u.values())
    print(f"\n|u| at the probe: {a:.15g} m, turned by 37°: {b:.15g} m (relative difference {abs(a - b) / a:.1e})")
    assert a > 0.01 and abs(a - b) <= 1e-10 * a


def test_centreline_strip_and_gmsh_direction(tmp_path, monkeypatch):
    """The solid experiment's other shapes: a straight centre-line gives the p0/p1 strip's
    nodes; a gmsh file's 'fibre' view is its direction field, quad by quad."""
    monkeypatch.chdir(tmp_path)  # the mesh file beside the run file, found from there
    strip_case = config.load(RUN).solid_case
    text = RUN.read_text().replace('p0 = ["0 cm", "2 cm"]\np1 = ["-1 cm", "0.1 cm"]',
                                   'centreline = [["0 cm", "2 cm"], ["-1 cm", "0.1 cm"]]')
    text = text.replace('side = "left"       # the line p0 -> p1 is the upstream ("right") side', 'side = "left"')
    (tmp_path / "c.toml").write_text(text)
    a, b = (build_problem(c).mesh for c in (strip_case, config.load(tmp_path / "c.toml").solid_case))
    assert np.abs(a.X - b.X).max() < 1e-14 and np.array_equal(a.quads, b.quads)
    centres = write_block(tmp_path / "leaflet.msh", lambda c: np.column_stack([np.cos(c[:, 0]), np.sin(c[:, 0])]))
    (tmp_path / "f.toml").write_text(FILE_RUN)
    mesh = build_problem(config.load(tmp_path / "f.toml").solid_case).mesh
    order = [int(np.argmin(np.linalg.norm(mesh.X[mesh.quads[:, 8]] - c, axis=1))) for c in centres]
    expected = np.column_stack([np.cos(centres[:, 0]), np.sin(centres[:, 0])])
    assert sorted(order) == list(range(mesh.nc)) and np.abs(mesh.direction[order] - expected).max() < 1e-15
