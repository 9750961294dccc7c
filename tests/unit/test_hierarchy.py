"""The Sonine hierarchy truncated at order k0 (eq:mu2mup with the exact mu_p)."""

import numpy as np
import pytest

from sonine._validate import ParameterError
from sonine.theory.collision import collision_prefactor, collisional_moment
from sonine.theory.hierarchy import (
    hierarchy_jacobian,
    hierarchy_residual,
    solve_hierarchies,
    solve_hierarchy,
    solve_linearised,
)
from sonine.theory.polynomials import maxwell_moment, moments_from_coefficients
from sonine.theory.predictions import a2_a3_closed_form, a2_nonlinear

PAPER_GRID = np.round(np.arange(0.1, 1.0001, 0.01), 2)


@pytest.fixture(scope="module", params=[2, 3])
def all_orders(request):
    dim = request.param
    return dim, solve_hierarchies(PAPER_GRID, dim, 10)


def _independent_residual(a, eps, dim):
    """[d mu_p - p mu_2 <c^p>] / (p K_d <c^p>_Maxwell) from collisional_moment and the moment map."""
    k0 = a.size + 1
    full = np.concatenate([[1.0, 0.0], a])
    moments = moments_from_coefficients(full, dim, kmax=k0)
    mu2 = collisional_moment(2, a, eps, dim)
    out = []
    for m in range(2, k0 + 1):
        p = 2 * m
        lhs = dim * collisional_moment(p, a, eps, dim) - p * mu2 * moments[m]
        out.append(lhs / (p * collision_prefactor(dim) * maxwell_moment(m, dim)))
    return np.array(out)


def test_order_two_is_the_nonlinear_a2_cubic(all_orders):
    dim, sols = all_orders
    sol = sols[2]
    assert sol.valid.all() and sol.reason is None
    np.testing.assert_allclose(sol.coefficient(2), a2_nonlinear(PAPER_GRID, dim), rtol=0, atol=1e-12)


def test_linearised_order_three_is_eq_a3lin():
    sol = solve_hierarchy(PAPER_GRID, 3, 3, linearised=True)
    a2, a3 = a2_a3_closed_form(PAPER_GRID)
    assert sol.linearised and sol.valid.all()
    np.testing.assert_allclose(sol.coefficient(2), a2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sol.coefficient(3), a3, rtol=0, atol=1e-12)
    assert np.max(sol.residual) < 1e-10


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("order", [2, 5, 10])
def test_linearised_any_order_solves_its_linear_system(order, dim):
    sol = solve_hierarchy(PAPER_GRID, dim, order, linearised=True)
    assert sol.valid.all() and np.max(sol.residual) < 1e-10
    assert np.all(sol.coefficients[-1] == 0.0)


def test_every_returned_solution_has_a_small_residual(all_orders):
    dim, sols = all_orders
    for order, sol in sols.items():
        assert sol.order == order and sol.coefficients.shape == (PAPER_GRID.size, order - 1)
        valid = sol.valid
        assert valid.any()
        assert np.all(sol.residual[valid] < 1e-10)
        assert np.all(np.isnan(sol.coefficients[~valid]))
        # recomputed independently of the solver's internal system
        for i in np.flatnonzero(valid)[::15]:
            res = _independent_residual(sol.coefficients[i], PAPER_GRID[i], dim)
            assert np.max(np.abs(res)) < 1e-10, (order, PAPER_GRID[i])


def test_breakdown_is_reported_not_hidden(all_orders):
    dim, sols = all_orders
    broken = [k for k, s in sols.items() if s.reason is not None]
    # the even truncations fold at eps that grow with k0 (d = 3: k0 = 6, 8, 10; d = 2: also k0 = 4)
    assert broken == ([6, 8, 10] if dim == 3 else [4, 6, 8, 10])
    breaks = [sols[k].eps_break for k in broken]
    assert breaks == sorted(breaks)
    for k in broken:
        sol = sols[k]
        assert sol.reason == "fold"
        np.testing.assert_array_equal(sol.valid, PAPER_GRID >= sol.eps_break)
        # a fold (saddle-node): the Jacobian's smallest singular value vanishes like
        # sqrt(eps - eps_break) as the branch approaches its turning point
        near = solve_hierarchy(sol.eps_break + np.array([1e-4, 1e-6]), dim, k)
        assert near.valid.all()
        smin = [
            np.linalg.svd(hierarchy_jacobian(a, e, dim), compute_uv=False)[-1]
            for a, e in zip(near.coefficients, near.eps)
        ]
        assert 0.05 < smin[1] / smin[0] < 0.2
    for k in set(sols) - set(broken):
        assert sols[k].valid.all() and sols[k].eps_break is None


@pytest.mark.parametrize("dim", [2, 3])
def test_coefficients_vanish_linearly_at_eps_one(dim):
    x = 10.0 ** -np.arange(2, 8)
    sols = solve_hierarchies(1 - x, dim, 10)
    for order in (2, 3, 7, 10):
        a = sols[order].coefficients
        ratio = a / x[:, None]  # -> -da/deps at eps = 1
        assert np.all(np.isfinite(ratio)) and np.max(np.abs(ratio)) < 1
        # a_k / (1 - eps) converges, with corrections O(1 - eps): the linearised solution
        # is the first-order term, and the difference is O((1 - eps)^2)
        lin = solve_linearised(1 - x, dim, order)
        second = np.max(np.abs(a - lin), axis=1) / x**2
        assert np.all(second < 1) and np.ptp(second[2:]) < 0.01 * max(second[-1], 1e-3)
        assert np.max(np.abs(np.diff(ratio, axis=0)) / x[:-1, None]) < 10


def test_solution_does_not_depend_on_the_requested_grid():
    alone = solve_hierarchy([0.5], 3, 7)
    grid = solve_hierarchy(PAPER_GRID, 3, 7)
    np.testing.assert_allclose(alone.coefficients[0], grid.coefficients[PAPER_GRID == 0.5][0], atol=1e-12)
    finer = solve_hierarchy([0.5], 3, 7, step=0.0025)
    np.testing.assert_allclose(finer.coefficients, alone.coefficients, atol=1e-12)
    unsorted = solve_hierarchy([0.9, 0.3, 1.0, 0.6], 3, 5)
    for i, e in enumerate(unsorted.eps):
        np.testing.assert_allclose(
            unsorted.coefficients[i], solve_hierarchy([e], 3, 5).coefficients[0], atol=1e-12
        )
    assert np.all(unsorted.coefficients[2] == 0.0)


@pytest.mark.parametrize("dim", [2, 3])
def test_analytic_jacobian(dim):
    rng = np.random.default_rng(np.random.SeedSequence(7))
    for order in (2, 4, 9):
        a = rng.uniform(-0.2, 0.2, order - 1)
        eps = 0.37
        jac = hierarchy_jacobian(a, eps, dim)
        h = 1e-6
        for j in range(order - 1):
            da = np.zeros_like(a)
            da[j] = h
            fd = (hierarchy_residual(a + da, eps, dim) - hierarchy_residual(a - da, eps, dim)) / (2 * h)
            np.testing.assert_allclose(jac[:, j], fd, atol=1e-7)


def test_bad_arguments():
    for order in (1, 11, 2.5, "x"):
        with pytest.raises(ParameterError):
            solve_hierarchy([0.5], 3, order)
    for eps in ([0.0], [1.2], [np.nan], []):
        with pytest.raises(ParameterError):
            solve_hierarchy(eps, 3, 3)
    with pytest.raises(ParameterError):
        solve_hierarchy([0.5], 4, 3)
    with pytest.raises(ParameterError):
        solve_hierarchy([0.5], 3, 4).coefficient(5)
