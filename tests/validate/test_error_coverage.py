"""Validation (opt-in): the quoted errors of a2..a6 cover at the nominal rate at quick scale.

Reruns the coverage study at eps = 0.5: 320 independent quick-size tasks (N = 1e4, 1000 cpp,
the sweep's engine defaults; seeds SeedSequence([1212, 500000, replica])), grouped into 20
disjoint 16-replica sets, each combined by the sweep's rule (replica variances pooled over
+-0.05 in eps, :mod:`sonine.stats.uncertainty`, the 20 sets standing in for neighbouring eps),
averaged over 100 random partitions.  The truth is the grand mean of the 320 tasks.  Coverage of
mean +- 1 sigma and +- 2 sigma must be nominal (0.683, 0.954) within 3 binomial errors of
20 sets, for every k = 2..6.  About 350 CPU s (two workers: ~3 min).

The same sets with the finite-N offset removed (the a{k}_inf columns: a_k - B_k/N, sigma_B/N
carried, :mod:`sonine.stats.finite_n`) must cover the exact a_k(inf) of the deterministic solver
(:func:`sonine.cache.solve_cached`) at the nominal rate too: the truth then is not the
grand mean of the same runs, so this also tests the bias.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

from sonine.cache import solve_cached

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))  # the coverage study's library
from error_coverage import coverage, rule_infinite_n, rule_pooled, run_tasks  # noqa: E402

NOMINAL = {1.0: 0.6827, 2.0: 0.9545}


@pytest.mark.validate
def test_pooled_errors_cover_nominally_at_quick_scale():
    data = run_tasks(0.5, range(320), workers=2)
    c = coverage(data, rule_pooled, replicas=16, partitions=100)
    for level, nominal in NOMINAL.items():
        p, err = c[level]
        print(f"{level:g} sigma: coverage", np.round(p, 3), "+-", np.round(err, 3), "marked", c["marked"])
        assert np.all(np.abs(p - nominal) < 3 * err), (level, p, err)
    assert np.all(c["marked"] < 0.5)
    (exact,) = solve_cached([0.5], 3)
    assert exact.converged
    truth = [exact.a(k) for k in range(2, 7)]
    c = coverage(data, rule_infinite_n(rule_pooled, 0.5, 3, 10_000), replicas=16, partitions=100, truth=truth)
    for level, nominal in NOMINAL.items():
        p, err = c[level]
        print(f"{level:g} sigma, a_k(inf) vs exact: coverage", np.round(p, 3), "+-", np.round(err, 3))
        assert np.all(np.abs(p - nominal) < 3 * err), (level, p, err)
