"""The buckets backend (sonine.dsmc.kernels_buckets): its bookkeeping stays exact, runs reproduce."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_dsmc_kernels import Gas, _one_collision

from sonine.dsmc import kernels, kernels_buckets, simulate

K = kernels_buckets.N_BUCKETS


def _check_buckets(gas):
    """Every particle sits in bucket min(floor(|v|/h), K-1), once, at its pos; the law's tables match."""
    bkt, pos, lists, cnt, cap, cum, bound, guide, bstate = gas.buckets
    n = gas.v.shape[0]
    speed = np.sqrt(np.sum(gas.v * gas.v, axis=1))
    np.testing.assert_array_equal(bkt[:, 0], np.minimum((speed / gas.width).astype(int), K - 1))
    assert cnt.sum() == n and np.all(cnt <= cap)
    members = np.concatenate([lists[b, : cnt[b]] for b in range(K)])
    assert sorted(members) == list(range(n))
    for b in range(K):
        np.testing.assert_array_equal(bkt[lists[b, : cnt[b]], 0], b)
        np.testing.assert_array_equal(pos[lists[b, : cnt[b]]], np.arange(cnt[b]))
    m = np.append(np.arange(1, K), bstate[kernels_buckets.M_TOP])
    np.testing.assert_array_equal(cum, np.cumsum(cap * m))
    # every speed lies below its bucket's bound (the majorant |g| <= U_b(i) + U_b(j))
    assert np.all(speed < bound[bkt[:, 0]])
    np.testing.assert_allclose(bound, m * gas.width, rtol=1e-11)
    # the guide table starts every search at or before the bucket of its first r
    t = np.arange(kernels_buckets.GUIDE)
    first = (cum[-1] * t) // kernels_buckets.GUIDE
    np.testing.assert_array_equal(guide, np.searchsorted(cum, first, side="right"))


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("width", [0.25, 0.05])
def test_buckets_stay_exact_over_many_collisions(dim, width):
    rng = np.random.default_rng(30 + dim)
    v = rng.standard_normal((3000, dim))
    gas = Gas(v, [9, 8, 7, 6], "buckets", width=width)  # width 0.05: many particles in the open top bucket
    _check_buckets(gas)
    gas.collide(20_000, 0.5)
    _check_buckets(gas)
    assert gas.counts[kernels.ACCEPTED] == 20_000
    assert gas.counts[kernels.EXCEEDED] == 0
    assert gas.aux[0] >= kernels.max_speed2(v)
    assert gas.buckets[-1][kernels_buckets.MOVES] > 0
    assert gas.buckets[-1][kernels_buckets.TABLES] > 1  # buckets filled up: the law was rebuilt mid-run


def test_buckets_backend_reproduces_bit_for_bit_and_doubles_the_acceptance():
    a = simulate(0.5, 3, 20_000, 10, seed=5, warmup_cpp=5, backend="buckets")
    b = simulate(0.5, 3, 20_000, 10, seed=5, warmup_cpp=5, backend="buckets")
    fast = simulate(0.5, 3, 20_000, 10, seed=5, warmup_cpp=5, backend="fast")
    assert a.backend == "buckets" and fast.backend == "fast"
    np.testing.assert_array_equal(a.moments, b.moments)
    np.testing.assert_array_equal(a.histogram_counts, b.histogram_counts)
    assert a.accepted_collisions == b.accepted_collisions == fast.accepted_collisions
    assert a.rejected_pairs == b.rejected_pairs
    assert not np.array_equal(a.moments, fast.moments)  # another algorithm, another realisation
    # about 0.6 against 0.3 (the empty slots cost a few per cent; more at small N)
    assert a.acceptance_fraction > 1.8 * fast.acceptance_fraction
    assert a.majorant_exceedances == 0
    assert math.isfinite(a.coefficients[2])


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("eps", [0.1, 0.5, 1.0])
def test_each_buckets_collision_obeys_the_collision_rule(dim, eps):
    """As for the other backends; e is recovered from Delta v_i, so |Delta v_i| is compared at
    round-off of the velocities' scale (a grazing collision has a small g.e)."""
    for seed in range(20):
        before, after, (i, j) = _one_collision("buckets", dim, eps, seed)
        dvi = after[i] - before[i]
        dvj = after[j] - before[j]
        scale = np.abs(before[[i, j]]).max()
        np.testing.assert_allclose(dvi + dvj, 0.0, atol=4e-16 * scale)
        g = before[i] - before[j]
        e = -dvi / np.linalg.norm(dvi)
        ge = g @ e
        assert ge > 0
        np.testing.assert_allclose(np.linalg.norm(dvi), 0.5 * (1 + eps) * ge, rtol=1e-12, atol=1e-13 * scale)
        g_after = after[i] - after[j]
        np.testing.assert_allclose(g_after @ e, -eps * ge, rtol=1e-10, atol=1e-13 * scale)
        np.testing.assert_allclose(g_after - (g_after @ e) * e, g - ge * e, atol=1e-13 * scale)
        loss = 0.5 * (np.sum(before[[i, j]] ** 2) - np.sum(after[[i, j]] ** 2))
        np.testing.assert_allclose(loss, 0.25 * (1 - eps**2) * ge**2, rtol=1e-9, atol=1e-14 * scale**2)


def test_a_sweep_records_its_backend_and_resumes_only_with_it(tmp_path):
    from sonine.cli import main
    from sonine.sweep import StoreMismatchError, open_store, run_sweep

    path = tmp_path / "buckets.sqlite"
    kwargs = dict(workers=1, warmup_cpp=2.0, quiet=True, backend="buckets")
    run_sweep([0.5], 3, 500, 4, 1, 3, path, **kwargs)
    with open_store(path) as store:
        assert store.params["backend"] == "buckets"
        (row,) = store.rows()
    again = run_sweep([0.5], 3, 500, 4, 1, 3, path, **kwargs)
    assert again["tasks_run"] == 0
    with pytest.raises(StoreMismatchError, match="backend"):
        run_sweep([0.5], 3, 500, 4, 1, 3, path, workers=1, warmup_cpp=2.0, quiet=True, backend="fast")
    # no backend named: the resume takes the store's own, and adds replica 1 with it
    more = run_sweep([0.5], 3, 500, 4, 2, 3, path, workers=1, warmup_cpp=2.0, quiet=True)
    assert more["tasks_run"] == 1
    assert main(["sweep", "--eps", "0.5", "--particles", "500", "--collisions", "4", "--warmup", "2",
                 "--replicas", "3", "--seed", "3", "--store", str(path), "--workers", "1", "--quiet"]) == 0
    with open_store(path) as store:
        rows = {r["replica"]: r for r in store.rows()}
        assert store.params["backend"] == "buckets" and sorted(rows) == [0, 1, 2]
        third = rows[2]
    np.testing.assert_array_equal(third["moments"], simulate(
        0.5, 3, 500, 4, seed=np.random.SeedSequence([3, 500_000, 2]), warmup_cpp=2.0, backend="buckets").moments)
    # the task is the engine's buckets run with the task's seed
    direct = simulate(0.5, 3, 500, 4, seed=np.random.SeedSequence([3, 500_000, 0]), warmup_cpp=2.0,
                      backend="buckets")
    np.testing.assert_array_equal(row["moments"], direct.moments)
    assert row["backend"] == "buckets"
    # a new store without a backend named is a fast one
    run_sweep([0.5], 3, 500, 4, 1, 3, tmp_path / "fast.sqlite", workers=1, warmup_cpp=2.0, quiet=True)
    with open_store(tmp_path / "fast.sqlite") as store:
        assert store.params["backend"] == "fast"
