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
    ('"missing.csv"', "table file not found"),
])
def test_bad_tables(tmp_path, table, message):
    with pytest.raises(config.ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        load_with(tmp_path, f'u1 = {{ amplitude = "0.2 m/s", time = "table", table = {table} }}')


def test_bad_csv_row_names_its_line(tmp_path):
    with pytest.raises(config.ConfigError, match=r"inflow.csv:3: expected two numbers"):
        load_with(tmp_path, 'u1 = { amplitude = "0.2 m/s", time = "table", table = "inflow.csv" }',
                  "t,factor\n0,0\n0.5,fast\n1,1\n")


def test_periodic_is_only_a_table_key(tmp_path):
    with pytest.raises(config.ConfigError, match="unknown key 'periodic'"):
        load_with(tmp_path, 'u1 = { amplitude = "0.2 m/s", time = "sin", periodic = true }')
