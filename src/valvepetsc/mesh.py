"""Fluid triangulations with quadratic (possibly curved) edges: pure numpy, no PETSc.

A :class:`TriMesh` is the data every other module works on: vertices, triangles,
unique edges, the midside node of every edge (the edge's midpoint unless the edge is
curved, §4.1.3), and boundary tags by name.  The P2+ dof numbering follows from it:
vertex ``i`` → ``i``, edge ``j`` → ``nv + j``, bubble of triangle ``t`` → ``nv + ne + t``.

Local conventions of a triangle ``t`` with vertices ``(a, b, c) = triangles[t]``
(counter-clockwise): local edge ``k`` joins local vertices ``k`` and ``(k + 1) % 3``, so
``tri_edges[t] = (ab, bc, ca)`` and the 7 local nodes are ``a, b, c, m_ab, m_bc, m_ca,
bubble``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np


class MeshError(ValueError):
    """A mesh that cannot be used (inverted cells, unknown names, missing file)."""


@dataclass(frozen=True, eq=False)
class TriMesh:
    """Triangulation with quadratic edges and named boundary parts.

    Attributes
    ----------
    points : (nv, 2) float64 vertex coordinates.
    triangles : (nt, 3) int64 vertex indices, counter-clockwise.
    edges : (ne, 2) int64 vertex pairs, ``edges[:, 0] < edges[:, 1]``.
    tri_edges : (nt, 3) int64, local edge ``k`` joins local vertices ``k, k+1``.
    midpoints : (ne, 2) float64 midside node of every edge (curved edges move it).
    edge_tags : (ne,) int64 physical-group id of boundary edges, 0 for none.
    tag_names : name → id of the boundary parts.
    """

    points: np.ndarray
    triangles: np.ndarray
    edges: np.ndarray
    tri_edges: np.ndarray
    midpoints: np.ndarray
    edge_tags: np.ndarray
    tag_names: Mapping[str, int] = field(default_factory=lambda: MappingProxyType({}))

    @property
    def nv(self) -> int:
        return len(self.points)

    @property
    def ne(self) -> int:
        return len(self.edges)

    @property
    def nt(self) -> int:
        return len(self.triangles)

    @property
    def n_p2plus(self) -> int:
        """Number of P2+ nodes (vertices, edges, bubbles)."""
        return self.nv + self.ne + self.nt

    def cell_nodes(self) -> np.ndarray:
        """(nt, 7) P2+ node numbers of every triangle in local order."""
        nv, ne = self.nv, self.ne
        return np.column_stack(
            [self.triangles, nv + self.tri_edges, nv + ne + np.arange(self.nt)]
        ).astype(np.int64)

    def cell_coords(self) -> np.ndarray:
        """(nt, 6, 2) geometry nodes: three vertices then three midside nodes."""
        return np.concatenate(
            [self.points[self.triangles], self.midpoints[self.tri_edges]], axis=1
        )

    def tag(self, name: str) -> int:
        """Id of a named boundary part; :class:`MeshError` naming the known ones."""
        try:
            return self.tag_names[name]
        except KeyError:
            known = ", ".join(sorted(self.tag_names)) or "none"
            raise MeshError(f"unknown boundary '{name}' (mesh has: {known})") from None

    def boundary_edges(self, name: str) -> np.ndarray:
        """Indices of the edges of the boundary part ``name``."""
        return np.flatnonzero(self.edge_tags == self.tag(name))

    def boundary_nodes(self, name: str) -> np.ndarray:
        """Sorted P2 node numbers (vertices and edge nodes) on boundary part ``name``."""
        e = self.boundary_edges(name)
        return np.unique(np.concatenate([self.edges[e].ravel(), self.nv + e]))

    def node_coords(self) -> np.ndarray:
        """(n_p2plus, 2) coordinates of all P2+ nodes (bubble at the mapped centroid)."""
        from valvepetsc.fem.elements import geometry_map

        centre = geometry_map(self.cell_coords(), np.array([[1.0 / 3.0, 1.0 / 3.0]]))
        return np.concatenate([self.points, self.midpoints, centre[:, 0, :]])

    def replace(self, **changes) -> "TriMesh":
        """Return a copy with some attributes replaced."""
        kw = {k: getattr(self, k) for k in self.__dataclass_fields__}
        kw.update(changes)
        return TriMesh(**kw)


def build_edges(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique edges and the triangle→edge map of a triangulation (local edge k: k→k+1)."""
    tri = np.asarray(triangles, dtype=np.int64)
    loc = np.stack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]], axis=1)  # (nt,3,2)
    pairs = np.sort(loc.reshape(-1, 2), axis=1)
    nmax = int(tri.max()) + 1 if len(tri) else 1
    keys = pairs[:, 0] * nmax + pairs[:, 1]
    ukeys, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    edges = pairs[first]
    return edges, inverse.reshape(-1, 3).astype(np.int64)


def from_triangles(
    points: np.ndarray,
    triangles: np.ndarray,
    boundary: Mapping[str, np.ndarray] | None = None,
    midpoints: Mapping[tuple[int, int], np.ndarray] | np.ndarray | None = None,
    tag_ids: Mapping[str, int] | None = None,
) -> TriMesh:
    """Build a :class:`TriMesh`, orienting triangles counter-clockwise.

    Parameters
    ----------
    points, triangles : vertices and vertex triples.
    boundary : name → (m, 2) vertex pairs of that part's edges.
    midpoints : (ne, 2) array in the order of the built edges, or ``None`` for straight
        edges (midpoints = average of the end vertices).
    tag_ids : optional fixed ids per name (default 1, 2, … in sorted-name order).
    """
    points = np.ascontiguousarray(points, dtype=np.float64)[:, :2]
    tri = np.array(triangles, dtype=np.int64)
    p = points[tri]
    area2 = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (
        p[:, 2, 0] - p[:, 0, 0]
    ) * (p[:, 1, 1] - p[:, 0, 1])
    if np.any(area2 == 0.0):
        raise MeshError(f"{int(np.sum(area2 == 0))} degenerate triangles (zero area)")
    flip = area2 < 0
    tri[flip] = tri[flip][:, [0, 2, 1]]
    edges, tri_edges = build_edges(tri)
    if midpoints is None:
        mid = 0.5 * (points[edges[:, 0]] + points[edges[:, 1]])
    else:
        mid = np.ascontiguousarray(midpoints, dtype=np.float64)
    boundary = boundary or {}
    names = sorted(boundary)
    ids = dict(tag_ids) if tag_ids else {n: i + 1 for i, n in enumerate(names)}
    tags = np.zeros(len(edges), dtype=np.int64)
    nmax = max(int(tri.max()) + 1, 1)
    ekeys = edges[:, 0] * nmax + edges[:, 1]
    order = np.argsort(ekeys)
    for name in names:
        bp = np.sort(np.asarray(boundary[name], dtype=np.int64).reshape(-1, 2), axis=1)
        k = bp[:, 0] * nmax + bp[:, 1]
        pos = np.searchsorted(ekeys, k, sorter=order)
        pos = np.minimum(pos, len(order) - 1)
        hit = ekeys[order[pos]] == k
        if not np.all(hit):
            raise MeshError(f"boundary '{name}' has {int((~hit).sum())} edges not in the mesh")
        tags[order[pos]] = ids[name]
    return TriMesh(points, tri, edges, tri_edges, mid, tags, MappingProxyType(ids))
