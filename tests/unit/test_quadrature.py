"""Quadrature rules: exactness on monomials (the reference integrals are exact)."""

from math import factorial

import numpy as np
import pytest

from valvepetsc.fem.quadrature import gauss_line, square, triangle


def _monomial_errors(X, w, degree):
    """max |rule − ∫_T x^a y^b| over a + b ≤ degree on the reference triangle."""
    return max(abs(np.sum(w * X[:, 0] ** a * X[:, 1] ** b) - factorial(a) * factorial(b) / factorial(a + b + 2))
               for a in range(degree + 1) for b in range(degree + 1 - a))


@pytest.mark.parametrize("degree", range(1, 11))
def test_triangle_rules_are_exact_to_their_degree(degree):
    X, w = triangle(degree)
    assert _monomial_errors(X, w, degree) < 1e-15
    assert np.all(w > 0) and np.all(X > 0) and np.all(X.sum(axis=1) < 1)


def test_degree_six_is_dunavants_twelve_points_and_not_exact_beyond():
    X, w = triangle(6)
    assert len(w) == 12
    assert _monomial_errors(X, w, 7) > 1e-7  # a degree-6 rule, not more
    # but close on the degree-8 convective term: 5e-6 (the collapsed 16-point rule: 8e-5)
    assert _monomial_errors(X, w, 8) < 1e-5


def test_line_and_square_rules():
    s, w = gauss_line(3)
    assert abs(np.sum(w * s ** 5) - 1 / 6) < 1e-15
    X, W = square(3)
    assert abs(np.sum(W * X[:, 0] ** 4 * X[:, 1] ** 2) - (2 / 5) * (2 / 3)) < 1e-15
