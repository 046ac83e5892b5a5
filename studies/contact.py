"""Contact timing and peak pressure of experiments 5.1 and 5.2 under mesh refinement and
under shifts of the leaflet by fractions of an element (issue 9, acceptance 4).

    .venv/bin/python studies/contact.py [--only 5.1|5.2] [--t-end T] [--levels 0,1,2] [--perturb EPS]
                                        [--dt-scale S] [--dt-halvings K] [--clearance C] [--scheme bdf2]

5.1 (``runs/slab_contact.toml``): the paper's base mesh and the base meshes refined 2× and
4× (``geometry.slab`` sizes h_zone, h_far halved per level), the leaflet at its place, and
on the paper's mesh the leaflet (attachment and tip) moved by +0.3 and +0.6 mm in x.
5.2 (``runs/mitral_coarse+.toml``): the coarse+ mesh, the leaflet moved by 0, +0.3, +0.6 mm.
Both, at the leaflet's place, also with the inlet's load (every boundary profile's amplitude)
scaled by 1 ± ``--perturb`` (default 1e-6): the spread of physically identical runs, the
yardstick against which the shift spread is read.  ``--dt-halvings K`` adds, at the leaflet's
place, the runs with Δt/2 … Δt/2^K (the time discretisation's share); ``--dt-scale S`` runs the
whole study at the run files' Δt × S (e.g. the shift test at Δt/2); ``--clearance C`` runs it
with ``[contact] clearance = C`` (m), ``--scheme bdf2`` with ``[time] scheme = "bdf2"``.

Printed per run: contact intervals (from the first step with an active contact node to the first
step without one, see the README), peak Δp, Newton iterations, Δt halvings and the mean leak
(history's ``leak``, the section flux less the volume the coupled side sweeps) within 10 ms of the
peak Δp, as a share of the largest inflow; then the spreads: of the first contact and the last
release, and of each contact episode (intervals less than ``CHATTER`` = 5 ms apart joined: a tip
chattering on the wall at a release is one episode) where the runs have as many. The muscle's A and
stop move with the leaflet (5.2), so a shift is a translation of the whole structure against the
fluid mesh. Every run writes its own folder under ``out/contact_study/`` (history, summary); a
finished run is not run again (delete its folder to redo it). Each group's histories are overlaid in
a figure there (``slab_shifts.png``, ``slab_meshes.png``, ``slab_load.png``, ``slab_dx0mm_dt.png``,
``mitral_coarse+_…``; a study run with ``--dt-scale``, ``--clearance`` or ``--scheme`` puts those options in its figures' and report's
names).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import petsc4py

petsc4py.init(sys.argv[:1])
from mpi4py import MPI  # noqa: E402

from valvepetsc import config, figures  # noqa: E402
from valvepetsc.timestepping import FSISimulation  # noqa: E402

OUT = Path("out/contact_study")
SHIFTS = (0.0, 3e-4, 6e-4)  # m, the issue's +0.3 and +0.6 mm
EXPERIMENTS = (("5.1", "runs/slab_contact.toml", "slab"), ("5.2", "runs/mitral_coarse+.toml", "mitral_coarse+"))


def case(path: str, name: str, dx: float = 0.0, level: int = 0, t_end: float | None = None,
         load: float = 1.0, dt_scale: float = 1.0, clearance: float | None = None, scheme: str | None = None):
    """The run file ``path`` with the leaflet moved by ``dx``, the base mesh refined
    ``level`` times (5.1's slab builder only), every boundary profile times ``load``,
    Δt times ``dt_scale``, the contact's clearance ``clearance`` and the time scheme
    ``scheme`` (``name`` then suffixed with the Δt, the clearance and the scheme)."""
    run = config.load(path)
    if dt_scale != 1.0:
        run = replace(run, time=replace(run.time, dt=run.time.dt * dt_scale))
        name = f"{name}_dt{run.time.dt:g}"
    if clearance is not None:
        run = replace(run, contact=replace(run.contact, clearance=clearance))
        name = f"{name}_clear{clearance * 1e6:g}um"
    if scheme is not None and scheme != run.time.scheme:  # suffixes in the order of the figures' tag
        run = replace(run, time=replace(run.time, scheme=scheme))
        name = f"{name}_{scheme}"
    if load != 1.0:
        def scaled(p):
            return p and replace(p, amplitude=p.amplitude * load)
        run = replace(run, bcs=tuple(replace(b, u1=scaled(b.u1), u2=scaled(b.u2), p=scaled(b.p)) for b in run.bcs))
    mesh = run.mesh
    if level:
        f = 0.5 ** level
        params = {"h_zone": 1.25e-3 * f, "h_far": 4.0e-3 * f}
        mesh = replace(mesh, file=OUT / "meshes" / f"slab_l{level}.msh", params=params)
    (s,) = run.leaflets
    time = run.time if t_end is None else replace(run.time, t_end=t_end)
    muscle = s.muscle and replace(s.muscle, A=(s.muscle.A[0] + dx, s.muscle.A[1]), stop=s.muscle.stop + dx)
    return replace(run, name=name, output=OUT / name, mesh=mesh, snapshots=(), time=time,
                   leaflets=(replace(s, attach=(s.attach[0] + dx, s.attach[1]), tip=(s.tip[0] + dx, s.tip[1]),
                                     muscle=muscle),))


def result(run) -> dict:
    """Run (unless done) and read the summary."""
    summary = run.output / "summary.json"
    if not summary.is_file():
        FSISimulation(run, MPI.COMM_WORLD, verbose=False).run()
    s = json.loads(summary.read_text())
    h = np.genfromtxt(run.output / "history.csv", delimiter=",", names=True)
    peak = np.abs(h["t"] - h["t"][np.nanargmax(h["dp"])]) <= 0.01
    return {"leak_peak": float(h["leak"][peak].mean() / np.abs(h["q_in"]).max()),
            "name": run.name, "steps": s["steps"], "contact_starts": s.get("contact_starts", []),
            "contact_ends": s.get("contact_ends", []), "dp_max": s["dp_max"],
            "newton": s["newton_its_mean"], "halvings": s.get("halvings", 0), "wall_s": s["wall_time_s"],
            "dir": str(run.output)}


#: contact intervals closer than this (s) are one episode (the tip's chatter at a release)
CHATTER = 5e-3


def episodes(starts, ends, gap: float = CHATTER) -> list[tuple[float, float]]:
    """Contact intervals (start, end; an open last one ends at inf) joined where the
    contact was off for less than ``gap``."""
    out = []
    for a, b in zip(starts, list(ends) + [float("inf")] * (len(starts) - len(ends))):
        if out and a - out[-1][1] < gap:
            out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return out


def spread(rows: list[dict], title: str, png: str) -> None:
    """Print the runs and the spread of their contact times and peak Δp; their histories
    overlaid in ``OUT / png``."""
    if MPI.COMM_WORLD.rank == 0:
        figures.fig_compare({r["name"]: figures.read_history(Path(r["dir"]) / "history.csv") for r in rows},
                            title, OUT / png)
    print(f"\n{title}")
    print(f"{'run':>22} {'contact starts (s)':>26} {'ends (s)':>22} {'dp_max (Pa)':>12} {'Newton':>7} {'halved':>6} "
          f"{'leak':>6}")
    for r in rows:
        print(f"{r['name']:>22} {str([round(t, 4) for t in r['contact_starts']]):>26} "
              f"{str([round(t, 4) for t in r['contact_ends']]):>22} {r['dp_max']:12.2f} {r['newton']:7.2f} "
              f"{r['halvings']:6d} {r['leak_peak']:6.2%}")
    eps = [episodes(r["contact_starts"], r["contact_ends"]) for r in rows]
    print(f"  contact episodes (intervals less than {1e3 * CHATTER:g} ms apart joined): "
          + " | ".join(", ".join(f"{a:.4g}-{b:.4g}" for a, b in e) for e in eps))
    for what, k in (("first contact", 0), ("last release", -1)):
        t = [e[k][k] for e in eps if e]
        if len(t) == len(rows):
            print(f"  {what}: spread {1e3 * (max(t) - min(t)):.1f} ms")
    if len({len(e) for e in eps}) == 1:
        for k in range(len(eps[0])):
            for j, what in ((0, "start"), (1, "end")):
                t = [e[k][j] for e in eps]
                print(f"  episode {k + 1} {what}: spread {1e3 * (max(t) - min(t)):.1f} ms")
    else:
        print(f"  the runs have {sorted({len(e) for e in eps})} episodes: no pairwise comparison")
    dp = [r["dp_max"] for r in rows]
    print(f"  peak dp: spread {(max(dp) - min(dp)) / (sum(dp) / len(dp)):.2%}")


def perturbed(path: str, stem: str, first: dict, eps: float, opts: dict, tag: str) -> list[dict]:
    """The run ``first`` (the leaflet at its place) beside the same file with its load
    times 1 + eps and 1 − eps (``opts``: the study's :func:`case` options): physically the
    same run, so their spread is what the discretisation and the dynamics make of a
    perturbation that size.  ``tag`` marks the figure's name with the study's options."""
    rows = [first] + [result(case(path, f"{stem}_load{s * eps:+g}", load=1 + s * eps, **opts)) for s in (1, -1)]
    spread(rows, f"{stem}, the leaflet at its place, load times 1, 1 + {eps:g}, 1 - {eps:g}", f"{stem}{tag}_load.png")
    return rows


def halved(path: str, stem: str, first: dict, k: int, opts: dict, tag: str) -> list[dict]:
    """The run ``first`` beside the same file with Δt/2, …, Δt/2^k: the time
    discretisation's share of the figures (backward Euler, first order); ``tag`` as in
    :func:`perturbed`."""
    rows = [first] + [result(case(path, stem, **{**opts, "dt_scale": opts["dt_scale"] * 0.5 ** j}))
                      for j in range(1, k + 1)]
    spread(rows, f"{stem}, the leaflet at its place, dt / {', '.join(str(2 ** j) for j in range(k + 1))}",
           f"{stem}{tag}_dt.png")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("5.1", "5.2"))
    ap.add_argument("--t-end", type=float, default=None, help="stop the runs at this time [s]")
    ap.add_argument("--levels", default="0,1,2", help="5.1 refinement levels to run")
    ap.add_argument("--perturb", type=float, default=1e-6,
                    help="relative change of the load for the reproducibility runs (0: none)")
    ap.add_argument("--dt-scale", type=float, default=1.0, help="every run at the run file's dt times this")
    ap.add_argument("--dt-halvings", type=int, default=0, help="also dt/2 ... dt/2^K at the leaflet's place")
    ap.add_argument("--clearance", type=float, default=None,
                    help="every run with this [contact] clearance [m] (README, 'When contact starts')")
    ap.add_argument("--scheme", choices=("euler", "bdf2"), default=None, help="every run with this [time] scheme")
    a = ap.parse_args()
    if not a.dt_scale > 0 or a.dt_halvings < 0 or (a.clearance is not None and a.clearance < 0):
        ap.error("--dt-scale must be > 0, --dt-halvings and --clearance >= 0")
    OUT.mkdir(parents=True, exist_ok=True)
    report = {}
    opts = {"t_end": a.t_end, "dt_scale": a.dt_scale, "clearance": a.clearance, "scheme": a.scheme}
    # the figures and the report of a study with other options beside, not over, the default's
    tag = (f"_dt{a.dt_scale:g}" if a.dt_scale != 1.0 else "") + \
        (f"_clear{a.clearance * 1e6:g}um" if a.clearance is not None else "") + (f"_{a.scheme}" if a.scheme else "")
    for key, path, stem in EXPERIMENTS:
        if a.only not in (None, key):
            continue
        shifts = [result(case(path, f"{stem}_dx{dx * 1e3:g}mm", dx, **opts)) for dx in SHIFTS]
        where = "paper's mesh" if key == "5.1" else "coarse+ mesh"
        spread(shifts, f"{key}, {where}, leaflet moved by 0, +0.3, +0.6 mm", f"{stem}{tag}_shifts.png")
        report[key] = {"shifts": shifts}
        if key == "5.1":
            levels = [int(k) for k in a.levels.split(",")]
            refined = [shifts[0] if k == 0 else result(case(path, f"{stem}_l{k}", level=k, **opts))
                       for k in levels]
            spread(refined, f"5.1, base mesh refined {', '.join(str(2 ** k) + 'x' for k in levels)}",
                   f"{stem}{tag}_meshes.png")
            report[key]["refined"] = refined
        if a.perturb:
            report[f"{key} perturbed"] = perturbed(path, stem, shifts[0], a.perturb, opts, tag)
        if a.dt_halvings:
            report[f"{key} dt"] = halved(path, f"{stem}_dx0mm", shifts[0], a.dt_halvings, opts, tag)
    if MPI.COMM_WORLD.rank == 0:
        (OUT / f"study{tag}.json").write_text(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
