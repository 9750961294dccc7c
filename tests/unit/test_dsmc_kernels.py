"""Exact tests of the DSMC kernels: RNG, index draws, collision rule, renormalisation, sampling."""

import numpy as np
import pytest

from sonine.dsmc import kernels, rules
from sonine.models import Smooth
from sonine.dsmc.rng import draw_u64, xoshiro_state

M64 = (1 << 64) - 1


def _xoshiro_python(state, n):
    """Pure-Python xoshiro256++ (Blackman & Vigna reference algorithm)."""
    s = [int(x) for x in state]
    rotl = lambda x, k: ((x << k) | (x >> (64 - k))) & M64
    out = []
    for _ in range(n):
        out.append((rotl((s[0] + s[3]) & M64, 23) + s[0]) & M64)
        t = (s[1] << 17) & M64
        s[2] ^= s[0]
        s[3] ^= s[1]
        s[1] ^= s[2]
        s[0] ^= s[3]
        s[2] ^= t
        s[3] = rotl(s[3], 45)
    return out


def test_xoshiro_matches_reference_algorithm():
    state = xoshiro_state([1, 2, 3, 4])
    out = np.zeros(1000, dtype=np.uint64)
    draw_u64(state, out)
    expected = _xoshiro_python([1, 2, 3, 4], 1000)
    assert out[0] == 41943041  # rotl(1 + 4, 23) + 1
    assert [int(x) for x in out] == expected


def test_xoshiro_all_zero_state_is_replaced():
    assert xoshiro_state([0, 0, 0, 0]).any()


def test_one_word_index_draw_matches_big_integer_arithmetic():
    from sonine._jit import njit
    from sonine.dsmc.rng import mul_index

    @njit
    def split(w, n):
        i, r1 = mul_index(w, np.uint64(n))
        j, r2 = mul_index(r1, np.uint64(n - 1))
        return i, r1, j, r2

    rng = np.random.default_rng(5)
    for n in (2, 3, 1000, 99_991, 10**6, 2**32 - 1):
        for w in rng.integers(0, 2**63, size=50, dtype=np.int64):
            w = int(w) * 2 + int(rng.integers(2))
            i, r1, j, r2 = split(np.uint64(w), n)
            assert int(i) == (w * n) >> 64 and int(r1) == (w * n) & M64
            assert int(j) == (int(r1) * (n - 1)) >> 64 and int(r2) == (int(r1) * (n - 1)) & M64
            assert 0 <= int(i) < n and 0 <= int(j) < n - 1


class Gas:
    """Velocities plus every array the kernels need; ``collide(n)`` runs ``n`` accepted collisions."""

    def __init__(self, v, words, backend="fast", kappa=kernels.KAPPA):
        self.v = v
        self.backend = backend
        self.rng = xoshiro_state(words)
        n = v.shape[0]
        temperature = np.sum(v * v) / v.size
        self.aux = np.zeros(kernels.N_AUX)
        self.aux[kernels.AUX_VMAX2] = kernels.max_speed2(v)
        self.aux[kernels.AUX_V2_SLOW] = kappa**2 * temperature
        self.counts = np.zeros(kernels.N_COUNTS, dtype=np.int64)
        self.flags = np.zeros(n, dtype=np.uint8)
        self.flist = np.zeros(n, dtype=np.int64)
        self.table = np.zeros(kernels.TABLE_SIZE, dtype=np.int32)
        self.istate = np.zeros(kernels.N_ISTATE, dtype=np.int64)
        self.istate[kernels.NF] = kernels.classify(v, self.aux[kernels.AUX_V2_SLOW], self.flags, self.flist)

    def collide(self, n, eps):
        params = Smooth(eps).params()
        if self.backend == "fast":
            kernels.collide_fast(self.v, n, params, self.rng, self.aux, self.counts, self.flags, self.flist,
                                 self.table, self.istate)
        else:
            kernels.collide_reference(self.v, n, params, self.rng, self.aux, self.counts)


def _one_collision(backend, dim, eps, seed):
    rng = np.random.default_rng(seed)
    v = rng.standard_normal((40, dim))
    before = v.copy()
    gas = Gas(v, rng.integers(1, 2**62, size=4), backend, kappa=1.5)  # kappa 1.5: both streams in use
    gas.collide(1, eps)
    assert gas.counts[kernels.ACCEPTED] == 1
    changed = np.flatnonzero(np.any(v != before, axis=1))
    assert changed.size == 2
    return before, v, changed


@pytest.mark.parametrize("backend", ["fast", "reference"])
@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("eps", [0.1, 0.5, 0.9, 1.0])
def test_each_collision_obeys_the_collision_rule(backend, dim, eps):
    """Momentum conserved to round-off; Delta v_i = -(1+eps)/2 (g.e) e; loss (1-eps^2)/4 (g.e)^2."""
    for seed in range(20):
        before, after, (i, j) = _one_collision(backend, dim, eps, seed)
        dvi = after[i] - before[i]
        dvj = after[j] - before[j]
        scale = np.abs(before[[i, j]]).max()
        np.testing.assert_allclose(dvi + dvj, 0.0, atol=4e-16 * scale)
        g = before[i] - before[j]
        e = -dvi / np.linalg.norm(dvi)  # the line of centres, oriented so that g.e > 0
        ge = g @ e
        assert ge > 0
        np.testing.assert_allclose(np.linalg.norm(dvi), 0.5 * (1 + eps) * ge, rtol=1e-12)
        g_after = after[i] - after[j]
        np.testing.assert_allclose(g_after @ e, -eps * ge, rtol=1e-10, atol=1e-13 * scale)
        np.testing.assert_allclose(g_after - (g_after @ e) * e, g - ge * e, atol=1e-13 * scale)
        loss = 0.5 * (np.sum(before[[i, j]] ** 2) - np.sum(after[[i, j]] ** 2))
        np.testing.assert_allclose(loss, 0.25 * (1 - eps**2) * ge**2, rtol=1e-9, atol=1e-14 * scale**2)


@pytest.mark.parametrize("dim", [2, 3])
def test_smooth_rule_along_a_given_direction(dim):
    from sonine._jit import njit

    @njit
    def collide(v, e, ge, params):
        return rules.smooth_along(v, 0, 1, e, ge, params)

    rng = np.random.default_rng(2)
    v = rng.standard_normal((2, dim))
    e = rng.standard_normal(dim)
    e /= np.linalg.norm(e)
    before = v.copy()
    eps = 0.7
    ge = (v[0] - v[1]) @ e
    vi2, vj2 = collide(v, e, ge, Smooth(eps).params())
    np.testing.assert_allclose(v[0], before[0] - 0.5 * (1 + eps) * ge * e, rtol=1e-14)
    np.testing.assert_allclose(v.sum(axis=0), before.sum(axis=0), atol=1e-15)
    np.testing.assert_allclose([vi2, vj2], np.sum(v * v, axis=1), rtol=1e-14)
    loss = 0.5 * (np.sum(before**2) - np.sum(v**2))
    np.testing.assert_allclose(loss, 0.25 * (1 - eps**2) * ge**2, rtol=1e-12)


@pytest.mark.parametrize("backend", ["fast", "reference"])
def test_total_momentum_stays_at_round_off_over_many_collisions(backend):
    rng = np.random.default_rng(3)
    v = rng.standard_normal((500, 3))
    v -= v.mean(axis=0)
    gas = Gas(v, [5, 6, 7, 8], backend)
    gas.collide(2000, 0.5)
    assert np.abs(v.sum(axis=0)).max() < 1e-12
    assert gas.counts[kernels.EXCEEDED] == 0
    # the running bound is a true bound of max |v|^2
    assert gas.aux[kernels.AUX_VMAX2] >= kernels.max_speed2(v)
    if backend == "fast":
        # every unflagged particle is slower than the threshold, every flagged one is listed
        speed2 = np.sum(v * v, axis=1)
        assert np.all(speed2[gas.flags == 0] <= gas.aux[kernels.AUX_V2_SLOW])
        nf = gas.istate[kernels.NF]
        assert sorted(gas.flist[:nf]) == list(np.flatnonzero(gas.flags))


def test_renormalise_removes_momentum_and_sets_temperature():
    rng = np.random.default_rng(4)
    v = 3.0 * rng.standard_normal((1001, 3)) + 0.5
    t_old, vmax2 = kernels.renormalise(v, 1.0)
    np.testing.assert_allclose(v.sum(axis=0), 0.0, atol=1e-11)
    np.testing.assert_allclose(np.sum(v * v) / v.size, 1.0, rtol=1e-14)
    np.testing.assert_allclose(vmax2, np.max(np.sum(v * v, axis=1)), rtol=1e-15)
    assert 8.0 < t_old < 10.0


@pytest.mark.parametrize("dim", [2, 3])
def test_renormalise_classify_samples_the_renormalised_state(dim):
    rng = np.random.default_rng(8)
    n = 3001
    v = 2.0 * rng.standard_normal((n, dim)) + 0.3
    flags = np.zeros(n, dtype=np.uint8)
    flist = np.zeros(n, dtype=np.int64)
    moments = np.zeros(11)
    hist = np.zeros(601, dtype=np.int64)
    scratch = np.zeros(n)
    _, vmax2, nf = kernels.renormalise_classify(v, 1.0, 9.0, flags, flist, moments, hist, 50.0, scratch)
    np.testing.assert_allclose(v.mean(axis=0), 0.0, atol=1e-14)
    speed2 = np.sum(v * v, axis=1)
    np.testing.assert_allclose(speed2.sum() / v.size, 1.0, rtol=1e-14)
    c2 = speed2 / 2.0
    np.testing.assert_allclose(moments, [np.mean(c2**k) for k in range(11)], rtol=1e-12)
    assert moments[1] == pytest.approx(dim / 2, rel=1e-15)
    np.testing.assert_array_equal(flags, speed2 > 9.0)
    assert nf == flags.sum() and list(flist[:nf]) == list(np.flatnonzero(flags))
    assert vmax2 == speed2.max()
    expected = np.bincount(np.minimum((np.sqrt(c2) * 50.0).astype(int), 600), minlength=601)
    np.testing.assert_array_equal(hist, expected)


def test_the_renormalisations_keep_the_free_cooling_temperature():
    """ln T of the unscaled gas = the sum of ln(T_before / T) over the renormalisations; its energy loss
    per collision is (1-eps^2)/4 (g.e)^2 > 0, so T falls, and an elastic gas keeps T to round-off."""
    from sonine.dsmc.state import maxwellian_state

    for eps, falls in ((0.5, True), (1.0, False)):
        state = maxwellian_state(np.random.SeedSequence(3), 2000, 3).with_classes()
        steps = np.full(20, 1000, dtype=np.int64)  # 20 cpp
        kernels.fast_intervals(state.v, steps, Smooth(eps).params(), 1.0, state.rng, state.aux, state.counts,
                               state.flags, state.flist, state.table, state.istate, state.scratch,
                               np.zeros((1, 11)), np.zeros((1, 0), dtype=np.int64), np.zeros(1, dtype=np.int64),
                               False)
        if falls:
            assert state.log_temperature < -1.0  # Haff: T falls by orders over 20 cpp at eps = 0.5
        else:
            assert abs(state.log_temperature) < 1e-10
