"""The named predictions against the paper's closed forms and SPEC section 6."""

import json

import numpy as np
import pytest

from sonine._validate import ParameterError
from sonine.theory.collision import collision_prefactor
from sonine.theory.hierarchy import hierarchy_residual, solve_hierarchy, solve_linearised
from sonine.theory.predictions import (
    TABLE_KEYS,
    a2_a3_closed_form,
    a2_a3_linear,
    a2_a3_nonlinear,
    a2_nonlinear,
    a2_van_noije_ernst,
    cooling_rate,
    nonlinear_a2_cubic,
    tail_exponent,
    tail_exponent_bp06,
    theory_table,
)

from test_collision import _corrected, _printed

GRID = np.round(np.linspace(0.0, 1.0, 101), 2)


def _within_printed_digits(value, printed: str) -> bool:
    """True if ``value`` rounds to the printed decimal ``printed`` (half a unit in its last place)."""
    decimals = len(printed.split(".")[1])
    return abs(value - float(printed)) <= 0.5 * 10.0**-decimals


# SPEC section 6, d = 3: eps -> (vNE, non-linear a2, a2 (a3lin), a3 (a3lin), b Maxwell)
SPEC_TABLE = {
    0.1: ("0.1774", "0.189", "0.1147", "-0.1119", "3.80"),
    0.5: ("0.0525", "0.0530", "0.0450", "-0.0177", "5.01"),
    0.9: ("-0.0146", "-0.0146", "-0.0157", "-0.0039", "19.79"),
}


@pytest.mark.parametrize("eps", sorted(SPEC_TABLE))
def test_spec_reference_values_d3(eps):
    vne, nl, a2, a3, b = SPEC_TABLE[eps]
    lin2, lin3 = a2_a3_linear(eps, 3)
    assert _within_printed_digits(a2_van_noije_ernst(eps, 3), vne)
    assert _within_printed_digits(a2_nonlinear(eps, 3), nl)
    assert _within_printed_digits(lin2, a2)
    assert _within_printed_digits(lin3, a3)
    assert _within_printed_digits(tail_exponent(eps, 3), b)
    row = theory_table([eps], 3)[0]
    assert _within_printed_digits(row["a2_bp06"], a2) and _within_printed_digits(row["tail_b"], b)


def test_nonlinear_a2_cubic_is_the_printed_one():
    e = GRID
    printed = np.stack(
        [
            90 * (e - 1),
            30 * e**3 - 30 * e**2 + 2001 * e - 1873,
            -1920 * e**3 + 1920 * e**2 - 1088 * e + 5184,
            -1024 * (2 * e**3 - 2 * e**2 - e + 1),
        ],
        axis=-1,
    )
    np.testing.assert_allclose(nonlinear_a2_cubic(e, 3), 3 * (1 + e[:, None]) / 2048 * printed, rtol=0, atol=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
def test_nonlinear_a2_is_the_physical_root(dim):
    e = GRID
    a = a2_nonlinear(e, dim)
    c3, c2, c1, c0 = np.moveaxis(nonlinear_a2_cubic(e, dim), -1, 0)
    assert np.max(np.abs(((c3 * a + c2) * a + c1) * a + c0)) < 1e-12
    assert a[-1] == 0.0  # exactly, at eps = 1
    assert np.max(np.abs(np.diff(a))) < 0.01  # continuous on a grid of 0.01
    near_one = e >= 0.9
    assert np.all(np.abs(a[near_one]) <= 0.5 * (1 - e[near_one]))  # -> 0 as eps -> 1
    # it is the root next to the linear one: within 2 % of van Noije-Ernst for eps >= 0.5 in d = 3
    if dim == 3:
        mask = (e >= 0.5) & (e < 1) & (np.abs(e - 1 / np.sqrt(2)) > 0.02)
        vne = a2_van_noije_ernst(e, 3)
        assert np.all(np.abs(a[mask] - vne[mask]) <= 0.02 * np.abs(vne[mask]))


def test_closed_form_a3lin_equals_the_general_d_solution():
    a2, a3 = a2_a3_linear(GRID, 3)
    c2, c3 = a2_a3_closed_form(GRID)
    np.testing.assert_allclose(a2, c2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a3, c3, rtol=0, atol=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
def test_van_noije_ernst_is_the_linearised_order_two(dim):
    np.testing.assert_allclose(
        a2_van_noije_ernst(GRID, dim), solve_linearised(GRID, dim, 2)[:, 0], rtol=0, atol=1e-13
    )


def _linear_a2_a3(coeffs, e, d):
    """The 2x2 system of (eq:mu4lin) + (eq:c4c6) + (eq:mu2mup), linearised, from given T's and D's."""
    n4, n6, q = d * (d + 2) / 4, d * (d + 2) * (d + 4) / 8, 1 - e**2
    A = np.array([
        [d * coeffs["T2"] - 4 * q * n4 * (1 + 3 / 16), d * coeffs["T3"] - 4 * q * n4 / 64],
        [d * coeffs["D2"] - 6 * q * n6 * (3 + 3 / 16), d * coeffs["D3"] - 6 * q * n6 * (-1 + 1 / 64)],
    ])
    b = np.array([4 * q * n4 - d * coeffs["T1"], 6 * q * n6 - d * coeffs["D1"]])
    return np.linalg.solve(A, b), np.linalg.det(A)


def test_printed_coefficients_give_the_wrong_a3():
    e = 0.5
    printed = _printed(np.array(e), 3)
    corrected = {**printed, **_corrected(np.array(e), 3)}
    (_a2, a3_printed), _ = _linear_a2_a3(printed, e, 3)
    (b2, b3), _ = _linear_a2_a3(corrected, e, 3)
    assert round(a3_printed, 3) == -0.175  # SPEC section 6
    lin2, lin3 = a2_a3_linear(e, 3)
    assert abs(b2 - lin2) < 1e-12 and abs(b3 - lin3) < 1e-12
    assert round(float(lin3), 4) == -0.0177
    # in d = 2 the printed system is singular near eps = 0.17 and 0.99; the corrected one nowhere
    es = np.linspace(0.01, 0.999, 400)
    det_printed = np.array([_linear_a2_a3(_printed(np.array(x), 2), x, 2)[1] for x in es])
    det_fixed = np.array(
        [_linear_a2_a3({**_printed(np.array(x), 2), **_corrected(np.array(x), 2)}, x, 2)[1] for x in es]
    )
    poles = es[1:][np.diff(np.sign(det_printed)) != 0]
    assert poles.size == 2 and abs(poles[0] - 0.17) < 0.01 and abs(poles[1] - 0.99) < 0.005
    assert np.all(np.diff(np.sign(det_fixed)) == 0)
    a2d, a3d = a2_a3_linear(es, 2)
    assert np.all(np.isfinite(a2d)) and np.max(np.abs(a3d)) < 0.3


@pytest.mark.parametrize("dim", [2, 3])
def test_nonlinear_a2_a3(dim):
    e = GRID[1:]
    n2, n3 = a2_a3_nonlinear(e, dim)
    assert np.all(np.isfinite(n2)) and np.all(np.isfinite(n3))
    res = hierarchy_residual(np.stack([n2, n3], axis=-1), e, dim)
    assert np.max(np.abs(res)) < 1e-10
    assert n2[-1] == 0.0 and n3[-1] == 0.0
    sol = solve_hierarchy(e, dim, 3)
    np.testing.assert_allclose(sol.coefficients, np.stack([n2, n3], axis=-1), atol=1e-11)
    if dim == 3:  # SPEC section 6: a3 moves by ~0.01 at eps = 0.1 and by < 2e-4 for eps >= 0.6
        l2, l3 = a2_a3_linear(e, 3)
        assert 0.005 < abs(n3[0] - l3[0]) < 0.02
        assert np.max(np.abs((n3 - l3)[e >= 0.6])) < 2e-4


@pytest.mark.parametrize("dim", [2, 3])
def test_tail_exponent_and_cooling_rate(dim):
    e = GRID
    kd = collision_prefactor(dim)
    np.testing.assert_allclose(cooling_rate(e, dim), kd * (1 - e**2), rtol=1e-15)
    np.testing.assert_allclose(cooling_rate(0.3, dim, 0.1, -0.05), kd * 0.91 * (1 + 0.3 / 16 - 0.05 / 64))
    # the quadratic form agrees with the linear one to first order
    small = 1e-4
    diff = cooling_rate(0.3, dim, small, small, quadratic=True) - cooling_rate(0.3, dim, small, small)
    assert abs(diff) < 10 * small**2
    b = tail_exponent(e, dim)
    assert np.isinf(b[-1])
    if dim == 3:
        np.testing.assert_allclose(b[:-1], 3 * np.pi / (np.sqrt(2 * np.pi) * (1 - e[:-1] ** 2)), rtol=1e-14)
    b2, b3 = a2_a3_linear(e[:-1], dim)
    np.testing.assert_allclose(
        tail_exponent_bp06(e[:-1], dim), tail_exponent(e[:-1], dim, mu2=cooling_rate(e[:-1], dim, b2, b3)),
        rtol=1e-15,
    )
    assert np.isinf(tail_exponent_bp06(1.0, dim))


@pytest.mark.parametrize("dim", [2, 3])
def test_theory_table(dim):
    rows = theory_table(np.round(np.arange(0.1, 1.0001, 0.01), 2), dim)
    assert len(rows) == 91
    assert all(tuple(row) == TABLE_KEYS for row in rows)
    last = rows[-1]
    assert last["eps"] == 1.0 and last["tail_b"] is None
    for key in TABLE_KEYS[2:-1]:
        assert last[key] == 0.0, key
    json.dumps(rows, allow_nan=False)
    row = rows[40]
    a2, a3 = a2_a3_linear(row["eps"], dim)
    assert row["a2_bp06"] == pytest.approx(float(a2), abs=1e-15)
    assert row["mu2"] == pytest.approx(float(cooling_rate(row["eps"], dim, a2, a3)), rel=1e-15)
    with_order = theory_table([0.2, 0.6, 1.0], dim, order=4)
    keys = [k for k in with_order[0] if k not in TABLE_KEYS]
    assert keys == ["a2_order_4", "a3_order_4", "a4_order_4"]
    assert [with_order[-1][k] for k in keys] == [0.0, 0.0, 0.0]


def test_bad_input():
    for bad in (0.0, 1.5, np.nan):
        with pytest.raises(ParameterError):
            theory_table([bad], 3)
    with pytest.raises(ParameterError):
        a2_van_noije_ernst(0.5, 4)
    with pytest.raises(ParameterError):
        theory_table([0.5], 3, order=11)
