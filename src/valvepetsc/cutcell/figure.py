"""Picture of the adapted §5.1 mesh near the leaflet (``make adapt-figure``).

``python -m valvepetsc.cutcell.figure [OUT.png]`` builds the slab base mesh with
:func:`valvepetsc.geometry.slab`, cuts in the straight leaflet from (0.10, 0.02) to
(0.09, 0.001) at ε̂ = 0.2 and 0.5 and draws both: triangles (cut ones shaded), γ^s,
γ^f with its curved edges, the free end piece, and the counts in the titles.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from valvepetsc.cutcell.adapt import adapt
from valvepetsc.cutcell.curve import Curve


def leaflet_curve(n_seg: int = 20) -> Curve:
    """The undeformed §5.1 leaflet side as ``n_seg`` straight quadratic segments."""
    return Curve.from_polyline(np.linspace([0.10, 0.02], [0.09, 0.001], n_seg + 1))


def slab_base():
    """The §5.1 base mesh (gmsh), written to a temporary file and read back."""
    from valvepetsc.geometry import slab
    from valvepetsc.mesh import read_msh

    with tempfile.TemporaryDirectory() as d:
        return read_msh(slab(Path(d) / "slab.msh"))


def min_angles(mesh) -> np.ndarray:
    """Smallest angle (degrees) of every (straight) triangle."""
    p = mesh.points[mesh.triangles]
    ang = []
    for i in range(3):
        u = p[:, (i + 1) % 3] - p[:, i]
        v = p[:, (i + 2) % 3] - p[:, i]
        c = np.sum(u * v, axis=1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)
        ang.append(np.degrees(np.arccos(np.clip(c, -1, 1))))
    return np.min(ang, axis=0)


def draw(ax, am, window):
    """Draw adapted mesh ``am`` on axes ``ax`` clipped to ``window`` (x0, x1, y0, y1)."""
    from matplotlib.collections import LineCollection, PolyCollection

    m = am.mesh
    x0, x1, y0, y1 = window
    p = m.points[m.triangles]
    keep = np.any((p[:, :, 0] > x0) & (p[:, :, 0] < x1) & (p[:, :, 1] > y0) & (p[:, :, 1] < y1), axis=1)
    split = np.diff(am.child_ptr)[am.parent] > 1
    ax.add_collection(PolyCollection(p[keep & split], facecolor="#ffe9b0", edgecolor="none"))
    s = np.linspace(0, 1, 9)[:, None]
    a, b, c = m.points[m.edges[:, 0]], m.points[m.edges[:, 1]], m.midpoints
    pts = (a[:, None] * ((1 - s) * (1 - 2 * s)) + c[:, None] * (4 * s * (1 - s))
           + b[:, None] * (s * (2 * s - 1)))
    inwin = np.any((pts[:, :, 0] > x0) & (pts[:, :, 0] < x1) & (pts[:, :, 1] > y0) & (pts[:, :, 1] < y1), axis=1)
    segs = pts[inwin]
    ax.add_collection(LineCollection(segs, colors="k", linewidths=0.4))
    for c_ in am.curves:
        k = np.arange(c_.n_segments)
        tt = np.linspace(0, 1, 11)
        x = c_.evaluate(np.repeat(k, len(tt)), np.tile(tt, len(k)))
        ax.plot(x[:, 0], x[:, 1], color="tab:blue", lw=1.0, label="γ^s")
    ge = np.concatenate([e[e >= 0] for e in am.gamma_f_edges])
    ax.add_collection(LineCollection(pts[ge], colors="tab:red", linewidths=2.0, label="γ^f"))
    gv = np.concatenate(am.gamma_f_vertices)
    ax.plot(m.points[gv, 0], m.points[gv, 1], "o", ms=2.5, color="tab:red")
    for fe in am.free_ends:
        c_ = am.curves[fe.curve]
        tt = np.linspace(fe.segment0 + fe.s0, fe.segment1 + fe.s1, 20)
        k = np.minimum(np.floor(tt).astype(int), c_.n_segments - 1)
        x = c_.evaluate(k, tt - k)
        ax.plot(x[:, 0], x[:, 1], "--", color="tab:green", lw=2.0, label="free end")
    ang = min_angles(m)
    near = np.isin(np.arange(m.nt), np.flatnonzero(split)) | np.any(
        np.isin(m.triangles, np.concatenate(am.gamma_f_vertices)), axis=1)
    ax.set_title(
        f"ε̂ = {am.eps_hat}: {am.n_triangles} triangles, {am.n_coupling_edges} coupling edges, "
        f"min angle {ang.min():.1f}° (cells touching γ^f: {ang[near].min():.1f}°)",
        fontsize=9,
    )
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")


def main(argv: list[str] | None = None) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0] if argv else "out/figures/adapt_slab.png")
    out.parent.mkdir(parents=True, exist_ok=True)
    base = slab_base()
    curve = leaflet_curve()
    fig, axs = plt.subplots(1, 2, figsize=(14, 8))
    for ax, eps in zip(axs, (0.2, 0.5)):
        draw(ax, adapt(base, curve, eps), (0.082, 0.108, 0.0, 0.02))
    axs[0].legend(loc="lower right", fontsize=8)
    fig.suptitle(f"§5.1 slab: base mesh {base.nt} triangles, leaflet (0.10, 0.02)–(0.09, 0.001)")
    fig.tight_layout()
    fig.savefig(out, dpi=150)
    print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
