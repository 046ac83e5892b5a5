"""A fibre-reinforced leaflet: neo-Hookean matrix plus exponential collagen fibres that carry
no compression (Holzapfel, Gasser & Ogden 2000, J. Elasticity 61:1–48, without dispersion).

Plane strain, incompressible (det F = 1 by the solid pressure, Eq. 13), C = FᵀF of the
in-plane F, I1 = tr C + 1, one or two families with reference directions a0 (unit):

    Ψ = G/2 (I1 − 3) + Σ_families k1/(2 k2) [exp(k2 (I4 − 1)²) − 1],   I4 = a0 · C a0 > 1,

and no fibre term where I4 ≤ 1.  With ψ4 = ∂Ψ/∂I4 = k1 (I4 − 1) exp(k2 (I4 − 1)²) and the
current fibre a = F a0, the fibre part of ∂Ψ/∂F is 2 ψ4 a ⊗ a0, and

    σ = −p I + G (B − I) + Σ 2 ψ4 a ⊗ a        (J = 1).

The switch at I4 = 1 is smoothed over 0 < E = I4 − 1 < δ (``delta``): ψ4 is multiplied by the
smoothstep w(t) = 3t² − 2t³, t = E/δ, there, so that ψ4 and its derivative are continuous (the
sharp switch's ψ4' jumps from 0 to k1, and a Jacobian taken on one side is stale on the other).
The fibre energy is then ∫₀^E w ψ4 dE; the fibres still carry no compression, and for E ≥ δ
the stress is the one above.  δ = 0 is the sharp switch.

``form = "cauchy"`` pulls this σ back (P = J σ F^{-T}, Eq. 6's form); ``"energy"`` takes
P = ∂Ψ/∂F − (G + p) cof F (:mod:`valvepetsc.materials.neohookean`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from valvepetsc.materials import neohookean
from valvepetsc.materials.base import DEFAULT_FORM, MaterialError, check_form, check_positive

CODE = 1
#: The smoothing width δ of the switch (in I4 − 1) when none is given: measured on 5.1
#: (docs/materials.md, "Cost of the fibre law").
DEFAULT_DELTA = 1e-3


@dataclass(frozen=True)
class Fibre:
    """Neo-Hookean matrix (shear modulus ``G``, Pa) with one family of exponential fibres at
    ``angle`` (radians) to the reference axis, or two at ± ``angle`` (``families``);
    ``k1`` (Pa) and ``k2`` (dimensionless) their stiffness and stiffening."""

    G: float
    k1: float
    k2: float
    angle: float = 0.0
    families: int = 1
    form: str = DEFAULT_FORM
    delta: float = DEFAULT_DELTA

    name: ClassVar[str] = "fibre"
    code: ClassVar[int] = CODE
    keys: ClassVar[dict] = {"G": ("pressure", "the matrix's shear modulus (> 0)"),
                            "k1": ("pressure", "the fibres' stiffness (≥ 0)"),
                            "k2": ("1", "the fibres' exponential stiffening (≥ 0)"),
                            "angle": ("angle", "the fibres' angle to the leaflet's axis (the centre-line direction), "
                                               "with its unit, e.g. \"30 deg\""),
                            "families": (int, "1: one family at `angle`; 2: two at ± `angle`"),
                            "delta": ("1", "the width in I4 − 1 over which the fibres' tension is switched on "
                                           "(smoothly: ψ4 × the smoothstep of (I4 − 1)/delta; ≥ 0); 0: a sharp switch")}

    def __post_init__(self):
        check_positive("G", self.G)
        check_positive("k1", self.k1, allow_zero=True)
        check_positive("k2", self.k2, allow_zero=True)
        check_positive("delta", self.delta, allow_zero=True)
        if not (isinstance(self.angle, (int, float)) and math.isfinite(self.angle)):
            raise MaterialError("angle", f"must be a finite number, got {self.angle}")
        if self.families not in (1, 2) or isinstance(self.families, bool):
            raise MaterialError("families", f"must be 1 or 2, got {self.families!r}")
        check_form(self.form)

    @property
    def params(self) -> np.ndarray:
        """The point function's parameters: [G, k1, k2, delta]."""
        return np.array([self.G, self.k1, self.k2, self.delta], dtype=np.float64)

    @property
    def scale(self) -> float:
        """The stress scale (Pa) of Newton's solid rows and the multipliers' rows: G + k1,
        a quarter of the small-strain modulus along a family (4 (G + k1)), as G is of the
        neo-Hookean one."""
        return float(self.G + self.k1)

    def directions(self, axis: np.ndarray) -> np.ndarray:
        """Reference fibre directions a0 (nc, families, 2): the unit ``axis`` (nc, 2) of each
        cell turned by +angle (and by −angle for the second family)."""
        axis = np.asarray(axis, dtype=np.float64)
        out = np.empty((len(axis), self.families, 2))
        for f, th in enumerate((self.angle, -self.angle)[:self.families]):
            c, s = math.cos(th), math.sin(th)
            out[:, f, 0] = c * axis[:, 0] - s * axis[:, 1]
            out[:, f, 1] = s * axis[:, 0] + c * axis[:, 1]
        return out


@njit(cache=True)
def point(prm, a0, F, Fi, J, p, energy, P, A4, jac):
    """First Piola stress P and, if ``jac``, A4 = ∂P/∂F at one quadrature point: the
    neo-Hookean part (:func:`valvepetsc.materials.neohookean.point`) plus each family in
    tension (I4 > 1),

        P += s 2 ψ4 a ⊗ a0,
        ∂P_iJ/∂F_kL += s (2 ψ4 δ_ik a0_J a0_L + 4 ψ4' a_i a0_J a_k a0_L) [+ 2 ψ4 a_i a0_J J F^{-1}_Lk],

    with ψ4' = k1 exp(k2 E²)(1 + 2 k2 E²), E = I4 − 1, s = 1 (energy form) or J (Eq. 6's
    form, whose J adds the bracket); for E < δ, ψ4 × w and ψ4' w + ψ4 w' in their place,
    w = 3t² − 2t³, t = E/δ.  ``prm`` = [G, k1, k2, δ]; ``a0`` (families, 2).
    """
    neohookean.point(prm, a0, F, Fi, J, p, energy, P, A4, jac)
    k1 = prm[1]
    k2 = prm[2]
    delta = prm[3]
    s = 1.0 if energy else J
    for f in range(a0.shape[0]):
        b0 = a0[f, 0]
        b1 = a0[f, 1]
        c0 = F[0, 0] * b0 + F[0, 1] * b1
        c1 = F[1, 0] * b0 + F[1, 1] * b1
        E = c0 * c0 + c1 * c1 - 1.0
        if E <= 0.0:
            continue
        ex = math.exp(k2 * E * E)
        psi4 = k1 * E * ex
        dpsi4 = k1 * ex * (1.0 + 2.0 * k2 * E * E)
        if E < delta:  # the smoothstep w(t) of the switch, w(0) = w'(0) = 0, w(1) = 1, w'(1) = 0
            t = E / delta
            dpsi4 = dpsi4 * t * t * (3.0 - 2.0 * t) + psi4 * 6.0 * t * (1.0 - t) / delta
            psi4 *= t * t * (3.0 - 2.0 * t)
        for i in range(2):
            ai = c0 if i == 0 else c1
            for jj in range(2):
                bj = b0 if jj == 0 else b1
                P[i, jj] += s * 2.0 * psi4 * ai * bj
                if not jac:
                    continue
                for k in range(2):
                    ak = c0 if k == 0 else c1
                    for L in range(2):
                        bL = b0 if L == 0 else b1
                        t = 4.0 * dpsi4 * ai * bj * ak * bL
                        if i == k:
                            t += 2.0 * psi4 * bj * bL
                        t *= s
                        if not energy:
                            t += 2.0 * psi4 * ai * bj * J * Fi[L, k]
                        A4[i, jj, k, L] += t
