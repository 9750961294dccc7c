"""The tail fit B exp(-b c), the automatic window, c*, and theory's b(eps)."""

import numpy as np
import pytest
from scipy.stats import chi2 as chi2_dist

from sonine._validate import ParameterError
from sonine.analysis.distribution import (
    distribution_from_histogram,
    histogram_moments,
    maxwell_bin_probabilities,
)
from sonine.analysis.synthetic import (
    crossover_bin_probabilities,
    crossover_parameter,
    exponential_bin_probabilities,
    exponential_tail_speeds,
    multinomial_histogram,
)
from sonine.analysis.tail import (
    TAIL_RULES,
    analyse_tail,
    data_end,
    fit_exponential_tail,
    predicted_tail_exponents,
)
from sonine.theory.polynomials import coefficients_from_moments


@pytest.mark.parametrize("dim", [2, 3])
def test_fit_recovers_a_known_b_from_exponential_samples(dim):
    b = 3.3
    c = exponential_tail_speeds(b, dim, 1_000_000, seed=314 + dim)
    edges = np.linspace(0.0, 10.0, 201)
    fit = fit_exponential_tail(edges, np.histogram(c, edges)[0], dim, 1.0, 5.0)
    assert fit.c_lo == pytest.approx(1.0) and fit.c_hi == pytest.approx(5.0)
    assert fit.bins == 80 and fit.replicas == 1
    assert abs(fit.b - b) < 3 * fit.b_err
    assert fit.b_err < 0.01  # 1e6 samples pin b to well below a percent
    assert fit.p_value > 1e-3


def test_fit_errors_are_calibrated_over_many_seeded_samples():
    # 40 independent multinomial histograms of 1e5 samples each: z = (b_fit - b)/sigma_b
    # must be standard normal, so sum z^2 ~ chi^2_40.
    b, dim = 2.5, 3
    edges = np.linspace(0.0, 12.0, 241)
    p = exponential_bin_probabilities(edges, b, dim)
    z = []
    for seed in range(40):
        counts = multinomial_histogram(p, 100_000, seed=seed)
        fit = fit_exponential_tail(edges, counts, dim, 0.5, 4.0)
        z.append((fit.b - b) / fit.b_err)
    total = float(np.sum(np.square(z)))
    assert chi2_dist.ppf(5e-4, 40) < total < chi2_dist.ppf(1 - 5e-4, 40), total


def test_fit_with_replicas_uses_the_jackknife():
    b, dim = 2.5, 3
    edges = np.linspace(0.0, 12.0, 241)
    counts = multinomial_histogram(exponential_bin_probabilities(edges, b, dim), 250_000, seed=9, replicas=4)
    fit = fit_exponential_tail(edges, counts, dim, 0.5, 4.0)
    assert fit.replicas == 4 and np.isfinite(fit.b_err_jackknife)
    assert fit.b_err == max(fit.b_err_poisson, fit.b_err_jackknife)
    assert abs(fit.b - b) < 3 * fit.b_err


def test_bin_integrated_model_is_exact_for_wide_bins():
    # noise-free expected counts in bins 0.5 wide, where exp(-b c) changes by e^-4 per bin
    b, dim = 8.0, 3
    edges = np.arange(0.0, 6.01, 0.5)
    expected = 1e9 * exponential_bin_probabilities(edges, b, dim)
    fit = fit_exponential_tail(edges, expected, dim, 1.0, 4.0)
    assert fit.b == pytest.approx(b, rel=1e-7)
    # B is the amplitude of f~ = B exp(-b c), normalised: B = b^d / (S_d (d-1)!) = b^3 / (8 pi)
    assert fit.B == pytest.approx(b**3 / (8 * np.pi), rel=1e-6)
    assert fit.deviance == pytest.approx(0.0, abs=1e-6)


def test_data_end_is_the_first_sparse_bin_beyond_one():
    edges = np.arange(0.0, 3.01, 0.5)
    counts = np.array([10, 100, 80, 30, 24, 50])  # the first bin (< 1) is ignored
    dist = distribution_from_histogram(edges, counts, 3)
    assert data_end(dist) == pytest.approx(2.0)
    assert data_end(dist, min_counts=10) == pytest.approx(3.0)


def _coefficients_and_errors(edges, counts, dim):
    a = np.array([coefficients_from_moments(histogram_moments(edges, row, kmax=6), dim)[2:] for row in counts])
    return a.mean(axis=0), a.std(axis=0, ddof=1) / np.sqrt(len(a))


def test_maxwell_data_show_no_tail():
    dim = 3
    edges = np.linspace(0.0, 8.0, 161)
    counts = multinomial_histogram(maxwell_bin_probabilities(edges, dim), 2_000_000, seed=1, replicas=4)
    a, da = _coefficients_and_errors(edges, counts, dim)
    result = analyse_tail(edges, counts, dim, a, da)
    assert not result.crossover.resolved
    assert result.fit is None and result.reason.startswith("no tail resolved")
    assert result.crossover.lower_bound == pytest.approx(data_end(result.distribution))


def test_automatic_window_on_a_crossover_distribution():
    # Gaussian core, exact exponential tail exp(-b c) beyond c ~ s (HCS-like, eps ~ 0.1 in d = 3)
    b, dim, n = 3.8, 3, 25_000_000
    edges = np.linspace(0.0, 10.0, 201)
    s = crossover_parameter(b, dim)
    p = crossover_bin_probabilities(edges, b, dim, s)
    counts = multinomial_histogram(p, n // 4, seed=42, replicas=4)
    a, da = _coefficients_and_errors(edges, counts, dim)
    result = analyse_tail(edges, counts, dim, a, da)
    cross, fit = result.crossover, result.fit
    assert cross.resolved and TAIL_RULES["c_start"] <= cross.c_star < cross.c_hi
    assert cross.order == TAIL_RULES["sonine_order"]
    assert fit is not None and result.reason == "ok"
    # the window obeys the stated rules
    assert fit.c_lo >= cross.c_star - 1e-12
    assert fit.c_hi == pytest.approx(data_end(result.distribution))
    assert fit.c_hi - fit.c_lo >= TAIL_RULES["min_width"] - 1e-12
    assert fit.p_value >= TAIL_RULES["p_min"]
    # unbiased: the fit of the noise-free expected counts over the same window
    exact = fit_exponential_tail(edges, p * (4 * (n // 4)), dim, fit.c_lo, fit.c_hi)
    assert abs(fit.b - exact.b) < 3 * fit.b_err
    # the local slope in a finite window lies below the asymptotic b for this family
    assert exact.b < b


def test_rules_and_windows_are_checked():
    edges = np.linspace(0.0, 5.0, 51)
    counts = multinomial_histogram(maxwell_bin_probabilities(edges, 3), 10_000, seed=3)
    with pytest.raises(ParameterError):
        analyse_tail(edges, counts, 3, [0.0], None, k_sgima=3)
    with pytest.raises(ParameterError):
        fit_exponential_tail(edges, counts, 3, 4.0, 4.15)


def test_predicted_tail_exponents_match_the_reference_table():
    # SPEC section 6: b with the Maxwellian mu_2, d = 3
    b = predicted_tail_exponents([0.1, 0.5, 0.9], 3)
    assert np.allclose(b["b_maxwell"], [3.80, 5.01, 19.79], atol=0.006)
    assert np.allclose(b["b_maxwell"], 3 * np.pi / (np.sqrt(2 * np.pi) * (1 - np.array([0.1, 0.5, 0.9]) ** 2)))
    # with the a2-a3 theory's mu_2 = mu_2^Maxwell (1 + 3 a2/16 + a3/64), (a2, a3) of (eq:a3lin)
    a2 = np.array([0.1147, 0.0450, -0.0157])
    a3 = np.array([-0.1119, -0.0177, -0.0039])
    assert np.allclose(b["b_a2a3"], b["b_maxwell"] / (1 + 3 * a2 / 16 + a3 / 64), rtol=2e-4)
