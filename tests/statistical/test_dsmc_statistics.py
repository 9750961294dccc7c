"""Seeded statistical tests of the DSMC engine; every sigma is estimated from the runs (batch means)."""

import math

import numpy as np
import pytest
from scipy import stats

from sonine.dsmc import final_velocities, simulate
from sonine.analysis.distribution import distribution_from_histogram, histogram_moments
from sonine.theory.predictions import a2_a3_closed_form


@pytest.fixture(scope="module", params=[3, 2])
def elastic(request):
    d = request.param
    return simulate(1.0, d, 20_000, 400, seed=11, warmup_cpp=10)


def test_elastic_gas_stays_maxwellian(elastic):
    r = elastic
    for k in range(2, 7):
        assert abs(r.coefficients[k]) < 4 * r.coefficient_errors[k], (k, r.coefficients[k])
    assert r.majorant_exceedances == 0


def test_histogram_integrates_to_one_and_reproduces_the_moments(elastic):
    r = elastic
    samples = r.histogram_counts.sum() + r.histogram_overflow
    dist = distribution_from_histogram(r.histogram_edges, r.histogram_counts, r.dim, total=samples)
    assert dist.integral() + r.histogram_overflow / samples == pytest.approx(1.0, abs=1e-12)
    hm = histogram_moments(r.histogram_edges, r.histogram_counts, kmax=6)
    # moment errors from the same batches as the coefficients
    per_batch = r.batch_moments[:, : 7]
    err = per_batch.std(axis=0, ddof=1) / math.sqrt(r.batches)
    assert hm[1] == pytest.approx(r.dim / 2, rel=1e-5)
    for k in range(2, 7):
        assert abs(hm[k] - r.moments[k]) < err[k], (k, hm[k], r.moments[k], err[k])


def test_elastic_velocity_component_is_gaussian_ks():
    v = final_velocities(1.0, 3, 50_000, 20, seed=12)
    ks = stats.kstest(v[:, 0], "norm")  # T = 1, unit mass: each component is N(0, 1)
    assert ks.pvalue > 1e-3, ks


def test_elastic_speed_histogram_chi2_against_maxwell():
    """One snapshot (independent particles): binned speeds vs the Maxwell speed law, chi^2."""
    r = simulate(1.0, 3, 100_000, 1, seed=13, warmup_cpp=20)
    assert r.samples == 1
    edges = r.histogram_edges
    counts = r.histogram_counts
    group, nkeep = 5, 35  # coarse bins of 5 fine bins, up to c = 35 * 5 * dc, then the tail
    coarse = edges[: group * nkeep + 1 : group]
    obs = counts[: group * nkeep].reshape(nkeep, group).sum(axis=1).astype(float)
    obs = np.append(obs, counts[group * nkeep:].sum() + r.histogram_overflow)
    # c = v/sqrt(2T): P(c < x) for the Maxwellian is the chi distribution with 3 dof at x sqrt(2)
    cdf = stats.chi.cdf(coarse * math.sqrt(2.0), 3)
    expected = np.append(np.diff(cdf), 1 - cdf[-1]) * obs.sum()
    chi2 = np.sum((obs - expected) ** 2 / expected)
    assert stats.chi2.sf(chi2, obs.size - 1) > 1e-3, chi2


@pytest.mark.parametrize("dim", [3, 2])
def test_fast_and_reference_backends_agree(dim):
    fast = simulate(0.5, dim, 5_000, 2000, seed=21, warmup_cpp=50, backend="fast", histogram=False)
    ref = simulate(0.5, dim, 5_000, 800, seed=22, warmup_cpp=50, backend="reference", histogram=False)
    for k in (2, 3):
        sigma = math.hypot(fast.coefficient_errors[k], ref.coefficient_errors[k])
        assert abs(fast.coefficients[k] - ref.coefficients[k]) < 4 * sigma, (k, fast.coefficients[k],
                                                                             ref.coefficients[k], sigma)
    assert fast.acceptance_fraction > 1.5 * ref.acceptance_fraction


def test_a2_at_eps_09_matches_the_a2_a3_theory():
    """(eq:a3lin), d = 3: a2(0.9) = -0.0157 (SPEC section 6)."""
    r = simulate(0.9, 3, 10_000, 1000, seed=31, warmup_cpp=50, histogram=False)
    a2_theory, _ = a2_a3_closed_form(0.9)
    assert a2_theory == pytest.approx(-0.0157, abs=1e-4)
    assert abs(r.coefficients[2] - a2_theory) < 4 * r.coefficient_errors[2] + 0.002
    assert r.coefficient_errors[2] < 1e-3
