"""Material laws as units (issue 25, acceptance 1 and 2): patch tests with affine F (exact in
Q2) against the closed forms of DESIGN.md's "Validation references", the consistent tangent
by finite differences for both laws and both forms, and the energy form's symmetric tangent.
Run with ``-s`` to see the measured figures."""

import math
from dataclasses import replace

import numpy as np
import pytest

from valvepetsc.materials import Fibre, MaterialError, NeoHookean, as_material, fibre
from valvepetsc.solid import (Displacement, SolidProblem, SolidTerm, Traction, cauchy_stress, deformation_gradient,
                              fibre_fields, layout_for, quasi_static)
from valvepetsc.solidmesh import strip

from test_solid import _distorted_block  # noqa: E402  (the same distorted 4 × 2 block)

G, K1, K2 = 1.0, 2.0, 1.5
FORMS = ("cauchy", "energy")


def _psi4(I4):
    E = I4 - 1.0
    assert not 0.0 < E < fibre.DEFAULT_DELTA  # the closed form is the law's outside its smoothed switch
    return K1 * E * math.exp(K2 * E * E) if E > 0 else 0.0


def _patch(material, F, sigma, steps=4):
    """Solve the block with x = F(f) X prescribed on the attachment and the dead traction
    N · P(f) of the closed-form Cauchy stress σ(f) (P = σ F^{-T}, J = 1) on the other sides,
    for load factors f up to 1; return the state and the error |x − F(1) X| / |X|."""
    m = _distorted_block()

    def P(f):
        return sigma(f) @ np.linalg.inv(F(f)).T

    prob = SolidProblem(m, material,
                        bcs=(Displacement(("attachment",), lambda X, f: X @ F(f).T - X, scaled=False),),
                        loads=tuple(Traction(n, lambda X, N, f: N @ P(f).T, scaled=False)
                                    for n in ("tip", "left", "right")))
    st = quasi_static(prob, np.linspace(0, 1, steps + 1)[1:])[-1]
    return m, st, np.abs(st.x - m.X @ F(1).T).max() / np.abs(m.X).max()


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("case", ["along", "across", "compressed"])
def test_uniaxial_stretch(form, case):
    """Plane-strain uniaxial stretch λ (σ22 = σ12 = 0): with fibres along it σ11 = G(λ² − λ⁻²)
    + 2 k1 λ² (λ² − 1) exp(k2 (λ² − 1)²); across it, or with λ < 1, the neo-Hookean value."""
    lam = 0.8 if case == "compressed" else 1.3
    angle = math.pi / 2 if case == "across" else 0.0
    a0 = np.array([math.cos(angle), math.sin(angle)])

    def F(f):
        return np.diag([lam**f, lam**-f])

    def sigma(f):  # the closed form along the load path, σ22 = 0 fixing p
        Ff = F(f)
        a = Ff @ a0
        iso = G * (Ff @ Ff.T - np.eye(2)) + 2 * _psi4(a @ a) * np.outer(a, a)
        return iso - iso[1, 1] * np.eye(2)

    s11 = G * (lam**2 - lam**-2) + (2 * K1 * lam**2 * (lam**2 - 1) * math.exp(K2 * (lam**2 - 1) ** 2)
                                    if case == "along" else 0.0)
    m, st, ex = _patch(Fibre(G, K1, K2, angle, 1, form), F, sigma)
    sig = cauchy_stress(m, Fibre(G, K1, K2, angle, 1, form), st.x, st.p)
    err = max(np.abs(sig[..., 0, 0] - s11).max() / abs(s11), np.abs(sig[..., 1, 1]).max() / abs(s11),
              np.abs(sig[..., 0, 1]).max() / abs(s11))
    print(f"\nuniaxial {case} ({form}): sigma11 {s11:.12g}, |x - F X| {ex:.1e}, stress error {err:.1e}")
    assert ex < 1e-12 and err < 1e-10
    I4 = fibre_fields(m, Fibre(G, K1, K2, angle, 1, form), st.x)["I4"]
    assert np.abs(I4 - (F(1) @ a0) @ (F(1) @ a0)).max() < 1e-12


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("families", [1, 2])
def test_simple_shear(form, families):
    """Simple shear γ with fibres at θ (and −θ): σ12 = Gγ + Σ 2ψ4 a1 a2 and σ11 − σ22 =
    Gγ² + Σ 2ψ4 (a1² − a2²), a = F a0, ψ4 = k1 (I4 − 1) exp(k2 (I4 − 1)²)."""
    gamma, theta, p0 = 0.4, math.radians(30.0), 0.7 * G
    thetas = (theta, -theta)[:families]

    def F(f):
        return np.array([[1.0, f * gamma], [0.0, 1.0]])

    def sigma(f):
        Ff = F(f)
        s = G * (Ff @ Ff.T - np.eye(2)) - f * p0 * np.eye(2)
        for th in thetas:
            a = Ff @ [math.cos(th), math.sin(th)]
            s = s + 2 * _psi4(a @ a) * np.outer(a, a)
        return s

    s12, d = G * gamma, G * gamma**2
    for th in thetas:
        a = F(1) @ [math.cos(th), math.sin(th)]
        s12 += 2 * _psi4(a @ a) * a[0] * a[1]
        d += 2 * _psi4(a @ a) * (a[0] ** 2 - a[1] ** 2)
    mat = Fibre(G, K1, K2, theta, families, form)
    m, st, ex = _patch(mat, F, sigma)
    sig = cauchy_stress(m, mat, st.x, st.p)
    e12 = np.abs(sig[..., 0, 1] - s12).max() / abs(s12)
    ed = np.abs(sig[..., 0, 0] - sig[..., 1, 1] - d).max() / abs(d)
    print(f"\nsimple shear, {families} famil{'ies' if families == 2 else 'y'} ({form}): sigma12 {s12:.12g}, "
          f"sigma11 - sigma22 {d:.12g}; |x - F X| {ex:.1e}, errors {e12:.1e}, {ed:.1e}")
    assert ex < 1e-12 and e12 < 1e-10 and ed < 1e-10
    assert np.abs(st.p[:, 0] - p0).max() < 1e-10 * G  # p is Eq. 6's pressure in both forms


# ------------------------------------------------------------------- consistent tangent
def _fd_check(term, x, cells, h=1e-6):
    """Largest entry of (central differences − the element Jacobian) over the largest entry."""
    A, _ = term.element_arrays(x, np.asarray(cells))
    worst = 0.0
    for k, e in enumerate(cells):
        fd = np.zeros_like(A[k])
        for j, g in enumerate(term.dofs[e]):
            xp, xm = x.copy(), x.copy()
            xp[g] += h
            xm[g] -= h
            fd[:, j] = (term.element_arrays(xp, np.array([e]))[1][0]
                        - term.element_arrays(xm, np.array([e]))[1][0]) / (2 * h)
        worst = max(worst, np.abs(fd - A[k]).max() / np.abs(A[k]).max())
    return worst


@pytest.fixture(scope="module")
def stretched():
    """A centred strip stretched by 1.2 along x (the fibres of the tests below in tension
    or compression, far from I4 = 1) plus noise, and a random state."""
    m = strip((0, 0), (1, 0.3), 0.3, 4, 2, side="centre")
    layout = layout_for(SolidProblem(m, G))
    rng = np.random.default_rng(0)
    xn = m.X @ np.diag([1.2, 1 / 1.2]) + 5e-4 * rng.standard_normal(m.X.shape)
    x = 5e-4 * rng.standard_normal(layout.size)
    return m, layout, xn, x


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("material", ["neo-hookean", "fibre 20°, 2 families", "fibre 90° (compressed)"])
def test_element_jacobian_by_finite_differences(stretched, form, material):
    m, layout, xn, x = stretched
    law = {"neo-hookean": NeoHookean(G, form), "fibre 20°, 2 families": Fibre(G, K1, K2, math.radians(20), 2, form),
           "fibre 90° (compressed)": Fibre(G, K1, K2, math.pi / 2, 1, form)}[material]
    term = SolidTerm(m, law, layout, xn, dt=0.7)
    if isinstance(law, Fibre):  # the state is on the intended side of I4 = 1 everywhere
        a = np.einsum("cqij,fj->cqfi", deformation_gradient(m, term.configuration(x)), law.directions([[1, 0]])[0])
        I4 = np.einsum("cqfi,cqfi->cqf", a, a)
        assert (I4 > 1.05).all() if law.angle < 1 else (I4 < 0.95).all()
    worst = _fd_check(term, x, [0, 3, 7])
    print(f"\n{material} ({form}): Jacobian vs central differences {worst:.1e}")
    assert worst < 1e-7


def _point(law, F, energy, p=0.3):
    """P and A4 = ∂P/∂F of ``law``'s point function at F (pressure p)."""
    P, A4 = np.zeros((2, 2)), np.zeros((2, 2, 2, 2))
    fibre.point(law.params, law.directions([[1.0, 0.0]])[0], F, np.linalg.inv(F), np.linalg.det(F), p, energy,
                P, A4, True)
    return P, A4


def _stretched_to(E, angle=0.3):
    """An F of J ≈ 1 that gives the fibre at ``angle`` the strain I4 − 1 = E exactly."""
    F0 = np.array([[1.0, 0.15], [-0.05, 1.0]])
    a = F0 @ [math.cos(angle), math.sin(angle)]
    return F0 * math.sqrt((1.0 + E) / (a @ a))


@pytest.mark.parametrize("energy", [False, True])
def test_switch_has_a_continuous_tangent(energy):
    """With δ > 0 the fibres' tangent is continuous where they switch on (I4 = 1) and where the
    smoothstep ends (I4 = 1 + δ), consistent (central differences) inside the ramp, and the
    energy form's is symmetric there (the stress has an energy); the sharp switch (δ = 0)
    jumps at I4 = 1 (measured 3.27 / 3.44 k1, cauchy / energy; asserted > k1/2)."""
    law = Fibre(G, K1, K2, 0.3, 1)  # the default δ
    assert law.delta > 0
    for E0 in (0.0, law.delta):
        jump = np.abs(_point(law, _stretched_to(E0 + 1e-11), energy)[1]
                      - _point(law, _stretched_to(E0 - 1e-11), energy)[1]).max()
        assert jump < 1e-5 * K1, (E0, jump)
    sharp = np.abs(_point(replace(law, delta=0.0), _stretched_to(1e-11), energy)[1]
                   - _point(replace(law, delta=0.0), _stretched_to(-1e-11), energy)[1]).max()
    assert sharp > 0.5 * K1
    for E in (0.2 * law.delta, 0.5 * law.delta, 0.9 * law.delta):
        F = _stretched_to(E)
        P, A4 = _point(law, F, energy)
        fd = np.zeros_like(A4)
        h = 1e-8
        for k in range(2):
            for L in range(2):
                dF = np.zeros((2, 2))
                dF[k, L] = h
                fd[..., k, L] = (_point(law, F + dF, energy)[0] - _point(law, F - dF, energy)[0]) / (2 * h)
        assert np.abs(fd - A4).max() < 1e-7 * np.abs(A4).max(), E
        if energy:
            assert np.abs(A4 - A4.transpose(2, 3, 0, 1)).max() < 1e-14 * np.abs(A4).max()
    print(f"\ntangent jump across I4 = 1 ± 1e-11: delta = {law.delta:g} below 1e-5 k1, sharp switch {sharp / K1:.2f} k1")


def test_energy_form_has_a_symmetric_tangent(stretched):
    """With Δt = 1 the element Jacobian of the energy form is symmetric (the second
    derivative of Ψ − (G + p)(J − 1)); that of Eq. 6's form is not."""
    m, layout, xn, x = stretched
    asym = {}
    for form in FORMS:
        term = SolidTerm(m, Fibre(G, K1, K2, math.radians(20), 2, form), layout, xn, dt=1.0)
        A, _ = term.element_arrays(x, np.arange(m.nc))
        asym[form] = np.abs(A - A.transpose(0, 2, 1)).max() / np.abs(A).max()
    print(f"\nelement Jacobian asymmetry: {asym}")
    assert asym["energy"] < 1e-14 < 1e-3 < asym["cauchy"]


def test_forms_agree_where_J_is_one():
    """Under an incompressible affine F (J = 1 at every point) both forms give the same
    element residuals."""
    m = strip((0, 0), (1, 0.3), 0.1, 4, 2, side="centre")
    layout = layout_for(SolidProblem(m, G))
    F = np.array([[1.3, 0.4], [0.1, (1 + 0.04) / 1.3]])
    x = np.zeros(layout.size)
    x[layout.field_slice("us")] = (m.X @ F.T - m.X).ravel()
    x[layout.field_slice("ps")] = np.tile([0.3, 0.0, 0.0], m.nc)
    b = [SolidTerm(m, Fibre(G, K1, K2, 0.3, 2, f), layout).element_arrays(x, np.arange(m.nc))[1] for f in FORMS]
    assert np.abs(b[0] - b[1]).max() < 1e-13 * np.abs(b[0]).max()


def test_bad_parameters():
    for kw, key in (({"k1": -1.0}, "k1"), ({"k2": -0.1}, "k2"), ({"families": 3}, "families"),
                    ({"form": "pk2"}, "form"), ({"G": 0.0}, "G"), ({"angle": math.inf}, "angle"),
                    ({"delta": -1e-3}, "delta")):
        with pytest.raises(MaterialError, match=f"^{key} must"):
            Fibre(**{"G": G, "k1": K1, "k2": K2, **kw})
    assert as_material(2.0) == NeoHookean(2.0) and Fibre(G, 0.0, 0.0).scale == G
    with pytest.raises(MaterialError):
        as_material("1 MPa")
