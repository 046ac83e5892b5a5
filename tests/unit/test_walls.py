"""Compliant walls, the mesh motion and the wave outlets (issue 27): each piece against
what it must reproduce exactly."""

import numpy as np
import pytest
from mpi4py import MPI

from valvepetsc import config, newton
from valvepetsc.assembly import Assembler, Dirichlet
from valvepetsc.fluid import FluidTerm, OutletTerm, fluid_sizes, velocity_dofs
from valvepetsc.layout import Layout
from valvepetsc.mesh import read_msh, rectangle
from valvepetsc.motion import MeshFolded, MeshMotion, area, jacobian_determinants
from valvepetsc.outlets import Outlet
from valvepetsc.walls import CompliantWall, Scheme, WallCoupling

WALL = config.Wall("top", E=0.75e5, nu=0.5, thickness=1e-3, rho=1100.0, tension=2.0)


@pytest.fixture(scope="module")
def channel(tmp_path_factory):
    """The benchmark's half channel, coarse (unstructured)."""
    from valvepetsc import geometry

    return read_msh(geometry.build("half_channel", tmp_path_factory.mktemp("hc") / "m.msh", h=1e-3))


def _all_boundary_nodes(m):
    return np.unique(np.concatenate([m.boundary_nodes(n) for n in m.tag_names]))


def _p2_nodes(m):
    return np.concatenate([m.points, m.midpoints])


def test_motion_reproduces_harmonic_fields(channel):
    """Without stiffening the P2 extension of a quadratic harmonic field is that field."""
    m = channel
    b = _all_boundary_nodes(m)
    X = _p2_nodes(m)

    def f(P):
        return 1e-4 * np.column_stack([P[:, 0] + 3 * P[:, 1], 50 * (P[:, 0] ** 2 - P[:, 1] ** 2)])

    mm = MeshMotion(m, b, stiffening=0.0)
    try:
        assert np.abs(mm.displacement(f(X[b])) - f(X)).max() <= 1e-15
    finally:
        mm.close()


def test_stiffening_keeps_small_cells_sound(tmp_path):
    """With cells 10× smaller near the wall, the stiffening leaves them nearly rigid: their
    worst area change under a wall bump drops (χ = 1 against χ = 0)."""
    from valvepetsc import geometry

    m = read_msh(geometry.build("half_channel", tmp_path / "m.msh", h=1e-3, h_wall=1e-4, grading=1e-3))
    top = m.boundary_nodes("wall")
    X = _p2_nodes(m)[top]
    d = np.column_stack([np.zeros(len(top)), -5e-4 * np.sin(np.pi * X[:, 0] / 0.06) ** 2])
    small = np.flatnonzero(jacobian_determinants(m).mean(axis=1) < 3e-8)
    assert len(small) > 100
    change = []
    for chi in (0.0, 1.0):
        mm = MeshMotion(m, top, chi)
        moved = mm.moved(d)
        mm.close()
        r = jacobian_determinants(moved)[small] / jacobian_determinants(m)[small]
        change.append(np.abs(r - 1).max())
    print("worst area change of the small cells, chi = 0 and 1:", change)
    assert change[1] < 0.5 * change[0]


def test_folding_is_detected():
    m = rectangle(4, 2)
    top = m.boundary_nodes("top")
    mm = MeshMotion(m, top)
    with pytest.raises(MeshFolded, match="folds"):
        mm.moved(np.column_stack([np.zeros(len(top)), -1.5 * np.ones(len(top))]))
    mm.close()


def test_wall_geometry(channel):
    w = CompliantWall.on(channel, config.Wall("wall", 1e5, 0.5, 1e-3, 1e3), 0, 0.005)
    X = w.points
    assert np.all(np.diff(X[:, 0]) > 0) and np.allclose(X[:, 1], 0.005)  # in order along x
    assert np.allclose(w.normal, [0.0, 1.0])  # out of the fluid
    assert np.isclose(w.length.sum(), 0.06) and np.all(w.length > 0)
    assert w.k == pytest.approx(1e5 * 1e-3 / (0.75 * 0.005 ** 2))
    assert channel.nv > w.nodes[0] and w.nodes[1] >= channel.nv  # vertex, middle, …


def test_wall_modes():
    """The wall's lowest free mode (ends fixed) has ω² = (k + T (π/L)²) / (ρ_w h), to the
    P2 elements' accuracy."""
    m = rectangle(30, 2, 0.0, 0.06, 0.0, 0.005)
    w = CompliantWall.on(m, WALL, 0, 0.005)
    n = w.n
    M, K = np.zeros((n, n)), np.zeros((n, n))
    for e, el in enumerate(w.elements):
        M[np.ix_(el, el)] += w.M[e]
        K[np.ix_(el, el)] += w.K[e]
    inner = np.arange(1, n - 1)
    lam = np.linalg.eigvals(np.linalg.solve(M[np.ix_(inner, inner)], K[np.ix_(inner, inner)])).real.min()
    exact = (w.k + WALL.tension * (np.pi / 0.06) ** 2) / (WALL.rho * WALL.thickness)
    assert lam == pytest.approx(exact, rel=1e-9)


def test_wall_terms_are_the_string_and_the_tie():
    """The wall's residual is M (v − ṽ)/Δt + K (η̃ + (Δt + τ) v); the coupling's rows are
    ℓ λ (fluid), −ℓ λ·n (wall) and ℓ (u − v n), a symmetric constant matrix."""
    m = rectangle(6, 2, 0.0, 0.06, 0.0, 0.005)
    spec = config.Wall("top", 1e5, 0.3, 1e-3, 1e3, tension=1.0, damping=1e-3)
    w = CompliantWall.on(m, spec, 0, 0.005)
    lay = Layout({**fluid_sizes(m), "uw": w.n, "lw": 2 * w.n}, MPI.COMM_SELF, widths={"uw": 1, "lw": 2})
    rng = np.random.default_rng(0)
    sc = Scheme(1e-4, rng.normal(size=w.n), rng.normal(size=w.n))
    (wt, cp), fixed = w.terms(lay, sc, np.zeros(0, np.int64))
    assert np.array_equal(fixed, lay.dofs("uw", w.ends))
    x = rng.normal(size=lay.size)
    _, b = wt.element_arrays(x, np.arange(len(wt.dofs)))
    v = x[wt.dofs]
    e0 = w.elements
    expect = np.einsum("eab,eb->ea", w.M, v - sc.v[e0]) / sc.dt + np.einsum(
        "eab,eb->ea", w.K, sc.eta[e0] + (sc.dt + spec.damping) * v)
    assert np.allclose(b, expect, rtol=1e-12, atol=1e-12 * np.abs(expect).max())
    A, b = cp.element_arrays(x, np.arange(w.n))
    assert np.array_equal(A, A.transpose(0, 2, 1))
    u, vw, lam = x[cp.dofs[:, :2]], x[cp.dofs[:, 2]], x[cp.dofs[:, 3:]]
    ell = w.length[:, None]
    assert np.allclose(b[:, :2], ell * lam)
    assert np.allclose(b[:, 2], -(ell * lam * w.normal).sum(axis=1))
    assert np.allclose(b[:, 3:], ell * (u - vw[:, None] * w.normal))


def test_outlet_term():
    """Q = ∫ u·n ds; residual (R Q + p₀) ∫ w·n, Jacobian R g gᵀ."""
    m = rectangle(3, 4)
    lay = Layout(fluid_sizes(m), MPI.COMM_SELF)
    t = OutletTerm(m, lay, "right", R=3.0, p0=0.5)
    x = np.zeros(lay.size)
    x[velocity_dofs(lay, np.arange(m.n_p2plus), 0)] = 2.0  # u = (2, 0): Q = 2 × 1 out of x = 1
    assert t.flux(x) == pytest.approx(2.0)
    A, b = t.element_arrays(x, np.array([0]))
    assert np.allclose(b[0], 6.5 * t.g) and np.allclose(A[0], 3.0 * np.outer(t.g, t.g))
    y = np.random.default_rng(1).normal(size=lay.size)
    d = t.dofs[0]
    fd = (t.element_arrays(y + 1e-6 * np.eye(lay.size)[d[5]], [0])[1] - t.element_arrays(y, [0])[1]) / 1e-6
    assert np.allclose(fd[0], t.element_arrays(y, [0])[0][0][:, 5], rtol=1e-6)


def test_windkessel_steps():
    """Backward Euler of C dp_c/dt = Q − p_c/R_d: one step by hand, and at constant Q the
    steady state p = (R + R_d) Q."""
    o = Outlet("out", R=2.0, R_d=5.0, C=0.1)
    dt, pc, Q = 0.01, 1.0, 3.0
    new = o.advance(Q, dt, pc)
    assert o.C * (new - pc) / dt == pytest.approx(Q - new / o.R_d)
    R_eff, p0 = o.affine(dt, pc)
    assert R_eff * Q + p0 == pytest.approx(o.R * Q + new)
    for _ in range(20000):
        pc = o.advance(Q, dt, pc)
    assert sum(o.affine(dt, pc) * np.array([Q, 1.0])) == pytest.approx((o.R + o.R_d) * Q, rel=1e-6)
    assert Outlet("out", 4.0).affine(dt, 0.0) == (4.0, 0.0)


def _skewed():
    m = rectangle(10, 4, 0.0, 2.0, 0.0, 1.0)
    rng = np.random.default_rng(3)
    inner = np.setdiff1d(np.arange(m.nv), _all_boundary_nodes(m))
    P = m.points.copy()
    P[inner] += 0.03 * rng.normal(size=(len(inner), 2))
    return m.replace(points=P, midpoints=0.5 * (P[m.edges[:, 0]] + P[m.edges[:, 1]]))


def _march_prescribed(u_exact, steps: int = 4, dt: float = 1e-3):
    """Solve the ALE Navier–Stokes on a mesh that a prescribed top-wall bulge moves (as the
    flow runs do: each step on Mⁿ with Mⁿ's grid velocity, the nodal values carried with
    the nodes), velocity Dirichlet ``u_exact`` on inlet, bottom and top, the outlet free;
    yield (mesh, u) per step."""
    base = _skewed()
    top = base.boundary_nodes("top")
    Xt = _p2_nodes(base)[top]
    mm = MeshMotion(base, top)
    lay = Layout(fluid_sizes(base), MPI.COMM_SELF)
    mesh, d_old = base, np.zeros((base.n_p2plus, 2))
    u = u_exact(base.node_coords())
    w = np.zeros_like(u)
    bnodes = np.unique(np.concatenate([base.boundary_nodes(p) for p in ("left", "top", "bottom")]))
    dofs = velocity_dofs(lay, bnodes, 0), velocity_dofs(lay, bnodes, 1)
    try:
        for n in range(1, steps + 1):
            fluid = FluidTerm(mesh, lay, 1.0, 0.01, dt, u_old=u, u_grid=w)
            ub = u_exact(mesh.node_coords()[bnodes])
            asm = Assembler(lay, [fluid], Dirichlet(np.concatenate(dofs), np.concatenate([ub[:, 0], ub[:, 1]])))
            x0 = np.zeros(lay.size)
            x0[lay.field_slice("uf")] = u.ravel()
            x = newton.solve(asm, x0, {"snes_atol": 1e-14, "snes_rtol": 1e-14}).x
            u_new = fluid.velocity(x).copy()
            yield mesh, u_new
            bump = 0.05 * np.sin(np.pi * Xt[:, 0] / 2.0) * np.sin(2 * np.pi * n / steps)
            mesh = mm.moved(np.column_stack([0.3 * bump, bump]))
            d = mesh.node_coords() - base.node_coords()
            w = (d - d_old) / dt
            d_old, u = d, u_new
    finally:
        mm.close()


def test_uniform_flow_stays_uniform_on_a_moving_mesh():
    """Acceptance 1: a uniform flow on a mesh moved by a prescribed wall motion stays
    uniform to 1e-12."""
    U = np.array([0.7, -0.2])
    worst = 0.0
    for mesh, u in _march_prescribed(lambda X: np.broadcast_to(U, X.shape).copy()):
        worst = max(worst, np.abs(u - U).max() / np.linalg.norm(U))
    print("uniform flow on the moving mesh: max |u - U| / |U| =", worst)
    assert worst <= 1e-12


def test_linear_flow_on_a_moving_mesh_needs_the_grid_velocity():
    """A linear flow (plane Couette: u·∇u = 0, no pressure) on the moving mesh is exact only
    with the grid velocity's convection: the carried nodal values are off by Δx·∇u, which
    −u_grid·∇u restores (Eq. 19).  Its rows vanish at the exact state; with u_grid = 0
    they do not."""
    base = _skewed()
    top = base.boundary_nodes("top")
    Xt = _p2_nodes(base)[top]
    mm = MeshMotion(base, top)
    m1 = mm.moved(np.column_stack([0.02 * np.sin(np.pi * Xt[:, 0] / 2), 0.05 * np.sin(np.pi * Xt[:, 0] / 2)]))
    mm.close()
    dt = 1e-3

    def ue(X):
        return np.column_stack([0.3 + 0.8 * X[:, 1], np.zeros(len(X))])

    lay = Layout(fluid_sizes(base), MPI.COMM_SELF)
    x0, x1 = base.node_coords(), m1.node_coords()
    x = np.zeros(lay.size)
    x[lay.field_slice("uf")] = ue(x1).ravel()
    inner = np.setdiff1d(np.arange(m1.n_p2plus), _all_boundary_nodes(m1))
    rows = velocity_dofs(lay, inner, 0)
    res = []
    for w in ((x1 - x0) / dt, np.zeros_like(x1)):
        F = Assembler(lay, [FluidTerm(m1, lay, 1.0, 0.01, dt, u_old=ue(x0), u_grid=w)]).residual(x)
        res.append(np.abs(F[rows]).max())
    print("interior momentum rows at the exact state, with and without u_grid:", res)
    assert res[0] <= 1e-10 * res[1]


def test_wall_part_must_be_one_open_line(tmp_path):
    m = rectangle(3, 3)
    spec = config.Wall("left", 1e5, 0.5, 1e-3, 1e3)
    CompliantWall.on(m, spec, 0, 0.5)
    whole = m.replace(edge_tags=np.where(m.edge_tags > 0, 1, 0))
    whole = whole.replace(tag_names={"ring": 1})
    with pytest.raises(ValueError, match="not one open line"):
        CompliantWall.on(whole, config.Wall("ring", 1e5, 0.5, 1e-3, 1e3), 0, 0.5)


def test_area_of_curved_cells():
    m = rectangle(2, 2, 0, 2, 0, 3)
    top = m.boundary_edges("top")
    mid = m.midpoints.copy()
    mid[top, 1] += 0.1  # each top edge bulges by a parabola: + 2/3 · 0.1 · its length
    assert area(m) == pytest.approx(6.0) and area(m.replace(midpoints=mid)) == pytest.approx(6.0 + 0.2 * 2 / 3)


def test_rigid_wall_of_any_shape_and_its_film_rule():
    """A rigid contact wall (issue 27): a straight part is a half-plane, a bent one the chain
    of its edges, admissible side the fluid; the film rule moves a free end onto the wall
    where its gap is below ``film`` × the length of the wall's edge there, and only there."""
    from valvepetsc.contact import HalfPlane, Polyline
    from valvepetsc.walls import RigidWall

    m = rectangle(8, 4)
    assert isinstance(RigidWall.on(m, "top").wall, HalfPlane)
    p = m.points.copy()
    top = m.boundary_nodes("top")
    top = top[top < m.nv]
    p[top, 1] += 0.1 * np.sin(np.pi * p[top, 0])
    bent = m.replace(points=p, midpoints=0.5 * (p[m.edges[:, 0]] + p[m.edges[:, 1]]))
    w = RigidWall.on(bent, "top", film=0.2)
    assert isinstance(w.wall, Polyline)
    inside = bent.cell_coords()[:, :3].mean(axis=1)
    assert np.all(w.wall.project(inside).delta > 0)  # the fluid is admissible
    h = 1.0 / 8  # the edges' length along x
    for gap, closed in ((0.1 * h, True), (0.3 * h, False)):
        x = 0.3 + 0.02
        y = 1.0 + 0.1 * np.sin(np.pi * x)
        P = np.array([[x, 0.5], [x, y - gap]])
        out = w.closed_film(P)
        assert np.array_equal(out[0], P[0])
        assert (abs(w.wall.project(out[-1:]).delta[0]) < 1e-14) == closed
