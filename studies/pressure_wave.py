"""The pressure-wave benchmark (issue 27, acceptance 2): ``runs/pressure_wave.toml`` on a
sequence of meshes and time steps, its first peak and trough of the wall displacement at
x = 1.5, 3 and 4.5 cm against the linear inviscid reference
(``studies/pressure_wave_reference.py``).

    .venv/bin/python studies/pressure_wave.py [--only linear|physical|nonlinear] [--quick]

Groups (every run BDF2, the outlet's resistance matched):

``linear``     p0 = 10 Pa (η/R ≈ 5e-4: linear), the viscosity η/100 = 3.5e-5 Pa s: the
               element size h = 1, 0.5, 0.25 mm at Δt = 0.1 ms and Δt = 0.2, 0.1,
               0.05 ms at h = 0.5 mm, each against the reference (time within 1 %, peak
               within 3 %, trough within 5 %) and the two finest of each sequence against
               each other (within 1 %);
``physical``   p0 = 10 Pa at the physical η = 3.5e-3 Pa s, the wall's boundary layer
               (0.08 mm at 200 Hz) resolved: h = 0.5 mm with 0.05 and 0.025 mm at the wall;
               the attenuation against the reference quoted;
``nonlinear``  p0 = 1333 Pa (10 mmHg, η/R ≈ 7 %) and 10 Pa at the physical η on the uniform
               0.5 mm mesh, both with the inlet's backflow stabilisation (β = 1): η/p0 of
               the one against the other's.  (Without it Newton fails at 1.6–2.8 ms with
               p0 = 1333 Pa: the traction inlet lets kinetic energy in, and the velocity at
               the inlet next to the wall's fixed end grows tenfold within 0.4 ms; docs/walls.md.)

Each run writes its own folder under ``out/pressure_wave_study/``; a finished run is not
run again (delete its folder to redo it).  ``--quick`` runs the coarsest case of each group
only.  The table goes to ``out/pressure_wave_study/report.txt``.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import petsc4py

petsc4py.init(sys.argv[:1])
from mpi4py import MPI  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
import pressure_wave_reference as ref  # noqa: E402

from valvepetsc import config  # noqa: E402
from valvepetsc.flow import FlowSimulation  # noqa: E402

OUT = Path("out/pressure_wave_study")
ETA = 3.5e-3  # the benchmark's viscosity (Pa s)
STATIONS = (0.015, 0.03, 0.045)
TOL = {"t": 0.01, "peak": 0.03, "trough": 0.05}  # the bounds against the reference


def case(name: str, h: float, dt: float, eta: float, p0: float, h_wall: float | None,
         backflow: bool = False) -> config.Run:
    """``runs/pressure_wave.toml`` with element size ``h`` (``h_wall`` at the wall), step
    ``dt``, viscosity ``eta`` and pulse amplitude ``p0``; with ``backflow`` the inlet's
    backflow stabilisation (β = 1) too."""
    run = config.load("runs/pressure_wave.toml")
    params = {**run.mesh.params, "h": h, **({"h_wall": h_wall} if h_wall else {})}
    out = OUT / name
    bcs = tuple(replace(b, p=replace(b.p, amplitude=p0)) if b.kind == "pressure" else b for b in run.bcs)
    bcs += (config.BC("inlet", "backflow", beta=1.0),) if backflow else ()
    return replace(run, name=name, mesh=replace(run.mesh, file=out / "mesh.msh", params=params),
                   fluid=replace(run.fluid, eta=eta), time=replace(run.time, dt=dt, save_every=10 ** 6),
                   bcs=bcs, output=out)


def history(run: config.Run) -> dict:
    """The run's history (run first unless it finished): t and η/p0 at the stations."""
    f = run.output / "history.csv"
    done = run.output / "results.json"
    if not done.is_file():
        FlowSimulation(run, MPI.COMM_WORLD).run()
    d = np.genfromtxt(f, delimiter=",", names=True)
    p0 = next(b.p.amplitude for b in run.bcs if b.kind == "pressure")
    t = np.concatenate([[0.0], d["t"]])
    return {"t": t, "eta": [np.concatenate([[0.0], d[f"eta_wall_{i + 1}"]]) / p0 for i in range(len(STATIONS))],
            "balance": float(__import__("json").loads(done.read_text())["volume_balance"])}


def extrema(h: dict) -> np.ndarray:
    """(stations, 4): t and η/p0 of the first peak and of the first trough after it."""
    return np.array([ref.extrema(h["t"], e) for e in h["eta"]])


def compare(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Relative differences (stations, 4) of ``a`` against ``b``."""
    return a / b - 1.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", choices=("linear", "physical", "nonlinear"), default=None)
    ap.add_argument("--quick", action="store_true", help="the coarsest case of each group only")
    a = ap.parse_args(argv)
    ch = ref.Channel()
    t, eta, _, _ = ref.synthesize(ch, np.array(STATIONS))
    exact = np.array([ref.extrema(t, eta[:, i]) for i in range(len(STATIONS))])  # per unit p0
    lines = [f"reference (linear, inviscid): per station t_peak, eta_peak k/p0, t_trough, eta_trough k/p0"]
    for x, e in zip(STATIONS, exact):
        lines.append(f"  x = {x * 100:.1f} cm: {e[0] * 1e3:.4f} ms {e[1] * ch.k:.5f}  {e[2] * 1e3:.4f} ms {e[3] * ch.k:.5f}")
    # per case: name, h, Δt, h at the wall (None: h), p0
    groups = {
        "linear": [("h", [(f"lin_h{h * 1e3:g}mm_dt0.1ms", h, 1e-4, None, 10.0) for h in (1e-3, 5e-4, 2.5e-4)]),
                   ("dt", [(f"lin_h0.5mm_dt{dt * 1e3:g}ms", 5e-4, dt, None, 10.0) for dt in (2e-4, 1e-4, 5e-5)])],
        "physical": [("h_wall", [(f"phys_hw{hw * 1e3:g}mm", 5e-4, 1e-4, hw, 10.0) for hw in (5e-5, 2.5e-5)])],
        "nonlinear": [("p0", [("phys_h0.5mm_bf", 5e-4, 1e-4, None, 10.0),
                              ("nonlin_h0.5mm_bf", 5e-4, 1e-4, None, 1333.0)])],
    }
    ok = True
    for g, seqs in groups.items():
        if a.only and g != a.only:
            continue
        eta_g = ETA / 100 if g == "linear" else ETA
        for label, seq in seqs:
            seq = seq[:1] if a.quick else seq
            res = []
            for name, h, dt, hw, p0 in seq:
                run = case(name, h, dt, eta_g, p0, hw, backflow=g == "nonlinear")
                hist = history(run)
                ex = extrema(hist)
                res.append(ex)
                err = compare(ex, exact)
                lines.append(f"{name}: volume balance {hist['balance']:.1e}")
                for x, e, r in zip(STATIONS, ex, err):
                    lines.append(f"  x = {x * 100:.1f} cm: peak {e[0] * 1e3:.4f} ms ({r[0]:+.2%}) {e[1] * ch.k:.5f} "
                                 f"({r[1]:+.2%}), trough {e[2] * 1e3:.4f} ms ({r[2]:+.2%}) {e[3] * ch.k:.5f} ({r[3]:+.2%})")
                if g == "linear":
                    bad = (np.abs(err[:, [0, 2]]) > TOL["t"]).any() or (np.abs(err[:, 1]) > TOL["peak"]).any() \
                        or (np.abs(err[:, 3]) > TOL["trough"]).any()
                    lines.append("  within the issue's bounds" if not bad else "  OUTSIDE the issue's bounds")
                    ok &= not bad or (name, h, dt, hw, p0) != seq[-1]  # the finest of a sequence must be
            if len(res) >= 2 and g != "nonlinear":
                d = np.abs(compare(res[-2], res[-1])).max()
                lines.append(f"{g} {label}: the two finest differ by at most {d:.3%}"
                             + ("" if d <= 0.01 else " (MORE than 1 %)"))
                ok &= bool(d <= 0.01) or g != "linear"
            if g == "nonlinear" and len(res) == 2:
                d = compare(res[1], res[0])
                lines.append("p0 = 1333 Pa against p0 = 10 Pa (eta/p0): " + "; ".join(
                    f"x = {x * 100:.1f} cm: peak t {r[0]:+.2%} value {r[1]:+.2%}, trough t {r[2]:+.2%} value {r[3]:+.2%}"
                    for x, r in zip(STATIONS, d)))
    if MPI.COMM_WORLD.rank == 0:
        OUT.mkdir(parents=True, exist_ok=True)
        (OUT / "report.txt").write_text("\n".join(lines) + "\n")
        print("\n".join(lines))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
