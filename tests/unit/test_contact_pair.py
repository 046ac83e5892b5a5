"""Contact between two deformable bodies (§2.3, Eq. 15 with a deformable master; issue 13
acceptance 4): the contact patch test on non-matching meshes both ways round, the kernel's
Jacobian against finite differences, a cantilever's tip on a cantilever against
Euler–Bernoulli, release, the candidate search and bad input.  Run with ``-s`` to see the
measured errors and Newton iteration counts."""


import numpy as np
import pytest
from mpi4py import MPI

from valvepetsc.contact_pair import (GAPS, ContactReachError, PairContactTerm,
                                     candidate_windows, ccw_chain, signed_distance)
from valvepetsc.fem import q2
from valvepetsc.layout import Layout
from valvepetsc.mesh import MeshError
from valvepetsc.solid import (Displacement, PairContact, Pressure, SolidProblem, build_terms,
                              layout_for, quasi_static)
from valvepetsc.solidmesh import SolidMesh, from_quads, strip

G = 1.0


def _block(x0, x1, y0, y1, nx, ny, grade=0.0) -> SolidMesh:
    """Q2 block [x0, x1] × [y0, y1] with the strip's parts ("right" the bottom, "left" the
    top, "attachment" at x0, "tip" at x1); corners placed along x by t ↦ (t + g t²)/(1 + g),
    mid-edge nodes at the midpoints (affine edges)."""
    m = strip((x0, y0), (x1, y0), y1 - y0, nx, ny, side="left")
    k = np.rint((m.X[:, 0] - x0) / (x1 - x0) * 2 * nx).astype(int)  # node column

    def f(kk):
        t = kk / (2 * nx)
        return (t + grade * t * t) / (1 + grade)

    X = m.X.copy()
    X[:, 0] = x0 + (x1 - x0) * np.where(k % 2 == 0, f(k), 0.5 * (f(k - 1) + f(k + 1)))
    return from_quads(X, m.quads, {n: p.nodes for n, p in m.parts.items()})


def _bodies(**meshes: SolidMesh) -> SolidMesh:
    """Disjoint union of meshes; part ``p`` of mesh ``name`` becomes ``name.p``."""
    X, quads, chains, off = [], [], {}, 0
    for name, m in meshes.items():
        X.append(m.X)
        quads.append(m.quads + off)
        chains.update({f"{name}.{p}": bp.nodes + off for p, bp in m.parts.items()})
        off += m.nn
    return from_quads(np.vstack(X), np.vstack(quads), chains)


def _signed_distance(points, chain_xy, n_sample=400):
    """Signed distance of ``points`` to a counter-clockwise quadratic chain (> 0 outside its
    body), from a dense sampling of the chain: independent of the contact code.  NaN for
    a point whose nearest sample is an end of the chain (beyond it, the sign is moot)."""
    N, dN = q2.edge_tabulate(np.linspace(0.0, 1.0, n_sample))
    e = chain_xy[2 * np.arange((len(chain_xy) - 1) // 2)[:, None] + np.arange(3)]
    q = np.einsum("sa,ead->esd", N, e).reshape(-1, 2)
    t = np.einsum("sa,ead->esd", dN, e).reshape(-1, 2)
    n = np.column_stack([t[:, 1], -t[:, 0]]) / np.linalg.norm(t, axis=1)[:, None]
    r = points[:, None, :] - q[None]
    k = np.argmin(np.einsum("pqd,pqd->pq", r, r), axis=1)
    d = np.einsum("pd,pd->p", r[np.arange(len(points)), k], n[k])
    return np.where((k == 0) | (k == len(q) - 1), np.nan, d)


# --------------------------------------------------------------------------- patch test

W, HA, HB, GAP, D = 1.0, 0.5, 0.4, 0.01, 0.06


def _patch_problem(slave: str, gap: str = "node", n_a=4, n_b=5):
    """Block A on a frictionless floor, block B above it (gap GAP), B's top pushed down by
    D × factor; x = 0 a symmetry plane of both.  The meshes do not match along the
    interface: A has n_a graded elements, B n_b uniform ones."""
    m = _bodies(A=_block(0, W, -HA, 0, n_a, 2, grade=0.6), B=_block(0, W, GAP, GAP + HB, n_b, 2))
    bcs = (Displacement(("A.attachment", "B.attachment"), components=(0,)),
           Displacement(("A.right",), components=(1,)),
           Displacement(("B.left",), (0.0, -D), components=(1,)))
    pair = (("B.right",), ("A.left",)) if slave == "B" else (("A.left",), ("B.right",))
    return m, SolidProblem(m, G, bcs, (), (PairContact(*pair, gap=gap),))


@pytest.mark.parametrize("gap", GAPS)
@pytest.mark.parametrize("slave", ["B", "A"], ids=["upper-slave", "lower-slave"])
def test_contact_patch_test_two_blocks_non_matching(slave, gap):
    """Two blocks pressed together: the homogeneous state is the discrete solution, so
    every slave node carries the uniform pressure p = G (s² − s⁻²) of the compression
    s⁻¹ = 1 − (D − GAP)/(HA + HB) (σ_xx = 0, σ_yy = −p in both), to round-off, whichever
    block is the slave, with either gap; unloading separates them fully."""
    m, prob = _patch_problem(slave, gap)
    top, bottom = m.part("A.left").nodes, m.part("B.right").nodes
    xa, xb = np.sort(m.X[top, 0])[1:-1], np.sort(m.X[bottom, 0])[1:-1]
    h = min(np.diff(xa).min(), np.diff(xb).min())
    assert np.abs(xa[:, None] - xb[None]).min() > 0.05 * h  # no interior node matches
    # Newton to its floor (the default rtol stops at 1e-11 of the residual, λ to ~4e-10)
    sts = quasi_static(prob, [0.5, 1.0, 0.5, 0.0], {"snes_rtol": 1e-14})
    full, last = sts[1], sts[-1]
    s = 1.0 / (1.0 - (D - GAP) / (HA + HB))
    p = G * (s**2 - s**-2)
    lam, delta = full.lam[0], full.delta[0]
    err = np.abs(lam / p - 1).max()
    ct = prob.contacts[0]
    xs, xm = full.x[ccw_chain(m, ct.parts)], full.x[ccw_chain(m, ct.master)]
    pen_s, pen_m = np.nanmin(_signed_distance(xs, xm)), np.nanmin(_signed_distance(xm, xs))
    print(f"\npatch test ({slave} slave, {gap} gap): Newton its per step {[st.its for st in sts]}, "
          f"max |λ/p - 1| = {err:.1e}, max |δ| = {np.abs(delta).max():.1e}, "
          f"penetration slave {pen_s:+.1e}, master {pen_m:+.1e}")
    assert err < 1e-8
    assert np.abs(delta).max() <= 1e-10 * W  # every slave node on the master (gap 0)
    assert min(pen_s, pen_m) >= -1e-6 * W  # no node of either block inside the other
    # the homogeneous state itself: x = s X, y from the fixed floor (A) or the pushed top (B)
    X, x = m.X, full.x
    yA = -HA + (X[:, 1] + HA) / s
    yB = GAP + HB - D - (GAP + HB - X[:, 1]) / s
    exact = np.column_stack([s * X[:, 0], np.where(X[:, 1] <= 0, yA, yB)])  # A: Y ≤ 0
    assert np.abs(x - exact).max() <= 1e-10 * W
    # release: back to the reference, every node free, the gap open again
    assert np.abs(last.lam[0]).max() <= 1e-12 * p
    assert last.delta[0].min() == pytest.approx(GAP, rel=1e-8)
    assert np.abs(last.x - m.X).max() <= 1e-10 * W


# --------------------------------------------------------------------------- the kernel


def _curved_pair(seed=0):
    """A curved slave chain (the bottom of a body above, running +x) over a wavy master
    chain (the top of a body below, running −x) with non-matching, perturbed nodes; the
    slave reaches beyond the master's right end."""
    rng = np.random.default_rng(seed)
    xs = np.linspace(0.0, 1.25, 2 * 6 + 1)
    slave = np.column_stack([xs, 0.02 + 0.3 * (xs - 0.5) ** 2])
    xm = np.linspace(1.1, -0.1, 2 * 5 + 1)
    master = np.column_stack([xm, 0.05 * np.sin(2 * xm)])
    X = np.vstack([slave, master]) + rng.normal(0.0, 0.003, (len(xs) + len(xm), 2))
    layout = Layout({"us": 2 * len(X), "lc": len(xs)}, MPI.COMM_SELF)
    nodes = np.arange(len(X))
    return X, nodes[: len(xs)], nodes[len(xs):], layout, rng


@pytest.mark.parametrize("gap", GAPS)
def test_pair_kernel_jacobian_is_the_derivative_of_its_residual(gap):
    """Every column of every element Jacobian (slave and master u_s, λ) against central
    differences of the residual, on curved non-matching surfaces with active, inactive and
    masterless nodes and sub-segments cut at master corners."""
    X, slave, master, layout, rng = _curved_pair()
    dt = 0.7
    term = PairContactTerm(slave, master, layout, X, c=1.3, dt=dt, reach=0.3, gap=gap)
    x = np.concatenate([rng.normal(0.0, 0.01, 2 * len(X)), rng.uniform(0.0, 1.0, len(slave))])
    cells = np.arange(term.n)
    A, b = term.element_arrays(x, cells)
    _, delta, active = term.state(x)
    assert active.any() and (~active & np.isfinite(delta)).any()  # active and inactive nodes
    assert np.isinf(delta).any()  # and nodes beyond the master's end
    cols = term.dofs[:, :-1] >= 2 * len(slave)  # master columns
    assert np.abs(A[:, :, :-1][np.broadcast_to(cols[:, None, :], A[:, :, :-1].shape)]).max() > 0.1
    h, err = 1e-6, 0.0
    for e in cells:
        for j in np.flatnonzero(term.dofs[e] >= 0):
            xp, xm = x.copy(), x.copy()
            xp[term.dofs[e, j]] += h
            xm[term.dofs[e, j]] -= h
            fd = (term.element_arrays(xp, [e])[1][0] - term.element_arrays(xm, [e])[1][0]) / (2 * h)
            err = max(err, np.abs(fd - A[e, :, j]).max())
    print(f"\npair kernel ({gap} gap): max |A - FD| = {err:.1e} (max |A| {np.abs(A).max():.2f})")
    assert err < 1e-8 * np.abs(A).max()


def test_candidate_windows_equal_all_pairs():
    """The sorted search finds the same windows as testing every slave node against every
    master edge."""
    rng = np.random.default_rng(3)
    slave = np.cumsum(rng.uniform(0.0, 0.1, (41, 2)), axis=0)
    master = np.cumsum(rng.uniform(-0.02, 0.1, (61, 2)), axis=0)[::-1] + [0.05, 0.0]
    reach = 0.07
    got = candidate_windows(slave, master, reach)
    ed = master[2 * np.arange(30)[:, None] + np.arange(3)]
    elo, ehi = ed.min(axis=1), ed.max(axis=1)
    for i in range(len(slave)):
        lo, hi = (max(i - 2, 0), min(i + 2, 40)) if i % 2 == 0 else (i - 1, i + 1)
        qlo, qhi = slave[lo:hi + 1].min(axis=0) - reach, slave[lo:hi + 1].max(axis=0) + reach
        hit = np.flatnonzero(np.all((elo <= qhi) & (ehi >= qlo), axis=1))
        want = (hit.min(), hit.max() + 1) if len(hit) else (0, 0)
        assert tuple(got[i]) == want, i
    assert (got[:, 1] > got[:, 0]).sum() > 10


@pytest.mark.parametrize("gap", GAPS)
def test_pair_on_two_bodies_is_the_pair_on_one(gap):
    """The slave and the master on two leaflets (their own node numbers and layout blocks,
    the master's body first) give the element arrays of the same pair on one mesh."""
    X, slave, master, one, rng = _curved_pair()
    two = Layout({"us": [2 * len(master), 2 * len(slave)], "lc": [3, len(slave) + 2]},
                 MPI.COMM_SELF)
    t1 = PairContactTerm(slave, master, one, X, c=1.3, dt=0.7, reach=0.3, gap=gap)
    t2 = PairContactTerm(np.arange(len(slave)), np.arange(len(master)), two,
                         (X[slave], X[master]), c=1.3, dt=0.7, first=2, reach=0.3, gap=gap,
                         bodies=(1, 0))
    assert t2.lc0 == two.block("lc", 1).start + 2
    x1 = np.concatenate([rng.normal(0.0, 0.01, 2 * len(X)), rng.uniform(0.0, 1.0, len(slave))])
    x2 = np.zeros(two.size)
    x2[t2.udofs] = x1[t1.udofs]
    x2[t2.lc0:t2.lc0 + t2.n] = x1[t1.lc0:t1.lc0 + t1.n]
    cells = np.arange(t1.n)
    A1, b1 = t1.element_arrays(x1, cells)
    A2, b2 = t2.element_arrays(x2, cells)
    assert np.array_equal(A1, A2) and np.array_equal(b1, b2)
    assert np.array_equal(t1.state(x1)[1], t2.state(x2)[1])


def test_contact_leaving_its_window_is_an_error():
    X, slave, master, layout, _ = _curved_pair()
    term = PairContactTerm(slave, master, layout, X, reach=0.0)
    x = np.zeros(2 * len(X) + len(slave))
    x[0:2 * len(slave):2] = -0.4  # the slave slides 2 master edges to the left
    with pytest.raises(ContactReachError, match="larger reach"):
        term.state(x)


def test_a_node_outside_its_window_but_outside_the_master_is_free():
    """An inclined master: the box search gives the slave's first node a window without
    the edge it faces.  Outside the master the node sees no master, λ = 0 (with a wide
    window its gap is d > 0); inside it is an error (the test above)."""
    t = np.linspace(1.0, 0.0, 2 * 10 + 1)
    master = np.column_stack([2.0 * t, 1.25 * t])  # running down-left, outward normal up-left
    n = np.array([-1.25, 2.0]) / np.hypot(1.25, 2.0)
    s = np.linspace(0.0, 0.3, 2 * 3 + 1)
    for d in (0.3, 0.2):
        X = np.vstack([np.column_stack([1.0 + s, 0.625 - 0.5 * s]) + d * n, master])
        layout = Layout({"us": 2 * len(X), "lc": len(s)}, MPI.COMM_SELF)
        nodes = np.arange(len(X))
        term = PairContactTerm(nodes[:len(s)], nodes[len(s):], layout, X, reach=0.1)
        x = np.zeros(layout.size)
        assert term._evaluate(x, np.arange(term.n), False)[4][0]  # escaped
        lam, delta, active = term.state(x)
        assert delta[0] == np.inf and not active[0]
        wide = PairContactTerm(nodes[:len(s)], nodes[len(s):], layout, X, reach=0.5)
        assert abs(wide.state(x)[1][0] - d) < 1e-12  # it lies d off the master


@pytest.mark.parametrize("gap", GAPS)
def test_a_master_folded_round_its_tip_gives_the_near_face(gap):
    """The master chain runs round a thin body's tip (top face, tip, bottom face): a slave
    below the bottom face lies in a zone of both faces; its gap is to the bottom one
    (0.02), not through the body to the top one (−0.07)."""
    top = np.column_stack([np.linspace(1.0, 0.0, 11), np.full(11, 0.05)])
    tip = np.array([[0.0, 0.025], [0.0, 0.0]])
    bottom = np.column_stack([np.linspace(0.0, 1.0, 11), np.zeros(11)])[1:]
    master = np.vstack([top, tip, bottom])
    slave = np.column_stack([np.linspace(0.4, 0.2, 5), np.full(5, -0.02)])  # a body below
    X = np.vstack([slave, master])
    layout = Layout({"us": 2 * len(X), "lc": len(slave)}, MPI.COMM_SELF)
    nodes = np.arange(len(X))
    term = PairContactTerm(nodes[:5], nodes[5:], layout, X, reach=1.0, gap=gap)
    lam, delta, active = term.state(np.zeros(layout.size))
    assert np.allclose(delta, 0.02, atol=1e-14) and not active.any()


def test_signed_distance_to_a_master_chain():
    """Against a circle's arc (quadratic edges through its nodes: the distance to the
    quadratic, within its error of the circle's) and against the dense sampling of the
    chain (``_signed_distance``, independent of the kernel's closest point)."""
    th = np.linspace(0.0, np.pi, 2 * 16 + 1)
    master = np.column_stack([np.cos(th), np.sin(th)])  # counter-clockwise: outward normal out
    p = np.array([[0.0, 1.2], [0.0, 0.6], [0.3 * np.sqrt(2), 0.3 * np.sqrt(2)], [1.5, -0.5]])
    d = signed_distance(p, master)
    assert np.allclose(d[:3], [0.2, -0.4, -0.4], atol=1e-4) and d[3] == np.inf
    rng = np.random.default_rng(3)
    q = rng.uniform([-0.9, 0.1], [0.9, 1.4], (200, 2))
    assert np.allclose(signed_distance(q, master), _signed_distance(q, master, n_sample=4000), atol=1e-6)


def test_bad_pair_input_is_a_clear_error():
    m, _ = _patch_problem("B")
    with pytest.raises(MeshError, match="unknown solid boundary part 'A.top'"):
        SolidProblem(m, G, contacts=(PairContact(("B.right",), ("A.top",)),))
    with pytest.raises(MeshError, match="do not join"):
        ccw_chain(m, ["A.left", "B.right"])
    with pytest.raises(MeshError, match="share nodes"):
        layout = layout_for(SolidProblem(m, G, contacts=(PairContact(("A.left",), ("A.tip",)),)))
        PairContactTerm(ccw_chain(m, "A.left"), ccw_chain(m, "A.tip"), layout, m.X)
    assert ccw_chain(m, ["A.tip", "A.left"]).tolist() == np.concatenate(
        [ccw_chain(m, "A.tip"), ccw_chain(m, "A.left")[1:]]).tolist()


# --------------------------------------------------------------------------- curved contact

L, T = 1.0, 0.025
EI = 4 * G * T**3 / 12  # plane-strain incompressible: E' = 4 G


@pytest.mark.parametrize("gap", GAPS)
def test_cantilever_tip_on_a_cantilever_is_euler_bernoulli_and_releases(gap):
    """A cantilever of length a = 0.8 L, g0 above a cantilever of length L, both clamped
    at x = 0, under a uniform pressure q that would bend its tip down by 0.04 alone.  Its
    tip corner comes to rest on the lower beam; Euler–Bernoulli (tip deflection of the
    upper = g0 + deflection of the lower under the same force at x = a) gives the contact
    force F = (q a⁴/8EI − g0) 3EI/(2a³) and an open gap everywhere else.  Meshes: 27
    and 40 elements along, non-matching; the upper beam's lower side is the slave."""
    a, g0 = 0.8 * L, 0.01
    q = 0.04 * 8 * EI / a**4
    m = _bodies(U=_block(0, a, g0, g0 + T, 27, 2), D=_block(0, L, -T, 0, 40, 2))
    prob = SolidProblem(m, G, (Displacement(("U.attachment", "D.attachment")),),
                        (Pressure("U.left", q),),
                        (PairContact(("U.right",), ("D.left",), gap=gap),))
    f = [0.25, 0.5, 0.75, 1.0, 0.5, 0.0]
    sts = quasi_static(prob, f)
    F_eb = (q * a**4 / (8 * EI) - g0) * 3 * EI / (2 * a**3)
    layout = layout_for(prob)
    slave, master = ccw_chain(m, "U.right"), ccw_chain(m, "D.left")
    lmax = max(st.lam[0].max() for st in sts)
    rows = []
    for st in sts:
        term = build_terms(prob, layout, st.x, st.factor)[-1]  # at the converged x, u = 0
        x = np.zeros(layout.size)
        x[layout.field_slice("lc")] = st.lam[0]
        F = term.resultant(x)
        lam, delta, active = term.state(x)
        assert np.abs(lam - st.lam[0]).max() == 0 and np.allclose(delta, st.delta[0], atol=1e-14)
        pen_s = np.nanmin(_signed_distance(st.x[slave], st.x[master]))
        pen_m = np.nanmin(_signed_distance(st.x[master], st.x[slave]))
        rows.append((st.factor, st.its, st.failed, int(active.sum()), F[1], pen_s, pen_m))
        assert pen_m >= -1e-6 * L  # no master node inside the upper beam
        if gap == "node":  # collocation: no slave node inside the lower beam either
            assert delta.min() >= -1e-9 * L and pen_s >= -1e-9 * L
        else:  # a zero weighted gap over its half edge lets the tip corner in (measured 0.3 % T)
            assert pen_s >= -5e-3 * T
        assert np.all(lam[active] >= 0.0)  # compressive only
        assert np.abs(lam[~active]).max(initial=0.0) <= 1e-10 * lmax  # free: λ = 0
    print(f"\ntip on beam ({gap} gap): factor, Newton its (in failed solves), active nodes, F_y, "
          "penetration slave, master")
    for r in rows:
        print("  {:.2f} {:3d} ({:2d}) {:3d} {:+.4e} {:+.1e} {:+.1e}".format(*r))
    full = rows[3]
    print(f"  F_y / F_EB - 1 = {full[4] / F_eb - 1:+.4f}")
    assert 0 < full[3] <= 3  # the tip corner and at most its neighbours
    assert full[4] == pytest.approx(F_eb, rel=0.03)
    last = sts[-1]  # unloaded: released and back to the reference
    assert np.abs(last.lam[0]).max() <= 1e-10 * lmax and last.delta[0].min() > 0
    assert np.abs(last.x - m.X).max() < 1e-10 * L


@pytest.mark.parametrize("gap", GAPS)
def test_two_stacked_cantilevers_share_the_load(gap):
    """Two cantilevers of length L stacked without a gap, both clamped at x = 0, a uniform
    pressure q on the upper one (tip deflection 0.05 L): Euler–Bernoulli gives each half
    the load, an interface pressure q/2 and the tip deflection q L⁴/(16 EI).  A long curved
    contact zone on non-matching meshes (54 and 80 elements along): the collocated gap
    (``node``) pins every slave node onto the master and its pressure scatters about q/2
    (measured ±47 % in mid-span here, ±15 % on meshes twice as fine); the weighted gap
    (``mortar``) scatters less (±10 %, ±4 %) but lets slave nodes in by ~5e-9 L.  The slave
    surface starts one edge from the clamp: a slave node whose dofs are all prescribed
    would have an empty contact row."""
    q = 0.05 * 16 * EI / L**4
    m = _bodies(U=_block(0, L, 0, T, 54, 2), D=_block(0, L, -T, 0, 80, 2))
    chains = {n: bp.nodes for n, bp in m.parts.items()}
    chains["U.contact"] = chains["U.right"][2:]
    m = from_quads(m.X, m.quads, chains)
    prob = SolidProblem(m, G, (Displacement(("U.attachment", "D.attachment")),),
                        (Pressure("U.left", q),),
                        (PairContact(("U.contact",), ("D.left",), gap=gap),))
    sts = quasi_static(prob, [0.5, 1.0, 0.0])
    slave, master = ccw_chain(m, "U.contact"), ccw_chain(m, "D.left")
    full, last = sts[1], sts[-1]
    lam, delta = full.lam[0], full.delta[0]
    active = np.isfinite(delta) & (G * delta <= 1e-12 * L)
    tip = (full.x[slave[-1], 1] - m.X[slave[-1], 1]) / (-q * L**4 / (16 * EI))
    mid = (m.X[slave, 0] > 0.2 * L) & (m.X[slave, 0] < 0.8 * L)
    spread = np.abs(lam[mid] / (q / 2) - 1).max()
    pen_s = np.nanmin(_signed_distance(full.x[slave], full.x[master]))
    pen_m = np.nanmin(_signed_distance(full.x[master], full.x[slave]))
    print(f"\nstacked cantilevers ({gap} gap): Newton its {[st.its for st in sts]}, tip / EB = "
          f"{tip:.4f}, active {active.sum()} of {len(lam)}, mid-span max |λ/(q/2) - 1| = "
          f"{spread:.3f}, penetration slave {pen_s:+.1e}, master {pen_m:+.1e}")
    assert tip == pytest.approx(1.0, abs=0.02)
    assert spread <= (0.6 if gap == "node" else 0.15)
    assert np.all(lam >= -1e-12 * q) and np.all(lam[~active] <= 1e-10 * q)
    assert pen_m >= -1e-6 * L and pen_s >= (-1e-9 if gap == "node" else -1e-6) * L
    # unloaded: back to the reference, touching (δ = 0) without a contact force; the nodes
    # stay active there, so λ is zero to Newton's floor only (rows of ~1e-13 G L)
    assert np.abs(last.lam[0]).max() <= 1e-6 * q and np.abs(last.x - m.X).max() < 1e-10 * L


@pytest.mark.mpi
def test_pair_contact_serial_equals_parallel():
    """The patch test's load path under ``mpirun -n 2`` equals a COMM_SELF solve."""
    from mpi4py import MPI

    _, prob = _patch_problem("B")
    f = [0.5, 1.0, 0.0]
    par = quasi_static(prob, f, comm=MPI.COMM_WORLD)
    ser = quasi_static(prob, f, comm=MPI.COMM_SELF)
    for a, b in zip(par, ser):
        assert a.its == b.its
        assert np.abs(a.x - b.x).max() < 1e-12 * W
        assert np.abs(a.lam[0] - b.lam[0]).max() <= 1e-10 * np.abs(ser[1].lam[0]).max()
