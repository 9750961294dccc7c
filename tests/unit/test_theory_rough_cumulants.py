"""First-Sonine cumulant theory of rough particles (sonine.theory.rough_cumulants): the exact production
rates, the limits of the cooling state, the parameter checks."""

import math

import numpy as np
import pytest

from sonine._validate import ParameterError
from sonine.dsmc.models import UNIFORM_INERTIA
from sonine.theory.predictions import a2_van_noije_ernst
from sonine.theory.rough import rough_coefficients, rough_collision, rough_energy_loss, temperature_ratio
from sonine.theory.rough_cumulants import (
    PSI,
    RoughCumulants,
    _add,
    _collision_map,
    _expect_product,
    _laguerre,
    _moment_table,
    _mul,
    _norm2,
    _production_cached,
    _residual,
    rough_cumulants,
    rough_production_rates,
)

CASES = [(0.9, 0.0), (0.7, 0.5), (0.5, -0.3), (1.0, 0.2), (0.8, 1.0)]


def _at(j, theta):
    """A production rate's (a = 0 value, d/da20, d/da02, d/da11) at theta."""
    return (theta ** (np.arange(5) / 2)) @ j


def _random_point(d, n, seed):
    dr = d * (d - 1) // 2
    return np.random.default_rng(seed).normal(size=(n, 2 * d + 2 * dr))


@pytest.mark.parametrize("d", [2, 3])
def test_the_linear_map_is_the_reference_rule(d):
    eps, beta, kappa, theta = 0.7, 0.3, 0.45, 1.7
    rows = _collision_map(eps, beta, kappa, d)
    x = _random_point(d, 9, 4)
    x[:, 2 * d:] *= math.sqrt(theta)  # the spin variables as W = sqrt(theta) w
    c1, c2, w1, w2 = (x @ rows[k].T for k in ("c1", "c2", "W1", "W2"))
    n = np.zeros((9, d))
    n[:, -1] = 1.0
    spin = 2 / math.sqrt(kappa)  # sigma = 1: omega = 2 u, u = W/sqrt(kappa)
    if d == 2:
        w1, w2 = w1[:, 0], w2[:, 0]
    ref = rough_collision(c1, c2, spin * w1, spin * w2, n, eps, beta, kappa)
    got = [x @ rows[k].T for k in ("c1'", "c2'", "W1'", "W2'")]
    for r, g in zip(ref[:2], got[:2]):
        np.testing.assert_allclose(g, r, rtol=1e-13, atol=1e-13)
    for r, g in zip(ref[2:], got[2:]):
        np.testing.assert_allclose(g.reshape(r.shape), r / spin, rtol=1e-13, atol=1e-13)
    before = np.sum(c1**2 + c2**2, axis=1) + np.sum(x[:, 2 * d:] ** 2, axis=1)
    after = sum(np.sum(g**2, axis=1) for g in got)
    loss = rough_energy_loss(c1 - c2, n, spin * w1, spin * w2, eps, beta, kappa)
    np.testing.assert_allclose(0.5 * (before - after), loss, rtol=1e-12)  # (m/2)(c^2 + W^2), m = 1


def test_the_polynomial_algebra_multiplies_and_expects_exactly():
    rows = np.array([[1.0, 2.0, 0.0], [0.0, -1.0, 3.0]])
    x = np.random.default_rng(2).normal(size=(5, 3))
    p = _norm2(rows)
    value = lambda poly: np.array([np.sum(poly[1] * np.prod(xi ** poly[0], axis=1)) for xi in x])
    np.testing.assert_allclose(value(p), np.sum((x @ rows.T) ** 2, axis=1), rtol=1e-13)
    q = _add((2.0, p), (-1.0, _mul(p, p)))
    np.testing.assert_allclose(value(q), 2 * value(p) - value(p) ** 2, rtol=1e-12)
    assert np.array_equal(np.sort(_mul(p, q)[1]), np.sort(_mul(q, p)[1]))
    # E[p q] without the product = E of the product
    table = _moment_table(3, 3, 12)
    one = (np.zeros((1, 12), dtype=np.int64), np.array([1.0]))
    big = _norm2(np.eye(12)[[0, 3, 5, 8]] + np.eye(12)[[1, 4, 6, 10]])
    assert _expect_product(big, _mul(big, big), table) == pytest.approx(_expect_product(_mul(big, big), big, table))
    assert _expect_product(big, one, table) == pytest.approx(_expect_product(one, big, table), rel=1e-14)


@pytest.mark.parametrize("d", [2, 3])
def test_the_sonine_weights_give_the_cumulants_of_their_definitions(d):
    """Under f_M(1 + a20 S2 + a02 S2 + a11 S1 S1), <c^4>, <w^4>, <c^2 w^2> carry exactly (1 + a)."""
    dr = d * (d - 1) // 2
    table = _moment_table(d, dr, 12)
    table[2 * d - 1] = _moment_table(d, dr, 12)[d]  # a plain Gaussian g_n: no collision weight
    rows = _collision_map(0.5, 0.0, 0.4, d)
    c2, w2 = _norm2(rows["c1"]), _norm2(rows["W1"])
    weights = [_laguerre(c2, d, 2), _laguerre(w2, dr, 2), _mul(_laguerre(c2, d, 1), _laguerre(w2, dr, 1))]
    one = (np.zeros((1, 2 * d + 2 * dr), dtype=np.int64), np.array([1.0]))
    for k, (psi, norm) in enumerate([(_mul(c2, c2), d * (d + 2) / 4), (_mul(w2, w2), dr * (dr + 2) / 4),
                                     (_mul(c2, w2), d * dr / 4)]):
        assert _expect_product(psi, one, table) == pytest.approx(norm, rel=1e-14)
        for i, wt in enumerate(weights):
            assert _expect_product(psi, wt, table) == pytest.approx(norm if i == k else 0.0, abs=1e-13)
    for wt in weights:  # the trial f stays normalised and keeps <c^2>, <w^2>
        for psi in (one, c2, w2):
            assert _expect_product(psi, wt, table) == pytest.approx(0.0, abs=1e-13)


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("eps,beta", CASES)
def test_the_second_moment_rates_are_the_two_temperature_coefficients(eps, beta, d):
    kappa = UNIFORM_INERTIA[d]
    c = rough_coefficients(eps, beta, kappa, d)
    j = rough_production_rates(eps, beta, dim=d)
    for theta in (0.3, 1.0, 2.5):
        one = _at(j["1"], theta)[0]
        assert _at(j["c2"], theta)[0] / one == pytest.approx(-2 * (d - 1) * (c["A"] - c["B"] * theta), abs=1e-14)
        assert _at(j["W2"], theta)[0] / one == pytest.approx(-2 * (d - 1) * (c["C"] * theta - c["B"]), abs=1e-14)
        # the collision frequency carries the smooth (1 - a20/16) and nothing of the spin
        np.testing.assert_allclose(_at(j["1"], theta), [1 / math.sqrt(2 * math.pi), -1 / (16 * math.sqrt(2 * math.pi)),
                                                         0, 0], atol=1e-15)


@pytest.mark.parametrize("d", [2, 3])
def test_elastic_perfectly_rough_collisions_keep_the_equipartition_maxwellian(d):
    """eps = beta = 1 is reversible: every moment is conserved on average at theta = 1, a = 0."""
    j = rough_production_rates(1.0, 1.0, dim=d)
    for name in PSI[1:]:
        assert _at(j[name], 1.0)[0] == pytest.approx(0.0, abs=1e-13), name
    r = rough_cumulants(1.0, 1.0, dim=d)
    assert r.theta == pytest.approx(1.0, abs=1e-12) and r.theta_maxwellian == pytest.approx(1.0, abs=1e-12)
    for value in (r.a20, r.a02, r.a11, r.cooling_rate):
        assert abs(value) < 1e-12


def _sympy_w4_disks():
    """J[W^4] of disks at a = 0 (eps 1/2, beta 1/3, kappa 1/2, theta 2), integrated by sympy from the rule."""
    sp = pytest.importorskip("sympy")
    gx_, gy_, big_x, big_y, w1, w2 = sp.symbols("gx gy Gx Gy w1 w2", real=True)
    eps, beta, kappa, theta = sp.Rational(1, 2), sp.Rational(1, 3), sp.Rational(1, 2), sp.Integer(2)
    c1 = sp.Matrix([big_x + gx_ / 2, big_y + gy_ / 2])
    c2 = sp.Matrix([big_x - gx_ / 2, big_y - gy_ / 2])
    om1, om2 = (2 * sp.sqrt(theta / kappa) * w for w in (w1, w2))  # sigma = 1, I = kappa/4
    g = c1 - c2
    slip = sp.Matrix([g[0] - (om1 + om2) / 2, 0])  # n = y: g - (g.n)n + (sigma/2)(w1 + w2) z x n
    dw = -(1 + beta) / (1 + kappa) * (-slip[0])  # n x g_ct = -g_ct,x
    rot = lambda om: (kappa / 4 * om**2) ** 2  # (I omega^2 / T_tr-units)^2 = W^4
    psi = sp.expand(rot(om1 + dw) + rot(om2 + dw) - rot(om1) - rot(om2))
    x = sp.symbols("x", real=True)
    half = [sp.integrate(x**p * sp.exp(-x**2 / 2) / sp.sqrt(2 * sp.pi), (x, 0, sp.oo)) for p in range(10)]
    var = {big_x: sp.Rational(1, 4), big_y: sp.Rational(1, 4), gx_: 1, w1: sp.Rational(1, 2), w2: sp.Rational(1, 2)}
    order = [big_x, big_y, gx_, gy_, w1, w2]
    total = 0
    for powers, coef in sp.Poly(psi * gy_, *order).terms():
        term = coef
        for v, p in zip(order, powers):
            term *= half[p] if v is gy_ else (0 if p % 2 else 2 * half[p] * var[v] ** sp.Rational(p, 2))
        total += term
    return float(total)


def test_a_quartic_rate_is_the_sympy_integral():
    j = rough_production_rates(0.5, 1 / 3, 0.5, dim=2)["W4"]
    assert _at(j, 2.0)[0] == pytest.approx(_sympy_w4_disks(), rel=1e-12)


def test_the_cumulant_columns_are_the_weighted_monte_carlo_average():
    """All production rates with their a-columns against 300 000 sampled pairs (d = 3), at 5 sigma."""
    eps, beta, kappa, theta, n, d = 0.7, 0.3, 0.4, 1.3, 300_000, 3
    rng = np.random.default_rng(7)
    c1, c2, w1, w2 = rng.normal(scale=math.sqrt(0.5), size=(4, n, d))
    normal = np.zeros((n, d))
    normal[:, -1] = 1.0
    s = 2 * math.sqrt(theta / kappa)
    p1, p2, o1, o2 = rough_collision(c1, c2, s * w1, s * w2, normal, eps, beta, kappa)
    weight = np.clip(c1[:, -1] - c2[:, -1], 0.0, None)
    sq = lambda v: np.sum(v * v, axis=1)
    s1 = lambda x, m: m / 2 - x
    s2 = lambda x, m: x * x / 2 - (m + 2) * x / 2 + m * (m + 2) / 8
    phis = [np.ones(n), s2(sq(c1), 3) + s2(sq(c2), 3), s2(sq(w1), 3) + s2(sq(w2), 3),
            s1(sq(c1), 3) * s1(sq(w1), 3) + s1(sq(c2), 3) * s1(sq(w2), 3)]
    big_w = [theta * sq(w1), theta * sq(w2), sq(o1) / s**2 * theta, sq(o2) / s**2 * theta]  # W^2 before, after
    tr = [sq(c1), sq(c2), sq(p1), sq(p2)]
    psis = {"1": lambda t, r: np.ones(n) / 2, "c2": lambda t, r: t, "W2": lambda t, r: r, "c4": lambda t, r: t * t,
            "W4": lambda t, r: r * r, "c2W2": lambda t, r: t * r}
    j = rough_production_rates(eps, beta, kappa, d)
    for name, f in psis.items():
        delta = (f(tr[2], big_w[2]) + f(tr[3], big_w[3]) - f(tr[0], big_w[0]) - f(tr[1], big_w[1])
                 if name != "1" else np.ones(n))
        samples = np.stack([delta * weight * ph for ph in phis])
        mean, err = samples.mean(axis=1), samples.std(axis=1) / math.sqrt(n)
        assert np.all(np.abs(_at(j[name], theta) - mean) < 5 * err + 1e-12), (name, _at(j[name], theta), mean, err)


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("eps", [0.3, 0.8, 0.95])
def test_smooth_particles_give_the_van_noije_ernst_a2(eps, d):
    r = rough_cumulants(eps, -1.0, dim=d)
    assert r.a20 == pytest.approx(float(a2_van_noije_ernst(eps, d)), rel=1e-12)
    assert r.theta == math.inf and r.theta_maxwellian == math.inf
    assert math.isnan(r.a02) and r.a11 == 0.0
    # per collision: (1 - eps^2)/d times (1 + 3 a2/16)/(1 - a2/16), expanded to first order
    assert r.cooling_rate == pytest.approx((1 - eps * eps) / d * (1 + r.a20 / 4), rel=1e-12)
    elastic = rough_cumulants(1.0, -1.0, dim=d)
    assert elastic.a20 == 0.0 and elastic.cooling_rate == 0.0 and math.isnan(elastic.theta)


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("eps,beta", [(0.9, 0.0), (0.7, 0.5), (0.95, 0.8), (0.8, 0.3)])
def test_the_cooling_state_solves_the_four_conditions(eps, beta, d):
    r = rough_cumulants(eps, beta, dim=d)
    j = dict(zip(PSI, _production_cached(eps, beta, UNIFORM_INERTIA[d], d)))
    res = _residual(np.array([r.theta, r.a20, r.a02, r.a11]), j, d, d * (d - 1) // 2)
    np.testing.assert_allclose(res, 0.0, atol=1e-11)
    assert r.theta_maxwellian == pytest.approx(float(temperature_ratio(eps, beta, UNIFORM_INERTIA[d], d)))
    assert abs(r.theta / r.theta_maxwellian - 1) < 0.15
    # the rate is the Maxwellian (2(d-1)/d)(A - B theta) at the new theta, plus first order in the a's
    c = rough_coefficients(eps, beta, UNIFORM_INERTIA[d], d)
    assert abs(r.cooling_rate / (2 * (d - 1) / d * (c["A"] - c["B"] * r.theta)) - 1) < 0.05


def test_nearly_elastic_nearly_rough_is_nearly_maxwellian():
    r = rough_cumulants(0.999, 0.999)
    assert abs(r.theta - 1) < 1e-2 and max(abs(r.a20), abs(r.a02), abs(r.a11)) < 1e-3


def test_inertia_defaults_to_the_uniform_body_and_arrays_broadcast():
    assert rough_cumulants(0.8, 0.2) == rough_cumulants(0.8, 0.2, 0.4, 3)
    assert rough_cumulants(0.8, 0.2, dim=2) == rough_cumulants(0.8, 0.2, 0.5, 2)
    grid = rough_cumulants([0.9, 0.7], [[0.0], [0.5]])
    assert isinstance(grid, RoughCumulants) and grid.theta.shape == (2, 2)
    assert grid.a02[1, 0] == rough_cumulants(0.9, 0.5).a02


@pytest.mark.parametrize("kwargs,name", [
    ({"restitution": 0.0}, "restitution"), ({"restitution": 1.5}, "restitution"),
    ({"roughness": -1.2}, "roughness"), ({"roughness": "x"}, "roughness"),
    ({"inertia": 0.0}, "inertia"), ({"inertia": -1.0}, "inertia"), ({"dim": 4}, "dim"),
])
def test_bad_parameters_name_themselves(kwargs, name):
    args = {"restitution": 0.9, "roughness": 0.0, "inertia": None, "dim": 3, **kwargs}
    with pytest.raises(ParameterError, match=name) as info:
        rough_cumulants(**args)
    assert "\n" not in str(info.value)
    with pytest.raises(ParameterError):
        rough_production_rates([0.9, 0.8], 0.0)
