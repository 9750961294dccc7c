"""Validation (opt-in): the quoted errors of a2..a6 cover at the nominal rate at quick scale (issue 12).

Reruns the coverage study at eps = 0.5: 320 independent quick-size tasks (N = 1e4, 1000 cpp,
the sweep's engine defaults; seeds SeedSequence([1212, 500000, replica])), grouped into 20
disjoint 16-replica sets, each combined by the sweep's rule (replica variances pooled over
+-0.05 in eps, :mod:`sonine.dsmc.uncertainty`, the 20 sets standing in for neighbouring eps),
averaged over 100 random partitions.  The truth is the grand mean of the 320 tasks.  Coverage of
mean +- 1 sigma and +- 2 sigma must be nominal (0.683, 0.954) within 3 binomial errors of
20 sets, for every k = 2..6.  About 350 CPU s (two workers: ~3 min).
"""

import numpy as np
import pytest

from sonine.sweep.coverage import coverage, rule_pooled, run_tasks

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
