"""5.1's closing, closed phase and release with error-controlled steps against a fixed-step
BDF2 reference (issue 28, acceptance 2).

    .venv/bin/python studies/step_study.py [--runs tol=6.25e-7,tol=1.5625e-7]
        [--reference dt=6.25e-5] [--t-end 0.13] [--out out/step_study]

``runs/slab_contact.toml`` with ``scheme = "bdf2"`` to ``--t-end`` (past the release at
about 0.117 s), once per run of ``--runs`` and for the ``--reference``: ``tol=X`` is an
error-controlled run (``[time] tolerance = X``, the first step 0.25 ms, ``dt_min`` 10 µs,
``dt_max`` 5 ms, as docs/time-steps.md's table), ``dt=X`` fixed steps X.  Each run writes
its own folder under ``--out`` (history, summary); a finished run (its ``summary.json``) is
read, not run again: delete its folder to redo it.

Printed per run: steps (rejected), Newton iterations, wall time, the contact episodes, the
peak Δp and the closed-phase oscillation of Δp (rms about its 10 ms moving mean over
0.06–0.11 s, :func:`valvepetsc.post.oscillation`, and its frequency).  Then each run against
the reference and each tolerance's run against the next's (tol against tol/4): the first contact's start,
the last contact's end (ms), the peak Δp and the rms (%), each with the acceptance's bound
(0.5 ms, 1 %, 5 %) and whether it holds.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import petsc4py

petsc4py.init(sys.argv[:1])
from mpi4py import MPI  # noqa: E402

from valvepetsc import config, post  # noqa: E402
from valvepetsc.timestepping import FSISimulation  # noqa: E402

SPAN = (0.06, 0.11)  # s: the closed phase
BOUNDS = {"start (ms)": 0.5, "end (ms)": 0.5, "peak dp (%)": 1.0, "rms (%)": 5.0}


def run(spec: str, t_end: float, out: Path) -> Path:
    """The folder of the run ``spec`` (``tol=X`` or ``dt=X``), run first unless finished."""
    kind, value = spec.split("=")
    if kind not in ("tol", "dt"):
        raise SystemExit(f"step_study: run '{spec}' is neither tol=X nor dt=X")
    folder = out / spec
    if (folder / "summary.json").exists():
        return folder
    cfg = config.load("runs/slab_contact.toml")
    time = replace(cfg.time, scheme="bdf2", t_end=t_end, save_every=1.0)
    time = (replace(time, dt=2.5e-4, tolerance=float(value), dt_min=1e-5, dt_max=5e-3) if kind == "tol"
            else replace(time, dt=float(value)))
    cfg = replace(cfg, output=folder, snapshots=(), time=time)
    FSISimulation(cfg, MPI.COMM_WORLD, verbose=False).run()
    return folder


def figures(folder: Path) -> dict:
    """The run's steps, contact, peak Δp and closed-phase oscillation."""
    s = json.loads((folder / "summary.json").read_text())
    with open(folder / "history.csv") as f:
        rows = list(csv.DictReader(f))
    t, dp = (np.array([float(r[k]) for r in rows]) for k in ("t", "dp"))
    rms, freq = post.oscillation(t, dp, SPAN)
    return {"steps": s["steps"], "rejected": s.get("rejected", 0), "newton": s["newton_its_mean"],
            "wall": s["wall_time_s"], "starts": s["contact_starts"], "ends": s["contact_ends"],
            "peak": float(np.nanmax(dp)), "rms": rms, "freq": freq}


def compare(a: dict, b: dict) -> dict:
    """``a`` against ``b``: the first contact's start and the last contact's end (ms), the peak
    Δp and the rms (% of ``b``'s)."""
    return {"start (ms)": 1e3 * abs(a["starts"][0] - b["starts"][0]),
            "end (ms)": 1e3 * abs(a["ends"][-1] - b["ends"][-1]) if a["ends"] and b["ends"] else float("nan"),
            "peak dp (%)": 100 * abs(a["peak"] / b["peak"] - 1), "rms (%)": 100 * abs(a["rms"] / b["rms"] - 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", default="tol=6.25e-7,tol=1.5625e-7")
    ap.add_argument("--reference", default="dt=6.25e-5")
    ap.add_argument("--t-end", type=float, default=0.13)
    ap.add_argument("--out", type=Path, default=Path("out/step_study"))
    a = ap.parse_args()
    specs = a.runs.split(",")
    got = {s: figures(run(s, a.t_end, a.out)) for s in [*specs, a.reference]}
    print(f"5.1 to t = {a.t_end:g} s, BDF2; closed-phase rms of dp about its 10 ms mean over {SPAN[0]:g}-{SPAN[1]:g} s")
    print(f"{'run':>14s} {'steps (rej.)':>13s} {'Newton':>7s} {'wall (s)':>9s} {'peak dp (Pa)':>13s} "
          f"{'rms (Pa)':>9s} {'f (Hz)':>7s}  contact (ms)")
    for s, f in got.items():
        episodes = ", ".join(f"{1e3 * t0:.3f}-{1e3 * t1:.3f}" if t1 is not None else f"{1e3 * t0:.3f}-"
                             for t0, t1 in zip(f["starts"], [*f["ends"], None]))
        print(f"{s:>14s} {f['steps']:>7d} ({f['rejected']:>3d}) {f['newton']:7.2f} {f['wall']:9.0f} "
              f"{f['peak']:13.2f} {f['rms']:9.3f} {f['freq']:7.1f}  {episodes}")
    tols = [s for s in specs if s.startswith("tol=")]
    pairs = [(s, a.reference) for s in specs] + list(zip(tols, tols[1:]))
    print(f"\n{'pair':>30s}" + "".join(f" {k:>12s}" for k in BOUNDS) + "  holds")
    for x, y in pairs:
        d = compare(got[x], got[y])
        ok = all(d[k] <= BOUNDS[k] for k in BOUNDS)
        print(f"{x + ' vs ' + y:>30s}" + "".join(f" {d[k]:12.3f}" for k in BOUNDS) + f"  {'yes' if ok else 'no'}")
    print("bounds:", ", ".join(f"{k} {v:g}" for k, v in BOUNDS.items()))


if __name__ == "__main__":
    main()
