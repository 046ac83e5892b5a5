"""The frozen settings of a run (data only, SI values), as :func:`valvepetsc.config.load`
returns them: fluid, boundary conditions, time, leaflets (with their muscles), contact,
cut-cell options, output; the standalone solid's case."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

if TYPE_CHECKING:
    from valvepetsc.contact import Circle, HalfPlane
    from valvepetsc.materials import Material


SPACE_FORMS = ("uniform", "parabolic")
TIME_FORMS = ("constant", "sin", "ramp", "pulse", "table")


@dataclass(frozen=True)
class Profile:
    """g(x, t) = amplitude · space(x) · time(t).

    space: ``uniform`` (1) or ``parabolic`` (4 s (1 − s) across the part, s ∈ [0, 1]
    along its extent in y or x); time: ``constant``, ``sin`` (sin(2π t / period)),
    ``ramp`` (½(1 − cos(π min(t / period, 1)))), ``pulse`` (½(1 − cos(2π t / period)) for
    t < period, then 0) or ``table``: the factor interpolated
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
        if self.time == "pulse":
            return 0.5 * (1.0 - math.cos(2.0 * math.pi * t / self.period)) if t < self.period else 0.0
        if self.time == "table":
            ts, fs = zip(*self.table)
            if self.periodic:
                t = ts[0] + (t - ts[0]) % (ts[-1] - ts[0])
            return float(np.interp(t, ts, fs))
        return 1.0


@dataclass(frozen=True)
class BC:
    """A condition on one named boundary part.

    kind ``velocity``: components ``u1``/``u2``/``u3`` (Profile or None = free; ``u3`` on a 3D
    mesh only); ``slip``: normal
    velocity 0; ``pressure``: natural σ·n = −p n (Eq. 21); ``free``: traction-free;
    ``backflow``: stabilises an open part where fluid may enter (factor ``beta``);
    ``resistance``: σ·n = −p n with p = R Q, Q = ∫ u·n the outflow (``R`` None: the
    characteristic impedance of the compliant wall the part meets,
    :mod:`valvepetsc.outlets`); ``windkessel``: p = R Q + p_c, C dp_c/dt = Q − p_c/R_d.
    """

    boundary: str
    kind: str
    u1: Profile | None = None
    u2: Profile | None = None
    p: Profile | None = None
    beta: float = 1.0
    R: float | None = None
    R_d: float = 0.0
    C: float = 0.0
    u3: Profile | None = None


@dataclass(frozen=True)
class MeshSpec:
    file: Path
    build: str | None = None
    params: Mapping[str, float] = field(default_factory=dict)
    mirror: str | None = None  # a straight boundary part: the mesh and its mirror image


@dataclass(frozen=True)
class Fluid:
    rho: float
    eta: float


@dataclass(frozen=True)
class Time:
    """``steady`` or backward Euler / BDF2 from 0 to ``t_end`` with step ``dt``; with a
    ``tolerance`` the steps are chosen by BDF2's local error estimate, ``dt`` the first, within
    [``dt_min``, ``dt_max``] (:mod:`valvepetsc.stepsize`).  ``save_every``: the fields are
    written every this long (None: every step)."""

    steady: bool = True
    dt: float = 0.0
    t_end: float = 0.0
    scheme: str = "euler"
    save_every: float | None = None
    tolerance: float | None = None
    dt_min: float | None = None
    dt_max: float | None = None

    @property
    def adaptive(self) -> bool:
        """Whether the steps are chosen by the error estimate."""
        return self.tolerance is not None


@dataclass(frozen=True)
class Post:
    """Derived quantities of a flow run (§5; DFG benchmark normalisation).

    ``forces``: boundary part whose drag/lift are computed (volume-integral form);
    coefficients 2F / (ρ U² D H), H the body's span on a 3D mesh (1 in 2D: forces per
    depth).  ``pressure_points``: Δp = p(a) − p(b).
    ``reference``: published values to print relative errors against.
    """

    forces: str | None = None
    U_mean: float = 1.0
    D: float = 1.0
    pressure_points: tuple = ()
    reference: Mapping[str, float] = field(default_factory=dict)
    flux_x: tuple[float, ...] = ()  # vertical sections x = flux_x for the flux / leakage, one
    forward: int | None = None  # the valve's forward direction along x, ±1 (None: from the leaflets)
    H: float = 1.0


REFERENCE_KEYS = ("c_D", "c_L", "dp", "St", "c_D_max", "c_L_max")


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

    ``material`` its law (:mod:`valvepetsc.materials`; ``G`` alone: Eq. 6's neo-Hookean);
    ``rho`` its density (kg/m³; 0, the paper's quasi-static Eq. 4, adds no inertia);
    ``coupled`` the part carrying γ^s; ``clamp`` the part with u_s = 0 (Eq. 20);
    ``contact`` the parts forming γ^c against the run's contact wall (default: the coupled
    side, §5.1); ``muscle`` its papillary muscle (§5.2) or None.
    """

    material: Material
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
    rho: float = 0.0

    @property
    def contact_parts(self) -> tuple[str, ...]:
        """The parts forming γ^c (§4.3)."""
        return (self.coupled,) if self.contact is None else self.contact


@dataclass(frozen=True)
class Contact:
    """Rigid contact of γ^c (the coupled side's nodes) with a straight fluid wall (§4.3)."""

    wall: str | None = None
    #: leaflet–leaflet contact (issue 13): (slave, master, parts) leaflet indices, the slave's
    #: γ^c nodes (of ``parts``; None: its ``contact``) against the master's γ^c segments
    #: (:mod:`valvepetsc.contact_pair`)
    pairs: tuple[tuple[int, int, tuple[str, ...] | None], ...] = ()
    gap: str = "node"  # the pairs' gap rows: "node" (collocated, §4.3) or "mortar"
    scaling: float | None = None  # complementarity c of Eq. 15's row, default the material's scale G (moves no converged state)
    #: the solid's contact holds γ^c this far from the wall (m): Eq. 15's gap is measured to
    #: the wall moved into the fluid by it, so contact starts before a squeeze film thinner
    #: than the mesh can resolve decides when (README, "When contact starts"); 0 (default):
    #: on the wall, as the paper's
    clearance: float = 0.0


@dataclass(frozen=True)
class CutCell:
    eps_hat: float = 0.2
    smoothing_layers: int = 2
    coupling: bool = True  # False only to show that leakage tests can fail
    free_end: bool = True
    multiplier: str = "p1disc"  # λ^fsi space on γ^f: "p1disc" (§4.2) or "p1" (continuous)
    #: an open γ^s end inside a triangle: "vertex" (made a mesh vertex) or "cut" (§4.1.1's
    #: cut, the end's piece uncoupled)
    ends: str = "vertex"
    #: a free end closer to the contact wall than film × the wall's edge there is cut on the
    #: wall (the film between them closed in the adapted mesh); 0 cuts films of any thickness
    film: float = 0.01
    #: a base edge with both ends on γ^s that γ^s follows: "keep" (whole, a γ^f edge) or
    #: "cut" where γ^s crosses it (by round-off on a straight stretch; docs/time-steps.md)
    chords: str = "keep"


@dataclass(frozen=True)
class Wall:
    """A compliant wall (``[[wall]]``): the boundary part ``part`` moves along its normal by
    η, a thin elastic wall of the generalized-string kind (:mod:`valvepetsc.walls`),

        ρ_w h η_tt + k (η + τ η_t) − T (η_xx + τ η_txx) = f,  k = E h / ((1 − ν²) R²),

    driven by the fluid's normal traction f, its ends fixed: Young's modulus ``E``,
    Poisson's ratio ``nu``, thickness ``thickness`` (h), density ``rho`` (ρ_w), radius ``R``
    (None: the channel's half-height), longitudinal tension ``tension`` (T, N/m) and the
    Kelvin–Voigt relaxation time ``damping`` (τ, s); ``stations``: points whose nearest
    wall point's η is a history column."""

    part: str
    E: float
    nu: float
    thickness: float
    rho: float
    R: float | None = None
    tension: float = 0.0
    damping: float = 0.0
    stations: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class MeshMotion:
    """How the base mesh follows the compliant walls (``[mesh_motion]``): the harmonic
    extension of their displacement, each cell's stiffness (|K̄| / |K|)^``stiffening``
    (:mod:`valvepetsc.motion`)."""

    stiffening: float = 1.0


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
    walls: tuple[Wall, ...] = ()  # compliant walls (fluid and fsi runs)
    motion: MeshMotion = MeshMotion()


EXPERIMENTS = ("fluid", "fsi", "solid")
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
class CentrelineStrip:
    """Q2 strip of width ``thickness`` (normal to the line) along the natural cubic spline
    through ``points`` (chord-length parameter, :func:`valvepetsc.leaflets.spline`), lying to
    the ``side`` of its direction of travel; parts ``attachment`` (at the first point),
    ``tip``, ``left``, ``right``."""

    points: tuple[tuple[float, float], ...]
    thickness: float
    n_along: int = 20
    n_across: int = 2
    side: str = "centre"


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
class SolidContact:
    """Rigid ``body`` (a :mod:`valvepetsc.contact` surface) against the nodes of ``parts``
    (γ^c, §4.3); ``c``: complementarity scaling (Pa), default the material's scale (G)."""

    parts: tuple[str, ...]
    body: HalfPlane | Circle
    c: float | None = None


@dataclass(frozen=True)
class SolidCase:
    """The ``solid`` experiment: a solid of ``material`` (:mod:`valvepetsc.materials`) with
    clamps, loads and rigid contacts, loaded quasi-statically (Eq. 4) in ``up`` steps to the
    full loads and ``down`` steps back to none.  ``shape``: a straight strip, a strip along
    a centre-line, or a gmsh file of 9-node quadrilaterals (``MeshSpec``: its ``file``, built
    first by :mod:`valvepetsc.geometry`'s ``build`` with ``params`` if given); ``probes``:
    named reference points whose displacement every load step records."""

    shape: Strip | CentrelineStrip | MeshSpec
    material: Material
    clamps: tuple[Clamp, ...] = ()
    loads: tuple[SolidLoad, ...] = ()
    contacts: tuple[SolidContact, ...] = ()
    up: int = 10
    down: int = 0
    probes: Mapping[str, tuple[float, float]] = field(default_factory=dict)
