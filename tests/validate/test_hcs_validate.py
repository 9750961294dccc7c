"""Validation tier of the exact HCS solver: the full paper grid and both paths (slow, opt-in)."""

import numpy as np
import pytest

from sonine.cache import solve_cached
from sonine.theory.boltzmann import DEFAULT_TOLERANCE, solve_hcs_weak

pytestmark = pytest.mark.validate

PAPER_GRID = np.round(np.arange(0.1, 1.0001, 0.01), 2)


@pytest.mark.parametrize("dim", [3, 2])
def test_full_grid_meets_the_refinement_tolerance(dim, tmp_path):
    sols = solve_cached(PAPER_GRID, dim, directory=tmp_path)
    for sol in sols:
        assert sol.converged, (sol.eps, sol.message)
        assert sol.refinement_change <= DEFAULT_TOLERANCE[dim]
        assert abs(sol.moments[0] - 1) < 1e-12 and abs(sol.moments[2] - dim / 2) < 1e-12


@pytest.mark.parametrize("dim", [3, 2])
@pytest.mark.parametrize("eps", [0.1, 0.5, 0.9])
def test_two_paths_agree(dim, eps, tmp_path):
    strong = solve_cached([eps], dim, directory=tmp_path)[0]
    # path 2 at its default resolution (weak_resolution), started from the Maxwellian, so that the
    # agreement is not inherited from path 1's solution
    weak = solve_hcs_weak(eps, dim, start=None)
    assert weak["converged"]
    assert abs(weak["coefficients"][2] - strong.coefficients[2]) < DEFAULT_TOLERANCE[dim]
