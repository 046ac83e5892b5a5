"""The incompressible neo-Hookean law of the paper (§2.1 Eq. 6): σ = G(B − I) − p I.

Strain energy Ψ = G/2 (I1 − 3), I1 = tr C + 1 (plane strain), with det F = 1 held by the
solid pressure (Eq. 13).  Two first Piola stresses P(F, p) are offered (``form``):

``cauchy``  the pull-back of Eq. 6, P = J σ F^{-T} = G J F − (G + p) cof F, the paper's form
            (and this code's until issue 25);
``energy``  P = ∂Ψ/∂F − (G + p) cof F = G F − (G + p) cof F, the derivative of
            Ψ − (G + p)(J − 1): a symmetric tangent.

The two agree where J = 1; the discrete J is 1 only in the P1disc mean (Eq. 13), so they
differ by O(J − 1).  The multiplier is written G + p so that p is the pressure of Eq. 6 in
both forms (the reference state is stress-free at p = 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from valvepetsc.materials.base import DEFAULT_FORM, check_form, check_positive

CODE = 0


@dataclass(frozen=True)
class NeoHookean:
    """Incompressible neo-Hookean solid of shear modulus ``G`` (Pa), Eq. 6.

    ``form``: ``"cauchy"`` (the pull-back of Eq. 6) or ``"energy"`` (∂Ψ/∂F), see the module.
    """

    G: float
    form: str = DEFAULT_FORM

    name: ClassVar[str] = "neo-hookean"
    code: ClassVar[int] = CODE
    families: ClassVar[int] = 0
    #: run-file keys → (their dimension (:mod:`valvepetsc.config.units`), their meaning for
    #: ``valvepetsc keys``)
    keys: ClassVar[dict] = {"G": ("pressure", "shear modulus (Eq. 6; > 0)")}

    def __post_init__(self):
        check_positive("G", self.G)
        check_form(self.form)

    @property
    def params(self) -> np.ndarray:
        """The point function's parameters: [G]."""
        return np.array([self.G], dtype=np.float64)

    @property
    def scale(self) -> float:
        """The stress scale (Pa) of Newton's solid rows and of the multipliers' rows: G."""
        return float(self.G)

    def directions(self, axis: np.ndarray) -> np.ndarray:
        """No structural directions: (nc, 0, 2)."""
        return np.zeros((len(axis), 0, 2))


@njit(cache=True)
def point(prm, a0, F, Fi, J, p, energy, P, A4, jac):
    """First Piola stress P (2, 2) and, if ``jac``, its tangent A4[i, J, k, L] = ∂P_iJ/∂F_kL
    at one quadrature point, pressure p included (Eq. 6; ∂P/∂p = −cof F is the caller's).

    ``prm`` = [G]; ``a0`` unused; ``F``, ``Fi`` = F^{-1}, ``J`` = det F; ``energy``: the
    energy form G F − (G + p) cof F (tangent G δ_ik δ_JL − (G + p) ε_ik ε_JL, cof F_iJ =
    ε_ik ε_JL F_kL in 2D), else the pull-back G J (F − F^{-T}) − p J F^{-T} with

        ∂P_iJ/∂F_kL = G J (F^{-1}_Lk F_iJ + δ_ik δ_JL)
                     − (G + p) J (F^{-1}_Lk F^{-1}_Ji − F^{-1}_Jk F^{-1}_Li).
    """
    G = prm[0]
    if energy:
        s = G + p
        for i in range(2):
            for jj in range(2):
                cof = F[1 - i, 1 - jj] if i == jj else -F[1 - i, 1 - jj]
                P[i, jj] = G * F[i, jj] - s * cof
        if jac:
            for i in range(2):
                for jj in range(2):
                    for k in range(2):
                        for L in range(2):
                            d = G if (i == k and jj == L) else 0.0
                            A4[i, jj, k, L] = d - s * ((k - i) * (L - jj))
        return
    for i in range(2):
        for jj in range(2):
            P[i, jj] = G * J * (F[i, jj] - Fi[jj, i]) - p * J * Fi[jj, i]
    if jac:
        for i in range(2):
            for jj in range(2):
                for k in range(2):
                    for L in range(2):
                        d = 1.0 if (i == k and jj == L) else 0.0
                        A4[i, jj, k, L] = G * J * (Fi[L, k] * F[i, jj] + d) - (G + p) * J * (
                            Fi[L, k] * Fi[jj, i] - Fi[jj, k] * Fi[L, i]
                        )
