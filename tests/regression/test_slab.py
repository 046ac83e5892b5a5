"""Experiment 5.1, short: the leaflet reaches the axis, contact holds without leakage;
restart, serial = parallel, Newton failure handling (issue 5).  The checks are made so
that they can fail (issue 9): every field compared against its own scale, contact as
complementarity, and the leakage measure shown to catch a leak while the valve is
closed."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from valvepetsc import config, leaflets, timestepping
from valvepetsc.timestepping import FSISimulation, StepFailure

H_F = 0.02  # channel height (Table 1): the scale of positions
U_MAX = 0.2  # inflow amplitude u_max (Table 2): the scale of velocities
# Leakage / inflow on a closed step.  Measured on the production settings (343e33f): at
# most 1.84e-4 over the first contact and 4.26e-5 over the 4 steps restarted from the
# closed checkpoint (6.1e-3, at the step contact starts, on the slab mesh before its
# inlet corner was refined); with a 1 mm hole in γ^f at least 2.48e-2 on every closed
# step (test_leak_while_closed_is_caught).  0.01 is 54× the first and 2.48× below the
# last.
LEAK_BOUND = 0.01


def slab_run(tmp, **changes):
    """runs/slab_contact.toml with its mesh and output in ``tmp`` and some fields changed."""
    run = config.load("runs/slab_contact.toml")
    mesh = config.MeshSpec(Path(tmp) / "slab.msh", run.mesh.build, run.mesh.params)
    return replace(run, mesh=mesh, output=Path(tmp) / "out", snapshots=(), **changes)


@pytest.fixture(scope="module")
def tmp(tmp_path_factory):
    comm = MPI.COMM_WORLD
    d = comm.bcast(str(tmp_path_factory.mktemp("slab")) if comm.rank == 0 else None)
    if comm.rank == 0:
        from valvepetsc import geometry

        geometry.build("slab", Path(d) / "slab.msh")
    comm.Barrier()
    return d


def time(run, t_end):
    return replace(run.time, t_end=t_end)


def _record_contact(states: list):
    """An ``after_step`` hook that keeps (λ, δ, active) of every accepted step
    (``ContactTerm.state`` at the converged Newton solution) in ``states``."""
    return lambda solved, row: states.append(solved.step.contacts[0].state(solved.x))


@pytest.fixture(scope="module")
def first_contact(slab_first_contact):
    """The rows of 65 steps of the coupled run (contact from near t = 0.045 s to the end),
    each with ``contact`` = (λ, δ, active) of all γ^c nodes (``slab_first_contact``,
    conftest.py)."""
    return slab_first_contact[1]


@pytest.fixture(scope="module")
def closed(slab_first_contact) -> Path:
    """The first-contact run's final checkpoint, after checking that its valve is closed."""
    folder, rows = slab_first_contact
    assert rows[-1]["contact_active"] > 0, "the first-contact run ends open"
    return folder / "out" / "checkpoint.h5"


def test_tip_reaches_axis_without_penetration(first_contact):
    """Contact happens, without Δt halvings or long Newton solves, and the contact state
    of every step satisfies the complementarity of Eq. 15 (§4.3):

    - δ ≥ −1e-12 H^f at every γ^c node: the active row c δ = 0 is solved to Newton's
      tolerance (snes_atol = 1e-12 G L, c = G, L ≈ H^f) and for a straight wall it is
      linear, so δ is exact to round-off (measured ≥ −3e-25 m);
    - λ ≥ −1e-12 λ_max on the active set (compression only);
    - |λ| ≤ 1e-12 λ_max off the active set: the inactive row λ = 0 is linear, hence
      exact to LU round-off (measured: exactly 0);
    - |λ δ| ≤ 1e-12 λ_max H^f at every node: λ_max H^f is the product of the largest
      contact force and a gap the size of the channel (measured ≤ 3e-25 N).

    λ_max is the largest λ over the run (> 0: contact must happen).  A contact force
    ≥ 0 alone would follow from the active-set rule λ − c δ ≥ 0 once δ ≈ 0; these also
    catch a force at a distance and a force on a free node.
    """
    rows = first_contact
    active = np.array([r["contact_active"] for r in rows]) > 0
    assert active.any(), "the tip never touched the axis"
    assert all(r["dt"] == pytest.approx(1e-3) for r in rows), "Newton needed a smaller step"
    lam_max = max(float(r["contact"][0].max()) for r in rows)
    assert lam_max > 0
    worst = {"gap": 0.0, "lam_on": 0.0, "lam_off": 0.0, "lam_gap": 0.0}
    for r in rows:
        lam, delta, on = r["contact"]
        assert r["contact_active"] == on.sum()  # the history counts the same set
        worst["gap"] = min(worst["gap"], float(delta.min()))
        worst["lam_on"] = min(worst["lam_on"], float(lam[on].min(initial=0.0)))
        worst["lam_off"] = max(worst["lam_off"], float(np.abs(lam[~on]).max(initial=0.0)))
        worst["lam_gap"] = max(worst["lam_gap"], float(np.abs(lam * delta).max()))
    print(f"first contact at t = {rows[int(np.argmax(active))]['t']:.3f} s, "
          f"max Newton its {max(r['newton_its'] for r in rows)}, λ_max {lam_max:.3e} N/m; "
          f"min δ {worst['gap']:.1e} m, min λ on the active set {worst['lam_on']:.1e}, "
          f"max |λ| off it {worst['lam_off']:.1e}, max |λ δ| {worst['lam_gap']:.1e}")
    assert worst["gap"] >= -1e-12 * H_F
    assert worst["lam_on"] >= -1e-12 * lam_max
    assert worst["lam_off"] <= 1e-12 * lam_max
    assert worst["lam_gap"] <= 1e-12 * lam_max * H_F
    assert max(r["newton_its"] for r in rows) <= 8


def leak_ratio(rows, mask):
    return np.array([abs(r["leak"]) / abs(r["q_in"]) for r, m in zip(rows, mask) if m])


def _closed(rows):
    return np.array([r["contact_active"] > 0 for r in rows])


def test_no_leakage_while_closed(first_contact, tmp):
    """|leak| / inflow ≤ LEAK_BOUND on every closed step of the first contact (leak =
    section flux − volume rate swept by γ^s, ``quantities.swept``); an uncoupled run
    over the first steps reads a leak of at least half the inflow (the measure sees an
    absent coupling; with the valve open)."""
    rows = first_contact
    ratio = leak_ratio(rows, _closed(rows))
    print(f"leakage / inflow while in contact: max {ratio.max():.2e}, mean {ratio.mean():.2e} "
          f"over {len(ratio)} steps")
    assert ratio.max() <= LEAK_BOUND
    run = slab_run(Path(tmp) / "u", cutcell=config.CutCell(coupling=False))
    run = replace(run, time=time(run, 0.003))
    loose = FSISimulation(run, MPI.COMM_SELF, verbose=False).run()
    assert leak_ratio(loose, [True] * len(loose)).min() > 0.5


def _hole(lo: float, hi: float):
    """``coupling_terms`` with λ^fsi set to zero on the γ^f edges whose mid curve
    parameter σ lies in [lo, hi): the Eq. 18 switch (used on walls) applied to a piece
    of the leaflet, so the fluid no longer sees the solid there — a hole in γ^f."""
    coupling_terms = leaflets.coupling_terms

    def holed(coupling, layout, fluid_dirichlet):
        terms, disabled = coupling_terms(coupling, layout, fluid_dirichlet)
        sigma = 0.5 * (coupling.tau[:-1] + coupling.tau[1:])
        edges = np.flatnonzero((sigma >= lo) & (sigma < hi))
        assert len(edges), "the hole misses γ^f"
        line = terms[0]  # the γ^f elements: dofs (uf, us, then the edge's 4 λ dofs)
        return terms, np.union1d(disabled, line.dofs[edges, -4:].ravel()).astype(np.int64)

    return holed


def test_leak_while_closed_is_caught(first_contact, closed, tmp, monkeypatch):
    """Restarted from the closed checkpoint (step 65, in contact since step 45), 4 steps:

    (a) production settings: every step closed, |leak| / inflow ≤ LEAK_BOUND (measured
        ≤ 4.26e-5);
    (b) the coupling broken on one of the 20 solid segments of γ^s (σ ∈ [9, 10), mid
        leaflet, ≈ 1.1 mm of 21.5 mm): the valve stays closed (contact on every step)
        and every closed step reads |leak| / inflow > LEAK_BOUND (measured 2.48e-2 …
        1.03e-1).

    Why not ``coupling = false``: the quasi-static leaflet then carries no load and
    springs back to its reference shape in one step (measured: tip at (9, 0.1) cm, no
    contact), so no closed step is left to measure.  ``ends = "cut"`` with
    ``free_end = false`` is the production run here (the tip lies on the wall: no free
    end; measured identical leaks)."""
    ck = closed
    t0, n = first_contact[-1]["t"], 4

    def restart(name):
        run = slab_run(Path(tmp) / name, checkpoint=config.Checkpoint(every=1000, restart=ck))
        return FSISimulation(replace(run, time=time(run, t0 + n * 1e-3)), MPI.COMM_SELF,
                             verbose=False).run()

    good = restart("closed")
    monkeypatch.setattr(leaflets, "coupling_terms", _hole(9.0, 10.0))
    holed = restart("holed")
    for rows in (good, holed):
        assert len(rows) == n and _closed(rows).all(), "the valve opened"
    ok, leak = leak_ratio(good, _closed(good)), leak_ratio(holed, _closed(holed))
    print(f"closed, restarted: leakage / inflow max {ok.max():.2e}; with a hole in γ^f "
          f"min {leak.min():.2e}, max {leak.max():.2e}")
    assert ok.max() <= LEAK_BOUND
    assert leak.min() > LEAK_BOUND


def _state(sim):
    """The state a checkpoint stores, as one vector (for bit-for-bit comparisons)."""
    s = sim.state
    return np.concatenate([s.xs.ravel(), s.us, s.ps, s.lc, s.u.ravel(), s.u_grid.ravel()])


#: Scale of each compared field where it has a physical one: positions H^f, velocities
#: u_max.  The pressures and multipliers (pf, ps, lf, lc) are compared against their own
#: range (max − min) in the reference run: measured 4e3–3e5 Pa for the solid pressure, 5e2
#: Pa for the fluid pressure, 80–590 Pa for λ^fsi, 0.7 N/m for λ^c in contact and 0 before
#: it (a range of 0 asks for exact equality: no contact in one run, contact in the other,
#: must fail).
SCALES = {"xs": H_F, "u_mapped": U_MAX, "u_grid": U_MAX, "uf": U_MAX, "us": U_MAX}


def _fields(sim) -> dict:
    """Every field a step leaves, flat: the state the next step starts from (xⁿ⁺¹, the
    velocity and the grid velocity mapped to M**) and the six fields of the last Newton
    solution (§4.5: uf pf us ps lf lc)."""
    s, last = sim.state, sim.last
    lay, x = last.step.layout, last.x
    out = {"xs": s.xs, "u_mapped": s.u, "u_grid": s.u_grid}
    out.update({k: x[lay.field_slice(k)] for k in ("uf", "pf", "us", "ps", "lf", "lc")})
    return {k: np.asarray(v, dtype=np.float64).ravel() for k, v in out.items()}


def _field_errors(ref: dict, other: dict, scales: dict = SCALES) -> dict:
    """max |other − ref| over each field, divided by its scale (``scales``, else the range
    of ``ref``'s field; a zero range gives 0 for equal fields and inf otherwise)."""
    assert ref.keys() == other.keys()
    err = {}
    for k, a in ref.items():
        b = other[k]
        assert a.shape == b.shape, f"{k}: {a.shape} vs {b.shape}"
        d = float(np.max(np.abs(a - b), initial=0.0))
        s = scales.get(k, float(np.ptp(a)) if a.size else 0.0)
        err[k] = d / s if s > 0 else (0.0 if d == 0 else np.inf)
    return err


def _say(label, err):
    print(f"{label}: max |difference| / scale per field: "
          + ", ".join(f"{k} {v:.1e}" for k, v in err.items()))


@pytest.mark.parametrize("start", ["rest", "closed", "rest_bdf2"])
def test_restart_reproduces_uninterrupted_run(tmp, request, start):
    """A run interrupted after k steps and resumed from its checkpoint equals the run
    that went through, in every field to 1e-10 of its scale (SCALES; positions to
    2e-12 m).  A restart reads back the float64 state it wrote, so both take the same
    steps (measured: bit-identical in every field).  From rest (k = 4, no contact yet),
    from the closed checkpoint (k = 2, λ^c ≠ 0), and from rest with BDF2, whose
    checkpoint also keeps the step before (xⁿ⁻¹, Δtⁿ⁻¹: without them the resumed run
    takes a backward Euler step and differs by 7e-4 in the velocity, 7e-5 in the
    positions, measured)."""
    t0, src, k = 0.0, None, 4
    if start == "closed":
        rows = request.getfixturevalue("first_contact")
        t0, src, k = rows[-1]["t"], request.getfixturevalue("closed"), 2

    def sim(name, restart):
        run = slab_run(Path(tmp) / f"{name}_{start}", checkpoint=config.Checkpoint(every=k, restart=restart))
        tm = time(run, t0 + 2 * k * 1e-3)
        if start == "rest_bdf2":
            tm = replace(tm, scheme="bdf2")
        return FSISimulation(replace(run, time=tm), MPI.COMM_SELF, verbose=False)

    whole = sim("r1", src)
    whole.run()
    sim("r2", src).run(k)
    resumed = sim("r2", Path(tmp) / f"r2_{start}" / "out" / "checkpoint.h5")
    assert resumed.state.step == whole.state.step - k
    resumed.run()
    err = _field_errors(_fields(whole), _fields(resumed))
    _say(f"restart from {start}", err)
    assert all(e <= 1e-10 for e in err.values()), err


def test_serial_reruns_are_identical(tmp):
    """The same run twice gives the same history and state, bit for bit (issue 9)."""
    hist, states = [], []
    for k in range(2):
        run = slab_run(Path(tmp) / f"same{k}")
        sim = FSISimulation(replace(run, time=time(run, 0.004)), MPI.COMM_SELF, verbose=False)
        rows = sim.run()
        hist.append([{c: v for c, v in r.items() if not c.startswith("t_")} for r in rows])
        states.append(_state(sim))
    assert hist[0] == hist[1]
    assert np.array_equal(states[0], states[1])


def shifted(run, dx):
    """``run`` with its leaflet (attachment and tip) moved by ``dx`` in x."""
    (s,) = run.leaflets
    return replace(run, leaflets=(replace(s, attach=(s.attach[0] + dx, s.attach[1]), tip=(s.tip[0] + dx, s.tip[1])),))


def test_first_release_independent_of_place(tmp, first_contact, closed):
    """The peak Δp just after the first release (t ≈ 0.121 s) with the leaflet at its
    place and moved by +0.3 mm (a quarter of the element under the tip) within 2 %
    (issue 9, acceptance 4 asks 5 % over the cycle).  Measured with ``[cutcell] film``
    = 0.01 (the default; 0.05 gives the same): 201.07 / 200.36 Pa (0.35 %).  Without the film rule (``film`` = 0, the film under a
    released tip cut into cells as thin as the gap, 3 µm) 202.0 / 213.0 Pa (5.3 %): at
    +0.3 mm the tip hangs 19 µm above the axis one step after the release instead of
    75 µm, and Δp overshoots.  The run at its place is the first contact continued from
    its checkpoint (t = 0.065 s: a restart is bit-identical, as
    test_restart_reproduces_uninterrupted_run checks)."""
    peaks = []
    for dx in (0.0, 3e-4):
        run = slab_run(Path(tmp) / f"release{dx:g}")
        run, before = ((replace(run, checkpoint=config.Checkpoint(every=1000, restart=closed)), first_contact)
                       if dx == 0 else (shifted(run, dx), []))
        rows = before + FSISimulation(replace(run, time=time(run, 0.122)), MPI.COMM_SELF, verbose=False).run()
        active = [r["contact_active"] > 0 for r in rows]
        assert any(active) and not active[-1], "no release by t = 0.122 s"
        peaks.append(max(r["dp"] for r in rows))
    print(f"peak Δp after the first release at 0 / +0.3 mm: {peaks[0]:.2f} / {peaks[1]:.2f} Pa")
    assert abs(peaks[1] - peaks[0]) <= 0.02 * np.mean(peaks)


def test_contact_clearance_holds_the_nodes_off_the_wall(tmp):
    """``[contact] clearance`` = c: Eq. 15's gap is measured to the wall moved by c into
    the fluid, so the active nodes rest at c from the axis (the history's ``gap_min`` is
    to the axis itself), and contact starts no later than without it."""
    c = 5e-6  # below 5.1's film reach, 0.01 × its shortest axis edge (1.25 mm)
    run = slab_run(Path(tmp) / "clear")
    run = replace(run, time=time(run, 0.047), contact=replace(run.contact, clearance=c))
    sim = FSISimulation(run, MPI.COMM_SELF, verbose=False)
    states = []
    rows = sim.run(after_step=_record_contact(states))
    on = [k for k, r in enumerate(rows) if r["contact_active"] > 0]
    assert on and rows[on[0]]["t"] <= 0.045 + 1e-9  # measured from 0.045 s (0.045 s without)
    for k in on:
        lam, delta, active = states[k]
        assert np.abs(delta[active]).max() <= 1e-12 * H_F  # on the moved plane
        assert abs(rows[k]["gap_min"] - c) <= 1e-12 * H_F  # c from the axis
    term, x = sim.last.step.contacts[0], sim.last.x  # the last step: the nodes themselves
    y = term.positions(x)[term.state(x)[2], 1]
    assert len(y) and np.abs(y - c).max() <= 1e-12 * H_F  # the axis is y = 0


def test_clearance_beyond_the_film_rule_is_refused(tmp):
    run = slab_run(Path(tmp) / "clear2")
    run = replace(run, contact=replace(run.contact, clearance=2e-5))  # reach 1.25e-5 m
    with pytest.raises(config.ConfigError, match="contact.clearance = 2e-05 m must be below cutcell.film"):
        FSISimulation(run, MPI.COMM_SELF, verbose=False)


def test_newton_failure_stops_cleanly(tmp):
    run = slab_run(Path(tmp) / "f")
    run = replace(run, time=time(run, 0.002), petsc={"snes_max_it": 1, "snes_atol": 1e-30})
    sim = FSISimulation(run, MPI.COMM_SELF, verbose=False)
    with pytest.raises(StepFailure, match="last good state"):
        sim.run()
    assert (Path(tmp) / "f" / "out" / "checkpoint.h5").is_file()


def test_step_retried_with_smaller_dt(tmp):
    run = slab_run(Path(tmp) / "h")
    run = replace(run, time=replace(run.time, dt=0.02, t_end=0.02), petsc={"snes_max_it": 3})
    rows = FSISimulation(run, MPI.COMM_SELF, verbose=False).run()
    assert rows[0]["dt"] < 0.02  # the first attempt failed, a halved step went through


@pytest.mark.parametrize("own", [False, True])
def test_failed_newton_retried_with_line_search_before_halving(tmp, monkeypatch, own):
    """A step whose Newton fails is retried at the same Δt with ``FALLBACK``'s line search
    (the contact's active set can cycle under full steps), and only then with Δt/2; a run
    that chooses its own line search goes straight to Δt/2.  The first two solves are
    made to fail."""
    calls, solve = [], timestepping.newton.solve

    def failing(assembler, x0, options, *args, **kw):
        calls.append(options.get("snes_linesearch_type"))
        if len(calls) <= 2:
            raise timestepping.newton.NewtonFailure(-5, 25)
        return solve(assembler, x0, options, *args, **kw)

    monkeypatch.setattr(timestepping.newton, "solve", failing)
    run = slab_run(Path(tmp) / f"ls{int(own)}", petsc={"snes_linesearch_type": "basic"} if own else {})
    dt = run.time.dt
    sim = FSISimulation(replace(run, time=time(run, dt)), MPI.COMM_SELF, verbose=False)
    rows = sim.run(1)
    if own:
        assert calls == ["basic"] * 3 and rows[0]["dt"] == dt / 4 and sim.retries == 0
    else:
        assert calls == [None, "l2", None] and rows[0]["dt"] == dt / 2 and sim.retries == 1


def _parallel_vs_serial(tmp, name: str, t_end: float, restart: Path | None = None, scheme: str = "euler",
                        **steps) -> dict:
    """Per-field errors (``_field_errors``) of a run under COMM_WORLD against a COMM_SELF
    run of the same file on each rank, and λ^fsi split apart (``lf_means``, ``lf_saw``:
    :func:`_split_lf`); ``scheme`` the time scheme, ``steps`` more [time] settings (the
    two runs' step times must then be the same).  Collective."""
    run = slab_run(Path(tmp) / name, checkpoint=config.Checkpoint(every=1000, restart=restart))
    run = replace(run, time=replace(time(run, t_end), scheme=scheme, **steps))
    par = FSISimulation(run, MPI.COMM_WORLD, verbose=False)
    par.run()
    ser = FSISimulation(replace(run, output=Path(tmp) / f"{name}_s{MPI.COMM_WORLD.rank}"),
                        MPI.COMM_SELF, verbose=False)
    ser.run()
    assert [r["t"] for r in par.history] == [r["t"] for r in ser.history]
    a, b = _fields(ser), _fields(par)
    n = ser.last.step.couplings[0].n_line
    sa, sb = (dict(zip(("lf_means", "lf_saw"), _split_lf(f["lf"], n))) for f in (a, b))
    return {**_field_errors(a, b), **_field_errors(sa, sb, dict.fromkeys(sa, float(np.ptp(a["lf"]))))}


def _split_lf(lf: np.ndarray, n_line: int):
    """λ^fsi (P1disc: edge, end, component) as each edge's mean, the traction the
    fluid's P2 trace feels, and its saw-tooth, half the difference of the end values:
    the mode only the chain's ends see (``valvepetsc.fsi``), fixed only to the round-off
    of that weak pairing and of the solid's rows.  The free-end multiplier goes with the means."""
    e = lf[:n_line].reshape(-1, 2, 2)
    return np.concatenate([e.mean(axis=1).ravel(), lf[n_line:]]), 0.5 * (e[:, 1] - e[:, 0]).ravel()


@pytest.mark.mpi
@pytest.mark.parametrize("scheme", ["euler", "bdf2"])
def test_parallel_equals_serial(tmp, scheme):
    """10 steps from rest under ``mpirun -n 2`` equal a COMM_SELF run to 1e-8 of each
    field's scale (SCALES) in every field, and in λ^fsi's edge means and its saw-tooth
    (to 1e-8 of λ^fsi's range).  Measured after 10 steps (2, 3 and 4 ranks): λ^fsi
    ≤ 1.5e-10, the other fields ≤ 6.9e-11; after 1–3, 5–8, 20 and 40 steps ≤ 4.8e-10.
    After exactly 4 steps the saw-tooth of one edge differs by 1.2e-8 (2 ranks) to
    3.9e-8 (4 ranks) of the range — the chain's second-to-last edge, 0.32 mm beside the
    1.45 mm tip edge there — and so does the serial run with MUMPS's PORD ordering
    instead of AMD (1.3e-8, the other fields ≤ 2.4e-10): the round-off sensitivity of
    that step's system, which a change of ordering or of rank count exposes alike, and
    why this test compares after 10 steps.  With BDF2 (``scheme``): ≤ 3.1e-10 (2, 3, 4 ranks)."""
    err = _parallel_vs_serial(tmp, f"p_{scheme}", 0.01, scheme=scheme)
    _say(f"serial vs parallel after 10 steps from rest ({scheme})", err)
    assert all(e <= 1e-8 for e in err.values()), err


@pytest.mark.mpi
def test_parallel_equals_serial_error_controlled(tmp):
    """Error-controlled steps (issue 28) under ``mpirun -n 2``: the same steps accepted (the
    estimate is taken on every rank from the same state) and the fields equal a COMM_SELF
    run's to 1e-8 of each field's scale after 12 ms (6 steps of 0.5–2 ms, measured: ≤ …)."""
    err = _parallel_vs_serial(tmp, "p_adaptive", 0.012, scheme="bdf2", dt=5e-4, tolerance=1e-4, dt_min=1e-5,
                              dt_max=2e-3)
    _say("serial vs parallel after 12 ms of error-controlled steps", err)
    assert all(e <= 1e-8 for e in err.values()), err


@pytest.fixture(scope="module")
def closed_checkpoint_mpi(tmp):
    """The first-contact run (65 steps, COMM_SELF) on rank 0 only, its closed checkpoint
    shared with every rank.  Collective."""
    comm = MPI.COMM_WORLD
    path = None
    if comm.rank == 0:
        run = slab_run(Path(tmp) / "cm")
        rows = FSISimulation(replace(run, time=time(run, 0.065)), MPI.COMM_SELF, verbose=False).run()
        assert rows[-1]["contact_active"] > 0, "the first-contact run ends open"
        path = (str(Path(tmp) / "cm" / "out" / "checkpoint.h5"), rows[-1]["t"])
    return comm.bcast(path)


@pytest.mark.mpi
def test_parallel_equals_serial_in_contact(tmp, closed_checkpoint_mpi):
    """3 steps under ``mpirun -n 2`` from the closed checkpoint (λ^c ≠ 0) equal a
    COMM_SELF run to 1e-8 of each field's scale (SCALES) in every field (measured:
    ≤ 5e-12 over three runs, λ^fsi and λ^c)."""
    path, t0 = closed_checkpoint_mpi
    err = _parallel_vs_serial(tmp, "pc", t0 + 3e-3, restart=Path(path))
    _say("serial vs parallel after 3 steps in contact", err)
    assert all(e <= 1e-8 for e in err.values()), err
