"""The elastic N-particle DSMC samples the microcanonical shell exactly, finite N included.

With elastic collisions the process conserves energy and (zero) momentum, and the
hard-sphere kernel |g.e| is symmetric under the collision map, so the stationary
law is uniform on the shell {sum v = 0, sum v^2 = const}.  A particle's reduced
c^2 is then D/2 times a Beta(d/2, (D-d)/2) variate with D = d (N - 1), so

    <c^{2k}> / <c^{2k}>_Maxwell = prod_{j<k} D / (D + 2j),   e.g. a2 = -2 / (D + 2).

This is the O(1/N) finite-size offset every DSMC estimate of a_k carries; at
N = 20 it is 30 sigma of these runs, so the test sees both the physics and any
bias of the pair selection at small N.
"""

import numpy as np
import pytest

import sonine
from sonine.theory.polynomials import coefficients_from_moments, maxwell_moment


def microcanonical_coefficients(particles: int, dim: int, kmax: int = 6) -> np.ndarray:
    D = dim * (particles - 1)
    reduced = np.array([np.prod([D / (D + 2 * j) for j in range(k)]) for k in range(kmax + 1)])
    return coefficients_from_moments(reduced * maxwell_moment(np.arange(kmax + 1), dim), dim)


def test_microcanonical_formula_limits():
    a = microcanonical_coefficients(20, 3)
    assert a[2] == pytest.approx(-2 / 59)
    big = microcanonical_coefficients(10**7, 3)
    assert np.all(np.abs(big[2:]) < 1e-6)  # the Maxwellian as N -> infinity


@pytest.mark.parametrize("backend", ["fast", "reference"])
@pytest.mark.parametrize("dim", [2, 3])
def test_elastic_small_n_is_microcanonical(dim, backend):
    n = 20
    r = sonine.simulate(restitution=1.0, dim=dim, particles=n, collisions_per_particle=40_000,
                        seed=2024, backend=backend, warmup_cpp=50)
    exact = microcanonical_coefficients(n, dim)
    z = (r.coefficients[2:5] - exact[2:5]) / r.coefficient_errors[2:5]
    assert np.all(np.abs(z) < 4), z
    # the offset itself is resolved: a2 differs from the Maxwellian value 0
    assert abs(r.coefficients[2]) > 5 * r.coefficient_errors[2]
