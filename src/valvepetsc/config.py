"""Run files (TOML) → frozen, validated, SI-valued settings.  Data only: nothing in a
run file is ever evaluated as code.

A quantity is a bare number (SI) or a string ``"<number> <unit>"`` with a unit from
:data:`UNITS` of the right dimension.  Unknown keys, unknown units, wrong dimensions
and out-of-range values raise :class:`ConfigError` naming the file and the key.

``experiment`` is ``fluid`` (default), ``fsi`` or ``solid``; a ``solid`` run file has no
fluid: its ``[mesh]`` is a straight strip and its settings go to :class:`SolidCase`.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np


class ConfigError(ValueError):
    """A user mistake in a run file or on the command line (one line, no traceback)."""


UNITS: Mapping[str, Mapping[str, float]] = MappingProxyType({
    "length": {"m": 1.0, "cm": 1e-2, "mm": 1e-3},
    "time": {"s": 1.0, "ms": 1e-3},
    "velocity": {"m/s": 1.0, "cm/s": 1e-2, "mm/s": 1e-3},
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "mmHg": 133.322387415},
    "viscosity": {"Pa s": 1.0, "Pa*s": 1.0, "mPa s": 1e-3, "mPa*s": 1e-3},
    "density": {"kg/m^3": 1.0, "kg/m3": 1.0, "g/cm^3": 1e3},
    "force_per_length": {"N/m": 1.0},
    "1": {"": 1.0},
})


def quantity(value: Any, dim: str, where: str) -> float:
    """SI value of a number or ``"<number> <unit>"`` string of dimension ``dim``."""
    if isinstance(value, bool):
        raise ConfigError(f"{where}: expected a {dim} quantity, got {value!r}")
    if isinstance(value, (int, float)):
        return float(value)
    if not isinstance(value, str):
        raise ConfigError(f"{where}: expected a {dim} quantity, got {value!r}")
    number, _, unit = value.strip().partition(" ")
    unit = unit.strip()
    try:
        x = float(number)
    except ValueError:
        raise ConfigError(f"{where}: cannot read a number in {value!r}") from None
    table = UNITS[dim]
    if unit not in table:
        known = ", ".join(u for u in table if u) or "none (a plain number)"
        raise ConfigError(f"{where}: unknown unit '{unit}' for a {dim} (use {known})")
    return x * table[unit]


class _Table:
    """Checked access to one TOML table: every key must be consumed or it is an error."""

    def __init__(self, data: Mapping[str, Any], where: str):
        if not isinstance(data, Mapping):
            raise ConfigError(f"{where}: expected a table")
        self.data, self.where, self.used = dict(data), where, set()

    def get(self, key: str, default: Any = ..., kind: type | tuple | None = None) -> Any:
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                raise ConfigError(f"{self.where}: missing key '{key}'")
            return default
        v = self.data[key]
        if kind is not None and not isinstance(v, kind):
            raise ConfigError(f"{self.where}.{key}: expected {_kind_name(kind)}, got {v!r}")
        return v

    def q(self, key: str, dim: str, default: Any = ..., positive: bool = False,
          nonnegative: bool = False) -> float:
        v = self.get(key, default)
        if v is None:
            return None
        x = quantity(v, dim, f"{self.where}.{key}")
        if positive and not x > 0:
            raise ConfigError(f"{self.where}.{key}: must be > 0, got {v!r}")
        if nonnegative and not x >= 0:
            raise ConfigError(f"{self.where}.{key}: must be ≥ 0, got {v!r}")
        if not math.isfinite(x):
            raise ConfigError(f"{self.where}.{key}: must be finite, got {v!r}")
        return x

    def sub(self, key: str, default: Any = ...) -> "_Table":
        return _Table(self.get(key, {} if default is ... else default), f"{self.where}.{key}")

    def done(self) -> None:
        extra = sorted(set(self.data) - self.used)
        if extra:
            raise ConfigError(f"{self.where}: unknown key '{extra[0]}'"
                              + (f" (known: {', '.join(sorted(self.used))})" if self.used else ""))


def _kind_name(kind) -> str:
    names = {str: "a string", bool: "true/false", int: "an integer", float: "a number",
             list: "a list", dict: "a table"}
    kinds = kind if isinstance(kind, tuple) else (kind,)
    return " or ".join(names.get(k, k.__name__) for k in kinds)


# ---------------------------------------------------------------------------------------
# Profiles: named forms with parameters, never expressions.

SPACE_FORMS = ("uniform", "parabolic")
TIME_FORMS = ("constant", "sin", "ramp", "table")


@dataclass(frozen=True)
class Profile:
    """g(x, t) = amplitude · space(x) · time(t).

    space: ``uniform`` (1) or ``parabolic`` (4 s (1 − s) across the part, s ∈ [0, 1]
    along its extent in y or x); time: ``constant``, ``sin`` (sin(2π t / period)),
    ``ramp`` (½(1 − cos(π min(t / period, 1)))) or ``table``: the factor interpolated
    linearly in the (t [s], factor) pairs of ``table`` (a measured waveform), held at its
    end values outside them, or repeated with period t_last − t_first if ``periodic``.
    """

    amplitude: float
    space: str = "uniform"
    time: str = "constant"
    period: float = 1.0
    table: tuple[tuple[float, float], ...] = ()
    periodic: bool = False

    def time_factor(self, t: float) -> float:
        if self.time == "sin":
            return math.sin(2.0 * math.pi * t / self.period)
        if self.time == "ramp":
            return 0.5 * (1.0 - math.cos(math.pi * min(t / self.period, 1.0)))
        if self.time == "table":
            ts, fs = zip(*self.table)
            if self.periodic:
                t = ts[0] + (t - ts[0]) % (ts[-1] - ts[0])
            return float(np.interp(t, ts, fs))
        return 1.0


def _waveform(v: Any, root: Path, where: str) -> tuple[tuple[float, float], ...]:
    """The (t, factor) pairs of a ``table`` profile: inline ``[[t, f], …]`` or a CSV file
    next to the run file (two numeric columns; lines starting with ``#`` and a first line
    that is not numeric are skipped)."""
    if isinstance(v, str):
        rel = PurePosixPath(v)
        if rel.is_absolute() or ".." in rel.parts:
            raise ConfigError(f"{where}: a table file must lie next to the run file, got '{v}'")
        f = root / Path(*rel.parts)
        if not f.is_file():
            raise ConfigError(f"{where}: table file not found: {f}")
        rows = []
        for i, line in enumerate(f.read_text().splitlines()):
            cells = [c.strip() for c in line.split(",")]
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            try:
                rows.append([float(c) for c in cells])
            except ValueError:
                if rows:  # a header only before the data
                    raise ConfigError(f"{f}:{i + 1}: expected two numbers 't, factor', got {line!r}") from None
        v, where = rows, str(f)
    if not isinstance(v, list) or len(v) < 2 or any(
            not isinstance(r, list) or len(r) != 2 or not all(isinstance(c, (int, float)) and not isinstance(c, bool)
                                                            and math.isfinite(c) for c in r) for r in v):
        raise ConfigError(f"{where}: expected at least two [t, factor] pairs of numbers")
    t = [float(r[0]) for r in v]
    if any(b <= a for a, b in zip(t, t[1:])):
        raise ConfigError(f"{where}: the times must increase strictly")
    return tuple((float(a), float(b)) for a, b in v)


def _profile(v: Any, dim: str, where: str, root: Path = Path(".")) -> Profile:
    if not isinstance(v, Mapping):
        return Profile(quantity(v, dim, where))
    t = _Table(v, where)
    form = t.get("time", "constant", str)
    table = _waveform(t.get("table"), root, f"{where}.table") if form == "table" else ()
    p = Profile(t.q("amplitude", dim), t.get("space", "uniform", str), form,
                t.q("period", "time", 1.0, positive=True), table,
                t.get("periodic", False, bool) if form == "table" else False)
    t.done()
    if p.space not in SPACE_FORMS:
        raise ConfigError(f"{where}.space: unknown form '{p.space}' (use {', '.join(SPACE_FORMS)})")
    if p.time not in TIME_FORMS:
        raise ConfigError(f"{where}.time: unknown form '{p.time}' (use {', '.join(TIME_FORMS)})")
    return p


# ---------------------------------------------------------------------------------------
# Settings


@dataclass(frozen=True)
class BC:
    """A condition on one named boundary part.

    kind ``velocity``: components ``u1``/``u2`` (Profile or None = free); ``slip``: normal
    velocity 0; ``pressure``: natural σ·n = −p n (Eq. 21); ``free``: traction-free;
    ``backflow``: stabilises an open part where fluid may enter (factor ``beta``).
    """

    boundary: str
    kind: str
    u1: Profile | None = None
    u2: Profile | None = None
    p: Profile | None = None
    beta: float = 1.0


@dataclass(frozen=True)
class MeshSpec:
    file: Path
    build: str | None = None
    params: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Fluid:
    rho: float
    eta: float


@dataclass(frozen=True)
class Time:
    """``steady`` or backward Euler / BDF2 from 0 to ``t_end`` with step ``dt``."""

    steady: bool = True
    dt: float = 0.0
    t_end: float = 0.0
    scheme: str = "euler"
    save_every: int = 1


@dataclass(frozen=True)
class Post:
    """Derived quantities of a flow run (§5; DFG benchmark normalisation).

    ``forces``: boundary part whose drag/lift are computed (volume-integral form);
    coefficients 2F / (ρ U² D).  ``pressure_points``: Δp = p(a) − p(b).
    ``reference``: published values to print relative errors against.
    """

    forces: str | None = None
    U_mean: float = 1.0
    D: float = 1.0
    pressure_points: tuple = ()
    reference: Mapping[str, float] = field(default_factory=dict)
    flux_x: tuple[float, ...] = ()  # vertical sections x = flux_x for the flux / leakage, one
    # per leaflet (downstream of it, upstream of the next); ``flux_x = "13 cm"``: one


REFERENCE_KEYS = ("c_D", "c_L", "dp", "St", "c_D_max", "c_L_max")


def _sections(t: "_Table") -> tuple[float, ...]:
    v = t.get("flux_x", [])
    where = f"{t.where}.flux_x"
    return tuple(quantity(x, "length", where) for x in v) if isinstance(v, list) else (quantity(v, "length", where),)


def _post(t: "_Table") -> Post:
    pts = t.get("pressure_points", [], list)
    if pts and (len(pts) != 2 or any(not isinstance(p, list) or len(p) != 2 for p in pts)):
        raise ConfigError(f"{t.where}.pressure_points: expected two [x, y] points")
    r = t.sub("reference", {})
    ref = {k: float(r.get(k, kind=(int, float))) for k in REFERENCE_KEYS if k in r.data}
    r.done()
    post = Post(t.get("forces", None, str), t.q("U_mean", "velocity", 1.0, positive=True),
                t.q("D", "length", 1.0, positive=True),
                tuple(tuple(quantity(c, "length", f"{t.where}.pressure_points") for c in p) for p in pts),
                MappingProxyType(ref), _sections(t))
    t.done()
    return post


SHAPES = ("straight", "centreline", "mesh")


@dataclass(frozen=True)
class Muscle:
    """The papillary muscle of §5.2 as a rigid rod from its leaflet's tip to a point A that
    slides along the wall line through its start ``A`` and may not pass x = ``stop``
    (:mod:`valvepetsc.muscle`)."""

    A: tuple[float, float]
    stop: float
    scaling: float | None = None


@dataclass(frozen=True)
class Leaflet:
    """One leaflet (``[solid]``, or one entry of ``[[solid]]``): a Q2 mesh given by one of
    three shapes (:mod:`valvepetsc.leaflets` places it):

    ``straight``    a parallelogram strip whose long side ``right`` runs from ``attach`` (on
                    a wall) to ``tip``, the other long side that one shifted along the wall
                    (the attachment edge lies on the wall), its width normal to the strip
                    ``thickness``;
    ``centreline``  a strip of width ``thickness`` around the smooth curve through the
                    points ``centreline`` (a natural cubic spline in chord length, from the
                    attachment point on a wall to the tip), its cross-sections parallel to
                    the wall at the attachment (a straight centre-line gives the straight
                    strip); parts ``attachment``, ``tip``, ``left``, ``right``;
    ``mesh``        a gmsh file ``mesh`` of 9-node quadrilaterals whose named physical
                    lines are the parts.

    ``G`` the shear modulus; ``coupled`` the part carrying γ^s; ``clamp`` the part with
    u_s = 0 (Eq. 20); ``contact`` the parts forming γ^c against the run's contact wall
    (default: the coupled side, §5.1); ``muscle`` its papillary muscle (§5.2) or None.
    """

    G: float
    shape: str
    attach: tuple[float, float] | None = None
    tip: tuple[float, float] | None = None
    centreline: tuple[tuple[float, float], ...] = ()
    mesh: Path | None = None
    thickness: float | None = None
    n_along: int = 20
    n_across: int = 2
    coupled: str = "right"
    clamp: str = "attachment"
    contact: tuple[str, ...] | None = None
    muscle: Muscle | None = None

    @property
    def contact_parts(self) -> tuple[str, ...]:
        """The parts forming γ^c (§4.3)."""
        return (self.coupled,) if self.contact is None else self.contact


@dataclass(frozen=True)
class Contact:
    """Rigid contact of γ^c (the coupled side's nodes) with a straight fluid wall (§4.3)."""

    wall: str | None = None
    scaling: float | None = None  # complementarity c of Eq. 15's row, default G (moves no
    # converged state, only Newton's path)


@dataclass(frozen=True)
class CutCell:
    eps_hat: float = 0.2
    smoothing_layers: int = 2
    coupling: bool = True  # False only to show that leakage tests can fail
    free_end: bool = True
    multiplier: str = "p1disc"  # λ^fsi space on γ^f: "p1disc" (§4.2) or "p1" (continuous)
    ends: str = "vertex"  # an open γ^s end inside a triangle: "vertex" (made a mesh vertex,
    # γ^f reaches it) or "cut" (the paper's cut only: an uncoupled last piece, §4.2)


@dataclass(frozen=True)
class Checkpoint:
    every: int = 100
    restart: Path | None = None


@dataclass(frozen=True)
class Run:
    path: Path
    name: str
    experiment: str
    mesh: MeshSpec
    fluid: Fluid
    time: Time
    bcs: tuple[BC, ...]
    output: Path
    petsc: Mapping[str, Any]
    post: Post
    raw: Mapping[str, Any]
    leaflets: tuple[Leaflet, ...] = ()
    contact: Contact = Contact()
    cutcell: CutCell = CutCell()
    checkpoint: Checkpoint = Checkpoint()
    probes: Mapping[str, tuple] = field(default_factory=dict)
    snapshots: tuple[float, ...] = ()
    solid_case: SolidCase | None = None  # experiment "solid" (then mesh and fluid are None)


EXPERIMENTS = ("fluid", "fsi", "solid")


def _point(v: Any, where: str) -> tuple[float, float]:
    if not isinstance(v, list) or len(v) != 2:
        raise ConfigError(f"{where}: expected a point [x, y]")
    return tuple(quantity(c, "length", where) for c in v)


def _muscle(t: _Table) -> Muscle:
    m = Muscle(_point(t.get("A"), f"{t.where}.A"), t.q("stop", "length"),
               t.q("scaling", "pressure", None, positive=True))
    t.done()
    if m.stop <= m.A[0]:
        raise ConfigError(f"{t.where}.stop: must lie downstream of A (x > {m.A[0]})")
    return m


def _leaflet(t: _Table, muscle: _Table | None = None) -> Leaflet:
    """One leaflet table; ``muscle`` the old top-level ``[muscle]`` of a single ``[solid]``."""
    given = [k for k, keys in (("straight", ("attach", "tip")), ("centreline", ("centreline",)),
                               ("mesh", ("mesh",))) if any(x in t.data for x in keys)]
    if len(given) != 1:
        raise ConfigError(f"{t.where}: give the shape by exactly one of 'attach'/'tip' (straight), "
                          f"'centreline' or 'mesh'" + (f", not {' and '.join(given)}" if given else ""))
    shape = given[0]
    kw: dict[str, Any] = {}
    if shape == "straight":
        kw["attach"], kw["tip"] = _point(t.get("attach"), f"{t.where}.attach"), _point(t.get("tip"), f"{t.where}.tip")
    elif shape == "centreline":
        pts = t.get("centreline", kind=list)
        if len(pts) < 2:
            raise ConfigError(f"{t.where}.centreline: expected at least two points [x, y]")
        kw["centreline"] = tuple(_point(p, f"{t.where}.centreline[{i}]") for i, p in enumerate(pts))
        if any(a == b for a, b in zip(kw["centreline"], kw["centreline"][1:])):
            raise ConfigError(f"{t.where}.centreline: two consecutive points coincide")
    else:
        kw["mesh"] = Path(t.get("mesh", kind=str))
    if shape != "mesh":
        kw["thickness"] = t.q("thickness", "length", positive=True)
        kw["n_along"], kw["n_across"] = t.get("n_along", 20, int), t.get("n_across", 2, int)
        if kw["n_along"] < 1 or kw["n_across"] < 1:
            raise ConfigError(f"{t.where}: n_along and n_across must be ≥ 1")
    contact = t.get("contact", None, list)
    if contact is not None and not all(isinstance(c, str) for c in contact):
        raise ConfigError(f"{t.where}.contact: expected a list of part names")
    if "muscle" in t.data:
        if muscle is not None:
            raise ConfigError(f"{t.where}.muscle: the muscle is given twice (also as [muscle])")
        muscle = t.sub("muscle")
    s = Leaflet(t.q("G", "pressure", positive=True), shape, **kw, coupled=t.get("coupled", "right", str),
                clamp=t.get("clamp", "attachment", str), contact=None if contact is None else tuple(contact),
                muscle=None if muscle is None else _muscle(muscle))
    t.done()
    return s


def _leaflets(top: _Table) -> tuple[Leaflet, ...]:
    """``[solid]`` (one leaflet, its muscle in ``[muscle]``) or ``[[solid]]`` (one table each)."""
    v = top.get("solid")
    muscle = top.sub("muscle") if "muscle" in top.data else None
    if isinstance(v, list):
        if muscle is not None:
            raise ConfigError(f"{top.where}.muscle: with [[solid]], give each leaflet's muscle as [solid.muscle]")
        if not v:
            raise ConfigError(f"{top.where}.solid: no leaflet")
        return tuple(_leaflet(t) for t in _tables(top, "solid"))
    return (_leaflet(top.sub("solid"), muscle),)


def _cutcell(t: _Table) -> CutCell:
    c = CutCell(t.q("eps_hat", "1", 0.2), t.get("smoothing_layers", 2, int),
                t.get("coupling", True, bool), t.get("free_end", True, bool),
                t.get("multiplier", "p1disc", str), t.get("ends", "vertex", str))
    if c.multiplier not in ("p1disc", "p1"):
        raise ConfigError(f"{t.where}.multiplier: unknown '{c.multiplier}' (use p1disc, p1)")
    if c.ends not in ("vertex", "cut"):
        raise ConfigError(f"{t.where}.ends: unknown '{c.ends}' (use vertex, cut)")
    if not 0.0 < c.eps_hat < 0.5:
        raise ConfigError(f"{t.where}.eps_hat: must lie in (0, 0.5), got {c.eps_hat}")
    if c.smoothing_layers < 0:
        raise ConfigError(f"{t.where}.smoothing_layers: must be ≥ 0")
    t.done()
    return c


def _safe_output(path: str, where: str) -> Path:
    p = PurePosixPath(path)
    if p.is_absolute() or ".." in p.parts or not p.parts:
        raise ConfigError(f"{where}: output dir must be a relative path inside the project, got '{path}'")
    return Path(*p.parts)


def _bc(v: Any, where: str, root: Path = Path(".")) -> BC:
    t = _Table(v, where)
    boundary = t.get("boundary", kind=str)
    kind = t.get("type", "velocity", str)
    if kind == "velocity":
        u1 = t.get("u1", None)
        u2 = t.get("u2", None)
        if "u" in t.data:
            if u1 is not None or u2 is not None:
                raise ConfigError(f"{where}: give 'u' or 'u1'/'u2', not both")
            u1 = u2 = t.get("u")
        bc = BC(boundary, kind,
                None if u1 is None else _profile(u1, "velocity", f"{where}.u1", root),
                None if u2 is None else _profile(u2, "velocity", f"{where}.u2", root))
        if bc.u1 is None and bc.u2 is None:
            raise ConfigError(f"{where}: a velocity condition needs 'u', 'u1' or 'u2'")
    elif kind == "pressure":
        bc = BC(boundary, kind, p=_profile(t.get("p"), "pressure", f"{where}.p", root))
    elif kind in ("slip", "free"):
        bc = BC(boundary, kind)
    elif kind == "backflow":
        bc = BC(boundary, kind, beta=t.q("beta", "1", 1.0, positive=True))
    else:
        raise ConfigError(f"{where}.type: unknown condition '{kind}' (use velocity, slip, pressure, free, backflow)")
    t.done()
    return bc


# ---------------------------------------------------------------------------------------
# The standalone solid experiment: a strip under loads and rigid contact, load stepping


STRIP_SIDES = ("left", "right", "centre")
RIGID_BODIES = ("line", "half_plane", "circle")


@dataclass(frozen=True)
class Strip:
    """Straight Q2 strip whose reference line runs from ``p0`` to ``p1``, lying to the
    ``side`` of p0 → p1 (:func:`valvepetsc.solidmesh.strip`; parts ``attachment``,
    ``tip``, ``left``, ``right``)."""

    p0: tuple[float, float]
    p1: tuple[float, float]
    thickness: float
    n_along: int = 20
    n_across: int = 2
    side: str = "left"


@dataclass(frozen=True)
class Clamp:
    """u_s = 0 on ``parts`` for the displacement ``components`` (0: x, 1: y) (Eq. 20)."""

    parts: tuple[str, ...]
    components: tuple[int, ...] = (0, 1)


@dataclass(frozen=True)
class SolidLoad:
    """A load on boundary part ``part``, × the load factor.

    kind ``pressure``: follower pressure ``value`` (Pa, > 0 pushes into the solid);
    ``traction``: dead traction ``value`` = (t_x, t_y) per reference length (Pa).
    """

    kind: str
    part: str
    value: float | tuple[float, float]


@dataclass(frozen=True)
class LineBody:
    """Rigid straight wall through ``p0`` and ``p1``; the solid stays on ``side`` of p0 → p1."""

    p0: tuple[float, float]
    p1: tuple[float, float]
    side: str = "left"


@dataclass(frozen=True)
class HalfPlaneBody:
    """Rigid half-plane through ``point``; ``normal`` points into the solid's side."""

    point: tuple[float, float]
    normal: tuple[float, float]


@dataclass(frozen=True)
class CircleBody:
    """Rigid disc (solid outside) or, with ``inside``, rigid exterior (solid inside)."""

    centre: tuple[float, float]
    radius: float
    inside: bool = False


@dataclass(frozen=True)
class SolidContact:
    """Rigid ``body`` against the nodes of ``parts`` (γ^c, §4.3); ``c``: complementarity
    scaling (Pa), default G."""

    parts: tuple[str, ...]
    body: LineBody | HalfPlaneBody | CircleBody
    c: float | None = None


@dataclass(frozen=True)
class SolidCase:
    """The ``solid`` experiment: a neo-Hookean strip (shear modulus ``G``) with clamps,
    loads and rigid contacts, loaded quasi-statically (Eq. 4) in ``up`` steps to the full
    loads and ``down`` steps back to none."""

    strip: Strip
    G: float
    clamps: tuple[Clamp, ...] = ()
    loads: tuple[SolidLoad, ...] = ()
    contacts: tuple[SolidContact, ...] = ()
    up: int = 10
    down: int = 0


def _count(t: _Table, key: str, default: int, minimum: int) -> int:
    v = t.get(key, default, int)
    if isinstance(v, bool) or v < minimum:
        raise ConfigError(f"{t.where}.{key}: must be an integer ≥ {minimum}, got {v!r}")
    return v


def _parts(t: _Table, key: str) -> tuple[str, ...]:
    v = t.get(key, kind=list)
    if not v or not all(isinstance(p, str) for p in v):
        raise ConfigError(f"{t.where}.{key}: expected a non-empty list of part names")
    return tuple(v)


def _tables(top: _Table, key: str) -> list[_Table]:
    """The entries of an array of tables ``[[key]]``."""
    return [_Table(v, f"{top.where}.{key}[{i}]") for i, v in enumerate(top.get(key, [], list))]


def _vector(v: Any, dim: str, where: str) -> tuple[float, float]:
    if not isinstance(v, list) or len(v) != 2:
        raise ConfigError(f"{where}: expected a vector [x, y]")
    return tuple(quantity(c, dim, where) for c in v)


def _strip(t: _Table) -> Strip:
    s = Strip(_point(t.get("p0"), f"{t.where}.p0"), _point(t.get("p1"), f"{t.where}.p1"),
              t.q("thickness", "length", positive=True), _count(t, "n_along", 20, 1),
              _count(t, "n_across", 2, 1), t.get("side", "left", str))
    if s.side not in STRIP_SIDES:
        raise ConfigError(f"{t.where}.side: unknown '{s.side}' (use {', '.join(STRIP_SIDES)})")
    if s.p0 == s.p1:
        raise ConfigError(f"{t.where}: p0 and p1 must differ")
    t.done()
    return s


def _clamp(t: _Table) -> Clamp:
    comps = t.get("components", [0, 1], list)
    if (not comps or len(set(comps)) != len(comps)
            or not all(c in (0, 1) and not isinstance(c, bool) for c in comps)):
        raise ConfigError(f"{t.where}.components: expected a list of 0 (x) and/or 1 (y)")
    c = Clamp(_parts(t, "parts"), tuple(comps))
    t.done()
    return c


def _load(t: _Table, kind: str) -> SolidLoad:
    if kind == "pressure":
        value = t.q("value", "pressure")
    else:
        value = _vector(t.get("value"), "pressure", f"{t.where}.value")
    ld = SolidLoad(kind, t.get("part", kind=str), value)
    t.done()
    return ld


def _rigid_body(t: _Table) -> LineBody | HalfPlaneBody | CircleBody:
    kind = t.get("type", kind=str)
    if kind == "line":
        body = LineBody(_point(t.get("p0"), f"{t.where}.p0"), _point(t.get("p1"), f"{t.where}.p1"),
                        t.get("side", "left", str))
        if body.side not in ("left", "right"):
            raise ConfigError(f"{t.where}.side: unknown '{body.side}' (use left, right)")
        if body.p0 == body.p1:
            raise ConfigError(f"{t.where}: p0 and p1 must differ")
    elif kind == "half_plane":
        body = HalfPlaneBody(_point(t.get("point"), f"{t.where}.point"),
                             _vector(t.get("normal"), "1", f"{t.where}.normal"))
        if not any(body.normal):
            raise ConfigError(f"{t.where}.normal: must be a non-zero vector")
    elif kind == "circle":
        body = CircleBody(_point(t.get("centre"), f"{t.where}.centre"),
                          t.q("radius", "length", positive=True), t.get("inside", False, bool))
    else:
        raise ConfigError(f"{t.where}.type: unknown rigid body '{kind}' (use {', '.join(RIGID_BODIES)})")
    t.done()
    return body


def _solid_contact(t: _Table) -> SolidContact:
    c = SolidContact(_parts(t, "parts"), _rigid_body(t.sub("body")),
                     t.q("c", "pressure", None, positive=True))
    t.done()
    return c


def _solid_case(top: _Table) -> SolidCase:
    """Tables of a ``solid`` run file: ``[mesh]`` (the strip), ``[material]`` G,
    ``[[clamp]]``, ``[[pressure]]``, ``[[traction]]``, ``[[contact]]``, ``[steps]``."""
    strip = _strip(top.sub("mesh"))
    m = top.sub("material")
    G = m.q("G", "pressure", positive=True)
    m.done()
    clamps = tuple(_clamp(t) for t in _tables(top, "clamp"))
    loads = tuple(_load(t, kind) for kind in ("pressure", "traction") for t in _tables(top, kind))
    contacts = tuple(_solid_contact(t) for t in _tables(top, "contact"))
    st = top.sub("steps", {})
    up, down = _count(st, "up", 10, 1), _count(st, "down", 0, 0)
    st.done()
    return SolidCase(strip, G, clamps, loads, contacts, up, down)


def load(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Run:
    """Read and validate a run file.  Raises :class:`ConfigError` on any mistake."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"run file not found: {path}")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML ({e})") from None
    for k, v in (overrides or {}).items():
        data[k] = v
    top = _Table(data, str(path))
    name = top.get("name", path.stem, str)
    experiment = top.get("experiment", "fluid", str)
    if experiment not in EXPERIMENTS:
        raise ConfigError(f"{path}.experiment: unknown '{experiment}' (use {', '.join(EXPERIMENTS)})")

    extra = {}
    if experiment == "solid":  # no fluid: [mesh] is the strip, loads replace [[bc]]
        extra["solid_case"] = _solid_case(top)
        mesh = fluid = None
        time, bcs = Time(), ()
    else:
        m = top.sub("mesh")
        mesh = MeshSpec(Path(m.get("file", kind=str)), m.get("build", None, str),
                        MappingProxyType(dict(m.get("params", {}, dict))))
        m.done()

        f = top.sub("fluid")
        fluid = Fluid(f.q("rho", "density", positive=True), f.q("eta", "viscosity", positive=True))
        f.done()

        tt = top.sub("time", {})
        steady = tt.get("steady", True, bool)
        if steady:
            time = Time(True)
        else:
            time = Time(False, tt.q("dt", "time", positive=True), tt.q("t_end", "time", positive=True),
                        tt.get("scheme", "euler", str), tt.get("save_every", 1, int))
            schemes = ("euler",) if experiment == "fsi" else ("euler", "bdf2")
            if time.scheme not in schemes:
                raise ConfigError(f"{tt.where}.scheme: '{time.scheme}' is not available for {experiment} runs "
                                  f"(use {', '.join(schemes)})")
            if time.save_every < 1:
                raise ConfigError(f"{tt.where}.save_every: must be ≥ 1")
        tt.done()

        bcs_raw = top.get("bc", [], list)
        bcs = tuple(_bc(b, f"{path}.bc[{i}]", path.parent) for i, b in enumerate(bcs_raw))

    o = top.sub("output", {})
    output = _safe_output(o.get("dir", f"out/{name}", str), f"{o.where}.dir")
    o.done()

    petsc = MappingProxyType(dict(top.get("petsc", {}, dict)))
    post = Post() if experiment == "solid" else _post(top.sub("post", {}))
    if experiment == "fsi":
        if time.steady:
            raise ConfigError(f"{path}.time: an fsi run is time-dependent (steady = false)")
        extra["leaflets"] = _leaflets(top)
        ct = top.sub("contact", {})
        extra["contact"] = Contact(ct.get("wall", None, str), ct.q("scaling", "pressure", None, positive=True))
        ct.done()
        extra["cutcell"] = _cutcell(top.sub("cutcell", {}))
        ck = top.sub("checkpoint", {})
        restart = ck.get("restart", None, str)
        extra["checkpoint"] = Checkpoint(ck.get("every", 100, int), None if restart is None else Path(restart))
        if extra["checkpoint"].every < 1:
            raise ConfigError(f"{ck.where}.every: must be ≥ 1")
        ck.done()
        pr = top.sub("probes", {})
        extra["probes"] = MappingProxyType({k: _point(pr.get(k), f"{pr.where}.{k}") for k in list(pr.data)})
        pr.done()
        snaps = top.get("snapshots", [], list)
        extra["snapshots"] = tuple(quantity(v, "time", f"{path}.snapshots") for v in snaps)
    top.done()
    return Run(path, name, experiment, mesh, fluid, time, bcs, output, petsc, post,
               MappingProxyType(data), **extra)
