"""A flow-only run (no solid): steady or time-dependent Navier–Stokes with the
conditions of a run file, drag/lift/Δp as the DFG benchmark defines them."""

from __future__ import annotations

import json
import math
from pathlib import Path
from time import perf_counter
from types import MappingProxyType

from mpi4py import MPI

import numpy as np

from valvepetsc import io, newton, post
from valvepetsc.assembly import Assembler, Dirichlet
from valvepetsc.config import ConfigError, Run
from valvepetsc.fluid import (FluidTerm, VelocityConditions, fluid_sizes, natural_terms, residual_scales,
                              velocity_dofs, velocity_scale)
from valvepetsc.layout import Layout
from valvepetsc.mesh import MeshError, TriMesh, mirrored, read_msh
from valvepetsc.numbering import cell_ranks


def load_mesh(run: Run, comm: MPI.Comm) -> TriMesh:
    """Read the run's mesh, building it first (rank 0) if the run says how.

    A built mesh has a sidecar ``<file>.build.json`` with its builder and parameters; the
    mesh is built again when they differ from the run's (no stale mesh after a change of
    ``[mesh] params``) or when the geometry code changed.
    """
    path = run.mesh.file
    if run.mesh.build:
        from valvepetsc import geometry

        recipe = {"build": run.mesh.build, "params": dict(run.mesh.params),
                  "builder": geometry.fingerprint()}
        side = path.with_name(path.name + ".build.json")
        if comm.rank == 0 and not (path.is_file() and side.is_file()
                                   and json.loads(side.read_text()) == recipe):
            geometry.build(run.mesh.build, path, **recipe["params"])
            side.write_text(json.dumps(recipe))
        comm.Barrier()
    if not path.is_file():
        raise ConfigError(f"{run.path}: mesh file not found: {path}")
    mesh = read_msh(path)
    if run.mesh.mirror:  # a half-channel mesh and its mirror image (issue 13)
        try:
            mesh = mirrored(mesh, run.mesh.mirror)
        except MeshError as e:
            raise ConfigError(f"{run.path}: mesh.mirror: {e}") from None
    return mesh


#: Newton defaults of flow runs (over valvepetsc.petsc.DEFAULTS, under the run file's
#: [petsc] table and the command line): the factorisation is kept once Newton's steps are
#: below 1 % of the velocity (DFG 2D-1 at 460k unknowns: 6 iterations and 4 factorisations
#: instead of 5 and 5, measured).
NEWTON = MappingProxyType({"newton_reuse_contraction": 0.2, "newton_reuse_step": 0.01})
#: PETSc options prefix of the flow solves (``-flow_snes_monitor``); the run file's
#: ``[petsc]`` table is given without it.
PREFIX = "flow_"


class FlowSimulation:
    """Navier–Stokes on a fixed mesh (Eqs. 1–3): ``run()`` solves and reports.

    Collective on ``comm``.
    """

    def __init__(self, run: Run, comm: MPI.Comm = MPI.COMM_WORLD, verbose: bool = True):
        self.cfg, self.comm, self.verbose = run, comm, verbose
        self.mesh = load_mesh(run, comm)
        self.layout = Layout(fluid_sizes(self.mesh), comm)
        try:
            self.bcs = VelocityConditions(self.mesh, self.layout, run.bcs)
            naturals = natural_terms(self.mesh, self.layout, run.bcs, run.fluid.rho)
        except (MeshError, ValueError) as e:
            raise ConfigError(f"{run.path}: {e}") from None
        dt = None if run.time.steady else run.time.dt
        self.fluid = FluidTerm(self.mesh, self.layout, run.fluid.rho, run.fluid.eta, dt)
        self.naturals = naturals
        self.dirichlet = Dirichlet(self.bcs.dofs, self.bcs.values(0.0))
        self.assembler = Assembler(self.layout, [self.fluid, *naturals], self.dirichlet,
                                   ranks=[cell_ranks(self.mesh, comm.size)])
        self.scales = residual_scales(self.mesh, run.fluid.rho, run.fluid.eta,
                                      velocity_scale(run.bcs, run.fluid.rho))  # Newton's stopping test
        self.assembler.system()  # the pattern, once per mesh, at set-up
        self.out = Path(run.output)
        if run.post.forces:
            try:
                nodes = self.mesh.boundary_nodes(run.post.forces)
            except MeshError as e:
                raise ConfigError(f"{run.path}: post.forces: {e}") from None
            self._drag = velocity_dofs(self.layout, nodes, 0)
            self._lift = velocity_dofs(self.layout, nodes, 1)

    # -- derived quantities ------------------------------------------------------------
    def quantities(self, x: np.ndarray) -> dict[str, float]:
        """c_D, c_L (volume-integral form: F = −R(v) with v = e_x, e_y on the body) and Δp."""
        q: dict[str, float] = {}
        p = self.cfg.post
        if p.forces:
            F = self.assembler.raw(x)
            rows = self.assembler.numbering.rows
            loc = lambda d: float(np.sum(F[rows(d)[rows(d) >= 0]]))  # noqa: E731
            fd = self.comm.allreduce(loc(self._drag))
            fl = self.comm.allreduce(loc(self._lift))
            scale = 2.0 / (self.cfg.fluid.rho * p.U_mean ** 2 * p.D)
            q["c_D"], q["c_L"] = -fd * scale, -fl * scale
        if p.pressure_points:
            pa, pb = post.pressure_at(self.mesh, self.fluid.pressure(x), np.array(p.pressure_points))
            q["dp"] = float(pa - pb)
        return q

    def _say(self, msg: str) -> None:
        if self.verbose and self.comm.rank == 0:
            print(msg, flush=True)

    def _write(self, series: io.XDMFSeries, t: float, x: np.ndarray) -> None:
        pts, cells, pd, cd = io.fluid_fields(self.mesh, self.fluid.velocity(x), self.fluid.pressure(x))
        series.write(t, pts, cells, pd, cd)

    # -- the run -----------------------------------------------------------------------
    def run(self) -> dict:
        """Solve (steady) or march in time; write outputs under the run's folder."""
        cfg = self.cfg
        rank = self.comm.rank
        series = io.XDMFSeries(self.out / "flow.xdmf", rank)
        self._say(f"{cfg.name}: {self.mesh.nt} triangles, {self.layout.size} unknowns, "
                  f"{self.comm.size} rank(s)")
        x = np.zeros(self.layout.size)
        t0 = perf_counter()
        if cfg.time.steady:
            res = newton.solve(self.assembler, x, {**NEWTON, **cfg.petsc}, PREFIX, scales=self.scales)
            x = res.x
            results = {"newton_its": res.its, **self.quantities(x)}
            self._write(series, 0.0, x)
        else:
            results = self._march(x, series)
        results["wall_time_s"] = perf_counter() - t0
        results.update(_errors(results, cfg.post.reference))
        if rank == 0:
            io.write_json(self.out / "results.json", {"name": cfg.name, "triangles": self.mesh.nt,
                                                      "unknowns": self.layout.size, **results})
        for k, v in results.items():
            if not isinstance(v, (list, dict)):
                self._say(f"  {k:>16s} = {v:.10g}" if isinstance(v, float) else f"  {k:>16s} = {v}")
        return results

    def _march(self, x: np.ndarray, series: io.XDMFSeries) -> dict:
        cfg, tm = self.cfg, self.cfg.time
        nsteps = int(round(tm.t_end / tm.dt))
        hist = io.History(self.out / "history.csv", ["step", "t", "c_D", "c_L", "dp", "newton_its", "step_s"],
                          self.comm.rank)
        u_prev = u_now = self.fluid.velocity(x).copy()
        rows = []
        for n in range(1, nsteps + 1):
            t = n * tm.dt
            ts = perf_counter()
            bdf2 = tm.scheme == "bdf2" and n > 1
            # BDF2 as backward Euler with a rescaled step: (3u − 4uⁿ + uⁿ⁻¹)/(2Δt)
            self.fluid.inv_dt = (1.5 if bdf2 else 1.0) / tm.dt
            self.fluid.u_old = (4.0 * u_now - u_prev) / 3.0 if bdf2 else u_now
            for term in self.naturals:
                term.t = t
            self.dirichlet.values = self.bcs.values(t)
            res = newton.solve(self.assembler, x, {**NEWTON, **cfg.petsc}, PREFIX, scales=self.scales)
            x = res.x
            u_prev, u_now = u_now, self.fluid.velocity(x).copy()
            q = self.quantities(x)
            row = {"step": n, "t": t, "c_D": q.get("c_D", math.nan), "c_L": q.get("c_L", math.nan),
                   "dp": q.get("dp", math.nan), "newton_its": res.its, "step_s": perf_counter() - ts}
            hist.append(row)
            rows.append(row)
            if n % tm.save_every == 0 or n == nsteps:
                self._write(series, t, x)
            self._say(f"step {n:6d}/{nsteps} t={t:.5f} newton {res.its} |F|={res.history[-1]:.2e} "
                      f"c_D={row['c_D']:.5f} c_L={row['c_L']:+.5f} {row['step_s']:.2f} s/step")
        hist.close()
        return periodic_summary(np.array([r["t"] for r in rows]), np.array([r["c_D"] for r in rows]),
                                np.array([r["c_L"] for r in rows]), cfg.post)


def periodic_summary(t: np.ndarray, cd: np.ndarray, cl: np.ndarray, p) -> dict:
    """Strouhal number from the lift period and max c_D, c_L over the last third."""
    keep = t >= t[0] + (t[-1] - t[0]) * 2.0 / 3.0
    t, cd, cl = t[keep], cd[keep], cl[keep]
    out = {"c_D_max": float(cd.max()), "c_L_max": float(cl.max())}
    s = cl - cl.mean()
    up = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
    if len(up) >= 2:
        tc = t[up] - s[up] * (t[up + 1] - t[up]) / (s[up + 1] - s[up])  # interpolated crossings
        period = float(np.mean(np.diff(tc)))
        out["St"] = p.D / (period * p.U_mean)
    return out


def _errors(results: dict, reference) -> dict:
    return {f"{k}_rel_err": abs(results[k] / v - 1.0) for k, v in reference.items() if k in results}
