"""The exact HCS solver (sonine.theory.boltzmann): identities it was not built from, at reduced resolution."""

import math

import numpy as np
import pytest

from sonine._validate import ParameterError
from sonine.theory.collision import collisional_moment
from sonine.theory.boltzmann import (
    Resolution,
    solve_hcs,
    solve_hcs_weak,
    weak_collisional_moments,
)
from sonine.theory.hierarchy import solve_hierarchy
from sonine.theory.polynomials import sonine_polynomial

FAST = Resolution(nodes=60, radial=12, angular=8)


@pytest.fixture(scope="module", params=[3, pytest.param(2, marks=pytest.mark.validate)])
def solution(request):
    """A converged solution at eps = 0.5 (d = 2 needs 84 nodes and a slow 2-D weak kernel: validate tier)."""
    dim = request.param
    return solve_hcs(0.5, dim, resolution=Resolution.default(dim), refine=False, max_step=1.0)[0]


def test_eps_one_is_the_maxwellian():
    for dim in (2, 3):
        sol = solve_hcs(1.0, dim, resolution=FAST, refine=False)[0]
        assert sol.converged
        for p in range(2, 11):
            assert abs(sol.coefficients[p]) < 1e-10
        c = np.linspace(0.0, 6.0, 61)
        phi = np.exp(-c * c) / math.pi ** (dim / 2)
        assert np.max(np.abs(sol(c) / phi - 1)) < 1e-10
        assert sol.mu2 == 0.0


@pytest.mark.parametrize("dim, tol", [(3, 1e-10), (2, 1e-8)])
@pytest.mark.parametrize("eps", [0.5, 0.1])
def test_weak_kernel_reproduces_exact_mu_p_for_sonine_form(dim, tol, eps):
    a = [0.1, -0.05, 0.02]  # a2, a3, a4

    def f(c):
        x = c * c
        return np.exp(-x) / math.pi ** (dim / 2) * (1 + sum(ak * sonine_polynomial(k, x, dim)
                                                            for k, ak in zip((2, 3, 4), a)))

    mu = weak_collisional_moments(f, eps, dim, (2, 4, 6, 8), length=7.0, radial=12, panel=0.7, angular=10)
    exact = np.array([collisional_moment(p, a, eps, dim) for p in (2, 4, 6, 8)])
    assert np.max(np.abs(mu / exact - 1)) < tol


def test_whole_moment_hierarchy_holds_on_the_solution(solution):
    """d mu_p = p mu_2 <c^p>, p = 4..20, with mu_p from the weak kernel (not from the solver's gain)."""
    sol = solution
    tol = 1e-7 if sol.dim == 3 else 1e-6
    powers = np.arange(2, 22, 2)
    mu = weak_collisional_moments(sol, sol.eps, sol.dim, powers, length=sol.length, radial=12, panel=0.5,
                                  angular=10)
    mu2 = mu[0]
    assert abs(mu2 - sol.mu2) <= 1e-12 * mu2
    for p, mup in zip(powers[1:], mu[1:]):
        rhs = p * mu2 * sol.moments[p]
        assert abs(sol.dim * mup - rhs) <= tol * rhs, p


def test_mass_and_energy(solution):
    assert abs(solution.moments[0] - 1.0) < 1e-12
    assert abs(solution.moments[2] - solution.dim / 2) < 1e-12
    assert solution.converged
    # lambda of the scaling term and mu_2 of the weak kernel are independent estimates
    assert abs(solution.lam * solution.dim - solution.mu2) < 1e-7 * solution.mu2


def test_coefficients_are_moments_of_f(solution):
    """a_p from S_p directly equals a_p from the moments <c^2k> (eq:ckak)."""
    from sonine.theory.polynomials import coefficients_from_moments

    d = solution.dim
    mom = [solution.moments[2 * k] for k in range(0, 5)]
    a = coefficients_from_moments(np.array(mom), d)
    for p in range(2, 5):
        assert abs(a[p] - solution.coefficients[p]) < 1e-11


@pytest.mark.parametrize("dim", [3, 2])
def test_near_elastic_agrees_with_order_10_hierarchy(dim):
    eps = [0.99, 0.95]
    sols = solve_hcs(eps, dim, resolution=Resolution(nodes=40, radial=12, angular=8), refine=False)
    hier = solve_hierarchy(eps, dim, 10)
    for i, sol in enumerate(sols):
        assert sol.converged
        assert abs(sol.coefficients[2] - hier.coefficient(2)[i]) < 1e-6
        assert abs(sol.coefficients[3] - hier.coefficient(3)[i]) < 1e-6


def test_two_paths_agree_fast_instance():
    """Path 2 (weak Petrov-Galerkin) started from the Maxwellian, not from path 1's solution, reaches
    path 1's a2 at eps = 0.5, d = 3, both at reduced resolution, with its residual at round-off (the
    full-resolution check at 0.1, 0.5, 0.9 is in tests/validate)."""
    strong = solve_hcs(0.5, 3, resolution=FAST, refine=False, max_step=1.0)[0]
    weak = solve_hcs_weak(0.5, 3, Resolution(nodes=40, radial=12, angular=16, weight_cut=45.0))
    assert weak["converged"]
    assert weak["residual"] < 1e-12
    assert abs(weak["coefficients"][2] - strong.coefficients[2]) < 1e-7


def test_two_paths_agree_fast_instance_d2():
    """d = 2: path 2 started from the Maxwellian, not from path 1's solution, reaches path 1's a2
    at eps = 0.5 (path 2 at reduced resolution), with its residual at round-off."""
    strong = solve_hcs(0.5, 2, resolution=Resolution.default(2), refine=False, max_step=1.0)[0]
    weak = solve_hcs_weak(0.5, 2, Resolution(nodes=40, radial=10, angular=8, weight_cut=45.0))
    assert weak["converged"]
    assert weak["residual"] < 1e-12
    assert abs(weak["coefficients"][2] - strong.coefficients[2]) < 1e-6


def test_refinement_change_is_reported_and_bounds_the_flag():
    sol = solve_hcs(0.8, 3, resolution=Resolution(nodes=40, radial=12, angular=8), tolerance=1e-14)[0]
    assert sol.refinement_change > 0
    assert not sol.converged  # 1e-14 cannot be met: the solution is marked, not silently returned
    assert "refinement" in sol.message
    row = sol.as_dict()
    assert set(row) == {"eps", "dim", "a2", "a3", "a4", "a5", "a6", "a7", "a8", "a9", "a10", "mu2",
                        "tail_b", "tail_prefactor", "residual", "refinement_change", "converged", "seconds"}


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.5, float("nan")])
def test_bad_restitution(bad):
    with pytest.raises(ParameterError):
        solve_hcs(bad, 3)


def test_bad_dimension():
    with pytest.raises(ParameterError):
        solve_hcs(0.5, 4)


def test_the_restitution_enters_the_operator_through_k_alone():
    """k = (1 + eps)/2 is derived once (restitution_factor) and handed to every kernel."""
    from sonine.theory.boltzmann import CollisionOperator, restitution_factor

    assert restitution_factor(0.5) == 0.75 and restitution_factor(1.0) == 1.0
    op = CollisionOperator(0.5, 3, Resolution(nodes=16, radial=6, angular=6))
    assert op.k == restitution_factor(0.5)


def test_the_old_import_path_warns_and_serves_the_same_objects():
    import sonine.theory.boltzmann as new
    import sonine.theory.hcs as old

    for name in ("solve_hcs", "solve_hcs_weak", "HCSSolution", "Resolution", "DEFAULT_TOLERANCE",
                 "scaling_terms", "weak_collisional_moments"):
        vars(old).pop(name, None)  # served once already: ask again
        with pytest.warns(DeprecationWarning, match="sonine.theory.boltzmann"):
            value = getattr(old, name)
        assert value is getattr(new, name)
    with pytest.raises(AttributeError):
        old.no_such_name
