"""The per-step quantities of an FSI run (§5): the rows of ``history.csv`` and the run's
``summary.json`` — per leaflet its tip, contact, the force of the fluid on it, the flux
through a section downstream of it and the leakage; Δp across the first leaflet, the
inflow, the element counts and the time split."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from valvepetsc import post
from valvepetsc.config import Run
from valvepetsc.leaflets import Body
from valvepetsc.mesh import TriMesh

HISTORY = ("step", "t", "dt", "tip_x", "tip_y", "contact_active", "contact_force", "gap_min",
           "dp", "F_x", "F_y", "p_tip_min", "q_in", "q_section", "q_swept", "leak", "A_x", "stop_gap", "stop_force",
           "rod_force", "rod_error", "triangles", "coupling_edges",
           "newton_its", "t_adapt", "t_map", "t_assemble", "t_factor", "t_solve", "t_step")
#: The columns of each leaflet (suffixed ``_i`` for leaflet i ≥ 1).
BODY_COLUMNS = ("tip_x", "tip_y", "contact_active", "contact_force", "gap_min", "F_x", "F_y", "p_tip_min",
                "q_section", "q_swept", "leak", "A_x", "stop_gap", "stop_force", "rod_force", "rod_error")
#: The columns of each leaflet–leaflet contact pair (suffixed ``_k`` for pair k ≥ 1).
PAIR_COLUMNS = ("pair_active", "pair_force", "pair_gap_min", "pair_lambda_min")
NO_MUSCLE = dict.fromkeys(("A_x", "stop_gap", "stop_force", "rod_force", "rod_error"), float("nan"))


def columns(n_bodies: int, n_pairs: int = 0) -> tuple[str, ...]:
    """The history's columns for ``n_bodies`` leaflets and ``n_pairs`` leaflet–leaflet
    contacts."""
    return HISTORY + tuple(f"{k}_{i}" for i in range(1, n_bodies) for k in BODY_COLUMNS) \
        + tuple(c if k == 0 else f"{c}_{k}" for k in range(n_pairs) for c in PAIR_COLUMNS)


def step_row(cfg: Run, base: TriMesh, bodies: Sequence[Body], mesh: TriMesh, x: np.ndarray, sy,
             xs_old: np.ndarray, xs: np.ndarray) -> dict:
    """The history row of one step solved on ``mesh`` (the system ``sy``, Newton's
    solution ``x``, the solid at tⁿ ``xs_old`` and tⁿ⁺¹ ``xs``): per leaflet (suffix
    ``_i`` for leaflet i ≥ 1) its tip, contact, force, section flux and leakage (the
    section ``post.flux_x[i]`` downstream of it, or the last one, shared: the leakage is
    the section's flux minus the flux swept by all the leaflets it serves), muscle; Δp
    and the inflow."""
    u, p = sy.fluid.velocity(x), sy.fluid.pressure(x)
    lo, hi = base.points.min(axis=0), base.points.max(axis=0)
    pr = cfg.probes
    q = {"dp": float(np.subtract(*post.pressure_at(mesh, p, np.array([pr["upstream"], pr["downstream"]]))))
         if "upstream" in pr and "downstream" in pr else float("nan"),
         "q_in": post.flux_x(mesh, u, lo[0] + 1e-9 * (hi[0] - lo[0]), lo[1], hi[1])}
    centre = mesh.cell_coords()[:, :3].mean(axis=1)
    sections = cfg.post.flux_x
    chords = {ch.body: ch for ch in sy.chords}
    # leaflet i's section: its own, else the last one (several leaflets across one section,
    # a bileaflet valve), whose leakage subtracts the swept flux of every leaflet it serves
    serves = [min(i, len(sections) - 1) for i in range(len(bodies))]
    swept_by = [swept(b, b.velocity(sy.layout, x), xs_old[b.nodes]) for b in bodies]
    for i, b in enumerate(bodies):
        r = {"tip_x": float(xs[b.nodes][b.tip, 0]), "tip_y": float(xs[b.nodes][b.tip, 1])}
        if sy.contacts:
            lam, delta, active = sy.contacts[i].state(x)
            r.update(contact_active=int(active.sum()), contact_force=float(lam[active].sum()),
                     gap_min=float(delta.min()) + cfg.contact.clearance)  # to the wall itself
        else:
            r.update(contact_active=0, contact_force=0.0, gap_min=float("nan"))
        force = sy.couplings[i].force(x[sy.layout.block("lf", i)]) if sy.couplings \
            else np.full(2, np.nan)
        r["F_x"], r["F_y"] = float(force[0]), float(force[1])
        near = np.linalg.norm(centre - xs[b.nodes][b.tip], axis=1) < 0.1 * (hi[1] - lo[1])
        r["p_tip_min"] = float(p[near, 0].min()) if near.any() else float("nan")
        r["q_section"] = post.flux_x(mesh, u, sections[serves[i]], lo[1], hi[1]) if sections else float("nan")
        r["q_swept"] = swept_by[i]
        r["leak"] = r["q_section"] - sum(w for w, k in zip(swept_by, serves) if k == serves[i])
        r.update(chords[i].state(x) if i in chords else NO_MUSCLE)
        q.update({k if i == 0 else f"{k}_{i}": v for k, v in r.items()})
    for k, pt in enumerate(sy.pairs):  # leaflet–leaflet contacts: active slave nodes, λ, gap
        lam, delta, active = pt.state(x)
        seen = np.isfinite(delta)
        r = {"pair_active": int(active.sum()), "pair_force": float(lam[active].sum()),
             "pair_gap_min": float(delta[seen].min()) if seen.any() else float("nan"),
             "pair_lambda_min": float(lam[active].min()) if active.any() else float("nan")}
        q.update({c if k == 0 else f"{c}_{k}": v for c, v in r.items()})
    return q


def swept(body: Body, us: np.ndarray, xs: np.ndarray) -> float:
    """∫_γs u_s·ν ds, ν the normal of γ^s toward +x (the volume rate the coupled side pushes
    toward a section downstream, whichever side of the leaflet is coupled), on γ^s at tⁿ
    (``xs``): where the step's coupling ties u_f to u_s, since γ^f is cut there.  On γ^s at
    tⁿ⁺¹ the same integral differs by O(Δt); near the 5.1 release (fast rotation) by 1.7 %
    of the inflow while the fluid flux through γ^f matched the section flux to 1e-4
    (measured): an artefact of the time level, not a leak."""
    part = body.mesh.part(body.spec.coupled)
    return float(post.swept_edges(xs[part.edges], us[part.edges], part.ccw).sum())


def summary(rows: list[dict], wall: float, dt: float) -> dict:
    """Contact times (per leaflet: suffix ``_i`` for leaflet i ≥ 1), peak Δp, element and
    coupling counts, time split of a run whose steps are ``dt`` unless halved."""
    t = np.array([r["t"] for r in rows])
    out = {"steps": len(rows), "wall_time_s": wall,
           "triangles_min": int(min(r["triangles"] for r in rows)),
           "triangles_max": int(max(r["triangles"] for r in rows)),
           "coupling_min": int(min(r["coupling_edges"] for r in rows)),
           "coupling_max": int(max(r["coupling_edges"] for r in rows)),
           "dp_max": float(np.nanmax([r["dp"] for r in rows])),
           "newton_its_mean": float(np.mean([r["newton_its"] for r in rows])),
           # steps retried with a smaller Δt (the last one may be short to land on t_end)
           "halvings": int(np.sum(np.array([r["dt"] for r in rows[:-1]]) < 0.999 * dt))}
    for sfx in [""] + sorted(k[len("contact_active"):] for k in rows[0] if k.startswith("contact_active_")):
        active = np.array([r["contact_active" + sfx] for r in rows]) > 0
        if active.any():
            out["contact_first" + sfx] = float(t[active][0])
            out["contact_last" + sfx] = float(t[active][-1])
            on = np.flatnonzero(np.diff(active.astype(int)) == 1) + 1
            off = np.flatnonzero(np.diff(active.astype(int)) == -1) + 1
            out["contact_starts" + sfx] = t[on].tolist() if len(on) else [float(t[active][0])]
            out["contact_ends" + sfx] = t[off].tolist()
    stopped = np.array([r["stop_force"] > 0 for r in rows])
    if stopped.any():
        out["stop_first"], out["stop_last"] = float(t[stopped][0]), float(t[stopped][-1])
        out["stop_gap_min"] = float(np.nanmin([r["stop_gap"] for r in rows]))
        out["rod_error_max"] = float(np.nanmax(np.abs([r["rod_error"] for r in rows])))
    split = {k: float(np.sum([r[k] for r in rows])) for k in
             ("t_adapt", "t_map", "t_assemble", "t_factor", "t_solve", "t_step")}
    out["time_split_s"] = split
    out["factor_solve_share"] = (split["t_factor"] + split["t_solve"]) / max(split["t_step"], 1e-300)
    return out
