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
    """The histogram counts the same (particle, snapshot) pairs as the moments: only the grouping error differs."""
    r = simulate(0.5, 3, 4_000, collisions_per_particle=200.0, warmup_cpp=20.0, seed=7)
    edges, counts = r.histogram_edges, r.histogram_counts
    assert r.histogram_overflow == 0
    hist = histogram_moments(edges, counts, kmax=6)[1:]
    # Sheppard's corrections remove the mean grouping error; what remains is random: a speed at
    # offset u ~ U(-h/2, h/2) from its bin centre moves c^{2k} by ~ 2k c^{2k-1} u, so the sd of the
    # mean over M samples is h / sqrt(12 M) * sqrt(<(2k c^{2k-1})^2>) (snapshots 1 cpp apart ~ independent)
    h = edges[1] - edges[0]
    mid = 0.5 * (edges[1:] + edges[:-1])
    p = counts / counts.sum()
    k = np.arange(1, 7)[:, None]
    grouping = h / np.sqrt(12 * counts.sum()) * np.sqrt(np.sum(p * (2 * k * mid ** (2 * k - 1)) ** 2, axis=1))
    measured = np.asarray(r.moments)[1:7]
    assert np.all(np.abs(hist - measured) <= 4 * grouping), ((hist - measured) / grouping)
    # <c^2> = d/2 exactly in every snapshot (renormalisation), and the uncorrected midpoints are off by h^2/12
    assert abs(hist[0] - 1.5) <= 4 * grouping[0]
    assert abs(np.sum(p * mid**2) - 1.5 - h**2 / 12) <= 4 * grouping[0]
