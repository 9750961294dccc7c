"""Long DSMC validation runs (opt-in: ``pytest -m validate``), issue 5.

* a2, a3 at eps = 0.3, 0.5, 0.7, 0.9 with sigma(a2) <= 3e-4; for eps >= 0.7,
  where the paper finds theory and simulation in agreement, a2 within
  4 sigma + 0.002 of (eq:a3lin);
* the fast and reference backends agree on a2..a4 at eps = 0.5 at this precision;
* finite N: N = 1e4 and N = 1e6 agree within errors.
"""

import math

import pytest

from sonine.dsmc import simulate
from sonine.theory.predictions import a2_a3_closed_form

pytestmark = pytest.mark.validate


@pytest.mark.parametrize("eps", [0.3, 0.5, 0.7, 0.9])
def test_a2_a3_precision_and_theory(eps):
    r = simulate(eps, 3, 100_000, 1500, seed=101, histogram=False)
    assert r.coefficient_errors[2] <= 3e-4, r.coefficient_errors[2]
    assert r.majorant_exceedances == 0
    # blocks much longer than the autocorrelation time
    assert r.batch_length_cpp > 20 * r.tau_int[2]
    a2_th, a3_th = a2_a3_closed_form(eps)
    print(f"eps={eps}: a2={r.coefficients[2]:+.5f}+-{r.coefficient_errors[2]:.5f} (a3lin {float(a2_th):+.5f}), "
          f"a3={r.coefficients[3]:+.5f}+-{r.coefficient_errors[3]:.5f} (a3lin {float(a3_th):+.5f}), "
          f"tau_a2={r.tau_int[2]:.2f} cpp")
    if eps >= 0.7:
        assert abs(r.coefficients[2] - a2_th) < 4 * r.coefficient_errors[2] + 0.002


def test_fast_and_reference_agree_precisely():
    fast = simulate(0.5, 3, 100_000, 1500, seed=201, histogram=False)
    ref = simulate(0.5, 3, 100_000, 1000, seed=202, backend="reference", histogram=False)
    for k in (2, 3, 4):
        sigma = math.hypot(fast.coefficient_errors[k], ref.coefficient_errors[k])
        assert abs(fast.coefficients[k] - ref.coefficients[k]) < 4 * sigma, (k, fast.coefficients[k],
                                                                             ref.coefficients[k], sigma)


@pytest.mark.parametrize("dim", [3, 2])
def test_finite_n(dim):
    small = simulate(0.5, dim, 10_000, 10_000, seed=301, histogram=False)
    large = simulate(0.5, dim, 1_000_000, 100, seed=302, warmup_cpp=60, histogram=False)
    for k in (2, 3):
        sigma = math.hypot(small.coefficient_errors[k], large.coefficient_errors[k])
        assert abs(small.coefficients[k] - large.coefficients[k]) < 4 * sigma, (k, small.coefficients[k],
                                                                               large.coefficients[k], sigma)
