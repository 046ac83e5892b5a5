"""The frozen system of one FSI step (§4.5; DESIGN "Bodies, walls and the step's problem").

:func:`build` makes a :class:`Problem` from the step's bodies and its time-level data
(:class:`Level`): the fluid on the adapted mesh M* (Eqs. 1–3, 19, with the mapped velocity
and the grid velocity of tⁿ), its conditions at tⁿ⁺¹ (Eq. 21), and every body's share.  A
body is anything with the small protocol of :class:`Body` — the leaflets
(:class:`valvepetsc.leaflets.Body`: solid, inertia, contact, muscle, coupling), their
contacts with each other (:class:`valvepetsc.contact_pair.ContactPair`), the compliant walls
(:class:`valvepetsc.walls.CompliantWall`): it names its layout blocks, builds its terms
with the step's data (nothing is written into a term afterwards), carries its own state
from step to step, may move the base mesh, and gives its history columns.  :func:`build`
loops over the bodies without knowing their kinds, and so do the runner
(:mod:`valvepetsc.timestepping`: solve, accept, adapt, map, record) and the history
(:func:`valvepetsc.quantities.step_row`): a body of a new kind needs no edit there.

The time discretisation of a step is a :class:`Scheme`: backward Euler from shifted
values, which is also variable-step BDF2.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any, Mapping, NamedTuple, Sequence

import numpy as np

from valvepetsc.assembly import Assembler, Dirichlet
from valvepetsc.fluid import FluidTerm, VelocityConditions, fluid_sizes, natural_terms
from valvepetsc.layout import Layout

NONE = MappingProxyType({})


class Scheme(NamedTuple):
    """One step's time discretisation, as backward Euler from shifted values: every
    d/dt is (yⁿ⁺¹ − ỹ)/Δt_eff.  Backward Euler: ỹ = yⁿ, Δt_eff = Δt.  BDF2 with
    ω = Δt/Δtⁿ⁻¹ (variable step): Δt_eff = Δt (1 + ω)/(1 + 2ω) and
    ỹ = ((1 + ω)² yⁿ − ω² yⁿ⁻¹)/(1 + 2ω), for the solid configuration (x^{n+1} =
    x̃ + Δt_eff u_s), the muscle's A, the fluid velocity (yⁿ⁻¹ = uⁿ − Δtⁿ⁻¹ duⁿ, both
    mapped onto M*), the solid velocity of a leaflet's inertia (u_sⁿ⁻¹ = u_sⁿ −
    Δtⁿ⁻¹ du_sⁿ) and each body's own state (a compliant wall's η and v)."""

    dt: float  # Δt_eff
    xs: np.ndarray  # x̃
    a: np.ndarray  # Ã
    u: np.ndarray  # ũ on M*
    us: np.ndarray | None = None  # ũ_s, the ``us`` field
    own: tuple[np.ndarray, ...] = ()  # each body's own state, shifted
    w: float | None = None  # ω (None: backward Euler)


def scheme(st, dt: float, bdf2: bool, sizes: Sequence[int] = ()) -> Scheme:
    """The step of size ``dt`` from the state ``st`` (:class:`valvepetsc.timestepping.State`)
    as a :class:`Scheme`: BDF2 when asked and the state has the step before.  ``sizes`` the
    sizes of the bodies' own states, one after the other in ``st.own``."""
    if not (bdf2 and st.xs_old is not None and st.du is not None):
        return Scheme(dt, st.xs, st.a, st.u, st.us, split(st.own, sizes))
    w = dt / st.dt_old
    k = 1.0 + 2.0 * w
    dte = dt * (1.0 + w) / k
    own = shifted(st.own, st.own_old, w) if sum(sizes) else st.own
    return Scheme(dte, shifted(st.xs, st.xs_old, w), shifted(st.a, st.a_old, w),
                  st.u + (w * w * st.dt_old / k) * st.du, st.us + (w * w * st.dt_old / k) * st.dus,
                  split(own, sizes), w)


def shifted(now, before, w: float):
    """BDF2's shifted value ỹ = ((1 + ω)² yⁿ − ω² yⁿ⁻¹)/(1 + 2ω), ω = ``w`` = Δt/Δtⁿ⁻¹."""
    return ((1.0 + w) ** 2 * now - w * w * before) / (1.0 + 2.0 * w)


def split(v: np.ndarray | None, sizes: Sequence[int]) -> tuple[np.ndarray, ...]:
    """``v`` cut into consecutive pieces of ``sizes`` (None: all empty)."""
    if v is None:
        return tuple(np.zeros(0) for _ in sizes)
    cut = np.cumsum([0, *sizes])
    return tuple(v[i:j] for i, j in zip(cut, cut[1:]))


class Start(NamedTuple):
    """Newton's start of a step: the last values of the fields, extrapolated with their rates
    over the last step where ``predict`` (a first attempt); λ^fsi, λ of the walls and the fluid
    pressure start from zero: they enter the equations linearly with constant Jacobian columns,
    so no start changes Newton's iterates.  ``own`` each body's own state at tⁿ."""

    u: np.ndarray  # (n_p2plus(M*), 2) fluid velocity
    us: np.ndarray  # the ``us`` field
    ps: np.ndarray
    lc: np.ndarray
    own: tuple[np.ndarray, ...] = ()


class Level(NamedTuple):
    """The data of one step that the bodies' blocks and terms are built from: the run's
    settings, the adapted mesh M*, the scheme, tⁿ⁺¹ and Newton's start; for the terms also
    the layout and the fluid velocity dofs its conditions prescribe (a body's multipliers
    there are fixed, as Eq. 18 does)."""

    cfg: Any  # valvepetsc.config.Run
    adapted: Any  # valvepetsc.cutcell.adapt.AdaptedMesh
    scheme: Scheme
    t: float
    start: Start
    layout: Layout | None = None
    fluid_dirichlet: np.ndarray | None = None


class Own(NamedTuple):
    """A body's own state in a step: at tⁿ and shifted by the scheme (ỹ)."""

    now: np.ndarray
    shifted: np.ndarray


class Blocks(NamedTuple):
    """A body's blocks of the layout in one step: ``sizes`` per field, the ``widths`` of
    fields beyond :data:`valvepetsc.layout.FIELDS`, and what the body built to know them
    (``made``: a leaflet's γ^f), handed back to :meth:`Body.share`."""

    sizes: Mapping[str, int] = NONE
    widths: Mapping[str, int] = NONE
    made: Any = None


class Share(NamedTuple):
    """A body's share of one step's system: its terms in assembly order, the dofs they fix
    at 0, Newton's start of its blocks (global slices and values) and its terms by role
    (the output's and the public hook's view, :meth:`Problem.role`)."""

    terms: tuple = ()
    fixed: np.ndarray = np.zeros(0, np.int64)
    start: tuple[tuple[slice, np.ndarray], ...] = ()
    roles: Mapping[str, Any] = NONE


class Body:
    """The protocol of a body of the step's problem, with what a body that lacks a part
    does (nothing).  Per step :func:`build` asks :meth:`blocks`, then :meth:`share`; the
    runner then asks :meth:`advance` (its own state at tⁿ⁺¹), the mesh motion its
    :meth:`displacement` if it has :attr:`moving` nodes, the history :meth:`row`.  A body's
    blocks of a field are numbered in body order (:meth:`valvepetsc.layout.Layout.block`).
    Per-step work loops over bodies, never over a body's elements, in Python."""

    #: the base mesh's fluid nodes it moves (the mesh motion's boundary), and the boundary part
    #: they are (its flux is the wall's motion, not an inflow)
    moving: np.ndarray = np.zeros(0, np.int64)
    part: str | None = None

    def rest(self) -> np.ndarray:
        """Its own state at t = 0 (a flat array; its length is the state's size)."""
        return np.zeros(0)

    def check(self, cfg, base, leaflets: Sequence) -> None:
        """Refuse (:class:`~valvepetsc.config.ConfigError`) a set-up it cannot join: the run
        ``cfg`` on the base mesh ``base`` with the ``leaflets``."""

    def scales(self, scales: Mapping[str, float]) -> dict[str, float]:
        """The residual scales of its fields (Newton's stopping test), given the fluid's and
        the leaflets' ``scales``."""
        return {}

    def blocks(self, level: Level, own: Own) -> Blocks:
        """Its blocks of the step's layout."""
        return Blocks()

    def share(self, level: Level, own: Own, blocks: Blocks) -> Share:
        """Its terms of the step (``level`` with the layout), built with their data."""
        return Share()

    def advance(self, layout: Layout, x: np.ndarray, dt: float, own: Own) -> np.ndarray:
        """Its own state at tⁿ⁺¹ from Newton's solution ``x`` (``dt`` = Δt_eff)."""
        return own.now

    def displacement(self, own: np.ndarray) -> np.ndarray:
        """(m, 2) displacement of its :attr:`moving` nodes in the state ``own``."""
        return np.zeros((0, 2))

    def columns(self) -> tuple[str, ...]:
        """Its history columns."""
        return ()

    def row(self, sample) -> dict:
        """Its values of :meth:`columns` in the step ``sample`` (:class:`valvepetsc.quantities.Sample`)."""
        return {}


class Problem(NamedTuple):
    """The system of one step on M* (§4.5): the layout, the fluid's terms, the bodies and
    their shares (:class:`Share`) and own states, the assembler with the Dirichlet rows,
    Newton's start ``x0`` and the data the terms were built with."""

    layout: Layout
    fluid: FluidTerm
    naturals: tuple
    bodies: tuple
    shares: tuple
    owns: tuple  # Own per body
    assembler: Assembler
    x0: np.ndarray
    level: Level

    @property
    def scheme(self) -> Scheme:
        return self.level.scheme

    def index(self, body) -> int:
        """The place of ``body`` among :attr:`bodies` (by identity: bodies are not compared)."""
        return next(k for k, b in enumerate(self.bodies) if b is body)

    def share(self, body) -> Share:
        """The share of ``body`` (one of :attr:`bodies`)."""
        return self.shares[self.index(body)]

    def role(self, name: str) -> tuple:
        """The terms of one role over the bodies that have it, in body order."""
        return tuple(s.roles[name] for s in self.shares if s.roles.get(name) is not None)

    # the roles the output and the tests read (the public hook's view of a step)
    solids = property(lambda self: self.role("solid"))
    contacts = property(lambda self: self.role("contact"), doc="The leaflets' wall contacts.")
    couplings = property(lambda self: self.role("coupling"), doc="The leaflets' couplings (): coupling off.")
    chords = property(lambda self: self.role("chord"), doc="The muscles, each with its leaflet's ``body``.")
    pairs = property(lambda self: self.role("pair"), doc="The leaflet–leaflet contacts.")


def layout_of(fluid: Mapping[str, int], blocks: Sequence[Blocks], comm, dim: int = 2) -> Layout:
    """The layout of the fluid's fields (sizes ``fluid``) and the bodies' ``blocks``, in body
    order."""
    sizes: dict = dict(fluid)
    for bl in blocks:
        for f, n in bl.sizes.items():
            sizes.setdefault(f, []).append(n)
    return Layout(sizes, comm, dim, {k: v for bl in blocks for k, v in bl.widths.items()})


def build(cfg, adapted, bodies: Sequence[Body], sc: Scheme, u_grid: np.ndarray, t: float, start: Start, comm,
          ranks: np.ndarray) -> Problem:
    """The :class:`Problem` of the step to ``t`` on the adapted mesh ``adapted`` (M*), with the
    run's settings ``cfg`` (fluid, conditions, cut-cell and contact options), the ``bodies``
    (:class:`Body`), the scheme ``sc``, the grid velocity on M*, Newton's start and the base
    cells' ``ranks``.  Collective (the layout's ``comm``)."""
    mesh = adapted.mesh
    level = Level(cfg, adapted, sc, t, start)
    owns = [Own(now, shift) for now, shift in zip(start.own, sc.own)]
    blocks = [b.blocks(level, o) for b, o in zip(bodies, owns)]
    layout = layout_of(fluid_sizes(mesh), blocks, comm)
    fluid = FluidTerm(mesh, layout, cfg.fluid.rho, cfg.fluid.eta, sc.dt, u_old=sc.u, u_grid=u_grid)
    vbc = VelocityConditions(mesh, layout, cfg.bcs)
    naturals = natural_terms(mesh, layout, cfg.bcs, cfg.fluid.rho, t)
    level = level._replace(layout=layout, fluid_dirichlet=vbc.dofs)
    shares = [b.share(level, o, bl) for b, o, bl in zip(bodies, owns, blocks)]
    terms = [fluid, *naturals, *(t for s in shares for t in s.terms)]
    dofs = np.concatenate([vbc.dofs, *(s.fixed for s in shares)])
    vals = np.concatenate([vbc.values(t), np.zeros(len(dofs) - len(vbc.dofs))])
    assembler = Assembler(layout, terms, Dirichlet(dofs, vals), ranks=[ranks[adapted.parent]])
    x0 = np.zeros(layout.size)
    x0[layout.field_slice("uf")] = start.u.ravel()
    for s in shares:
        for where, v in s.start:
            x0[where] = v
    x0[dofs] = vals
    return Problem(layout, fluid, tuple(naturals), tuple(bodies), tuple(shares), tuple(owns), assembler, x0, level)
