"""Run-file profiles: tabulated time profiles (a measured waveform as data), inline or CSV."""

import math

import numpy as np
import pytest

from valvepetsc import config

SLAB = open("runs/slab_contact.toml").read()
SIN = 'u1 = { amplitude = "0.2 m/s", time = "sin", period = "1 s" }'


def load_with(tmp_path, u1: str, csv: str | None = None) -> config.Run:
    f = tmp_path / "case.toml"
    f.write_text(SLAB.replace(SIN, u1))
    if csv is not None:
        (tmp_path / "inflow.csv").write_text(csv)
    return config.load(f)


def inlet(run: config.Run) -> config.Profile:
    return next(b.u1 for b in run.bcs if b.boundary == "inlet" and b.u1 is not None)


def test_inline_table_interpolates_and_holds(tmp_path):
    p = inlet(load_with(tmp_path, 'u1 = { amplitude = "0.2 m/s", time = "table", table = [[0, 0], [0.5, 1], [1, 0.5]] }'))
    assert p.amplitude == 0.2
    assert [p.time_factor(t) for t in (0.0, 0.25, 0.5, 0.75, 1.0, 2.0, -1.0)] == [0, 0.5, 1, 0.75, 0.5, 0.5, 0]


def test_periodic_csv_table_is_the_sine_it_samples(tmp_path):
    """A sine sampled at 1001 points in a CSV next to the run file, periodic: the factor
    equals sin(2πt/T) to the linear-interpolation error (π² Δt² / 2 with Δt = 1e-3: 4.9e-6),
    over several periods and before the first sample."""
    ts = np.linspace(0.0, 1.0, 1001)
    csv = "# t [s], factor\nt,factor\n" + "".join(f"{t!r},{math.sin(2 * math.pi * t)!r}\n" for t in ts)
    p = inlet(load_with(tmp_path, 'u1 = { amplitude = "0.2 m/s", time = "table", table = "inflow.csv", periodic = true }', csv))
    t = np.linspace(-0.7, 3.3, 397)
    err = max(abs(p.time_factor(x) - math.sin(2 * math.pi * x)) for x in t)
    assert err <= 0.5 * (2 * math.pi * 1e-3) ** 2 / 4 * 1.01 + 1e-12


@pytest.mark.parametrize("table, message", [
    ("[[0, 0]]", "at least two [t, factor] pairs"),
    ("[[0, 0], [0, 1]]", "times must increase strictly"),
    ("[[0, 0], [1, true]]", "at least two"),
    ('"../elsewhere.csv"', "must lie next to the run file"),
    ('"/tmp/elsewhere.csv"', "must lie next to the run file"),
    ('"missing.csv"', "table file not found"),
])
def test_bad_tables(tmp_path, table, message):
    with pytest.raises(config.ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        load_with(tmp_path, f'u1 = {{ amplitude = "0.2 m/s", time = "table", table = {table} }}')


def test_bad_csv_row_names_its_line(tmp_path):
    with pytest.raises(config.ConfigError, match=r"inflow.csv:3: expected two numbers"):
        load_with(tmp_path, 'u1 = { amplitude = "0.2 m/s", time = "table", table = "inflow.csv" }',
                  "t,factor\n0,0\n0.5,fast\n1,1\n")


TABLE = 'u1 = { amplitude = "0.2 m/s", time = "table", table = "inflow.csv", periodic = true }'


@pytest.mark.parametrize("csv", [
    "0,0\n0.3,1\n1,0\n",                          # no header
    "\ufeff0,0\n0.3,1\n1,0\n",                    # a byte-order mark (a spreadsheet's "CSV UTF-8")
    "\ufefft [s],factor\n0,0\n0.3,1\n1,0\n",      # BOM and header
    "# from the scanner\nt,factor\n\n0,0\n\n0.3,1\n1,0\n\n",  # comment, header, blank lines
    "t,factor,\n0,0,\n0.3,1,\n1,0,\n",               # trailing commas
    " 0 , 0 \r\n0.3,1\r\n1,0\r\n",                   # spaces, CRLF
])
def test_csv_tables_keep_every_row(tmp_path, csv):
    """The rows 0,0 / 0.3,1 / 1,0 (periodic) in every accepted spelling: the first row is
    data, not a header (the issue's case: it was dropped, leaving a 0.7 s period with
    factor 0.43 at t = 0)."""
    f = tmp_path / "inflow.csv"
    f.write_bytes(csv.encode("utf-8"))
    p = inlet(load_with(tmp_path, TABLE))
    assert p.table == ((0.0, 0.0), (0.3, 1.0), (1.0, 0.0))
    assert p.time_factor(0.0) == 0.0 and p.time_factor(1.3) == pytest.approx(1.0, abs=1e-15)  # the period is 1 s


@pytest.mark.parametrize("csv, message", [
    ("0,0\nt,factor\n1,0\n", "inflow.csv:2: expected two numbers"),        # a header after the data
    ("0,O\n0.3,1\n1,0\n", "inflow.csv:1: expected two numbers"),           # a typo in row 1
    ("0;0\n0.3;1\n1;0\n", "inflow.csv:1: expected two numbers"),           # another separator
    ("0,0,\n0.3,1,2\n1,0\n", "inflow.csv:2: expected two numbers"),        # three columns
    ("0,\n0.3,1\n1,0\n", "inflow.csv:1: expected two numbers"),            # a missing value
    ("time\n0,0\n1,0\n", "inflow.csv:1: a header names two columns"),
    ("t,factor\n0,0\n0.3,nan\n1,0\n", "inflow.csv:3: the numbers must be finite"),
    ("0,0\n0.3,1\n0.3,0\n", r"inflow.csv:3: the times must increase strictly \(0.3 after 0.3\)"),
    ("t,factor\n", "at least two"),
])
def test_bad_csv_tables_name_their_line(tmp_path, csv, message):
    (tmp_path / "inflow.csv").write_text(csv)
    with pytest.raises(config.ConfigError, match=message):
        load_with(tmp_path, TABLE)


@pytest.mark.parametrize("data, message", [
    ("t,factor\n0,0\n1,1\n".encode("utf-16"), "inflow.csv: UTF-16 text; save it as UTF-8"),
    ("# débit\n0,0\n1,1\n".encode("latin-1"), r"inflow.csv:1: not UTF-8 \(byte 0xe9\)"),
])
def test_tables_that_are_not_utf8(tmp_path, data, message):
    (tmp_path / "inflow.csv").write_bytes(data)
    with pytest.raises(config.ConfigError, match=message):
        load_with(tmp_path, TABLE)


def test_run_file_encodings(tmp_path):
    """A run file with a byte-order mark reads as without; Latin-1 or UTF-16 is one error
    naming the file (and the line)."""
    f = tmp_path / "case.toml"
    f.write_bytes(b"\xef\xbb\xbf" + SLAB.encode())
    assert config.load(f).leaflets == write(tmp_path, SLAB).leaflets
    f.write_bytes(SLAB.replace("# ", "# é ", 1).encode("latin-1"))
    with pytest.raises(config.ConfigError, match=r"case.toml:1: not UTF-8"):
        config.load(f)
    f.write_bytes(SLAB.encode("utf-16"))
    with pytest.raises(config.ConfigError, match="case.toml: UTF-16 text"):
        config.load(f)


def test_whole_number_of_steps(tmp_path):
    """``t_end`` a whole number of steps ``dt`` (a flow run stopped a step short; an FSI
    run with t_end < dt took one shortened step without a word)."""
    for t_end in ('"0.5 ms"', '"1.0005 s"'):
        with pytest.raises(config.ConfigError, match="t_end: must be a whole number of steps dt"):
            write(tmp_path, SLAB.replace('t_end = "1 s"', f"t_end = {t_end}"))


def test_periodic_is_only_a_table_key(tmp_path):
    with pytest.raises(config.ConfigError, match="unknown key 'periodic'"):
        load_with(tmp_path, 'u1 = { amplitude = "0.2 m/s", time = "sin", periodic = true }')


def write(tmp_path, text: str) -> config.Run:
    f = tmp_path / "case.toml"
    f.write_text(text)
    return config.load(f)


def test_fsi_time_scheme(tmp_path):
    """The FSI step is backward Euler (§4.5) unless ``scheme = "bdf2"``; another scheme is
    an error, not ignored."""
    assert write(tmp_path, SLAB).time.scheme == "euler"
    assert write(tmp_path, SLAB.replace('dt = "1e-3 s"', 'dt = "1e-3 s"\nscheme = "bdf2"')).time.scheme == "bdf2"
    with pytest.raises(config.ConfigError, match="scheme: 'rk4' is not one of euler, bdf2"):
        write(tmp_path, SLAB.replace('dt = "1e-3 s"', 'dt = "1e-3 s"\nscheme = "rk4"'))


STRAIGHT = SLAB[SLAB.index("[solid]"):SLAB.index("[contact]")]


def test_old_solid_table_is_one_leaflet(tmp_path):
    (leaflet,) = write(tmp_path, SLAB).leaflets
    assert (leaflet.shape, leaflet.attach, leaflet.tip, leaflet.contact_parts) == \
        ("straight", (0.1, 0.02), (0.09, 0.001), ("right",))


def test_leaflet_tables(tmp_path):
    """``[[solid]]`` tables: each its own shape, G and muscle; the old top-level [muscle]
    goes only with a single [solid]."""
    second = ('[[solid]]\nG = "2 MPa"\ncentreline = [["15 cm", "2 cm"], ["14.5 cm", "1 cm"], ["14 cm", "0.1 cm"]]\n'
              'thickness = "0.05 cm"\n[solid.muscle]\nA = ["17 cm", "2 cm"]\nstop = "19 cm"\n')
    run = write(tmp_path, SLAB.replace(STRAIGHT, STRAIGHT.replace("[solid]", "[[solid]]") + second))
    a, b = run.leaflets
    assert (a.shape, a.muscle, b.shape, b.material.G, b.muscle.stop) == ("straight", None, "centreline", 2e6, 0.19)
    assert b.centreline[1] == pytest.approx((0.145, 0.01))
    with pytest.raises(config.ConfigError, match=r"with \[\[solid\]\], give each leaflet's muscle"):
        write(tmp_path, SLAB.replace(STRAIGHT, STRAIGHT.replace("[solid]", "[[solid]]") + second)
              + '[muscle]\nA = ["9 cm", "1 cm"]\nstop = "11 cm"\n')


ATTACH_TIP = ('attach = ["10 cm", "2 cm"]      # reading: 10 cm downstream of the inlet (long inlet part)\n'
              'tip = ["9 cm", "0.1 cm"]')


@pytest.mark.parametrize("shape, message", [
    ("", "give the shape by exactly one of 'attach'/'tip' .straight., 'centreline' or 'mesh'$"),
    (ATTACH_TIP + '\ncentreline = [["10 cm", "2 cm"], ["9 cm", "0.1 cm"]]', "not straight and centreline"),
    ('centreline = [["10 cm", "2 cm"]]', "at least two points"),
    ('centreline = [["10 cm", "2 cm"], ["10 cm", "2 cm"]]', "two consecutive points coincide"),
])
def test_bad_leaflet_shape(tmp_path, shape, message):
    assert ATTACH_TIP in SLAB
    with pytest.raises(config.ConfigError, match=message):
        write(tmp_path, SLAB.replace(ATTACH_TIP, shape))


def test_contact_clearance(tmp_path):
    """``[contact] clearance``: a length (µm as ``um``), ≥ 0, and only with a contact wall."""
    wall = 'wall = "axis"'
    assert write(tmp_path, SLAB.replace(wall, f'{wall}\nclearance = "10 um"')).contact.clearance == pytest.approx(1e-5)
    assert write(tmp_path, SLAB).contact.clearance == 0.0
    for table, message in ((f'{wall}\nclearance = "-1 um"', "contact.clearance: must be ≥ 0"),
                           (f'{wall}\nclearance = "1 nm"', "unknown unit 'nm' for a length"),
                           ('clearance = "1 um"', "contact.clearance: needs a contact wall")):
        with pytest.raises(config.ConfigError, match=message):
            write(tmp_path, SLAB.replace(wall, table))


SLAB_G = 'G = "1.2 MPa"           # Table 2'


def test_leaflet_material_table(tmp_path):
    """``[solid.material]`` (issue 25): the law and its keys; ``G`` alone stays Eq. 6's law;
    ``rho`` a leaflet's density (default 0)."""
    from valvepetsc.materials import Fibre, NeoHookean

    assert SLAB_G in SLAB
    (a,) = write(tmp_path, SLAB).leaflets
    assert a.material == NeoHookean(1.2e6) and a.rho == 0.0
    table = ('rho = "1.1 g/cm^3"\n[solid.material]\nlaw = "fibre"\nG = "34.8 kPa"\nk1 = "31.3 kPa"\nk2 = 55.93\n'
             'angle = "0.5 rad"\nfamilies = 2\nform = "energy"\ndelta = 1e-3\n')
    (b,) = write(tmp_path, SLAB.replace(SLAB_G, "").replace("[contact]", table + "\n[contact]")).leaflets
    assert b.material == Fibre(34.8e3, 31.3e3, 55.93, 0.5, 2, "energy", 1e-3) and b.rho == pytest.approx(1100.0)
    assert b.material.scale == pytest.approx(66.1e3)
    for text, message in (
            (SLAB.replace("[contact]", '[solid.material]\nG = "1 MPa"\n[contact]'), "give G in its material table"),
            (SLAB.replace(SLAB_G, "").replace("[contact]", '[solid.material]\nlaw = "fibre"\nG = 1e6\n[contact]'),
             r"solid.material: missing key 'k1'"),
            (SLAB.replace(SLAB_G, "").replace("[contact]", '[solid.material]\nG = 1e6\nk1 = 1\n[contact]'),
             r"solid.material: unknown key 'k1'"),
            (SLAB.replace(SLAB_G, "").replace("[contact]", '[solid.material]\nG = 1e6\nform = "pk2"\n[contact]'),
             r"solid.material.form: 'pk2' is not one of cauchy, energy"),
            (SLAB.replace(SLAB_G, SLAB_G + '\nrho = "-1 kg/m^3"'), r"solid.rho: must be ≥ 0")):
        with pytest.raises(config.ConfigError, match=message):
            write(tmp_path, text)


def test_wall_tables_and_wave_outlets(tmp_path):
    """``[[wall]]`` in SI, the matched resistance, a Windkessel, the pulse profile."""
    text = open("runs/pressure_wave.toml").read()
    run = config.load("runs/pressure_wave.toml")
    (w,) = run.walls
    assert (w.part, w.E, w.nu, w.thickness, w.rho, w.R, w.tension, w.damping) == \
        ("wall", 0.75e5, 0.5, 1e-3, 1100.0, None, 0.0, 0.0)
    assert w.stations == ((0.015, 0.005), (0.03, 0.005), (0.045, 0.005))
    out = next(b for b in run.bcs if b.boundary == "outlet")
    assert (out.kind, out.R) == ("resistance", None)
    p = next(b for b in run.bcs if b.boundary == "inlet").p
    assert [p.time_factor(t) for t in (0.0, 2.5e-3, 5e-3, 6e-3)] == pytest.approx([0.0, 1.0, 0.0, 0.0])
    f = tmp_path / "wk.toml"
    f.write_text(text.replace('R = "matched"', 'type = "windkessel"\nR = "8e5 Pa s/m^2"\nR_d = "1e7 Pa s/m^2"\n'
                              'C = "1e-10 m^2/Pa"').replace('type = "resistance"\n', "")
                 .replace('rho = "1100 kg/m^3"', 'rho = "1.1 g/cm^3"\ntension = "2 N/m"\ndamping = "1 ms"'))
    run = config.load(f)
    out = next(b for b in run.bcs if b.boundary == "outlet")
    assert (out.kind, out.R, out.R_d, out.C) == ("windkessel", 8e5, 1e7, 1e-10)
    (w,) = run.walls
    assert (w.rho, w.tension, w.damping) == (1100.0, 2.0, 1e-3)
    f.write_text(text.replace('experiment = "fluid"', 'experiment = "fsi"'))
    with pytest.raises(config.ConfigError, match="fluid runs"):
        config.load(f)


def test_centreline_from_a_csv_file_next_to_the_run_file(tmp_path):
    """A leaflet's centre-line as a CSV of points (x, y in m, a header and comments skipped)
    is the same leaflet as the inline list; a bad row names its line."""
    text = open("runs/curved_leaflet.toml").read()
    inline = config.load("runs/curved_leaflet.toml").leaflets[0].centreline
    start = text.index("centreline = [")
    end = text.index("]]", start) + 2
    f = tmp_path / "case.toml"
    f.write_text(text[:start] + 'centreline = "valve.csv"' + text[end:])
    (tmp_path / "valve.csv").write_text("# my valve\nx,y\n" + "".join(f"{x!r}, {y!r}\n" for x, y in inline))
    assert config.load(f).leaflets[0].centreline == inline
    (tmp_path / "valve.csv").write_text("x,y\n0.1, 0.02\n0.09, wide\n")
    with pytest.raises(config.ConfigError, match=r"valve.csv:3: expected two numbers 'x, y'"):
        config.load(f)
