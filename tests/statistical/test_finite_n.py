"""The elastic N-particle DSMC samples the microcanonical shell exactly, finite N included.

With elastic collisions the process conserves energy and (zero) momentum, and the
hard-sphere kernel |g.e| is symmetric under the collision map, so the stationary
law of the process in time is uniform on the shell {sum v = 0, sum v^2 = const}.  A
particle's reduced c^2 is then D/2 times a Beta(d/2, (D-d)/2) variate with D = d (N - 1), so

    <c^{2k}> / <c^{2k}>_Maxwell = prod_{j<k} D / (D + 2j),   e.g. a2 = -2 / (D + 2).

The DSMC's snapshots are taken every fixed number of collisions, so they sample the jump
chain, whose stationary law is that shell weighted by the total collision rate,
Lambda = sum_{i<j} |v_i - v_j|: <X>_chain = <Lambda X>_shell / <Lambda>_shell.  The weight
moves a_k by O(1/N) too (at N = 20, d = 3: -0.0014 in a2, about 4 % of the offset; d = 2:
-0.0025), computed here as a Monte Carlo over the shell of the difference between the two
averages (its error is a few 1e-6, far below the DSMC's).

This is the O(1/N) finite-size offset every DSMC estimate of a_k carries; at
N = 20 it is 30 sigma of these runs, so the test sees both the physics and any
bias of the pair selection at small N.
"""

import functools

import numpy as np
import pytest

import sonine
from sonine.theory.polynomials import coefficients_from_moments, maxwell_moment


def microcanonical_coefficients(particles: int, dim: int, kmax: int = 6) -> np.ndarray:
    D = dim * (particles - 1)
    reduced = np.array([np.prod([D / (D + 2 * j) for j in range(k)]) for k in range(kmax + 1)])
    return coefficients_from_moments(reduced * maxwell_moment(np.arange(kmax + 1), dim), dim)


@functools.lru_cache(maxsize=None)
def collision_weighted_shift(particles: int, dim: int, samples: int = 200_000, seed: int = 9, kmax: int = 4,
                             blocks: int = 20):
    """<a_k>_chain - <a_k>_shell, k = 0..kmax, and its error: the shell sampled as N Gaussian vectors with the
    mean removed and the energy fixed, each configuration weighted by Lambda = sum_{i<j} |v_i - v_j|; the
    difference of the two estimates from the same configurations, its error from ``blocks`` blocks."""
    rng = np.random.default_rng(seed)
    iu = np.triu_indices(particles, 1)
    shifts = []
    for _ in range(blocks):
        v = rng.standard_normal((samples // blocks, particles, dim))
        v -= v.mean(axis=1, keepdims=True)
        v *= np.sqrt(particles / (v * v).sum(axis=(1, 2)))[:, None, None]  # <v^2> = 1 per particle
        weight = np.linalg.norm(v[:, iu[0]] - v[:, iu[1]], axis=2).sum(axis=1)
        c2 = (v * v).sum(axis=2) * (dim / 2.0)  # reduced c^2, <c^2> = d/2
        moments = np.stack([(c2**k).mean(axis=1) for k in range(kmax + 1)], axis=1)
        chain = coefficients_from_moments(weight @ moments / weight.sum(), dim)
        shifts.append(chain - coefficients_from_moments(moments.mean(axis=0), dim))
    shifts = np.array(shifts)
    return shifts.mean(axis=0), shifts.std(axis=0, ddof=1) / np.sqrt(blocks)


def test_the_collision_rate_weight_moves_a2_by_a_few_percent_of_the_offset():
    for dim in (3, 2):
        shift, err = collision_weighted_shift(20, dim)
        offset = microcanonical_coefficients(20, dim)[2]
        # at a fixed energy an even spread (small c^4) has the larger total rate sum |g_ij|: a2 falls
        assert shift[2] < -20 * err[2]
        assert 0.02 < shift[2] / offset < 0.08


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
    shift, shift_err = collision_weighted_shift(n, dim)
    exact = microcanonical_coefficients(n, dim)[2:5] + shift[2:5]
    z = (r.coefficients[2:5] - exact) / np.hypot(r.coefficient_errors[2:5], shift_err[2:5])
    assert np.all(np.abs(z) < 4), z
    assert np.all(shift_err[2:5] < 0.05 * r.coefficient_errors[2:5])  # the weight's Monte Carlo error is negligible
    # the offset itself is resolved: a2 differs from the Maxwellian value 0
    assert abs(r.coefficients[2]) > 5 * r.coefficient_errors[2]
