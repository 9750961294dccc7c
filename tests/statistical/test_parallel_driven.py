"""The driven states on the parallel backend against the fast noise kernels: the same steady state.

White noise at eps = 0.2, 0.5, 0.9 (d = 3) and the Fokker-Planck bath at gamma* = 1 (eps = 0.5, and d = 2):
a_k within 3 sigma of the noise kernels' at the same N, sigma from both runs' batch means, for the k whose
one-run error the engine trusts at the run's size (a_2, a_3 at N = 4000 and 600 cpp; a_2..a_6 at
N x cpp = 1.6e8, ``validate``), and the measured temperature within 3 sigma.  Each test also checks that
a_2 is resolved (the comparison has teeth).
"""

import math

import numpy as np
import pytest

import sonine


def _pair(eps, state, n, cpp, seed, dim=3, friction=None):
    kw = dict(seed=seed, warmup_cpp=20, state=state, friction=friction)
    par = sonine.simulate(eps, dim, n, cpp, backend="parallel", **kw)
    fast = sonine.simulate(eps, dim, n, cpp, backend="fast", **{**kw, "seed": seed + 1})
    assert par.backend == "parallel" and fast.backend == "noise"
    assert par.majorant_exceedances == 0
    return par, fast


def _assert_agree(par, fast, ks, teeth=5.0):
    a = np.array([par.coefficients[k] for k in ks])
    b = np.array([fast.coefficients[k] for k in ks])
    sigma = np.hypot([par.coefficient_errors[k] for k in ks], [fast.coefficient_errors[k] for k in ks])
    assert np.all(np.abs(a - b) < 3 * sigma), (a, b, sigma)
    assert abs(b[0]) > teeth * sigma[0]  # a_2 is resolved
    dt = math.hypot(par.drive["temperature_err"], fast.drive["temperature_err"])
    assert abs(par.drive["temperature_mean"] - fast.drive["temperature_mean"]) < 3 * dt


@pytest.mark.parametrize("eps", [0.2, 0.5, 0.9])
def test_white_noise_agrees_with_the_noise_kernels(eps):
    """N = 4000, 600 cpp: a_2 and a_3 within 3 sigma."""
    _assert_agree(*_pair(eps, "white-noise", 4000, 600, 700 + round(100 * eps)), [2, 3])


@pytest.mark.parametrize("dim", [3, 2])
def test_the_bath_agrees_with_the_noise_kernels(dim):
    """gamma* = 1, eps = 0.5, N = 4000, 600 cpp: a_2 and a_3 within 3 sigma."""
    _assert_agree(*_pair(0.5, "fokker-planck", 4000, 600, 760 + dim, dim=dim, friction=1.0), [2, 3])


@pytest.mark.validate
@pytest.mark.parametrize("eps", [0.2, 0.5, 0.9])
def test_white_noise_agrees_on_a2_to_a6(eps):
    """d = 3, N = 20000, 8000 cpp (N x cpp = 1.6e8): a_2..a_6 within 3 sigma."""
    _assert_agree(*_pair(eps, "white-noise", 20_000, 8000, 800 + round(100 * eps)), [2, 3, 4, 5, 6], teeth=10.0)
