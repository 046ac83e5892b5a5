"""The quadratic edge: its 1-D Lagrange basis and its tangents and normals (§4.1.3: every
P2 fluid edge, Q2 solid edge and γ^f edge is a quadratic through its start, middle and
end node, parameter s ∈ [0, 1])."""

from __future__ import annotations

import numpy as np


def tabulate(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Basis at ``s`` ∈ [0, 1] for the nodes (start, middle, end): values (n, 3) and
    derivatives d/ds (n, 3)."""
    s = np.asarray(s, dtype=np.float64)
    phi = np.stack([(1.0 - s) * (1.0 - 2.0 * s), 4.0 * s * (1.0 - s), s * (2.0 * s - 1.0)], axis=-1)
    dphi = np.stack([4.0 * s - 3.0, 4.0 - 8.0 * s, 4.0 * s - 1.0], axis=-1)
    return phi, dphi


def tangents(dphi: np.ndarray, X: np.ndarray) -> np.ndarray:
    """dx/ds (ne, nq, 2) at the points of ``dphi`` (nq, 3) on edges with nodes ``X``
    (ne, 3, 2), ordered as ``dphi``'s columns."""
    return np.einsum("qa,ead->eqd", dphi, X)


def right_normals(t: np.ndarray) -> np.ndarray:
    """The tangents ``t`` (…, 2) turned clockwise, of the same length (|t| = ds/dξ): the
    outward normal where the edge runs counter-clockwise around its domain."""
    return np.stack([t[..., 1], -t[..., 0]], axis=-1)
