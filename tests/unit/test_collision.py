"""The exact collisional moments mu_p = K_d a.M_p.a (eq:mupviaDelta).

Three independent checks of the quadrature evaluator: exact rational
arithmetic (Gaussian moments in fractions), a plain Monte Carlo estimate of the
defining integral with the collision rule applied to sampled vectors, and the
paper's printed coefficients (eq:mu4lin, eq:T2), with the misprints of SPEC
section 6.
"""

from fractions import Fraction
from math import factorial

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import gamma

from sonine._validate import ParameterError
from sonine.theory.collision import (
    collision_matrices,
    collision_matrix,
    collision_prefactor,
    collisional_moment,
    collisional_moment_jacobian,
)
from sonine.theory.polynomials import maxwell_moment, sonine_polynomial

EPS = np.linspace(0.0, 1.0, 21)


# --------------------------------------------------------------------------- exact reference
def _rising(a: Fraction, n: int) -> Fraction:
    out = Fraction(1)
    for i in range(n):
        out *= a + i
    return out


def exact_collision_polynomial(p: int, k: int, l: int, dim: int) -> list[Fraction]:
    """M_p(k, l) as exact rational polynomial coefficients in eps (ascending powers).

    Same centre-of-mass decomposition as the module (Z ~ N(0,1/4), G with weight
    |G| exp(-G^2/2), rho ~ Gamma((d-1)/2)) but with every expectation taken from
    the exact moments E[Z^2n] = (2n-1)!!/4^n, E_u[G^2n] = 2^n n!, E[rho^n] = ((d-1)/2)_n
    in rational arithmetic: no quadrature, no floating point.
    """
    from sympy import QQ
    from sympy.polys.rings import ring

    ring_, Z, G, E, R = ring("Z,G,E,R", QQ)
    m = p // 2

    def q(x: Fraction):
        return QQ(x.numerator, x.denominator)

    def sonine(kk, x):
        out = ring_(0)
        for n in range(kk + 1):
            c = (-1) ** n * _rising(Fraction(dim, 2) + n, kk - n) / (factorial(kk - n) * factorial(n))
            out += q(c) * x**n
        return out

    def e_rho(poly):
        out = ring_(0)
        for mon, c in poly.terms():
            out += c * q(_rising(Fraction(dim - 1, 2), mon[3])) * Z ** mon[0] * G ** mon[1] * E ** mon[2]
        return out

    h = QQ(1, 2)
    x1, x2 = (Z + h * G) ** 2, (Z - h * G) ** 2
    y1, y2 = (Z - h * E * G) ** 2, (Z + h * E * G) ** 2

    def part(ka, kb, xa, ya, xb):
        return e_rho(sonine(kb, R + xb)) * e_rho(sonine(ka, R + xa) * ((R + ya) ** m - (R + xa) ** m))

    total = part(k, l, x1, y1, x2) + part(l, k, x2, y2, x1)
    coeffs = [Fraction(0)] * (p + 1)
    for (a, b, e, _r), c in total.terms():
        if a % 2 == 0 and b % 2 == 0:
            zmom = Fraction(factorial(a), factorial(a // 2) * 2 ** (a // 2) * 4 ** (a // 2))
            gmom = 2 ** (b // 2) * factorial(b // 2)
            coeffs[e] -= Fraction(c.numerator, c.denominator) * zmom * gmom
    return coeffs


def _eval(coeffs, eps):
    return np.array([float(sum(c * Fraction(x) ** i for i, c in enumerate(coeffs))) for x in eps])


@pytest.mark.parametrize(
    "p,k,l,dim",
    [(2, 2, 3, 3), (4, 0, 3, 2), (4, 2, 2, 3), (6, 3, 2, 2), (6, 3, 3, 3), (8, 4, 3, 3), (8, 0, 4, 2),
     (10, 5, 2, 2), (12, 6, 6, 2)],
)
def test_matches_exact_rational_evaluation(p, k, l, dim):
    exact = exact_collision_polynomial(p, k, l, dim)
    assert all(c == 0 for c in exact[p + 1 :])
    ref = _eval(exact, EPS)
    got = collision_matrix(p, max(k, l), dim, EPS)[:, k, l]
    scale = np.max(np.abs(ref))
    assert np.max(np.abs(got - ref)) <= 1e-13 * scale


@pytest.mark.validate
@pytest.mark.parametrize("p,k,l,dim", [(20, 10, 10, 3), (20, 10, 10, 2), (20, 0, 10, 3), (16, 8, 7, 2)])
def test_highest_orders_match_exact_rational_evaluation(p, k, l, dim):
    ref = _eval(exact_collision_polynomial(p, k, l, dim), EPS)
    got = collision_matrix(p, 10, dim, EPS)[:, k, l]
    assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref))


# --------------------------------------------------------------------------- Maxwellian facts
@pytest.mark.parametrize("dim", [2, 3])
def test_prefactor(dim):
    expected = {3: np.sqrt(2 * np.pi), 2: np.sqrt(np.pi / 2)}[dim]
    assert collision_prefactor(dim) == pytest.approx(expected, rel=1e-15)
    assert collision_prefactor(dim) == pytest.approx(np.pi ** (dim / 2) / (np.sqrt(2 * np.pi) * gamma(dim / 2)))


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("p", range(2, 21, 2))
def test_maxwellian_is_stationary_for_elastic_collisions(p, dim):
    # mu_p of the Maxwellian vanishes at eps = 1 for every p (scale: <c^p> of the Maxwellian)
    mu = collisional_moment(p, np.zeros(0), 1.0, dim)
    assert abs(mu) <= 1e-14 * maxwell_moment(p // 2, dim)
    # ... and not for inelastic ones: energy and higher moments are lost
    assert collisional_moment(p, np.zeros(0), 0.9, dim) > 0


@pytest.mark.parametrize("dim", [2, 3])
def test_maxwellian_cooling_rate(dim):
    mu2 = collisional_moment(2, np.zeros(0), EPS, dim)
    np.testing.assert_allclose(mu2, collision_prefactor(dim) * (1 - EPS**2), rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize("dim", [2, 3])
def test_structure(dim):
    m = collision_matrices(12, 6, dim, EPS)
    assert m.shape == (EPS.size, 7, 7, 7)
    np.testing.assert_array_equal(m, np.swapaxes(m, -1, -2))  # symmetric by construction
    assert np.all(m[:, 0] == 0)  # number conservation
    # energy loss: every M_2(k, l) carries the factor 1 - eps^2
    assert np.max(np.abs(m[-1, 1])) <= 1e-13
    # a1 S1 is a change of temperature to first order: mu_2 ~ T^{3/2} gives 2 M_2(0,1) = -3/2 (1 - eps^2)
    np.testing.assert_allclose(2 * m[:, 1, 0, 1], -1.5 * (1 - EPS**2), atol=1e-14)
    # shape follows eps
    assert collision_matrix(4, 3, dim, np.zeros((2, 5))).shape == (2, 5, 4, 4)
    assert collision_matrix(4, 3, dim, 0.3).shape == (4, 4)


def test_bad_arguments():
    with pytest.raises(ParameterError):
        collision_matrix(3, 2, 3, 0.5)
    with pytest.raises(ParameterError):
        collision_matrix(22, 2, 3, 0.5)
    with pytest.raises(ParameterError):
        collision_matrix(4, 11, 3, 0.5)
    with pytest.raises(ParameterError):
        collision_matrix(4, 2, 4, 0.5)
    with pytest.raises(ParameterError):
        collision_matrix(4, 2, 3, 1.5)


# --------------------------------------------------------------------------- the paper's coefficients
def _printed(eps, d):
    e = eps
    B = (1 + e) * ((d - 3) * (3 + 4 * e**2) + 2 * (d**2 - e))
    return {
        "T1": (1 - e**2) * (d + 1.5 + e**2),
        "T2": 3 / 32 * (1 - e**2) * (10 * d + 10 * e**2 + 39) + (1 + e) * (d - 1),
        "T3": (1 - e**2) / 128 * (10 * e**2 + 97) - (1 + e) * (d - 1) / 64 * (21 - 5 * e),
        "D1": 0.75 * (1 - e**2) * ((d + e**2) * (5 + 2 * e**2) + d**2 + 19 / 4),
        "D2": 3 / 256 * (1 - e**2) * (1289 - 4 * (d + e**2) * (311 + 70 * e**2) + 172 * d**2) + 0.75 * B,
        "D3": -3 / 1024 * (1 - e**2) * (2537 + 4 * (d + e**2) * (583 + 70 * e**2) + 236 * d**2) - 9 / 16 * B,
        "B": B,
    }


def _corrected(eps, d):
    e = eps
    B = (1 + e) * ((d - e) * (3 + 4 * e**2) + 2 * (d**2 - e))
    return {
        "T3": -(1 - e**2) / 128 * (10 * e**2 + 97) - (1 + e) * (d - 1) / 64 * (21 - 5 * e),
        "D2": 3 / 256 * (1 - e**2) * (1289 + 4 * (d + e**2) * (311 + 70 * e**2) + 172 * d**2) + 0.75 * B,
        "D3": -3 / 1024 * (1 - e**2) * (2537 + 4 * (d + e**2) * (583 + 70 * e**2) + 236 * d**2) - 9 / 16 * B,
    }


def _evaluated(eps, d):
    m = collision_matrices(6, 3, d, eps)
    return {
        "mu2_0": m[:, 1, 0, 0], "mu2_a2": 2 * m[:, 1, 0, 2], "mu2_a3": 2 * m[:, 1, 0, 3],
        "T1": m[:, 2, 0, 0], "T2": 2 * m[:, 2, 0, 2], "T3": 2 * m[:, 2, 0, 3],
        "D1": m[:, 3, 0, 0], "D2": 2 * m[:, 3, 0, 2], "D3": 2 * m[:, 3, 0, 3],
    }


@pytest.mark.parametrize("dim", [2, 3])
def test_printed_coefficients_that_are_correct(dim):
    got, printed = _evaluated(EPS, dim), _printed(EPS, dim)
    # mu2 linear form (1 - eps^2)(1 + 3 a2/16 + a3/64) of (eq:mu4lin)
    np.testing.assert_allclose(got["mu2_0"], 1 - EPS**2, atol=1e-14)
    np.testing.assert_allclose(got["mu2_a2"], 3 / 16 * (1 - EPS**2), atol=1e-14)
    np.testing.assert_allclose(got["mu2_a3"], 1 / 64 * (1 - EPS**2), atol=1e-14)
    for name in ("T1", "T2", "D1"):
        np.testing.assert_allclose(got[name], printed[name], rtol=1e-13, atol=1e-13, err_msg=name)


@pytest.mark.parametrize("dim", [2, 3])
def test_printed_misprints_and_their_corrections(dim):
    got, printed, corrected = _evaluated(EPS, dim), _printed(EPS, dim), _corrected(EPS, dim)
    inelastic = EPS < 0.95
    for name in ("T3", "D2", "D3"):
        # the printed form is wrong (by far more than round-off) ...
        assert np.min(np.abs(got[name] - printed[name])[inelastic]) > 0.1, name
        # ... and the corrected one is right
        np.testing.assert_allclose(got[name], corrected[name], rtol=1e-13, atol=1e-13, err_msg=name)
    # T3: only the sign of the first term; D3 only through B
    first = (1 - EPS**2) / 128 * (10 * EPS**2 + 97)
    np.testing.assert_allclose(got["T3"] - printed["T3"], -2 * first, atol=1e-13)
    B_printed, B_true = printed["B"], (1 + EPS) * ((dim - EPS) * (3 + 4 * EPS**2) + 2 * (dim**2 - EPS))
    np.testing.assert_allclose(got["D3"] - printed["D3"], -9 / 16 * (B_true - B_printed), atol=1e-12)


# --------------------------------------------------------------------------- Monte Carlo
_PAIRS = [(0, 0), (0, 2), (0, 3), (2, 2), (2, 3), (3, 3)]


def _monte_carlo_entries(eps, dim, n, seed, chunk=250_000):
    """Plain MC of (eq:mupviaDelta) for M_p(k, l), p = 2, 4, 6, (k, l) in _PAIRS.

    c1, c2 ~ phi (independent N(0, I/2)), e uniform on the unit sphere, the collision
    rule (eq:eps) applied to the vectors; K_d M_p(k, l) is the mean of
    -1/2 |S^{d-1}| Theta(-g.e) |g.e| S_k(c1^2) S_l(c2^2) Delta(c1^p + c2^p)
    (symmetrised in k, l).  Returns (mean, standard error) arrays of shape (3, len(_PAIRS)).
    """
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    sphere = 2 * np.pi ** (dim / 2) / gamma(dim / 2)
    total = np.zeros((3, len(_PAIRS)))
    total_sq = np.zeros((3, len(_PAIRS)))
    for start in range(0, n, chunk):
        size = min(chunk, n - start)
        c1 = rng.normal(scale=np.sqrt(0.5), size=(size, dim))
        c2 = rng.normal(scale=np.sqrt(0.5), size=(size, dim))
        e = rng.normal(size=(size, dim))
        e /= np.linalg.norm(e, axis=1, keepdims=True)
        ge = np.sum((c1 - c2) * e, axis=1)
        c1p = c1 - 0.5 * (1 + eps) * ge[:, None] * e
        c2p = c2 + 0.5 * (1 + eps) * ge[:, None] * e
        x1, x2 = np.sum(c1 * c1, axis=1), np.sum(c2 * c2, axis=1)
        y1, y2 = np.sum(c1p * c1p, axis=1), np.sum(c2p * c2p, axis=1)
        s1 = {k: sonine_polynomial(k, x1, dim) for k in (0, 2, 3)}
        s2 = {k: sonine_polynomial(k, x2, dim) for k in (0, 2, 3)}
        rate = -0.5 * sphere * (ge < 0) * np.abs(ge) / collision_prefactor(dim)
        for i, m in enumerate((1, 2, 3)):
            delta = y1**m + y2**m - x1**m - x2**m
            for j, (k, l) in enumerate(_PAIRS):
                sample = rate * 0.5 * (s1[k] * s2[l] + s1[l] * s2[k]) * delta
                total[i, j] += sample.sum()
                total_sq[i, j] += (sample**2).sum()
    mean = total / n
    var = (total_sq / n - mean**2) * n / (n - 1)
    return mean, np.sqrt(var / n)


def _check_monte_carlo(dim, n, misprints):
    eps = 0.5
    mean, sigma = _monte_carlo_entries(eps, dim, n=n, seed=[2024, dim, n])
    exact = collision_matrices(6, 3, dim, eps)[1:]
    exact = np.array([[exact[i, k, l] for k, l in _PAIRS] for i in range(3)])
    assert np.all(np.abs(mean - exact) <= 4 * sigma)
    # the comparison has teeth: the Maxwellian entries are resolved to 2 per cent ...
    assert np.all(sigma[:, 0] < 0.02 * np.abs(exact[:, 0]))
    # ... and the same samples reject the paper's misprinted coefficients
    printed = _printed(np.array([eps]), dim)
    where = {"T3": (1, 2), "D2": (2, 1)}
    for name in misprints:
        i, j = where[name]
        assert abs(printed[name][0] / 2 - mean[i, j]) > 4 * sigma[i, j], name


@pytest.mark.parametrize("dim", [2, 3])
def test_against_plain_monte_carlo(dim):
    _check_monte_carlo(dim, n=1_000_000, misprints=["D2"])


@pytest.mark.validate
@pytest.mark.parametrize("dim", [2, 3])
def test_against_long_plain_monte_carlo(dim):
    _check_monte_carlo(dim, n=16_000_000, misprints=["D2", "T3"])


# --------------------------------------------------------------------------- Jacobian
@settings(max_examples=25, deadline=None)
@given(
    a=st.lists(st.floats(-0.3, 0.3), min_size=1, max_size=5),
    eps=st.floats(0.0, 1.0),
    dim=st.sampled_from([2, 3]),
    p=st.sampled_from([2, 4, 8, 12]),
)
def test_quadratic_form_and_jacobian(a, eps, dim, p):
    a = np.array(a)
    jac = collisional_moment_jacobian(p, a, eps, dim)
    h = 1e-6
    for j in range(a.size):
        da = np.zeros_like(a)
        da[j] = h
        # the form is exactly quadratic: the central difference is exact up to round-off
        fd = (collisional_moment(p, a + da, eps, dim) - collisional_moment(p, a - da, eps, dim)) / (2 * h)
        scale = abs(collisional_moment(p, np.abs(a), 0.0, dim)) + maxwell_moment(p // 2, dim)
        assert abs(fd - jac[j]) <= 1e-7 * scale
