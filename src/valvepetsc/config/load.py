"""Run files (TOML) → :class:`~valvepetsc.config.schema.Run`: every table read with the
shared reader (:mod:`valvepetsc.config.units`), validated and converted to SI."""

from __future__ import annotations

import math
import tomllib
from dataclasses import MISSING, fields, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

from valvepetsc.config.schema import (EXPERIMENTS, REFERENCE_KEYS, RIGID_BODIES, SPACE_FORMS, STRIP_SIDES,
                                      TIME_FORMS, BC, CentrelineStrip, Checkpoint, Clamp, Contact, CutCell, Fluid,
                                      Leaflet, MeshMotion, MeshSpec, Muscle, Post, Profile, Run, SolidCase,
                                      SolidContact, SolidLoad, Strip, Time, Wall)
from valvepetsc.config.units import (ConfigError, Table, count, next_to, part_names, point, quantity, read_text, reads,
                                     si_unit, tables, vector)
from valvepetsc.contact import Circle, HalfPlane, Line
from valvepetsc.contact_pair import GAPS
from valvepetsc.materials import DEFAULT_FORM, FORMS, LAWS, Material, MaterialError, NeoHookean


def _waveform(v: Any, root: Path, where: str) -> tuple[tuple[float, float], ...]:
    """The (t, factor) pairs of a ``table`` profile: inline ``[[t, f], …]`` or a CSV file
    next to the run file (:func:`_csv_rows`)."""
    if isinstance(v, str):
        v, where = _csv_rows(next_to(root, v, f"{where}: a table file")), str(root / v)
    if not isinstance(v, list) or len(v) < 2 or any(
            not isinstance(r, list) or len(r) != 2 or not all(isinstance(c, (int, float)) and not isinstance(c, bool)
                                                            and math.isfinite(c) for c in r) for r in v):
        raise ConfigError(f"{where}: expected at least two [t, factor] pairs of numbers")
    t = [float(r[0]) for r in v]
    if any(b <= a for a, b in zip(t, t[1:])):
        raise ConfigError(f"{where}: the times must increase strictly")
    return tuple((float(a), float(b)) for a, b in v)


def _csv_rows(f: Path, columns: str = "t, factor", increasing: bool = True) -> list[list[float]]:
    """The rows of a CSV table: UTF-8 (a byte-order mark is dropped), one row of the two
    ``columns`` per line, a trailing comma allowed; blank lines and lines starting with ``#``
    are skipped; the first other line is a header if it holds two names (each starting with
    a letter, neither a number); every other line is two finite numbers (the first
    increasing, if ``increasing``), or a :class:`ConfigError` names its line."""
    if not f.is_file():
        raise ConfigError(f"table file not found: {f}")
    rows: list[list[float]] = []
    first = True
    for i, line in enumerate(read_text(f).splitlines(), 1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        cells = [c.strip() for c in text.split(",")]
        if len(cells) > 2 and cells[-1] == "":
            cells.pop()
        numbers = [_number(c) for c in cells]
        header, first = first and all(x is None and c[:1].isalpha() for x, c in zip(numbers, cells)), False
        if header and len(cells) == 2:
            continue
        if header:
            raise ConfigError(f"{f}:{i}: a header names two columns ('{columns}'), got {line!r}")
        if len(cells) != 2 or None in numbers:
            raise ConfigError(f"{f}:{i}: expected two numbers '{columns}', got {line!r}")
        if not all(math.isfinite(x) for x in numbers):
            raise ConfigError(f"{f}:{i}: the numbers must be finite, got {line!r}")
        if increasing and rows and numbers[0] <= rows[-1][0]:
            raise ConfigError(f"{f}:{i}: the times must increase strictly ({numbers[0]:g} after {rows[-1][0]:g})")
        rows.append(numbers)
    return rows


def _number(cell: str) -> float | None:
    try:
        return float(cell)
    except ValueError:
        return None


@reads("profile", "A boundary value (`u`, `u1`, `u2` or `p` of a `[[bc]]`) is a quantity, constant in "
       "space and time, or this table: g(x, t) = amplitude · space(x) · time(t), e.g. "
       "`u1 = { amplitude = \"0.2 m/s\", time = \"sin\", period = \"1 s\" }`.",
       header="A profile (the table form of `u`, `u1`, `u2`, `p`)")
def _profile(v: Any, dim: str, where: str, root: Path) -> Profile:
    if not isinstance(v, Mapping):
        return Profile(quantity(v, dim, where))
    t = Table(v, where)
    form = t.get("time", "constant", str, choices=TIME_FORMS,
                 doc="time(t): 1; sin(2πt/period); ½(1 − cos(π min(t/period, 1))); ½(1 − cos(2πt/period)) for "
                     "t < period, then 0 (a pulse); or the waveform `table`")
    table = _waveform(t.get("table", doc="`time = \"table\"`: (t [s], factor) pairs, inline `[[0, 0], [0.3, 1], …]` "
                                         "or a CSV file next to the run file (an optional header line `t, factor`, then one "
                                         "`t, factor` row per line), interpolated linearly"),
                      root, f"{where}.table") if form == "table" else ()
    p = Profile(t.q("amplitude", dim, doc="the value's scale (a velocity or a pressure, as the key)"),
                t.get("space", "uniform", str, choices=SPACE_FORMS,
                      doc="space(x): 1, or 4s(1 − s) across the boundary part (s ∈ [0, 1])"), form,
                t.q("period", "time", 1.0, positive=True, doc="the period of `sin` and the length of `ramp`"), table,
                t.get("periodic", False, bool, doc="`time = \"table\"`: repeat the table with period "
                                                   "t_last − t_first (otherwise its end values hold)")
                if form == "table" else False)
    t.done()
    return p


@reads("post")
def _sections(t: "Table") -> tuple[float, ...]:
    v = t.get("flux_x", [], doc="x of the vertical sections (a length or a list, one per leaflet, else the last "
                                "is shared) through which the flux and the leakage are measured (FSI runs)")
    where = f"{t.where}.flux_x"
    return tuple(quantity(x, "length", where) for x in v) if isinstance(v, list) else (quantity(v, "length", where),)


@reads("post", "Derived quantities of a run: forces and their coefficients, a pressure drop, sections for the "
                "flux (§5; the DFG benchmark's normalisation).")
def _post(t: "Table") -> Post:
    pts = t.get("pressure_points", [], list, doc="two points [[x, y], [x, y]] (lengths; [x, y, z] on a 3D mesh): "
                                                  "Δp = p(first) − p(second) (flow runs)")
    if pts and (len(pts) != 2 or any(not isinstance(p, list) or len(p) not in (2, 3) or len(p) != len(pts[0])
                                     for p in pts)):
        raise ConfigError(f"{t.where}.pressure_points: expected two [x, y] (or two [x, y, z]) points")
    r = t.sub("reference", {}, doc="Published values to print the relative errors against (flow runs), plain "
                                   "numbers: any of `c_D`, `c_L`, `dp`, `St`, `c_D_max`, `c_L_max`.")
    ref = {k: float(r.get(k, kind=(int, float))) for k in REFERENCE_KEYS if k in r.data}
    r.done()
    post = Post(t.get("forces", None, str, doc="the boundary part whose drag and lift are computed "
                                               "(a volume integral), with c = 2F/(ρ U_mean² D H)"),
                t.q("U_mean", "velocity", 1.0, positive=True, doc="U_mean of the force coefficients"),
                t.q("D", "length", 1.0, positive=True, doc="D of the force coefficients and the Strouhal number"),
                tuple(tuple(quantity(c, "length", f"{t.where}.pressure_points") for c in p) for p in pts),
                MappingProxyType(ref), _sections(t),
                {None: None, "+x": 1, "-x": -1}[t.get("forward", None, str, choices=("+x", "-x"),
                                                      doc="the valve's forward direction (FSI runs: the valve "
                                                          "metrics' flows and Δp are signed by it); unset: the "
                                                          "way the leaflets' tips point from their attachments "
                                                          "at t = 0 (docs/metrics.md)")],
                t.q("H", "length", 1.0, positive=True, doc="H of the force coefficients: the body's span on a 3D "
                                                          "mesh (DFG 3D: the channel's height), 1 in 2D (forces "
                                                          "per depth)"))
    t.done()
    return post


@reads("solid.muscle", "The leaflet's papillary muscle of §5.2 (`valvepetsc.muscle`): a rigid rod from the "
                        "leaflet's tip to a point A that slides along the wall and may not pass x = `stop`. "
                        "With a single `[solid]` it may also be given as a top-level `[muscle]`.")
def _muscle(t: Table) -> Muscle:
    m = Muscle(point(t.get("A", doc="[x, y] (lengths): A at t = 0, on a straight wall y = const"), f"{t.where}.A"),
               t.q("stop", "length", doc="A may not pass x = stop (downstream of A)"),
               t.q("scaling", "pressure", None, positive=True,
                   doc="complementarity scaling of the stop's contact row (moves no converged state); "
                       "default the leaflet's G"))
    t.done()
    if m.stop <= m.A[0]:
        raise ConfigError(f"{t.where}.stop: must lie downstream of A (x > {m.A[0]})")
    return m


def _law_keys() -> dict:
    """The reference's rows of every law's keys (:attr:`keys` of its record)."""
    rows = {}
    for name, cls in LAWS.items():
        defaults = {f.name: f.default for f in fields(cls)}
        for key, (dim, doc) in cls.keys.items():
            row = rows.setdefault(key, {"doc": [], "type": "integer" if dim is int else "number" if dim == "1"
                                        else "quantity",
                                        "unit": "" if dim is int else si_unit(dim),
                                        "default": defaults[key]})
            row["doc"].append(f"{name}: {doc}")
    return {k: {**r, "doc": "; ".join(r["doc"])} for k, r in rows.items()}


@reads("solid.material", "A leaflet's material law (`valvepetsc.materials`): `law`, its keys and `form`; instead "
                         "of `G` beside the leaflet's keys (the paper's neo-Hookean solid).", named=_law_keys)
def _material(t: Table) -> Material:
    """A ``[material]`` / ``[solid.material]`` table: ``law`` (default ``neo-hookean``), the
    law's keys (:attr:`keys` of its record, with their dimensions and meanings) and ``form``."""
    law = t.get("law", "neo-hookean", str, choices=LAWS, doc="the law: its keys below")
    cls = LAWS[law]
    required = {f.name for f in fields(cls) if f.default is MISSING}
    kw = {"form": t.get("form", DEFAULT_FORM, str, choices=FORMS,
                        doc="cauchy: P pulled back from σ (Eq. 6's form); energy: P = ∂Ψ/∂F (a symmetric "
                            "tangent)")}
    for key, (dim, _) in cls.keys.items():
        if key not in t.data and key not in required:
            continue
        if dim is int:
            v = t.get(key, kind=int)
            if isinstance(v, bool):
                raise ConfigError(f"{t.where}.{key}: expected an integer, got {v!r}")
            kw[key] = v
        elif dim == "angle" and not isinstance(t.get(key), str):
            raise ConfigError(f"{t.where}.{key}: give the angle with its unit, e.g. \"30 deg\"")
        else:
            kw[key] = t.q(key, dim)
    t.done()
    try:
        return cls(**kw)
    except MaterialError as e:
        raise ConfigError(f"{t.where}.{e.key}: {e.reason}") from None


@reads("solid")
def _leaflet_material(t: Table) -> Material:
    """A leaflet's law: its ``[solid.material]`` table, or ``G`` alone (Eq. 6)."""
    if "material" not in t.data:
        return NeoHookean(t.q("G", "pressure", positive=True, doc="shear modulus of the incompressible neo-Hookean "
                                                                  "solid (Eq. 6), unless `[solid.material]` gives "
                                                                  "the law"))
    if "G" in t.data:
        raise ConfigError(f"{t.where}: give G in its material table, not beside it")
    return _material(t.sub("material"))


@reads("solid", "One leaflet (`[solid]`), or one table each (`[[solid]]`, leaflet i is entry i). Its shape is "
                 "given by exactly one of `attach`/`tip` (a straight strip), `centreline` or `mesh` "
                 "(`valvepetsc.leaflets` places it; README, Leaflets).", header="`[solid]` or `[[solid]]`")
def _leaflet(t: Table, root: Path, muscle: Table | None = None) -> Leaflet:
    """One leaflet table (a mesh file next to the run file in ``root``); ``muscle`` the old
    top-level ``[muscle]`` of a single ``[solid]``."""
    given = [k for k, keys in (("straight", ("attach", "tip")), ("centreline", ("centreline",)),
                               ("mesh", ("mesh",))) if any(x in t.data for x in keys)]
    if len(given) != 1:
        raise ConfigError(f"{t.where}: give the shape by exactly one of 'attach'/'tip' (straight), "
                          f"'centreline' or 'mesh'" + (f", not {' and '.join(given)}" if given else ""))
    shape = given[0]
    kw: dict[str, Any] = {}
    if shape == "straight":
        kw["attach"] = point(t.get("attach", doc="straight strip: [x, y] of the coupled side's end on a wall"),
                             f"{t.where}.attach")
        kw["tip"] = point(t.get("tip", doc="straight strip: [x, y] of the coupled side's free end"), f"{t.where}.tip")
    elif shape == "centreline":
        pts = t.get("centreline", kind=(list, str),
                    doc="points [[x, y], …] from the attachment (on a wall) to the tip, or a CSV file of them next "
                        "to the run file (two columns x, y in m): a strip of width `thickness` around the natural "
                        "cubic spline through them")
        where = f"{t.where}.centreline"
        if isinstance(pts, str):
            f = next_to(root, pts, f"{where}: a centre-line file")
            pts, where = _csv_rows(f, "x, y", increasing=False), str(f)
        if len(pts) < 2:
            raise ConfigError(f"{where}: expected at least two points [x, y]")
        kw["centreline"] = tuple(point(p, f"{where}[{i}]") for i, p in enumerate(pts))
        if any(a == b for a, b in zip(kw["centreline"], kw["centreline"][1:])):
            raise ConfigError(f"{t.where}.centreline: two consecutive points coincide")
    else:
        kw["mesh"] = next_to(root, t.get("mesh", kind=str, doc="a gmsh file (next to the run file) of 9-node "
                                                               "quadrilaterals whose named physical lines are the "
                                                               "parts"), f"{t.where}.mesh")
    if shape != "mesh":
        kw["thickness"] = t.q("thickness", "length", positive=True, doc="the strip's width normal to it")
        kw["n_along"] = t.get("n_along", 20, int, doc="Q2 elements along the strip")
        kw["n_across"] = t.get("n_across", 2, int, doc="Q2 elements across the strip")
        if kw["n_along"] < 1 or kw["n_across"] < 1:
            raise ConfigError(f"{t.where}: n_along and n_across must be ≥ 1")
    contact = t.get("contact", None, list, doc="the parts forming γ^c against the contact wall (§4.3); default the "
                                               "coupled side")
    if contact is not None and not all(isinstance(c, str) for c in contact):
        raise ConfigError(f"{t.where}.contact: expected a list of part names")
    if "muscle" in t.data:
        if muscle is not None:
            raise ConfigError(f"{t.where}.muscle: the muscle is given twice (also as [muscle])")
        muscle = t.sub("muscle")
    s = Leaflet(_leaflet_material(t), shape, **kw,
                coupled=t.get("coupled", "right", str, doc="the part carrying γ^s, coupled to the fluid"),
                clamp=t.get("clamp", "attachment", str, doc="the part held still, u_s = 0 (Eq. 20)"),
                contact=None if contact is None else tuple(contact),
                muscle=None if muscle is None else _muscle(muscle),
                rho=t.q("rho", "density", 0.0, nonnegative=True, doc="the leaflet's density (0: quasi-static, "
                                                                     "the paper's Eq. 4)"))
    t.done()
    return s


@reads("")
def _leaflets(top: Table, root: Path) -> tuple[Leaflet, ...]:
    """``[solid]`` (one leaflet, its muscle in ``[muscle]``) or ``[[solid]]`` (one table each)."""
    v = top.get("solid")
    muscle = top.sub("muscle", doc="The muscle of a single `[solid]` (as `[solid.muscle]`).") \
        if "muscle" in top.data else None
    if isinstance(v, list):
        if muscle is not None:
            raise ConfigError(f"{top.where}.muscle: with [[solid]], give each leaflet's muscle as [solid.muscle]")
        if not v:
            raise ConfigError(f"{top.where}.solid: no leaflet")
        return tuple(_leaflet(t, root) for t in tables(top, "solid"))
    return (_leaflet(top.sub("solid"), root, muscle),)


@reads("cutcell", "The cut-cell adapter (§4.1) and the coupling's multiplier (§4.2), FSI runs.")
def _cutcell(t: Table) -> CutCell:
    c = CutCell(t.q("eps_hat", "1", 0.2, doc="ε̂ of §4.1.1, in (0, 0.5): a cut nearer a vertex than ε̂ of the "
                                             "edge moves the vertex onto γ^s"),
                t.get("smoothing_layers", 2, int, doc="layers of vertices around γ^f smoothed (Eq. 17), ≥ 0"),
                t.get("coupling", True, bool, doc="false switches the FSI coupling off (only to show that the leakage "
                                                  "tests can fail)"),
                t.get("free_end", True, bool, doc="the free-end multiplier of §4.2 at an open γ^s end"),
                t.get("multiplier", "p1disc", str, choices=("p1disc", "p1"),
                      doc="λ^fsi's space on γ^f: discontinuous P1 (§4.2) or continuous P1 (leaks, README)"),
                t.get("ends", "vertex", str, choices=("vertex", "cut"),
                      doc="an open γ^s end inside a triangle: made a mesh vertex, or §4.1.1's cut (the end's piece "
                          "uncoupled)"),
                t.q("film", "1", 0.01, doc="a free end closer to the contact wall than film × the wall's edge there "
                                          "is cut on the wall (the film closed), in [0, 0.5); 0 cuts films of any "
                                          "thickness"),
                t.get("chords", "keep", str, choices=("keep", "cut"),
                      doc="a base edge whose two ends lie on γ^s and which γ^s follows: kept whole as a γ^f edge, or "
                          "cut where γ^s crosses it (the paper's cut; by round-off on a straight stretch, so that the "
                          "cut flickers from step to step: docs/time-steps.md)"))
    if not 0.0 < c.eps_hat < 0.5:
        raise ConfigError(f"{t.where}.eps_hat: must lie in (0, 0.5), got {c.eps_hat}")
    if not 0.0 <= c.film < 0.5:
        raise ConfigError(f"{t.where}.film: must lie in [0, 0.5), got {c.film}")
    if c.smoothing_layers < 0:
        raise ConfigError(f"{t.where}.smoothing_layers: must be ≥ 0")
    t.done()
    return c


BC_TYPES = ("velocity", "slip", "pressure", "free", "backflow", "resistance", "windkessel")


@reads("bc", "One boundary condition on a named part of the mesh; where conditions on several parts meet, the "
             "later one wins.")
def _bc(t: Table, root: Path) -> BC:
    where = t.where
    boundary = t.get("boundary", kind=str, doc="the mesh's boundary part (a physical group name)")
    kind = t.get("type", "velocity", str, choices=BC_TYPES,
                 doc="prescribed velocity components; slip (normal velocity 0); pressure (σ·n = −p n, Eq. 21); "
                     "free (traction-free); backflow (stabilises an open part where fluid may enter); resistance "
                     "(p = R Q, Q the outflow); windkessel (p = R Q + p_c, C dp_c/dt = Q − p_c/R_d)")
    if kind == "velocity":
        u1 = t.get("u1", None, doc="velocity: u_x, a velocity or a profile (unset: free)")
        u2 = t.get("u2", None, doc="velocity: u_y, a velocity or a profile (unset: free)")
        u3 = t.get("u3", None, doc="velocity: u_z on a 3D mesh, a velocity or a profile (unset: free)")
        if "u" in t.data:
            if u1 is not None or u2 is not None or u3 is not None:
                raise ConfigError(f"{where}: give 'u' or 'u1'/'u2'/'u3', not both")
            u1 = u2 = u3 = t.get("u", doc="velocity: every component (u1 = u2 [= u3] = u)")
        prof = [None if u is None else _profile(u, "velocity", f"{where}.u{i + 1}", root)
                for i, u in enumerate((u1, u2, u3))]
        bc = BC(boundary, kind, prof[0], prof[1], u3=prof[2])
        if bc.u1 is None and bc.u2 is None and bc.u3 is None:
            raise ConfigError(f"{where}: a velocity condition needs 'u', 'u1', 'u2' or 'u3'")
    elif kind == "pressure":
        bc = BC(boundary, kind, p=_profile(t.get("p", doc="pressure: p, a pressure or a profile"), "pressure",
                                           f"{where}.p", root))
    elif kind in ("slip", "free"):
        bc = BC(boundary, kind)
    elif kind == "backflow":
        bc = BC(boundary, kind, beta=t.q("beta", "1", 1.0, positive=True, doc="backflow: the stabilisation's factor"))
    else:
        R = None if t.get("R", "matched", doc="resistance, windkessel: R (Pa s/m², per unit depth), or \"matched\": "
                                              "the characteristic impedance ρ c0 / A of the compliant wall the part "
                                              "meets (fluid runs)") == "matched" \
            else t.q("R", "resistance", positive=True)
        bc = BC(boundary, kind, R=R, **({"R_d": t.q("R_d", "resistance", positive=True,
                                                    doc="windkessel: the distal resistance R_d"),
                                         "C": t.q("C", "compliance", positive=True,
                                                  doc="windkessel: the compliance C (m²/Pa per unit depth)")}
                                        if kind == "windkessel" else {}))
    t.done()
    return bc


@reads("wall", "A compliant wall (fluid and fsi runs): the boundary part moves along its normal by η, a thin elastic "
               "wall ρ_w h η_tt + k (η + τ η_t) − T (η_ss + τ η_tss) = f, k = E h / ((1 − ν²) R²), driven by the "
               "fluid's traction, its ends fixed; the mesh follows (docs/walls.md).")
def _wall(t: Table) -> Wall:
    stations = t.get("stations", [], list, doc="points [x, y]: η at the wall point nearest each is a history column "
                                               "`eta_<part>_<i>`")
    w = Wall(t.get("part", kind=str, doc="the boundary part that is the wall (one open line of edges; no [[bc]] on it)"),
             t.q("E", "pressure", positive=True, doc="the wall's Young's modulus"),
             t.q("nu", "1", doc="its Poisson's ratio, in (−1, 0.5]"),
             t.q("thickness", "length", positive=True, doc="its thickness h"),
             t.q("rho", "density", positive=True, doc="its density ρ_w"),
             t.q("R", "length", None, positive=True, doc="the radius in k (default: the channel's half-height, the "
                                                         "wall's distance to a slip axis)"),
             t.q("tension", "force_per_length", 0.0, nonnegative=True, doc="the longitudinal tension T"),
             t.q("damping", "time", 0.0, nonnegative=True, doc="the Kelvin–Voigt relaxation time τ (viscoelastic "
                                                               "damping)"),
             tuple(point(p, f"{t.where}.stations[{i}]") for i, p in enumerate(stations)))
    if not -1.0 < w.nu <= 0.5:
        raise ConfigError(f"{t.where}.nu: must lie in (-1, 0.5], got {w.nu}")
    t.done()
    return w


@reads("mesh_motion", "How the base mesh follows the compliant walls (runs with [[wall]]): the harmonic "
                      "extension of their displacement (valvepetsc.motion).")
def _motion(t: Table) -> MeshMotion:
    m = MeshMotion(t.q("stiffening", "1", 1.0, nonnegative=True,
                       doc="χ: each cell's stiffness (mean area / its area)^χ, small cells move nearly rigidly"))
    t.done()
    return m


@reads("")
def _walls(top: Table, bcs: tuple[BC, ...], experiment: str) -> tuple[Wall, ...]:
    """The ``[[wall]]`` tables: compliant walls of a fluid run, each on a part no ``[[bc]]``
    names; a ``matched`` resistance needs one."""
    walls = tuple(_wall(t) for t in tables(top, "wall", doc="The compliant walls (fluid and fsi runs)."))
    where = f"{top.where}.wall"
    parts = [w.part for w in walls]
    if len(set(parts)) != len(parts):
        raise ConfigError(f"{where}: part '{next(p for p in parts if parts.count(p) > 1)}' is given twice")
    for i, bc in enumerate(bcs):
        if bc.boundary in parts:
            raise ConfigError(f"{top.where}.bc[{i}]: boundary '{bc.boundary}' is a compliant wall ([[wall]]): "
                              "its velocity is the wall's, remove this condition")
        if bc.kind in ("resistance", "windkessel"):
            if experiment != "fluid":
                raise ConfigError(f"{top.where}.bc[{i}]: a {bc.kind} outlet is available in fluid runs only, so far")
            if bc.R is None and not walls:
                raise ConfigError(f"{top.where}.bc[{i}].R: 'matched' needs a compliant wall ([[wall]]) to match")
    return walls


@reads("mesh", "The solid experiment's solid, given by exactly one of `p0`/`p1` (a straight strip of Q2 elements, "
               "`valvepetsc.solidmesh.strip`), `centreline` (a strip along a curve) or `file` (a gmsh file of 9-node "
               "quadrilaterals whose named physical lines are the parts); strips have the parts `attachment`, "
               "`tip`, `left`, `right`.", experiment="solid")
def _solid_shape(t: Table, root: Path) -> Strip | CentrelineStrip | MeshSpec:
    """The solid experiment's ``[mesh]``: a straight strip (``p0``, ``p1``), a strip along a
    ``centreline`` (+ ``thickness``, ``n_along``, ``n_across``, ``side``) or a gmsh ``file``
    (+ ``build``, ``params``)."""
    given = [k for k, keys in (("strip", ("p0", "p1")), ("centreline", ("centreline",)), ("file", ("file",)))
             if any(x in t.data for x in keys)]
    if len(given) != 1:
        raise ConfigError(f"{t.where}: give the shape by exactly one of 'p0'/'p1' (a straight strip), "
                          f"'centreline' or 'file'" + (f", not {' and '.join(given)}" if given else ""))
    if given[0] == "file":
        s = MeshSpec(next_to(root, t.get("file", kind=str, doc="a gmsh file (next to the run file) of 9-node "
                                                               "quadrilaterals with named physical lines (the "
                                                               "parts) and, optionally, the direction view `fibre` "
                                                               "(docs/materials.md)"), f"{t.where}.file"),
                     t.get("build", None, str, doc="a `valvepetsc.geometry` builder that writes `file` (e.g. "
                                                   "`cook`), run when the file or its recipe is missing or old"),
                     MappingProxyType(dict(t.get("params", {}, dict, doc="the builder's keywords (SI numbers), "
                                                                          "e.g. `{ n = 16 }`"))))
        t.done()
        return s
    kw = {"thickness": t.q("thickness", "length", positive=True, doc="the strip's width"),
          "n_along": count(t, "n_along", 20, 1, doc="Q2 elements along"),
          "n_across": count(t, "n_across", 2, 1, doc="Q2 elements across")}
    if given[0] == "strip":
        s = Strip(point(t.get("p0", doc="[x, y]: the reference line's start (the attachment)"), f"{t.where}.p0"),
                  point(t.get("p1", doc="[x, y]: the reference line's end (the tip)"), f"{t.where}.p1"), **kw,
                  side=t.get("side", "left", str, choices=STRIP_SIDES, doc="where the strip lies of its line"))
        if s.p0 == s.p1:
            raise ConfigError(f"{t.where}: p0 and p1 must differ")
    else:
        pts = t.get("centreline", kind=list, doc="[[x, y], …]: points of the strip's line from the attachment "
                                                 "to the tip (a natural cubic spline through them; cross-sections "
                                                 "normal to it)")
        s = CentrelineStrip(tuple(point(p, f"{t.where}.centreline[{i}]") for i, p in enumerate(pts)), **kw,
                            side=t.get("side", "centre", str, choices=STRIP_SIDES))
        if len(s.points) < 2 or any(a == b for a, b in zip(s.points, s.points[1:])):
            raise ConfigError(f"{t.where}.centreline: expected at least two points [x, y], no two "
                              "consecutive ones equal")
    t.done()
    return s


def _probes(t: Table) -> Mapping[str, tuple[float, float]]:
    """``[probes]``: name = [x, y] points."""
    pr = MappingProxyType({k: point(t.get(k), f"{t.where}.{k}") for k in list(t.data)})
    t.done()
    return pr


@reads("clamp", "u_s = 0 on boundary parts (Eq. 20).", experiment="solid")
def _clamp(t: Table) -> Clamp:
    comps = t.get("components", [0, 1], list, doc="the components held: 0 (x) and/or 1 (y)")
    if (not comps or len(set(comps)) != len(comps)
            or not all(c in (0, 1) and not isinstance(c, bool) for c in comps)):
        raise ConfigError(f"{t.where}.components: expected a list of 0 (x) and/or 1 (y)")
    c = Clamp(part_names(t, "parts", doc="the strip's parts held"), tuple(comps))
    t.done()
    return c


@reads("pressure", "A load × the load factor: `[[pressure]]` a follower pressure, `[[traction]]` a dead traction.",
       header="`[[pressure]]` and `[[traction]]` (experiment = \"solid\")", experiment="solid")
def _load(t: Table, kind: str) -> SolidLoad:
    if kind == "pressure":
        value = t.q("value", "pressure", doc="pressure: its value (> 0 pushes into the solid); traction: "
                                              "[t_x, t_y] per reference length")
    else:
        value = vector(t.get("value"), "pressure", f"{t.where}.value")
    ld = SolidLoad(kind, t.get("part", kind=str, doc="the strip's part it acts on"), value)
    t.done()
    return ld


@reads("contact.body", "The rigid surface (`valvepetsc.contact`).", experiment="solid")
def _rigid_body(t: Table) -> HalfPlane | Circle:
    """A rigid surface of :mod:`valvepetsc.contact` (``line``: a half-plane bounded by the
    line through ``p0``, ``p1``, the solid on its ``side``)."""
    kind = t.get("type", kind=str, choices=RIGID_BODIES,
                 doc="line (the half-plane bounded by the line p0 p1), half_plane (point, normal), circle")
    if kind == "line":
        p0 = point(t.get("p0", doc="line: [x, y], a point of the line"), f"{t.where}.p0")
        p1 = point(t.get("p1", doc="line: [x, y], another point of the line"), f"{t.where}.p1")
        side = t.get("side", "left", str, choices=("left", "right"), doc="line: the solid's side of p0 → p1")
        if p0 == p1:
            raise ConfigError(f"{t.where}: p0 and p1 must differ")
        body = Line(p0, p1, side)
    elif kind == "half_plane":
        normal = vector(t.get("normal", doc="half_plane: [n_x, n_y], pointing to the solid's side"), "1",
                        f"{t.where}.normal")
        if not any(normal):
            raise ConfigError(f"{t.where}.normal: must be a non-zero vector")
        body = HalfPlane(point(t.get("point", doc="half_plane: [x, y] on its boundary"), f"{t.where}.point"), normal)
    else:
        body = Circle(point(t.get("centre", doc="circle: [x, y]"), f"{t.where}.centre"),
                      t.q("radius", "length", positive=True, doc="circle: its radius"),
                      t.get("inside", False, bool, doc="circle: the solid inside it (else outside)"))
    t.done()
    return body


@reads("contact", "Rigid contact of the strip's nodes on some parts with a surface (γ^c, §4.3).",
       experiment="solid")
def _solid_contact(t: Table) -> SolidContact:
    c = SolidContact(part_names(t, "parts", doc="the parts whose nodes form γ^c"), _rigid_body(t.sub("body")),
                     t.q("c", "pressure", None, positive=True,
                         doc="complementarity scaling of Eq. 15's row (moves no converged state); default G"))
    t.done()
    return c


def _pairs(v: list, n: int, where: str) -> tuple[tuple, ...]:
    """Leaflet–leaflet contact pairs [slave, master] or [slave, master, parts] (0-based
    ``[[solid]]`` indices; ``parts``: the slave's γ^c for this pair, default its
    ``contact``)."""
    out = []
    for i, p in enumerate(v):
        if (not isinstance(p, list) or len(p) not in (2, 3) or not all(type(k) is int for k in p[:2])
                or not all(0 <= k < n for k in p[:2]) or p[0] == p[1]):
            raise ConfigError(f"{where}[{i}]: a pair is [slave, master], two different leaflet "
                              f"indices in 0..{n - 1}, got {p!r}")
        parts = None
        if len(p) == 3:
            parts = (p[2],) if isinstance(p[2], str) else p[2]
            if not isinstance(parts, list | tuple) or not parts or not all(isinstance(q, str) for q in parts):
                raise ConfigError(f"{where}[{i}]: the third entry is the slave's parts, a name or "
                                  f"a list of names, got {p[2]!r}")
            parts = tuple(parts)
        out.append((p[0], p[1], parts))
    if len({(s, m, q) for s, m, q in out}) != len(out):
        raise ConfigError(f"{where}: a pair is given twice")
    return tuple(out)


@reads("", experiment="solid")
def _solid_case(top: Table, root: Path) -> SolidCase:
    """Tables of a ``solid`` run file: ``[mesh]`` (:func:`_solid_shape`), ``[material]``,
    ``[[clamp]]``, ``[[pressure]]``, ``[[traction]]``, ``[[contact]]``, ``[steps]``,
    ``[probes]``."""
    shape = _solid_shape(top.sub("mesh"), root)
    material = _material(top.sub("material", doc="The solid's material law, as a leaflet's `[solid.material]`."))
    clamps = tuple(_clamp(t) for t in tables(top, "clamp"))
    loads = tuple(_load(t, kind) for kind in ("pressure", "traction") for t in tables(top, kind))
    contacts = tuple(_solid_contact(t) for t in tables(top, "contact"))
    st = top.sub("steps", {}, doc="The quasi-static load steps (Eq. 4): up to the full loads, then back to none.")
    up = count(st, "up", 10, 1, doc="load steps up to the full loads")
    down = count(st, "down", 0, 0, doc="load steps back to none")
    st.done()
    probes = _probes(top.sub("probes", {}, doc="Named reference points `name = [x, y]` (solid runs) whose "
                                               "displacement at every load step goes to results.json "
                                               "(`probes.<name>.u`, `probes.<name>.X`)."))
    return SolidCase(shape, material, clamps, loads, contacts, up, down, probes)


@reads("time", "Steady, or time steps from 0 to `t_end`: of a fixed `dt`, or chosen by an error estimate "
               "(`tolerance`, docs/time-steps.md).")
def _time(tt: Table) -> Time:
    """The ``[time]`` table of a time-dependent (fluid or fsi) run."""
    every = tt.data.get("save_every")
    if isinstance(every, int) and not isinstance(every, bool):  # before issue 28 a number of steps
        raise ConfigError(f"{tt.where}.save_every: a time, e.g. \"10 ms\" (a bare {every} was a number of steps)")
    dt = tt.q("dt", "time", positive=True, doc="the time step Δt; with `tolerance` the first step")
    time = Time(False, dt,
                tt.q("t_end", "time", positive=True, doc="the end time; without `tolerance` a whole number of steps dt"),
                tt.get("scheme", "euler", str, choices=("euler", "bdf2"),
                       doc="backward Euler (the paper's, §4.5) or variable-step BDF2"),
                tt.q("save_every", "time", None, positive=True,
                     doc="write the XDMF fields every this long (a time, e.g. \"10 ms\"; unset: every step)"),
                tt.q("tolerance", "1", None, positive=True,
                     doc="choose the steps by BDF2's local error estimate (scheme = \"bdf2\"): per step, the "
                         "estimated local error at most this of the leaflets' configuration (fsi runs: rms over "
                         "their nodes, in units of the largest leaflet's size) or of the fluid velocity (fluid runs: "
                         "rms over its nodes, in units of the run's velocity scale U) (docs/time-steps.md)"))
    lo = tt.q("dt_min", "time", None, positive=True, doc="with `tolerance`: the shortest step, and how closely a "
                                                         "contact event is located (default dt/1000)")
    hi = tt.q("dt_max", "time", None, positive=True, doc="with `tolerance`: the longest step (default t_end/10)")
    if not time.adaptive:
        for key, v in (("dt_min", lo), ("dt_max", hi)):
            if v is not None:
                raise ConfigError(f"{tt.where}.{key}: only with `tolerance` (error-controlled steps)")
        n = time.t_end / time.dt
        if round(n) < 1 or abs(n - round(n)) > 1e-6 * n:
            raise ConfigError(f"{tt.where}.t_end: must be a whole number of steps dt (t_end / dt = {n:.6g})")
        return time
    if time.scheme != "bdf2":
        raise ConfigError(f"{tt.where}.tolerance: error-controlled steps need scheme = \"bdf2\" (the estimate "
                          f"is BDF2's), got \"{time.scheme}\"")
    lo = dt / 1000 if lo is None else lo
    hi = time.t_end / 10 if hi is None else hi
    if lo > hi:
        raise ConfigError(f"{tt.where}: dt_min = {lo:.6g} s exceeds dt_max = {hi:.6g} s")
    if not lo <= dt <= hi:
        raise ConfigError(f"{tt.where}.dt: the first step {dt:.6g} s lies outside [dt_min, dt_max] = "
                          f"[{lo:.6g}, {hi:.6g}] s")
    return replace(time, dt_min=lo, dt_max=hi)


@reads("", "The keys outside any table.")
def load(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Run:
    """Read and validate a run file.  Raises :class:`ConfigError` on any mistake."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"run file not found: {path}")
    root = path.parent  # every file the run file names lies next to it (config.units.next_to)
    try:
        data = tomllib.loads(read_text(path))
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML ({e})") from None
    for k, v in (overrides or {}).items():
        data[k] = v
    top = Table(data, str(path))
    name = top.get("name", path.stem, str, doc="the run's name (default: the run file's name without `.toml`); "
                                               "the output goes to `out/<name>/` next to the run file unless "
                                               "`[output] dir` says")
    experiment = top.get("experiment", "fluid", str, choices=EXPERIMENTS,
                         doc="fluid: a flow (Navier–Stokes, steady or in time); fsi: leaflets in a channel "
                             "(§4.5); solid: the standalone solid with rigid contact")

    extra = {}
    if experiment == "solid":  # no fluid: [mesh] is the solid, loads replace [[bc]]
        extra["solid_case"] = _solid_case(top, root)
        mesh = fluid = None
        time, bcs = Time(), ()
    else:
        m = top.sub("mesh", doc="The base fluid mesh (fluid and fsi runs).")
        mesh = MeshSpec(next_to(root, m.get("file", kind=str, doc="the gmsh `.msh` file with named physical groups, "
                                                                  "next to the run file (there a `build` writes "
                                                                  "it)"), f"{m.where}.file"),
                        m.get("build", None, str, doc="build `file` with this gmsh builder when it is missing or was "
                                                      "built from other parameters: dfg, slab, mitral_coarse, "
                                                      "mitral_coarse+, mitral_fine, channel, channel_plate, "
                                                      "half_channel (`valvepetsc.geometry`)"),
                        MappingProxyType(dict(m.get("params", {}, dict, doc="the builder's keyword arguments, SI "
                                                                           "numbers or lists of them ([x, y], "
                                                                           "wall_cuts)"))),
                        m.get("mirror", None, str, doc="a straight boundary part y = const: the mesh and its mirror "
                                                       "image across it (a half channel made whole)"))
        m.done()

        f = top.sub("fluid", doc="The Newtonian fluid.")
        fluid = Fluid(f.q("rho", "density", positive=True, doc="density ρ"),
                      f.q("eta", "viscosity", positive=True, doc="dynamic viscosity η"))
        f.done()

        tt = top.sub("time", {})
        steady = tt.get("steady", True, bool, doc="a steady solve (fluid runs); fsi runs need false")
        time = Time(True) if steady else _time(tt)
        tt.done()

        bcs = tuple(_bc(t, root) for t in tables(top, "bc"))
        extra["walls"] = _walls(top, bcs, experiment)
        extra["motion"] = _motion(top.sub("mesh_motion", {}))
        if extra["walls"] and time.steady:
            raise ConfigError(f"{path}.wall: compliant walls move in time (set [time] steady = false)")

    o = top.sub("output", {}, doc="Where the run writes.")
    output = next_to(root, o.get("dir", f"out/{name}", str, doc="the output folder, next to the run file (default "
                                                                "`out/<name>`); an earlier run's is replaced only "
                                                                "with --overwrite (docs/reliability.md)"),
                     f"{o.where}.dir: the output folder")
    o.done()

    petsc = MappingProxyType(dict(top.get("petsc", {}, dict, doc="PETSc options without the problem's prefix, e.g. "
                                                                "`snes_rtol = 1e-10`; the command line wins "
                                                                "(docs/solver.md)")))
    post = Post() if experiment == "solid" else _post(top.sub("post", {}))
    if experiment == "fsi":
        if time.steady:
            raise ConfigError(f"{path}.time: an fsi run is time-dependent (steady = false)")
        extra["leaflets"] = _leaflets(top, root)
        ct = top.sub("contact", {}, doc="Contact of the leaflets with a rigid wall (§4.3) and with each other.")
        extra["contact"] = Contact(
            ct.get("wall", None, str, doc="the straight boundary part the leaflets' γ^c may touch (unset: none)"),
            _pairs(ct.get("pairs", [], list, doc="leaflet–leaflet contacts: [slave, master] or [slave, master, "
                                                 "parts] (0-based `[[solid]]` indices; parts: the slave's γ^c for this "
                                                 "pair, a name or a list)"),
                   len(extra["leaflets"]), f"{ct.where}.pairs"),
            ct.get("gap", "node", str, choices=GAPS, doc="the pairs' gap: collocated at the slave's nodes (§4.3) or "
                                                         "the mortar mean over each node's support"),
            ct.q("scaling", "pressure", None, positive=True, doc="complementarity scaling c of Eq. 15's rows (moves "
                                                                 "no converged state); default each leaflet's G"),
            ct.q("clearance", "length", 0.0, nonnegative=True,
                 doc="γ^c is held this far off the wall (Eq. 15's gap measured to the wall moved into the fluid); "
                     "below the film rule's reach"))
        if extra["contact"].clearance and extra["contact"].wall is None:
            raise ConfigError(f"{ct.where}.clearance: needs a contact wall (its 'wall' key)")
        ct.done()
        extra["cutcell"] = _cutcell(top.sub("cutcell", {}))
        ck = top.sub("checkpoint", {}, doc="The HDF5 checkpoint `checkpoint.h5` in the output folder (FSI runs).")
        restart = ck.get("restart", None, str, doc="start a new run from this checkpoint file (next to the run "
                                                   "file, of the same meshes) instead of from rest; `--resume` "
                                                   "continues the run itself")
        extra["checkpoint"] = Checkpoint(ck.get("every", 100, int, doc="write it every this many steps (and at "
                                                                       "the end), ≥ 1"),
                                         None if restart is None else next_to(root, restart, f"{ck.where}.restart"))
        if extra["checkpoint"].every < 1:
            raise ConfigError(f"{ck.where}.every: must be ≥ 1")
        ck.done()
        extra["probes"] = _probes(top.sub("probes", {}, doc="Named points `name = [x, y]` in the fluid domain (FSI "
                                                             "runs): each adds the history columns `p_name`, "
                                                             "`ux_name`, `uy_name` and `in_leaflet_name` (the leaflet "
                                                             "it lies in at a step, −1: none; then the fluid's values "
                                                             "are nan); `upstream` and `downstream`, both or none, "
                                                             "give Δp = p(upstream) − p(downstream)."))
        if len({"upstream", "downstream"} & set(extra["probes"])) == 1:
            raise ConfigError(f"{path}.probes: upstream and downstream give Δp, both or none (Δp), got "
                              f"{', '.join(sorted(extra['probes']))}")
        snaps = top.get("snapshots", [], list, doc="times (FSI runs) at which the full fields are saved to "
                                                   "`snapshots/` for the figures")
        extra["snapshots"] = tuple(quantity(v, "time", f"{path}.snapshots") for v in snaps)
    top.done()
    return Run(path, name, experiment, mesh, fluid, time, bcs, output, petsc, post,
               MappingProxyType(data), **extra)
