"""The one straight-line fit: numpy.polyfit's slope and intercept to the last bit, its unscaled covariance."""

import numpy as np
import pytest

from sonine.stats.fits import weighted_line


@pytest.mark.parametrize("weighted", [False, True])
def test_line_is_numpy_polyfit_bit_for_bit(weighted):
    rng = np.random.default_rng(3)
    x = np.sort(rng.uniform(2.0, 9.0, 25)) ** 1.5
    sigma = rng.uniform(0.01, 0.2, x.size)
    y = 1.3 - 0.7 * x + sigma * rng.normal(size=x.size)
    w = 1.0 / sigma if weighted else None
    fit = weighted_line(x, y, w)
    p, cov = np.polyfit(x, y, 1, w=w, cov="unscaled")
    assert (fit.slope, fit.intercept) == (p[0], p[1])
    np.testing.assert_allclose(fit.covariance, cov, rtol=1e-12)
    assert fit.slope_err == pytest.approx(np.sqrt(cov[0, 0]), rel=1e-12)
    assert fit.intercept_err == pytest.approx(np.sqrt(cov[1, 1]), rel=1e-12)
    resid = y - np.polyval(p, x)
    np.testing.assert_allclose(fit.residuals, resid, rtol=0, atol=1e-12)
    weights = np.ones_like(x) if w is None else w
    assert fit.chi2 == pytest.approx(np.sum((weights * resid) ** 2), rel=1e-10)
    assert fit.dof == x.size - 2


def test_weighted_normal_equations_and_chi2_law():
    # the covariance is (X^T W^2 X)^{-1}; with the true sigma, chi2 / dof averages to 1
    rng = np.random.default_rng(11)
    x = np.linspace(0.0, 3.0, 12)
    sigma = 0.05 * (1.0 + x)
    design = np.stack([np.ones_like(x), x], axis=1)
    expected = np.linalg.inv(design.T @ (design / sigma[:, None] ** 2))
    chi2, slopes = [], []
    for _ in range(2000):
        fit = weighted_line(x, 2.0 + 0.5 * x + sigma * rng.normal(size=x.size), 1.0 / sigma)
        chi2.append(fit.chi2)
        slopes.append(fit.slope)
    np.testing.assert_allclose(fit.covariance[::-1, ::-1], expected, rtol=1e-10)
    # means within 4 standard errors: chi2 has variance 2 dof, the slope that of the covariance
    assert abs(np.mean(chi2) - fit.dof) <= 4 * np.sqrt(2 * fit.dof / len(chi2))
    assert abs(np.mean(slopes) - 0.5) <= 4 * fit.slope_err / np.sqrt(len(slopes))


def test_a_line_needs_two_distinct_points():
    with pytest.raises(ValueError):
        weighted_line([1.0], [2.0])
    with pytest.raises(ValueError):
        weighted_line([1.0, 1.0, 1.0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError):
        weighted_line([1.0, 2.0], [1.0, 2.0], w=[1.0])
