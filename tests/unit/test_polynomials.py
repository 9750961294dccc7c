"""Exact tests of the Sonine polynomials and the moment <-> coefficient maps."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate
from scipy.special import eval_genlaguerre, gamma

from sonine.theory.polynomials import (
    coefficients_from_moments,
    maxwell_moment,
    moments_from_coefficients,
    sonine_polynomial,
    sonine_polynomial_coefficients,
)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("p", range(9))
def test_sonine_is_generalised_laguerre(p, dim):
    x = np.linspace(0, 12, 37)
    # round-off of a power series is bounded by machine epsilon times sum |s_n| x^n
    scale = np.polynomial.polynomial.polyval(x, np.abs(sonine_polynomial_coefficients(p, dim)))
    err = np.abs(sonine_polynomial(p, x, dim) - eval_genlaguerre(p, dim / 2 - 1, x))
    assert np.all(err <= 20 * np.finfo(float).eps * scale)


def test_paper_low_order_forms_general_d():
    # (eq:Sonindef), written for general d
    for d in (2, 3):
        assert np.allclose(sonine_polynomial_coefficients(1, d), [d / 2, -1])
        assert np.allclose(sonine_polynomial_coefficients(2, d), [d * (d + 2) / 8, -(d + 2) / 2, 0.5])
        assert np.allclose(
            sonine_polynomial_coefficients(3, d),
            [d * (d + 2) * (d + 4) / 48, -(d + 2) * (d + 4) / 8, (d + 4) / 4, -1 / 6],
        )


@pytest.mark.parametrize("dim", [2, 3])
def test_orthogonality_under_maxwell_weight(dim):
    """int d^dc phi(c) S_p(c^2) S_q(c^2) = 0 for p != q, by quadrature (p, q <= 8)."""
    surface = 2 * np.pi ** (dim / 2) / gamma(dim / 2)

    def inner(p, q):
        def integrand(c):
            return (surface * c ** (dim - 1) * np.pi ** (-dim / 2) * np.exp(-c * c)
                    * sonine_polynomial(p, c * c, dim) * sonine_polynomial(q, c * c, dim))
        return integrate.quad(integrand, 0, np.inf, epsabs=1e-13, epsrel=1e-12, limit=200)[0]

    for p in range(9):
        for q in range(p + 1):
            value = inner(p, q)
            if p == q:
                norm = gamma(p + dim / 2) / (gamma(dim / 2) * gamma(p + 1))
                assert value == pytest.approx(norm, rel=1e-9)
            else:
                assert abs(value) < 1e-8


@pytest.mark.parametrize("dim", [2, 3])
def test_maxwell_moments_by_quadrature(dim):
    surface = 2 * np.pi ** (dim / 2) / gamma(dim / 2)
    for k in range(11):
        val = integrate.quad(
            lambda c: surface * c ** (dim - 1 + 2 * k) * np.pi ** (-dim / 2) * np.exp(-c * c), 0, np.inf
        )[0]
        assert maxwell_moment(k, dim) == pytest.approx(val, rel=1e-10)


def test_paper_eq_c4c6_every_dimension():
    for d in (2, 3, 4, 5):
        a2, a3 = 0.037, -0.011
        m = moments_from_coefficients([1, 0, a2, a3], d, 3)
        assert m[1] == pytest.approx(d / 2)
        assert m[2] == pytest.approx(d * (d + 2) / 4 * (1 + a2))
        assert m[3] == pytest.approx(d * (d + 2) * (d + 4) / 8 * (1 + 3 * a2 - a3))


def test_d3_prefactor_is_double_factorial():
    for k in range(11):
        dfact = np.prod(np.arange(2 * k + 1, 0, -2, dtype=float))
        assert maxwell_moment(k, 3) == pytest.approx(dfact / 2 ** k, rel=1e-13)


@settings(max_examples=60, deadline=None)
@given(
    dim=st.sampled_from([2, 3]),
    coeffs=st.lists(st.floats(-0.5, 0.5, allow_nan=False), min_size=1, max_size=9),
)
def test_round_trip_coefficients_moments(dim, coeffs):
    a = np.array([1.0, 0.0] + coeffs)
    m = moments_from_coefficients(a, dim)
    back = coefficients_from_moments(m, dim)
    np.testing.assert_allclose(back, a, atol=1e-9)
    m2 = moments_from_coefficients(back, dim)
    np.testing.assert_allclose(m2, m, rtol=1e-10, atol=1e-10)


def test_moments_of_explicit_distribution_by_quadrature():
    """<c^2k> of phi (1 + a2 S2 + a3 S3) by quadrature equals the formula (k <= 10)."""
    dim, a2, a3 = 3, 0.08, -0.05
    surface = 4 * np.pi

    def f(c):
        x = c * c
        return np.pi ** -1.5 * np.exp(-x) * (1 + a2 * sonine_polynomial(2, x, 3) + a3 * sonine_polynomial(3, x, 3))

    m = moments_from_coefficients([1, 0, a2, a3], dim, 10)
    for k in range(11):
        val = integrate.quad(lambda c: surface * c ** (2 + 2 * k) * f(c), 0, np.inf, limit=200)[0]
        assert m[k] == pytest.approx(val, rel=1e-9)
