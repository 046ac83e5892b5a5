"""Rigid-leaflet accuracy study (issue 9): is the fictitious-domain load trustworthy?

    .venv/bin/python studies/accuracy.py [--quick] [--only a|b|c] [--reuse] [--out DIR]

The case is ``runs/rigid_leaflet.toml`` (cut-cell FSI, G = 1e9 Pa: rigid) and its
body-fitted reference ``runs/rigid_leaflet_bodyfitted.toml`` (steady Navier–Stokes, the
leaflet a no-slip hole of thickness t whose upstream face is the coupled side).  Every
run starts from those files; the study changes only the mesh sizes, the leaflet's place
and the hole's thickness.  Tables (plain text, also ``<out>/{a,b,c}.json`` and ``.csv``):

(a) position independence: the leaflet on the base mesh (h0 = 0.45 mm, about 2 elements
    across the 1 mm gap under the tip) shifted as a whole in x by 0, h0/8, …, 7h0/8 (the
    pressure probes move with it, so the physical case is the same), and its tip alone
    shifted in y by 0, h0/4, h0/2, 3h0/4 (the attachment stays: the gap changes, so each
    is compared against the body-fitted solution of its own geometry at (T_REF, H_REF)
    and the spread is that of the ratio FSI / body-fitted; "vs ref" scales that solution
    to the t → 0 limit of (c) by the ratio at dy = 0);
(b) convergence: the FSI case on h0 · 2^(−k/2), k = 0…4 (h0 to h0/4), observed orders;
(c) the body-fitted sequence: t = 0.5 mm · 2^(−k), k = 0…10 (to 0.5 µm: the limit is
    approached slowly), on h0 · 2^(−k/2), k = 0…4 (three meshes below 0.0625 mm), the tip
    corners refined to h_tip = (h/h0) · min(0.1 mm, t/4); each t extrapolated in h with
    order H_ORDER from its two finest meshes, then t → 0 by Richardson with the order
    observed on the three thinnest plates, and the finest FSI result's difference from
    that limit.

``--quick`` (a few minutes): 3 shifts in x and 2 of the tip, 3 FSI meshes, 6 plates
(t = 0.5 mm · 4^(−k)) on 2 meshes each.  ``<out>/tables.txt`` holds the printed tables.

Forces are those of the fluid on the leaflet per unit depth (N/m): body-fitted, the
volume-integral residual force of ``FlowSimulation.quantities`` (c_D, c_L scaled back by
½ ρ U² D); FSI, the history's ``F_x``, ``F_y`` at the last step (∫_γf λ^fsi ds plus the
free-end multiplier, §4.2).  Runs are serial; ``--reuse`` takes a run's
``results.json`` from an earlier study instead of running it again (same parameters,
not necessarily the same code).
"""

from __future__ import annotations

import argparse
import csv
import gc
import json
import math
import sys
from dataclasses import replace
from pathlib import Path
from time import perf_counter

import petsc4py

petsc4py.init(sys.argv[:1])
from mpi4py import MPI  # noqa: E402
from petsc4py import PETSc  # noqa: E402

import numpy as np  # noqa: E402

from valvepetsc import config, geometry, io  # noqa: E402
from valvepetsc.flow import FlowSimulation  # noqa: E402
from valvepetsc.timestepping import FSISimulation  # noqa: E402

FSI_RUN = Path("runs/rigid_leaflet.toml")
BF_RUN = Path("runs/rigid_leaflet_bodyfitted.toml")
H0 = 4.5e-4  # base mesh size near the leaflet [m]
# Body-fitted plates: (t, number of meshes h0 · 2^(−k/2)).  Δp still grows by 0.8 % from
# t = 8 to 4 µm (measured), so the sequence runs to 0.5 µm; below 0.0625 mm the h-spread
# is < 0.05 % and three meshes serve.
FULL = {"dx": [k / 8 for k in range(8)], "dy": [k / 4 for k in range(4)], "levels": 5,
        "t": [(5e-4 / 2 ** k, 5 if k < 4 else 3) for k in range(11)]}
QUICK = {"dx": [0.0, 1 / 3, 2 / 3], "dy": [0.0, 1 / 2], "levels": 3,
         "t": [(5e-4 / 4 ** k, 2) for k in range(6)]}
T_REF, H_REF = 5e-4 / 2 ** 8, H0  # the tip-shift references: t = 2 µm (Δp 0.3 % below t → 0)
H_ORDER = 1.0  # order assumed in h for the body-fitted plates (singular tip corners; observed 0.5–2.6)


# -- single runs -------------------------------------------------------------------------
class Study:
    """Builds the meshes and runs of the study under ``out`` (serial, ``COMM_SELF``)."""

    def __init__(self, out: Path, reuse: bool):
        self.out, self.reuse = out, reuse
        self.done: dict[Path, dict] = {}  # folder → results of this study's runs
        self.fsi_run, self.bf_run = config.load(FSI_RUN), config.load(BF_RUN)
        if not self.fsi_run.mesh.params["h"] == self.bf_run.mesh.params["h"] == H0:
            raise config.ConfigError(f"{FSI_RUN} and {BF_RUN}: [mesh] params.h must be {H0}")

    def _mesh(self, name: str, params: dict) -> config.MeshSpec:
        tag = "_".join(f"{k}{_fmt(v)}" for k, v in sorted(params.items()))
        path = self.out / "meshes" / f"{name}_{tag}.msh"
        if not (self.reuse and path.is_file()):
            geometry.build(name, path, **params)
        return config.MeshSpec(path, None, {})

    def _cached(self, folder: Path, compute) -> dict:
        """Results of the run in ``folder``: from this study, ``--reuse``, or ``compute()``."""
        done = folder / "results.json"
        if folder not in self.done:
            if self.reuse and done.is_file():
                self.done[folder] = json.loads(done.read_text())
            else:
                t0 = perf_counter()
                self.done[folder] = {**compute(), "wall_s": perf_counter() - t0}
                io.write_json(done, self.done[folder])
                gc.collect()
                PETSc.garbage_cleanup()
        return dict(self.done[folder])

    def fsi(self, h: float, dx: float = 0.0, dy: float = 0.0) -> dict:
        """The FSI case on the channel of size ``h``, the leaflet shifted by ``dx`` (with
        the probes) and its tip by ``dy``; the last step's loads."""
        run = self.fsi_run
        mesh = self._mesh("channel", {**run.mesh.params, "h": h})
        (leaflet,) = run.leaflets
        (ax, ay), (tx, ty) = leaflet.attach, leaflet.tip
        solid = replace(leaflet, attach=(ax + dx, ay), tip=(tx + dx, ty + dy))
        probes = {k: (x + dx, y) for k, (x, y) in run.probes.items()}
        folder = self.out / "runs" / f"fsi_h{_fmt(h)}_dx{_fmt(dx)}_dy{_fmt(dy)}"
        run = replace(run, mesh=mesh, leaflets=(solid,), probes=probes, output=folder)

        def compute():
            sim = FSISimulation(run, MPI.COMM_SELF, verbose=False)
            rows = sim.run()
            last = rows[-1]
            cp = sim.last.step.couplings[0]
            n_seg = len(cp.chain_nodes) // 2
            length = math.dist(solid.attach, solid.tip)
            return {"h": h, "dx": dx, "dy": dy, "dp": last["dp"], "F_x": last["F_x"], "F_y": last["F_y"],
                    "triangles": last["triangles"], "coupling_edges": last["coupling_edges"],
                    "short_mm": 1e3 * (n_seg - cp.tau[-1]) * length / n_seg,
                    "tip_move_um": 1e6 * math.dist((last["tip_x"], last["tip_y"]), solid.tip),
                    "halvings": sum(r["dt"] < run.time.dt * (1 - 1e-9) for r in rows),
                    "newton_its": sum(r["newton_its"] for r in rows)}
        return self._cached(folder, compute)

    def bodyfitted(self, h: float, t: float, dy: float = 0.0) -> dict:
        """The body-fitted case: hole of thickness ``t``, box size ``h``, tip shifted by ``dy``."""
        run = self.bf_run
        p = run.mesh.params
        tip = (p["tip"][0], p["tip"][1] + dy)
        # tip corners: the run file's size, at most t/4, on the base mesh; scaled with h
        h_tip = h / p["h"] * min(p["h_tip"], t / 4)
        mesh = self._mesh("channel_plate", {**p, "h": h, "thickness": t, "h_tip": h_tip, "tip": tip})
        folder = self.out / "runs" / f"bf_h{_fmt(h)}_t{_fmt(t)}_dy{_fmt(dy)}"
        run = replace(run, mesh=mesh, output=folder)
        scale = 0.5 * run.fluid.rho * run.post.U_mean ** 2 * run.post.D

        def compute():
            sim = FlowSimulation(run, MPI.COMM_SELF, verbose=False)
            res = sim.run()
            return {"h": h, "t": t, "dy": dy, "h_tip": h_tip, "dp": res["dp"],
                    "F_x": res["c_D"] * scale, "F_y": res["c_L"] * scale,
                    "triangles": sim.mesh.nt, "unknowns": sim.layout.size,
                    "newton_its": res["newton_its"]}
        return self._cached(folder, compute)


# -- sequences -----------------------------------------------------------------------------
def richardson(h: list[float], v: list[float], order: float | None = None) -> dict:
    """Limit of ``v`` as ``h`` → 0, the ratio r = h[i]/h[i+1] constant.

    With ``order`` p: v₂ + Δ₂/(r^p − 1) from the last two values.  Without: p observed on
    the last three, log(Δ₁/Δ₂)/log r, where their differences keep their sign and shrink;
    otherwise no extrapolation (the last value).  The uncertainty is the size of the
    correction, or the last difference where there is none.
    """
    if len(v) < 2:
        return {"limit": v[-1], "order": math.nan, "uncertainty": math.nan}
    r, d2 = h[-2] / h[-1], v[-1] - v[-2]
    p = order
    if p is None and len(v) >= 3:
        d1 = v[-2] - v[-3]
        if d1 * d2 > 0 and abs(d2) < abs(d1):
            p = math.log(d1 / d2) / math.log(r)
    if p is None:
        return {"limit": v[-1], "order": math.nan, "uncertainty": abs(d2)}
    corr = d2 / (r ** p - 1)
    return {"limit": v[-1] + corr, "order": p, "uncertainty": abs(corr)}


def add_orders(rows: list[dict], h: list[float]) -> None:
    """Set ``order_dp``, ``order_F_x`` of each row: the observed order of the triple it
    ends (NaN for the first two and where the differences change sign)."""
    for k in ("dp", "F_x"):
        v = [r[k] for r in rows]
        for i, r in enumerate(rows):
            d1, d2 = (v[i - 1] - v[i - 2], v[i] - v[i - 1]) if i >= 2 else (0.0, 0.0)
            r[f"order_{k}"] = math.log(d1 / d2) / math.log(h[i - 1] / h[i]) if d1 * d2 > 0 else math.nan


def spread(values: list[float]) -> float:
    """(max − min) / mean."""
    return (max(values) - min(values)) / float(np.mean(values))


# -- the three tables ---------------------------------------------------------------------
def study_a(s: Study, plan: dict, ref: dict | None) -> dict:
    """Position independence on the base mesh (see the module docstring)."""
    xs = [s.fsi(H0, dx=f * H0) for f in plan["dx"]]
    ys = []
    for f in plan["dy"]:
        fsi, bf = s.fsi(H0, dy=f * H0), s.bodyfitted(H_REF, T_REF, dy=f * H0)
        ys.append({**fsi, "dp_bf": bf["dp"], "F_x_bf": bf["F_x"],
                   "dp_ratio": fsi["dp"] / bf["dp"], "F_x_ratio": fsi["F_x"] / bf["F_x"]})
    out = {"x_shifts": xs, "y_shifts": ys,
           "spread_x": {k: spread([r[k] for r in xs]) for k in ("dp", "F_x")},
           "spread_y": {k: spread([r[f"{k}_ratio"] for r in ys]) for k in ("dp", "F_x")}}
    if ref:
        for k in ("dp", "F_x"):
            for r in xs:
                r[f"{k}_vs_ref"] = r[k] / ref[k]["limit"] - 1
            for r in ys:  # plan["dy"] starts at 0: ys[0] is the unshifted geometry
                r[f"{k}_vs_ref"] = r[f"{k}_ratio"] * ys[0][f"{k}_bf"] / ref[k]["limit"] - 1
    return out


def study_b(s: Study, plan: dict) -> dict:
    """FSI convergence on h0 · 2^(−k/2)."""
    rows = [s.fsi(H0 * 2 ** (-k / 2)) for k in range(plan["levels"])]
    h = [r["h"] for r in rows]
    add_orders(rows, h)
    return {"rows": rows, **{k: richardson(h, [r[k] for r in rows]) for k in ("dp", "F_x")},
            "spread_3_finest": {k: spread([r[k] for r in rows[-3:]]) for k in ("dp", "F_x")}}


def study_c(s: Study, plan: dict) -> dict:
    """Body-fitted h-sequences per thickness t and their t → 0 limit."""
    per_t = []
    for t, levels in plan["t"]:
        rows = [s.bodyfitted(H0 * 2 ** (-k / 2), t) for k in range(levels)]
        h = [r["h"] for r in rows]
        add_orders(rows, h)
        per_t.append({"t": t, "rows": rows, **{k: richardson(h, [r[k] for r in rows], H_ORDER)
                                               for k in ("dp", "F_x")}})
    ts = [p["t"] for p in per_t]
    limit = {k: richardson(ts, [p[k]["limit"] for p in per_t]) for k in ("dp", "F_x")}
    for k in ("dp", "F_x"):  # the h-uncertainty of the thinnest plate adds to the t one
        limit[k]["uncertainty"] += per_t[-1][k]["uncertainty"]
    return {"per_t": per_t, "limit": limit}


# -- output --------------------------------------------------------------------------------
def table(rows: list[dict], cols: list[tuple[str, str, str]]) -> str:
    """Aligned plain-text table: ``cols`` are (key, header, format)."""
    cells = [[h for _, h, _ in cols]] + [[format(r.get(k, math.nan), f) for k, _, f in cols] for r in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(cols))]
    return "\n".join("  ".join(c.rjust(w) for c, w in zip(line, widths)) for line in cells)


def _fmt(v) -> str:
    return "-".join(f"{c:g}" for c in v) if isinstance(v, (list, tuple)) else f"{v:g}"


def _save(out: Path, name: str, data: dict, rows: list[dict]) -> None:
    io.write_json(out / f"{name}.json", data)
    with open(out / f"{name}.csv", "w", newline="") as f:
        keys = list(dict.fromkeys(k for r in rows for k in r))
        w = csv.DictWriter(f, keys)
        w.writeheader()
        w.writerows(rows)


FSI_COLS = [("dp", "dp [Pa]", ".5f"), ("F_x", "F_x [N/m]", ".6f"), ("F_y", "F_y [N/m]", ".6f"),
            ("coupling_edges", "gamma_f", "d"), ("short_mm", "short [mm]", ".3f"),
            ("tip_move_um", "tip moved [um]", ".2f"), ("halvings", "dt/2", "d")]
BF_COLS = [("h_mm", "h [mm]", ".4f"), ("h_tip_mm", "h_tip [mm]", ".3g"), ("triangles", "triangles", "d"),
           ("unknowns", "unknowns", "d"), ("dp", "dp [Pa]", ".5f"), ("F_x", "F_x [N/m]", ".6f"),
           ("F_y", "F_y [N/m]", ".6f"), ("order_dp", "order dp", ".2f"), ("order_F_x", "order F_x", ".2f"),
           ("newton_its", "newton", "d")]


def _mm(rows: list[dict], *keys) -> list[dict]:
    return [{**r, **{f"{k}_mm": 1e3 * r[k] for k in keys}} for r in rows]


def _limit(name: str, r: dict) -> str:
    return f"{name} -> {r['limit']:.5g} +- {r['uncertainty']:.2g} (order {r['order']:.2f})"


def report_a(a: dict) -> str:
    xs, ys = _mm(a["x_shifts"], "dx"), _mm(a["y_shifts"], "dy")
    vs = [("dp_vs_ref", "dp vs ref", "+.2%"), ("F_x_vs_ref", "F_x vs ref", "+.2%")] if "dp_vs_ref" in xs[0] else []
    ratio = [("dp_bf", "dp bf [Pa]", ".5f"), ("F_x_bf", "F_x bf", ".6f"),
             ("dp_ratio", "dp/bf", ".4f"), ("F_x_ratio", "F_x/bf", ".4f")]
    sx, sy = a["spread_x"], a["spread_y"]
    return "\n".join([
        f"(a) position independence, FSI on h = {H0 * 1e3:g} mm", "",
        "leaflet shifted in x (probes with it):",
        table(xs, [("dx_mm", "dx [mm]", ".4f"), *FSI_COLS, *vs]),
        f"spread (max-min)/mean: dp {sx['dp']:.2%}, F_x {sx['F_x']:.2%}", "",
        f"tip shifted in y (attachment fixed); bf: body-fitted, same geometry, t = {T_REF * 1e3:g} mm,"
        f" h = {H_REF * 1e3:g} mm:",
        table(ys, [("dy_mm", "dy [mm]", ".4f"), *FSI_COLS, *ratio, *vs]),
        f"spread of FSI/bf (max-min)/mean: dp {sy['dp']:.2%}, F_x {sy['F_x']:.2%}"])


def report_b(b: dict) -> str:
    rows = _mm(b["rows"], "h")
    return "\n".join([
        "(b) FSI convergence", "",
        table(rows, [("h_mm", "h [mm]", ".4f"), ("triangles", "triangles", "d"), *FSI_COLS,
                     ("order_dp", "order dp", ".2f"), ("order_F_x", "order F_x", ".2f")]),
        _limit("dp", b["dp"]) + "; " + _limit("F_x", b["F_x"]),
        "three finest: spread (max-min)/mean dp {dp:.2%}, F_x {F_x:.2%}".format(**b["spread_3_finest"])])


def report_c(c: dict, b: dict | None) -> str:
    lines = ["(c) body-fitted reference (no-slip hole of thickness t)", ""]
    for p in c["per_t"]:
        lines += [f"t = {p['t'] * 1e3:g} mm:", table(_mm(p["rows"], "h", "h_tip"), BF_COLS),
                  "h -> 0: " + _limit("dp", p["dp"]) + "; " + _limit("F_x", p["F_x"]), ""]
    ts = [p["t"] for p in c["per_t"]]
    summary = [{"t_mm": 1e3 * p["t"], "meshes": len(p["rows"]),
                **{f"{k}{suffix}": p[k][key] for k in ("dp", "F_x")
                   for suffix, key in (("", "limit"), ("_unc", "uncertainty"))}} for p in c["per_t"]]
    add_orders(summary, ts)
    lim = c["limit"]
    lines += ["h -> 0 per t, and the order in t of each consecutive triple:",
              table(summary, [("t_mm", "t [mm]", ".6g"), ("meshes", "meshes", "d"), ("dp", "dp [Pa]", ".5f"),
                              ("dp_unc", "+-", ".1g"), ("order_dp", "order t", ".2f"), ("F_x", "F_x [N/m]", ".6f"),
                              ("F_x_unc", "+-", ".1g"), ("order_F_x", "order t", ".2f")]),
              "t -> 0 (Richardson on the h-extrapolated values): " + _limit("dp", lim["dp"]) + "; "
              + _limit("F_x", lim["F_x"])]
    if b:
        fine = b["rows"][-1]
        lines.append(f"finest FSI (h = {fine['h'] * 1e3:.4f} mm) vs t -> 0: "
                     + ", ".join(f"{k} {fine[k] / lim[k]['limit'] - 1:+.2%}" for k in ("dp", "F_x")))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer shifts, meshes and plates (CI-sized)")
    ap.add_argument("--only", choices=("a", "b", "c"), help="one table")
    ap.add_argument("--reuse", action="store_true", help="take finished runs' results from --out")
    ap.add_argument("--out", type=Path, help="output folder (out/accuracy, with --quick out/accuracy_quick)")
    args = ap.parse_args(argv)
    plan = QUICK if args.quick else FULL
    args.out = args.out or Path("out/accuracy_quick" if args.quick else "out/accuracy")
    s = Study(args.out, args.reuse)
    wanted = [args.only] if args.only else ["c", "b", "a"]
    c = study_c(s, plan) if "c" in wanted else None
    b = study_b(s, plan) if "b" in wanted else None
    a = study_a(s, plan, c["limit"] if c else None) if "a" in wanted else None
    text = []
    if a:
        _save(args.out, "a", a, a["x_shifts"] + a["y_shifts"])
        text.append(report_a(a))
    if b:
        _save(args.out, "b", b, b["rows"])
        text.append(report_b(b))
    if c:
        _save(args.out, "c", c, [r for p in c["per_t"] for r in p["rows"]])
        text.append(report_c(c, b))
    report = "\n\n".join(text)
    (args.out / "tables.txt").write_text(report + "\n")
    print(report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
