"""f~(c) and f~/phi from speed histograms: normalisation, Maxwell chi^2, errors, moments."""

import numpy as np
import pytest
from scipy import integrate
from scipy.special import gammaincc

from sonine._validate import ParameterError
from sonine.analysis.distribution import (
    chi2_against,
    distribution_from_histogram,
    histogram_moments,
    maxwell_bin_probabilities,
    maxwellian,
    rebin,
    shell_volumes,
    sonine_ratio,
    sphere_area,
)
from sonine.analysis.synthetic import maxwell_speeds, multinomial_histogram
from sonine.theory.polynomials import maxwell_moment, moments_from_coefficients, sonine_polynomial


@pytest.mark.parametrize("dim", [2, 3])
def test_shell_volumes_fill_the_ball(dim):
    edges = np.sort(np.random.default_rng(3).uniform(0, 5, 40))
    edges = np.concatenate([[0.0], edges, [5.0]])
    ball = np.pi ** (dim / 2) / {2: 1.0, 3: 0.75 * np.sqrt(np.pi)}[dim] * 5.0**dim
    assert np.isclose(shell_volumes(edges, dim).sum(), ball, rtol=1e-13)
    assert np.isclose(sphere_area(dim), {2: 2 * np.pi, 3: 4 * np.pi}[dim], rtol=1e-14)


@pytest.mark.parametrize("dim", [2, 3])
def test_maxwellian_and_its_bin_probabilities_are_normalised(dim):
    radial = lambda c: sphere_area(dim) * c ** (dim - 1) * maxwellian(c, dim)
    assert np.isclose(integrate.quad(radial, 0, np.inf)[0], 1.0, rtol=1e-12)
    edges = np.array([0.0, 0.3, 1.1, 2.0, 3.7, 9.0, 40.0])
    p = maxwell_bin_probabilities(edges, dim)
    assert np.isclose(p.sum(), 1.0, rtol=1e-14)
    direct = [integrate.quad(radial, lo, hi, epsabs=0, epsrel=1e-12)[0] for lo, hi in zip(edges[:-1], edges[1:])]
    assert np.allclose(p, direct, rtol=1e-9, atol=1e-300)


@pytest.mark.parametrize("dim", [2, 3])
def test_histogram_density_integrates_to_one_on_a_maxwell_sample(dim):
    n = 200_000
    c = maxwell_speeds(dim, n, seed=11)
    edges = np.linspace(0.0, 6.0, 121)
    counts = np.histogram(c, edges)[0]
    dist = distribution_from_histogram(edges, counts, dim)
    assert abs(dist.integral() - 1.0) < 1e-12
    # a range that misses part of the sample, normalised by the full sample size:
    # the integral is the fraction inside, which for the Maxwellian is 1 - Q(d/2, c_max^2)
    short = np.linspace(0.0, 1.5, 31)
    part = distribution_from_histogram(short, np.histogram(c, short)[0], dim, total=n)
    inside = 1.0 - gammaincc(dim / 2, 1.5**2)
    assert abs(part.integral() - inside) < 4 * np.sqrt(inside * (1 - inside) / n)


@pytest.mark.parametrize("dim", [2, 3])
def test_f_over_phi_of_maxwell_samples_is_one_by_chi2(dim):
    c = maxwell_speeds(dim, 300_000, seed=2024 + dim)
    edges = np.linspace(0.0, 5.0, 101)
    dist = distribution_from_histogram(edges, np.histogram(c, edges)[0], dim)
    chi2, dof, p = chi2_against(dist)
    assert dof > 40
    assert p > 1e-3, (chi2, dof)
    # the per-bin errors are right: sum of ((ratio - 1) / err)^2 over rich bins is chi^2-like
    rich = dist.counts >= 100
    z = (dist.ratio[rich] - 1.0) / dist.ratio_err[rich]
    m = rich.sum()
    assert abs(np.mean(z**2) - 1.0) < 4 * np.sqrt(2.0 / m)
    # and the test has power: the same data reject a Sonine form with a2 = 0.02
    _, _, p_wrong = chi2_against(dist, lambda x: sonine_ratio(x, [0.02], dim))
    assert p_wrong < 1e-6


def test_replica_errors_match_poisson_for_independent_samples():
    dim = 3
    edges = np.linspace(0.0, 4.5, 91)
    counts = multinomial_histogram(maxwell_bin_probabilities(edges, dim), 50_000, seed=5, replicas=8)
    dist = distribution_from_histogram(edges, counts, dim)
    assert dist.replicas == 8 and dist.error_kind == "replicas"
    # spread variance / Poisson variance per rich bin ~ chi^2_7 / 7: mean 1, variance 2/7
    m = int(np.count_nonzero(dist.counts >= 100))
    assert abs(dist.overdispersion - 1.0) < 4 * np.sqrt(2.0 / 7.0 / m)
    assert np.all(dist.ratio_err >= np.sqrt(np.maximum(dist.counts, 1)) / dist.total
                  / maxwell_bin_probabilities(edges, dim) * (1 - 1e-12))
    single = distribution_from_histogram(edges, counts[0], dim)
    assert single.error_kind == "poisson" and np.isnan(single.overdispersion)


@pytest.mark.parametrize("dim", [2, 3])
def test_histogram_moments_reproduce_sample_moments_within_errors(dim):
    c = maxwell_speeds(dim, 100_000, seed=77)
    edges = np.linspace(0.0, 8.0, 1601)
    hist = histogram_moments(edges, np.histogram(c, edges)[0], kmax=6)
    k = np.arange(7)
    sample = np.array([np.mean(c ** (2 * j)) for j in k])
    error = np.array([np.std(c ** (2 * j)) for j in k]) / np.sqrt(c.size)
    assert hist[0] == pytest.approx(1.0, abs=1e-14)
    assert np.all(np.abs(hist[1:] - sample[1:]) < 0.05 * error[1:])
    # and they are those of the Maxwellian within the sampling error
    assert np.all(np.abs(sample[1:] - maxwell_moment(k[1:], dim)) < 5 * error[1:])


def test_sonine_ratio_forms_and_errors():
    c = np.linspace(0, 4, 9)
    x = c**2
    assert np.allclose(sonine_ratio(c, [0.1, -0.02], 3, order=1), 1.0)
    expect = 1 + 0.1 * sonine_polynomial(2, x, 3) - 0.02 * sonine_polynomial(3, x, 3)
    assert np.allclose(sonine_ratio(c, [0.1, -0.02], 3), expect)
    assert np.allclose(sonine_ratio(c, {2: 0.1, 3: -0.02}, 3), expect)
    r, s = sonine_ratio(c, [0.1, -0.02], 3, errors=[0.01, 0.0])
    assert np.allclose(r, expect)
    assert np.allclose(s, 0.01 * np.abs(sonine_polynomial(2, x, 3)))
    with pytest.raises(ParameterError):
        sonine_ratio(c, [0.1], 3, order=4)


def test_rebin_keeps_the_counts():
    edges = np.linspace(0, 3, 31)
    counts = np.arange(60).reshape(2, 30)
    e2, c2 = rebin(edges, counts, 3)
    assert e2.size == 11 and np.allclose(e2, np.linspace(0, 3, 11))
    assert np.array_equal(c2.sum(axis=1), counts.sum(axis=1))


@pytest.mark.parametrize(
    "edges, counts",
    [
        ([0.0, 1.0, 0.5], [1, 1]),
        ([0.0, 1.0, 2.0], [1, 1, 1]),
        ([-1.0, 1.0, 2.0], [1, 1]),
        ([0.0, 1.0, 2.0], [1, -1]),
        ([0.0, 1.0, 2.0], [0, 0]),
    ],
)
def test_bad_histograms_are_refused(edges, counts):
    with pytest.raises(ParameterError):
        distribution_from_histogram(edges, counts, 3)


def _sonine_bin_probabilities(edges, coefficients, dim):
    """Exact bin probabilities of f~ = phi (1 + sum a_p S_p(c^2)): sums of incomplete gamma functions."""
    from scipy.special import gamma, gammaincc

    from sonine.theory.polynomials import sonine_polynomial_coefficients

    series = np.zeros(max(coefficients) + 1)
    series[0] = 1.0
    for p, a in coefficients.items():
        series[: p + 1] += a * sonine_polynomial_coefficients(p, dim)
    # int over the shell of phi c^{2n} d^d c = Gamma(n + d/2)/Gamma(d/2) (Q(n + d/2, lo^2) - Q(n + d/2, hi^2))
    q = np.array([gamma(n + dim / 2) / gamma(dim / 2) * gammaincc(n + dim / 2, np.asarray(edges) ** 2)
                  for n in range(series.size)])
    return series @ (q[:, :-1] - q[:, 1:])


@pytest.mark.parametrize("dim", [2, 3])
def test_histogram_moments_are_sheppard_corrected(dim):
    """Exact bin probabilities of a non-Maxwellian f~: the grouping error is removed, to 1e-8 at h = 0.02."""
    coefficients = {2: 0.1, 3: -0.05}
    a = np.zeros(7)
    a[0], a[2], a[3] = 1.0, 0.1, -0.05
    exact = moments_from_coefficients(a, dim)
    for h, tol in ((0.02, 1e-8), (0.1, 1e-5)):
        edges = np.arange(round(12 / h) + 1) * h
        got = histogram_moments(edges, _sonine_bin_probabilities(edges, coefficients, dim), kmax=6)
        np.testing.assert_allclose(got, exact, rtol=tol, atol=0)
        # the uncorrected midpoint moments are off by O(h^2): the correction matters
        mid = 0.5 * (edges[1:] + edges[:-1])
        p = _sonine_bin_probabilities(edges, coefficients, dim)
        assert abs(np.sum(p * mid**4) / np.sum(p) / exact[2] - 1) > 100 * tol


def test_histogram_moments_refuse_unequal_bins_and_positional_kmax():
    edges = np.array([0.0, 0.5, 1.5, 2.0])
    with pytest.raises(ParameterError, match="equal bin widths"):
        histogram_moments(edges, [1, 2, 3])
    with pytest.raises(TypeError):
        histogram_moments(np.linspace(0, 1, 4), [1, 2, 3], 3)  # kmax is keyword-only: no silent dim/kmax mix-up
