"""The rigid-leaflet benchmark's body-fitted reference (``runs/rigid_leaflet_bodyfitted.toml``,
issue 9) on a coarse mesh: the force ``FlowSimulation`` reports is the fluid's traction on
the plate, and Δp is near its converged value."""

from dataclasses import replace

import numpy as np
import pytest
from mpi4py import MPI

from valvepetsc import config, geometry, newton
from valvepetsc.fem import elements, quadrature
from valvepetsc.flow import FlowSimulation

# studies/accuracy.py: t = 0.5 mm on h = 0.45 … 0.1125 mm, extrapolated to h → 0 (± 0.1 %)
DP_LIMIT = 9.940


def traction_force(mesh, u: np.ndarray, p: np.ndarray, eta: float, part: str) -> np.ndarray:
    """∫ σ(u, p) n ds over the boundary ``part``, n out of the body (into the fluid), σ from
    the P2+ gradient and the P1disc pressure of each edge's triangle: the force of the fluid
    on the body, by a route independent of the residual."""
    edges = mesh.boundary_edges(part)
    t, k = np.nonzero(np.isin(mesh.tri_edges, edges))
    xi, w = quadrature.gauss_line(6)
    vert = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    coords = mesh.cell_coords()
    F = np.zeros(2)
    for tt, kk in zip(t, k):
        a, b = vert[kk], vert[(kk + 1) % 3]  # counter-clockwise: the fluid is on the left
        R = a + xi[:, None] * (b - a)
        phi, dphi = elements.p2plus(R)
        J = elements.geometry_jacobian(coords[tt:tt + 1], R)[0]
        grad = np.einsum("ac,qaj,qjd->qcd", u[mesh.cell_nodes()[tt]], dphi, np.linalg.inv(J))
        x = elements.geometry_map(coords[tt:tt + 1], R)[0]
        xc, h = elements.p1disc_scale(coords[tt:tt + 1, :3])
        pq = elements.p1disc(x[None], xc, h)[0] @ p[tt]
        sigma = -pq[:, None, None] * np.eye(2) + eta * (grad + grad.transpose(0, 2, 1))
        tang = J @ (b - a)  # dx/dξ along the edge
        n_ds = np.column_stack([-tang[:, 1], tang[:, 0]])  # left of the edge: into the fluid
        F += np.einsum("q,qcd,qd->c", w, sigma, n_ds)
    return F


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    """The run file on a 0.9 mm mesh (tip corners 0.2 mm), solved."""
    tmp = tmp_path_factory.mktemp("rigid")
    run = config.load("runs/rigid_leaflet_bodyfitted.toml")
    path = geometry.build("channel_plate", tmp / "plate.msh", **{**run.mesh.params, "h": 9e-4, "h_tip": 2e-4})
    run = replace(run, mesh=config.MeshSpec(path, None, {}), output=tmp / "out")
    sim = FlowSimulation(run, MPI.COMM_SELF, verbose=False)
    x = newton.solve(sim.assembler, np.zeros(sim.layout.size), run.petsc).x
    return run, sim, x


def test_volume_force_is_the_plate_traction(coarse):
    run, sim, x = coarse
    q = sim.quantities(x)
    F = np.array([q["c_D"], q["c_L"]]) * 0.5 * run.fluid.rho * run.post.U_mean ** 2 * run.post.D
    T = traction_force(sim.mesh, sim.fluid.velocity(x), sim.fluid.pressure(x), run.fluid.eta, "plate")
    print("volume-integral force", F, "traction", T, "relative difference", F / T - 1)
    assert F[0] > 0 > F[1]  # pushed downstream and towards the axis
    # O(h) apart: v = e_x, e_y on the plate's nodes includes the two it shares with the
    # wall, so the volume integral also takes some wall load near them (measured 0.09 %
    # and 0.65 % here, 0.08 % and 0.3 % at h = 0.45 mm)
    assert F[0] == pytest.approx(T[0], rel=3e-3)
    assert F[1] == pytest.approx(T[1], rel=1.5e-2)


def test_pressure_jump_near_its_limit(coarse):
    run, sim, x = coarse
    dp = sim.quantities(x)["dp"]
    print("dp", dp, "limit", DP_LIMIT, "relative", dp / DP_LIMIT - 1)
    # measured +1.1 %; without the inlet-corner refinement (h_inlet = 3.6 mm) −4.3 %
    assert dp == pytest.approx(DP_LIMIT, rel=2e-2)


def _shifted_runs(tmp, ends: str, h: float = 6e-4, n: int = 3, steps: int = 3):
    """The FSI rigid leaflet (``runs/rigid_leaflet.toml``) on an ``h`` mesh, moved as a whole
    by k h / n in x (probes with it), ``steps`` steps of Δt = 2 s: (Δp, F_x) per shift.  The
    loads are steady after 3 steps (the 4th moves Δp by 7.5e-5, F_x by 2.1e-4 of themselves;
    the 2nd is 0.65 % short of the 3rd, measured)."""
    from valvepetsc.timestepping import FSISimulation

    run = config.load("runs/rigid_leaflet.toml")
    mesh = replace(run.mesh, file=tmp / "m.msh", params={**run.mesh.params, "h": h})
    out = []
    (s,) = run.leaflets
    for k in range(n):
        dx = k * h / n
        r = replace(run, mesh=mesh, output=tmp / f"{ends}{k}", cutcell=replace(run.cutcell, ends=ends),
                    time=replace(run.time, t_end=steps * run.time.dt),
                    leaflets=(replace(s, attach=(s.attach[0] + dx, s.attach[1]), tip=(s.tip[0] + dx, s.tip[1])),),
                    probes={k_: (p[0] + dx, p[1]) for k_, p in run.probes.items()})
        last = FSISimulation(r, MPI.COMM_SELF, verbose=False).run()[-1]
        out.append((last["dp"], last["F_x"]))
    return np.array(out)


def spread(a: np.ndarray) -> np.ndarray:
    """(max − min) / mean of each column."""
    return np.ptp(a, axis=0) / a.mean(axis=0)


def test_loads_independent_of_the_leaflets_place(tmp_path):
    """Issue 9: Δp and the leaflet force F_x within 3 % when the leaflet moves by a third
    and two thirds of an element (0.6 mm mesh, about 1.7 elements across the 1 mm gap;
    measured 1.60 % and 1.65 %, the same to 2e-5 after 4 steps).  The paper's cut (ends =
    "cut": an uncoupled last piece at the tip) scatters by 40 % and 43 % on the same runs:
    the measure can tell."""
    vertex = spread(_shifted_runs(tmp_path, "vertex"))
    cut = spread(_shifted_runs(tmp_path, "cut"))
    print(f"spread of (dp, F_x): tip as a vertex {vertex}, paper's cut {cut}")
    assert np.all(vertex <= 0.03)
    assert np.all(cut > 0.1)
