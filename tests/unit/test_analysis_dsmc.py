"""The analysis on real DSMC output: normalisation with the overflow, the elastic gas is Maxwellian
(chi^2 of f~/phi), and the histogram reproduces the measured moments within their errors."""

import numpy as np
import pytest

from sonine.analysis.distribution import chi2_against, distribution_from_histogram, histogram_moments, rebin
from sonine.dsmc import simulate


@pytest.mark.parametrize("dim", [2, 3])
def test_elastic_gas_histogram_is_maxwellian(dim):
    # one snapshot per run after a short elastic warm-up: the N speeds of a snapshot are
    # (up to the fixed total energy, an O(1/N) constraint) independent, so Pearson chi^2 applies
    counts, overflow, total = 0, 0, 0
    for seed in range(6):
        r = simulate(1.0, dim, 10_000, collisions_per_particle=1.0, warmup_cpp=5.0, seed=100 + seed)
        assert r.samples == 1
        counts = counts + r.histogram_counts
        overflow += r.histogram_overflow
        total += r.particles * r.samples
    assert counts.sum() + overflow == total
    edges, merged = rebin(r.histogram_edges, counts, 5)
    dist = distribution_from_histogram(edges, merged, dim, total=total)
    assert dist.integral() == pytest.approx(1.0 - overflow / total, abs=1e-12)
    chi2, dof, p = chi2_against(dist)
    assert dof >= 20
    assert p > 1e-3, (chi2, dof)


def test_histogram_reproduces_the_measured_moments():
    r = simulate(0.5, 3, 4_000, collisions_per_particle=200.0, warmup_cpp=20.0, seed=7)
    edges, counts = r.histogram_edges, r.histogram_counts
    assert r.histogram_overflow == 0
    hist = histogram_moments(edges, counts, 3, kmax=6)[1:]
    # statistical error of the run's moments from its batch means
    bm = np.asarray(r.batch_moments)
    sigma = bm[:, 1:7].std(axis=0, ddof=1) / np.sqrt(bm.shape[0])
    # discretisation error of the shell averages, O(dc^2): Richardson estimate from doubled bins
    coarse = histogram_moments(*rebin(edges, counts, 2), 3, kmax=6)[1:]
    discretisation = np.abs(coarse - hist) / 3.0
    measured = np.asarray(r.moments)[1:7]
    assert np.all(np.abs(hist - measured) <= 3 * sigma + 2 * discretisation + 1e-12), (hist, measured, sigma)
    # <c^2> = d/2 exactly in every snapshot (renormalisation): only the discretisation error remains
    assert abs(hist[0] - 1.5) <= 2 * discretisation[0]
