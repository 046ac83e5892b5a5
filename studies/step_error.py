"""The local error estimate of the error-controlled steps on 5.1's approach (issue 28,
acceptance 1): is it of third order in Δt, and does it track the true local error?

    .venv/bin/python studies/step_error.py [--t0 0.016] [--steps 4e-3,2e-3,1e-3,5e-4]

For each Δt = h: 5.1 (``runs/slab_contact.toml``) marched with fixed BDF2 steps h to t0
(before contact: the leaflet's smooth approach), then restarted from that state's checkpoint
for one more step h (the corrector, whose estimate the runner takes,
:meth:`FSISimulation.estimate`) and, again, for 8 steps of h/8 (the reference).  The true local error is the rms over the
leaflet's nodes of the corrector less the reference, in units of the leaflet's size (the
estimate's units).  Printed: per h both errors and their ratio, and the observed orders
(log-log slope between successive h and fitted over all).  Runs in ``out/step_error``.

``--frozen D``: the same on the frozen cut (the coupled step on the mesh of t = 0, never re-cut:
``studies/time_order.py``'s ``frozen`` hook), every h from one history: a run of steps D to
t0 + max h gives x(t0 − h), x(t0) and the rates over h (the state at t0 with the step before it
h long), then one step h against that run at t0 + h (the true local error; D ≤ h/4).  Each h
then starts from the same solution, where with its own march to t0 each h starts from its own
(BDF2 keeps more of the leaflet's ~360 Hz ringing the shorter the step, docs/time-steps.md).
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
from time_order import frozen  # noqa: E402
from valvepetsc.timestepping import FSISimulation  # noqa: E402

OUT = Path("out/step_error")
SUBSTEPS = 8


def errors(h: float, t0: float, atol: float | None) -> tuple[float, float]:
    """(estimated, true) local error of one BDF2 step h after fixed steps h to t0 (Newton's
    ``snes_atol`` ``atol``, None: the run's): the run to t0, then two runs restarted from its
    checkpoint, one step h and 8 steps h/8."""
    run = config.load("runs/slab_contact.toml")
    petsc = run.petsc if atol is None else {**run.petsc, "snes_atol": atol}
    run = replace(run, snapshots=(), petsc=petsc, time=replace(run.time, scheme="bdf2", save_every=None))

    def march(name: str, dt: float, t_end: float, restart: Path | None = None) -> FSISimulation:
        return FSISimulation(replace(run, output=OUT / f"h{h:g}" / name, time=replace(run.time, dt=dt, t_end=t_end),
                                     checkpoint=replace(run.checkpoint, restart=restart)), MPI.COMM_WORLD, verbose=False)

    march("start", h, t0).run()
    state = OUT / f"h{h:g}" / "start" / "checkpoint.h5"
    one = march("one", h, t0 + h, state)
    start = one.state
    one.run()
    ref = march("ref", h / SUBSTEPS, t0 + h, state)
    ref.run()
    est = one.estimate(start, one.state.xs, h, 1.0)  # the steps before were BDF2 of h: ω = 1
    return est, stepsize.rms(one.state.xs - ref.state.xs, one.size)


def frozen_errors(hs: list[float], t0: float, d: float) -> list[tuple[float, float]]:
    """(estimated, true) local error of one BDF2 step h on the frozen cut, for every h of
    ``hs`` from the history of one frozen run of steps ``d`` (which gives the true value)."""
    run = config.load("runs/slab_contact.toml")
    run = replace(run, snapshots=(), time=replace(run.time, scheme="bdf2", save_every=None),
                  checkpoint=replace(run.checkpoint, every=10**9))

    def sim(name: str, dt: float, t_end: float) -> FSISimulation:
        return FSISimulation(replace(run, output=OUT / "frozen" / name, time=replace(run.time, dt=dt, t_end=t_end)),
                             MPI.COMM_WORLD, verbose=False)

    n0, ks = round(t0 / d), [round(h / d) for h in hs]
    fine = sim("fine", d, t0 + max(hs))
    mesh, hook, kept = fine.adapted, frozen(fine), {}

    def keep(solved, row):
        hook(solved, row)
        if fine.state.step in {n0, *(n0 - k for k in ks), *(n0 + k for k in ks)}:
            kept[fine.state.step] = fine.state

    fine.run(after_step=keep)
    now, rows = kept[n0], []
    for h, k in zip(hs, ks):
        before = kept[n0 - k]
        start = replace(now, xs_old=before.xs, a_old=before.a, own_old=before.own, dt_old=h, du=(now.u - before.u) / h,
                        dus=(now.us - before.us) / h, dlc=(now.lc - before.lc) / h)
        one = sim(f"h{h:g}", h, t0 + h)
        one.state, one.adapted = start, mesh
        one.run(n_steps=1)
        rows.append((one.estimate(start, one.state.xs, h, 1.0), stepsize.rms(one.state.xs - kept[n0 + k].xs, one.size)))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t0", type=float, default=0.016)
    ap.add_argument("--steps", default="4e-3,2e-3,1e-3,5e-4")
    ap.add_argument("--snes-atol", type=float, default=None, help="Newton's tolerance (× the field scales)")
    ap.add_argument("--frozen", type=float, default=None, metavar="D",
                    help="the frozen cut, every h from the history of one run of steps D (s)")
    a = ap.parse_args()
    hs = [float(s) for s in a.steps.split(",")]
    if a.frozen is not None and any(h < 4 * a.frozen * (1 - 1e-9) or abs(h / a.frozen - round(h / a.frozen)) > 1e-6
                                    for h in hs):
        ap.error(f"--frozen {a.frozen:g}: every step must be a multiple of it, at least 4 times it")
    rows = [errors(h, a.t0, a.snes_atol) for h in hs] if a.frozen is None else frozen_errors(hs, a.t0, a.frozen)
    what = "" if a.frozen is None else f", frozen cut, one history (steps {a.frozen * 1e3:g} ms)"
    print(f"5.1's approach, t0 = {a.t0:g} s{what}; errors: rms over the leaflet's nodes / its size")
    print(f"{'dt (ms)':>9s} {'estimate':>11s} {'true':>11s} {'est/true':>9s} {'order est':>10s} {'order true':>10s}")
    for i, (h, (e, t)) in enumerate(zip(hs, rows)):
        oe = ot = ""
        if i:
            (e0, t0), r = rows[i - 1], np.log(hs[i - 1] / h)
            oe, ot = f"{np.log(e0 / e) / r:10.2f}", f"{np.log(t0 / t) / r:10.2f}"
        print(f"{h * 1e3:9.3g} {e:11.3e} {t:11.3e} {e / t:9.2f} {oe:>10s} {ot:>10s}")
    est, true = np.array(rows).T
    print(f"fitted orders: estimate {np.polyfit(np.log(hs), np.log(est), 1)[0]:.2f}, "
          f"true {np.polyfit(np.log(hs), np.log(true), 1)[0]:.2f}; est/true {(est / true).min():.2f}–"
          f"{(est / true).max():.2f}")


if __name__ == "__main__":
    main()
