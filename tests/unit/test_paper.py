"""The paper's statistical power: the paper-equivalent errors and the scales of `sonine paper`."""

import numpy as np
import pytest

from sonine.paper import SCALES
from sonine.stats.power import (
    PAPER_PARTICLES,
    PAPER_SNAPSHOTS,
    paper_equivalent_errors,
    paper_power,
)
from sonine.theory.polynomials import coefficients_from_moments, maxwell_moment


def _snapshot_coefficients(v):
    """a_2..a_5 of each snapshot (rows of v: snapshots x particles x d), T from the snapshot (eq:ckT)."""
    d = v.shape[-1]
    v2 = np.sum(v * v, axis=-1)
    T = v2.mean(axis=1, keepdims=True) / d
    u = v2 / (2 * T)
    m = np.stack([np.mean(u**j, axis=1) for j in range(6)], axis=-1)
    return coefficients_from_moments(m, d)[:, 2:6]


@pytest.mark.parametrize("mixture", [False, True])
def test_paper_errors_match_the_spread_of_snapshot_estimates(mixture):
    """sqrt(Var IF_k / n) is the standard deviation of a2, a3 over snapshots of n particles (4 sigma).

    Higher k converge to the first-order formula only slowly in n (the c^{4k} tails), so the
    test stops at a3; test_maxwell_value_is_the_sonine_norm pins the formula itself.
    """
    rng = np.random.default_rng(20061)
    snapshots, n, d = 1500, 2000, 3
    v = rng.standard_normal((snapshots, n, d))
    if mixture:  # a non-Maxwellian isotropic law: Gaussian with a random scale
        v *= rng.choice([0.8, 1.25], size=(snapshots, n, 1))
    estimates = _snapshot_coefficients(v)
    # moments of the law itself, from a large independent sample
    big = rng.standard_normal((4_000_000, d))
    if mixture:
        big *= rng.choice([0.8, 1.25], size=(big.shape[0], 1))
    u = np.sum(big**2, axis=1)
    u /= u.mean() / (d / 2)
    m = np.array([np.mean(u**j) for j in range(11)])
    predicted = paper_equivalent_errors(m, d)[:2] * np.sqrt(PAPER_PARTICLES * PAPER_SNAPSHOTS / n)
    est = estimates[:, :2]
    observed = est.std(axis=0, ddof=1)
    # relative standard error of a standard deviation, from the estimates' own kurtosis
    z = (est - est.mean(axis=0)) / observed
    kurtosis = np.mean(z**4, axis=0)
    rel_sigma = np.sqrt((kurtosis - 1) / (4 * (snapshots - 1)))
    np.testing.assert_array_less(np.abs(observed / predicted - 1), 4 * rel_sigma)


def test_maxwell_value_is_the_sonine_norm():
    """For the Maxwellian Var IF_2 = Var(c^4/M2 - 2 c^2/M1) = 8/15 in d = 3."""
    m = maxwell_moment(np.arange(11), 3)
    assert paper_equivalent_errors(m, 3)[0] == pytest.approx(np.sqrt(8 / 15 / 1.6e9), rel=1e-12)


def test_histogram_route_agrees_with_the_moment_route():
    """paper_power's bin-wise variance equals the exact moment formula up to binning error."""
    rng = np.random.default_rng(5)
    d = 3
    c = np.sqrt(np.sum(rng.standard_normal((2_000_000, d)) ** 2, axis=1) / 2)
    edges = np.linspace(0, 10, 401)
    counts = np.histogram(c, edges)[0][None, :]
    u = c * c / np.mean(c * c) * (d / 2)
    m = np.array([np.mean(u**j) for j in range(11)])  # this sample's own moments: only binning differs
    a = coefficients_from_moments(m, d)
    row = {"eps": 1.0, **{f"a{k}": a[k] for k in range(2, 11)},
           **{f"a{k}_err": 1e-5 for k in range(2, 7)}, **{f"a{k}_err_batch": 2e-5 for k in range(2, 7)}}
    power = paper_power([row], {1.0: (edges, counts)}, d)[0]
    exact = paper_equivalent_errors(m, d)
    for k in range(2, 6):
        assert power[f"paper_err_a{k}"] == pytest.approx(exact[k - 2], rel=0.01)
    assert power["ratio_a2"] == pytest.approx(1e-5 / power["paper_err_a2"])
    assert power["ratio_batch_a2"] == pytest.approx(2e-5 / power["paper_err_a2"])
    assert power["at_least_paper"] == all(power[f"ratio_batch_a{k}"] <= 1 for k in range(2, 7))


def test_scales_cover_the_paper_grid():
    for scale in SCALES.values():
        assert scale.eps == "0.1:1.0:0.01" and scale.dim == 3 and scale.replicas >= 2
    full = SCALES["full"]
    # the paper's 1.6e9 independent velocities per eps, allowing 2 tau_int = 5.2 cpp per snapshot
    assert full.particles * full.collisions_per_particle * full.replicas >= 1.6e9 * 5.2
