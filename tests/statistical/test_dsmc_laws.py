"""The kernels sample the collision law exactly: pair ~ |g_ij|, scattering direction from |g.e|.

Many independent single collisions from one fixed state of five particles, two
of them fast, so that both proposal streams of the fast backend are used.
"""

import itertools
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "unit"))
from test_dsmc_kernels import Gas

from sonine.dsmc import kernels

TRIALS = 8000
EPS = 0.6


def _state(dim):
    rng = np.random.default_rng(40 + dim)
    v = rng.standard_normal((5, dim)) * 0.5
    v[0] *= 0.0
    v[0, 0] = 3.0
    v[1, 1] = -2.5
    return v


def _trials(backend, dim):
    base = _state(dim)
    words = np.random.default_rng(7 + dim).integers(1, 2**62, size=(TRIALS, 4))
    pairs = list(itertools.combinations(range(5), 2))
    counts = np.zeros(len(pairs), dtype=int)
    law = []
    alpha = 0.25 * (1 + EPS)
    streams = 0
    for t in range(TRIALS):
        v = base.copy()
        # kappa 1.0 (T ~ 1.6 here): particles 0 and 1 are fast, the rest slow
        gas = Gas(v, words[t], backend, kappa=1.0)
        if backend == "fast":
            assert gas.istate[kernels.NF] == 2
        gas.collide(1, EPS)
        streams += gas.istate[kernels.STREAM2]
        i, j = np.flatnonzero(np.any(v != base, axis=1))
        counts[pairs.index((i, j))] += 1
        g = base[i] - base[j]
        dvi = v[i] - base[i]
        if dim == 3:
            sigma = (g + dvi / alpha) / np.linalg.norm(g)
            law.append(sigma @ g / np.linalg.norm(g))  # cos(chi): uniform on [-1, 1]
        else:
            e = -dvi / np.linalg.norm(dvi)
            gh = g / np.linalg.norm(g)
            law.append(gh[0] * e[1] - gh[1] * e[0])  # sin(angle(g, e)): uniform on (-1, 1)
    rates = np.array([np.linalg.norm(base[i] - base[j]) for i, j in pairs])
    g1 = 2.0 * math.sqrt(np.sum(base * base) / base.size)  # 2V, V = kappa sqrt(T), kappa = 1
    truncated = np.minimum(rates, g1)  # the law without stream 2
    return counts, rates / rates.sum(), truncated / truncated.sum(), np.array(law), streams


@pytest.mark.parametrize("backend", ["fast", "reference"])
@pytest.mark.parametrize("dim", [3, 2])
def test_pair_and_scattering_laws(backend, dim):
    counts, p, p_wrong, law, streams = _trials(backend, dim)
    expected = p * TRIALS
    chi2 = np.sum((counts - expected) ** 2 / expected)
    assert stats.chi2.sf(chi2, len(counts) - 1) > 1e-3, (counts, expected)
    ks = stats.kstest(law, stats.uniform(loc=-1, scale=2).cdf)
    assert ks.pvalue > 1e-3, ks
    if backend == "fast":
        assert streams > TRIALS / 20  # stream 2 was exercised
    # the test has the power to reject the law that stream 1 alone would give
    wrong = p_wrong * TRIALS
    assert stats.chi2.sf(np.sum((counts - wrong) ** 2 / wrong), len(counts) - 1) < 1e-6
