"""The driven states' noise kernels (sonine.dsmc.kernels_noise): the normals and the transition law.

Fixed seeds; every statistical check is at k sigma with sigma from the sample size.
"""

import math

import numpy as np
from scipy import stats

from sonine.dsmc import kernels_noise as kn

ZIG = kn.ziggurat_tables()


def _normals(count: int, seed: int) -> np.ndarray:
    state = np.array(np.random.SeedSequence(seed).generate_state(4, dtype=np.uint64))
    out = np.empty(count)
    buf = np.empty(kn.ZBUF)
    slow_k = np.empty(kn.ZBUF, np.int64)
    slow_w = np.empty(kn.ZBUF, np.uint64)
    s = tuple(state)
    for start in range(0, count, kn.ZBUF):
        s = tuple(np.uint64(x) for x in kn.fill_normals(buf, ZIG, slow_k, slow_w, *s))
        out[start:start + kn.ZBUF] = buf[: count - start]
    return out


def test_buffered_ziggurat_is_standard_normal():
    z = _normals(200_000, 1)
    n = z.size
    assert abs(z.mean()) <= 4 / math.sqrt(n)
    assert abs(z.var() - 1) <= 4 * math.sqrt(2 / n)
    assert abs(np.mean(z**4) - 3) <= 4 * math.sqrt(96 / n)  # Var(z^4) = 105 - 9
    assert stats.kstest(z, "norm").pvalue > 1e-3
    # the wedges and the tail (the second pass) are drawn with their exact weights
    for x in (1.0, 2.5, kn._ZIG_R, 4.0):
        p = 2 * stats.norm.sf(x)
        assert abs(np.mean(np.abs(z) > x) - p) <= 4 * math.sqrt(p * (1 - p) / n) + 1 / n
    assert not np.array_equal(z[:100], _normals(100, 2))


def test_sync_draws_the_exact_ornstein_uhlenbeck_and_brownian_laws():
    n, dt, xi2 = 100_000, 0.3, 2.0
    for gamma in (0.0, 1.5):
        w = np.zeros((n, 4))
        w[:, 0] = 1.0  # every particle starts at v = (1, 0, 0), time 0
        clock = np.array([0.0, gamma, xi2, math.pi])
        rng = np.array(np.random.SeedSequence(3).generate_state(4, dtype=np.uint64))
        kn.sync_noise(w, 3, dt, clock, rng, ZIG)
        decay = math.exp(-gamma * dt)
        var = xi2 * dt if gamma == 0 else xi2 * (1 - math.exp(-2 * gamma * dt)) / (2 * gamma)
        assert np.all(w[:, 3] == dt) and clock[0] == dt
        for a, mean in ((0, decay), (1, 0.0), (2, 0.0)):
            assert abs(w[:, a].mean() - mean) <= 4 * math.sqrt(var / n)
            assert abs(w[:, a].var() / var - 1) <= 4 * math.sqrt(2 / n)


def test_mean_adjacent_speed_is_the_mean_over_neighbouring_rows():
    w = np.random.default_rng(4).standard_normal((1000, 4))
    for d in (2, 3):
        brute = np.mean(np.linalg.norm(w[1:, :d] - w[:-1, :d], axis=1))
        assert math.isclose(kn.mean_adjacent_speed(w, d), brute, rel_tol=1e-12)
