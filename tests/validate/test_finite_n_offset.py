"""Validation (opt-in): the finite-N offset of a2 in the inelastic HCS scales as 1/N.

Runs eps = 0.3 at N = 300, 1000 and 3000 (32 replicas each, about a minute on 2 cores)
and fits a2(N) = a2_inf + B / N by weighted least squares.  It checks that the
offset is resolved and negative, and that the three points follow the 1/N law
(chi^2 with 1 degree of freedom below its 99.99% point).  The README's statement
on finite N quotes this fit; run it with `make validate`.
"""

import numpy as np
import pytest
from scipy.stats import chi2

import sonine


@pytest.mark.validate
def test_a2_offset_scales_as_one_over_n():
    eps, replicas = 0.3, 32
    sizes = np.array([300, 1000, 3000])
    means, errors = [], []
    for n in sizes:
        cpp = 1.2e6 / n  # equal statistical weight per N
        a2 = [sonine.simulate(restitution=eps, dim=3, particles=int(n), collisions_per_particle=cpp,
                              seed=np.random.SeedSequence([31, int(n), r])).coefficients[2]
              for r in range(replicas)]
        means.append(np.mean(a2))
        errors.append(np.std(a2, ddof=1) / np.sqrt(replicas))
    means, errors = np.array(means), np.array(errors)
    design = np.stack([np.ones(3), 1.0 / sizes], axis=1) / errors[:, None]
    coef, *_ = np.linalg.lstsq(design, means / errors, rcond=None)
    cov = np.linalg.inv(design.T @ design)
    residual = float(np.sum(((design @ coef) - means / errors) ** 2))
    print(f"a2(N) = {coef[0]:.5f} + ({coef[1]:.3f} +- {np.sqrt(cov[1, 1]):.3f}) / N, chi2 = {residual:.2f}")
    assert coef[1] < -4 * np.sqrt(cov[1, 1])
    assert residual < chi2.ppf(0.9999, 1)
