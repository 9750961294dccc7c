"""Validation tier of the driven states (opt-in: ``pytest -m validate``; minutes per case on one core).

White noise at eps = 0.2, 0.5, 0.8 (d = 3) and 0.5 (d = 2), each with sigma(a2) <= 1.5e-4,
against the white-noise a2-a3 theory (SPEC section 8) and the exact steady state, and the slope
of the c^(3/2) tail at eps = 0.5 against A; and the Fokker-Planck bath at gamma* = 1, 10
(eps = 0.5, d = 3) against its exact steady state.  ``python tests/validate/test_driven_validate.py``
runs the white-noise cases and prints their numbers as JSON.
"""

import json
import sys

import pytest

import sonine
from sonine.report.compute import TAIL_BIN_WIDTH, _merge_bins
from sonine.report.driven import _exact_window_slope, _maxwell_local_slope, tail_slope
from sonine.theory import a2_a3_linear, a2_a3_nonlinear, a2_linear, cooling_rate, tail_constant
from sonine.theory.boltzmann import solve_hcs

pytestmark = pytest.mark.validate

CASES = [(0.2, 3, 31), (0.5, 3, 32), (0.8, 3, 33), (0.5, 2, 34)]
N, CPP, WARMUP = 100_000, 800, 50
#: d = 2 needs more collisions for sigma(a2) <= 1.5e-4 (800 cpp gave 1.70e-4, 1300 cpp 1.13e-4)
CPP_BY_DIM = {3: CPP, 2: 1300}


def run_case(eps: float, dim: int, seed: int) -> dict:
    """One white-noise run and its comparison with the theories."""
    cpp = CPP_BY_DIM[dim]
    res = sonine.simulate(eps, dim, N, cpp, seed=seed, warmup_cpp=WARMUP, state="white-noise")
    l2, l3 = (float(x) for x in a2_a3_linear(eps, dim, "white-noise"))
    n2, n3 = (float(x) for x in a2_a3_nonlinear(eps, dim, "white-noise"))
    out = {"eps": eps, "dim": dim, "particles": N, "cpp": cpp, "seed": seed,
           "a2": float(res.coefficients[2]), "a2_err": float(res.coefficient_errors[2]),
           "a3": float(res.coefficients[3]), "a3_err": float(res.coefficient_errors[3]),
           "a2_linear": float(a2_linear(eps, dim, "white-noise")), "a2a3_a2": l2, "a2a3_a3": l3,
           "a2a3_nonlinear_a2": n2, "a2a3_nonlinear_a3": n3,
           "exceedances": res.majorant_exceedances, "temperature": res.drive["temperature_mean"],
           "collision_frequency": res.collision_frequency, "cpu_seconds": res.cpu_seconds}
    exact = solve_hcs(eps, dim, state="white-noise")[0]  # the exact steady state (sonine solve)
    out.update(exact_a2=exact.a(2), exact_a3=exact.a(3), exact_converged=exact.converged, exact_tail_A=exact.tail_A)
    edges, counts = _merge_bins(res.histogram_edges, res.histogram_counts[None, :], TAIL_BIN_WIDTH)
    fit = tail_slope(edges, counts, dim, 1.5)
    a_pred = float(tail_constant(eps, dim, mu2=cooling_rate(eps, dim, l2, l3)))
    exact_slope, _curve = _exact_window_slope(exact, fit, 1.5, dim)  # the same fit on the exact solution
    out.update(tail_slope=fit["slope"], tail_slope_err=fit["slope_err"], tail_c_lo=fit["c_lo"],
               tail_exact_slope=exact_slope,
               tail_c_hi=fit["c_hi"], tail_A=a_pred,
               tail_maxwell_slope=_maxwell_local_slope(fit["c_lo"], fit["c_hi"], 1.5))
    return out


@pytest.fixture(scope="module", params=CASES, ids=[f"eps{e}-d{d}" for e, d, _ in CASES])
def case(request):
    return run_case(*request.param)


def test_white_noise_a2_a3_against_the_theory(case):
    assert case["a2_err"] <= 1.5e-4
    assert case["exceedances"] == 0
    assert abs(case["temperature"] - 1.0) < 2e-3  # the noise was set for T = 1 from the theory's mu2
    # the exact steady state at every eps; 2e-5 allows for the O(1/N) offset at N = 1e5 (|B| <= 2)
    assert case["exact_converged"]
    assert abs(case["a2"] - case["exact_a2"]) <= 4 * case["a2_err"] + 2e-5
    assert abs(case["a3"] - case["exact_a3"]) <= 4 * case["a3_err"] + 2e-5
    if case["eps"] >= 0.5:  # where the Sonine theories are expected to hold (at 0.2 the numbers are reported)
        assert abs(case["a2"] - case["a2a3_a2"]) <= 4 * case["a2_err"] + 5e-4
        assert abs(case["a3"] - case["a2a3_a3"]) <= 4 * case["a3_err"] + 5e-4


def test_tail_slope_at_05_against_A(case):
    if case["eps"] != 0.5 or case["dim"] != 3:
        pytest.skip("the tail slope is checked at eps = 0.5, d = 3")
    slope, a = case["tail_slope"], case["tail_A"]
    # overpopulated against the Maxwellian over the same window, and within 15 % of -A
    assert slope > case["tail_maxwell_slope"]
    assert abs(slope / -a - 1) <= 0.15
    # and the same fit on the exact steady state (same bins, shells and weights) within 4 sigma
    assert abs(slope - case["tail_exact_slope"]) <= 4 * case["tail_slope_err"]


if __name__ == "__main__":
    json.dump([run_case(*c) for c in CASES], sys.stdout, indent=1, default=float)
    print()


@pytest.mark.parametrize("friction, seed", [(1.0, 41), (10.0, 42)])
def test_bath_against_the_exact_steady_state(friction, seed):
    """DSMC of the Fokker-Planck bath (eps = 0.5, d = 3) against the exact solution at the run's own
    reduced friction (gamma / nu0 at the measured T): a2, a3 within 4 sigma + 2e-5 (the O(1/N) allowance)."""
    res = sonine.simulate(0.5, 3, N, CPP, seed=seed, warmup_cpp=WARMUP, state="fokker-planck", friction=friction)
    exact = solve_hcs(0.5, 3, state="fokker-planck", friction=res.drive["friction_effective"])[0]
    assert exact.converged and res.majorant_exceedances == 0
    assert res.coefficient_errors[2] <= 1.5e-4
    for k in (2, 3):
        assert abs(res.coefficients[k] - exact.a(k)) <= 4 * res.coefficient_errors[k] + 2e-5, k
