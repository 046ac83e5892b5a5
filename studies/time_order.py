"""Which part of 5.1's coupled step sets its order in Δt (issue 28): BDF2's global error
from rest at t = T against a finer reference, for the pieces of the step one at a time.

    .venv/bin/python studies/time_order.py [--parts fluid,frozen,full,keep] [--T 0.016]
        [--steps 2e-3,1e-3,5e-4,2.5e-4,1.25e-4] [--ref 6.25e-5]

``runs/slab_contact.toml`` with ``scheme = "bdf2"`` from rest (the first step backward
Euler) to T, before contact, at each Δt of ``--steps`` and at ``--ref``; three parts:

- ``fluid``: the fluid alone (``[cutcell] coupling = false``) on the mesh of t = 0, kept as
  in ``frozen``: the leaflet stays, but to round-off only, and a cut along a curve moved by
  1e-14 m may differ (a flicker, ``docs/time-steps.md``); BDF2 for Navier–Stokes on a fixed
  cut mesh.
- ``frozen``: the coupled step on the mesh of t = 0, never re-cut: after every step
  (``after_step``) the state's velocity is put back on that mesh unmapped, with no grid
  velocity.  The coupling then ties the fixed γ^f to the leaflet's material points.
- ``full``: the step as it is (§4.6: M* cut along γ^s(xⁿ), u mapped to M** after it).
- ``keep``: the full step with ``[cutcell] chords = "keep"`` (the cut no longer flickers).

Errors at T: the leaflet's configuration (rms over its nodes / its size, the unit of the
error-controlled steps' estimate), the tip's path (rms over the coarsest Δt's step ends in
(0, T], the same unit; less subject to the phase of an oscillation at T), the fluid velocity (rms over the P2+ nodes / the inflow
amplitude; ``fluid`` and ``frozen`` only, where every Δt has the same mesh), the velocity at
the two probes (the same unit; every part) and Δp; each with its observed order between
successive Δt.  Runs in ``out/time_order``.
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

from valvepetsc import config, stepsize  # noqa: E402
from valvepetsc.timestepping import FSISimulation  # noqa: E402

OUT = Path("out/time_order")
PARTS = ("fluid", "frozen", "full", "keep")


def frozen(sim: FSISimulation):
    """An ``after_step`` hook that keeps ``sim`` on its present adapted mesh: the step's
    velocity back on it (the mesh the step was solved on), unmapped, with its rate and no
    grid velocity."""
    mesh, last = sim.adapted, {"u": sim.state.u}

    def keep(solved, row):
        u = solved.step.fluid.velocity(solved.x).copy()
        sim.state = replace(sim.state, u=u, du=(u - last["u"]) / row["dt"], u_grid=np.zeros_like(u))
        sim.adapted = mesh
        last["u"] = u

    return keep


def final(part: str, dt: float, T: float) -> dict:
    """The state at T of one run of ``part`` with steps ``dt``."""
    run = config.load("runs/slab_contact.toml")
    run = replace(run, snapshots=(), output=OUT / part / f"dt{dt:g}",
                  time=replace(run.time, scheme="bdf2", dt=dt, t_end=T, save_every=None),
                  cutcell=replace(run.cutcell, coupling=part != "fluid", chords="keep" if part == "keep" else "cut"))
    sim = FSISimulation(run, MPI.COMM_WORLD, verbose=False)
    rows = sim.run(after_step=frozen(sim) if part in ("fluid", "frozen") else None)
    row = rows[-1]
    probes = [row[f"u{c}_{p}"] for p in run.probes for c in "xy"]
    tips = {round(r["t"] / dt): np.array([r["tip_x"], r["tip_y"]]) for r in rows}  # by step number
    return {"xs": sim.state.xs, "u": sim.state.u, "probes": np.array(probes), "dp": row["dp"], "size": sim.size,
            "dt": dt, "tips": tips,
            "U": max(abs(bc.u1.amplitude) for bc in run.bcs if bc.u1 is not None and bc.u1.amplitude)}


def table(part: str, hs: list[float], runs: list[dict], ref: dict) -> None:
    """Print the errors of ``runs`` (steps ``hs``) against ``ref`` and their orders."""
    same_mesh = part in ("fluid", "frozen")
    def path(r):  # the tip over time: rms at the coarsest run's step ends, / the leaflet's size
        n = round(hs[0] / r["dt"]), round(hs[0] / ref["dt"])
        k = [i for i in runs[0]["tips"]]
        return stepsize.rms(np.array([r["tips"][i * n[0]] - ref["tips"][i * n[1]] for i in k]), ref["size"])

    cols = {"x": lambda r: stepsize.rms(r["xs"] - ref["xs"], ref["size"]), "tip(t)": path,
            "u": (lambda r: stepsize.rms(r["u"] - ref["u"], ref["U"])) if same_mesh else None,
            "probes": lambda r: stepsize.rms(r["probes"] - ref["probes"], ref["U"]),
            "dp (Pa)": lambda r: abs(r["dp"] - ref["dp"])}
    cols = {k: f for k, f in cols.items() if f is not None}
    err = {k: [f(r) for r in runs] for k, f in cols.items()}
    print(f"\n{part}: errors at T against dt = {ref['dt'] * 1e3:g} ms, observed orders")
    print(f"{'dt (ms)':>8s}" + "".join(f" {k:>11s} {'order':>6s}" for k in cols))
    for i, h in enumerate(hs):
        line = f"{h * 1e3:8.4g}"
        for k in cols:
            o = f"{np.log(err[k][i - 1] / err[k][i]) / np.log(hs[i - 1] / h):6.2f}" if i else ""
            line += f" {err[k][i]:11.3e} {o:>6s}"
        print(line)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", default=",".join(PARTS))
    ap.add_argument("--T", type=float, default=0.016)
    ap.add_argument("--steps", default="2e-3,1e-3,5e-4,2.5e-4,1.25e-4")
    ap.add_argument("--ref", type=float, default=6.25e-5)
    a = ap.parse_args()
    hs = [float(s) for s in a.steps.split(",")]
    for part in a.parts.split(","):
        if part not in PARTS:
            ap.error(f"--parts: '{part}' is none of {', '.join(PARTS)}")
        ref = {**final(part, a.ref, a.T), "dt": a.ref}
        table(part, hs, [final(part, h, a.T) for h in hs], ref)


if __name__ == "__main__":
    main()
