"""The pooled error rule of the sweep on synthetic skewed replicas with a known answer (seeded).

Replicas are x = mu + sigma(eps) (g - kappa) / sqrt(kappa), g ~ Gamma(kappa), kappa = 0.45:
skewness 2 / sqrt(kappa) = 3.0, the measured skewness of one quick-size run's a6 at eps = 0.5.
The mean of R = 16 of them is Gamma(16 kappa) up to scale, so the coverage of
mean +- k sigma / sqrt(R) with the true sigma is known exactly; the pooled rule must reach
it within binomial error, and the plain replica spread (the old rule) must miss it.
"""

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from sonine.stats.uncertainty import MAX_DOMINANCE, MIN_POOLED_DOF, pooled_variance, reliable, reliable_single_run
from sonine.sweep.aggregate import aggregate_rows

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))  # the coverage study's library

KAPPA = 0.45
R = 16
WINDOW = np.round(np.arange(0.45, 0.5501, 0.01), 2)  # the 11 eps of the +-0.05 pool around 0.5


def _sigma(eps):
    return 1e-3 * np.exp(-15.0 * (np.asarray(eps) - 0.5))  # steep, smooth trend (a factor 4.5 across the window)


def _replicas(rng, eps):
    g = rng.gamma(KAPPA, size=(np.size(eps), R))
    return _sigma(eps)[:, None] * (g - KAPPA) / math.sqrt(KAPPA)


def _exact_coverage(level):
    """P(|mean - mu| <= level sigma / sqrt(R)) for the Gamma replicas (sum of R Gamma(kappa) = Gamma(R kappa))."""
    half = level * math.sqrt(R * KAPPA)
    return stats.gamma.cdf(R * KAPPA + half, R * KAPPA) - stats.gamma.cdf(R * KAPPA - half, R * KAPPA)


def test_pooled_rule_covers_like_the_true_sigma_and_the_spread_does_not():
    rng = np.random.default_rng(2012)
    trials = 2000
    centre = WINDOW.size // 2
    hits = {"pooled": {1: 0, 2: 0}, "spread": {1: 0, 2: 0}}
    ratio = []
    for _ in range(trials):
        x = _replicas(rng, WINDOW)
        var = x.var(axis=1, ddof=1)
        vhat, dof = pooled_variance(WINDOW, var, np.full(WINDOW.size, R - 1), at=centre)
        mean = x[centre].mean()
        ratio.append(vhat[centre] / _sigma(0.5) ** 2)
        for name, v in (("pooled", vhat[centre]), ("spread", var[centre])):
            for level in (1, 2):
                hits[name][level] += abs(mean) <= level * math.sqrt(v / R)
    assert dof[centre] == 11 * (R - 1)
    # under the exponential trend the pooled variance is close to the truth: the non-linear fit
    # leaves a bias of -4.0 +- 0.6 % (sigma: -2 %) for these skewed replicas, -0.8 % for Gaussian ones
    assert abs(np.mean(ratio) - 1.0) < 0.06
    for level in (1, 2):
        exact = _exact_coverage(level)
        binomial = math.sqrt(exact * (1 - exact) / trials)
        pooled = hits["pooled"][level] / trials
        assert abs(pooled - exact) < 4 * binomial, (level, pooled, exact)
    # the old rule under-covers at 2 sigma by far more than the binomial error
    exact2 = _exact_coverage(2)
    assert hits["spread"][2] / trials < exact2 - 4 * math.sqrt(exact2 * (1 - exact2) / trials)


def test_pooled_variance_edges_and_fallbacks():
    # one eps: its own variance; two eps: their dof-weighted mean
    v, d = pooled_variance([0.5], [4.0], [15])
    assert v[0] == 4.0 and d[0] == 15
    v, d = pooled_variance([0.5, 0.51], [1.0, 3.0], [15, 5])
    assert v == pytest.approx([1.5, 1.5]) and list(d) == [20, 20]
    # an exact exponential trend is recovered exactly, at the ends of the grid too
    eps = np.round(np.arange(0.1, 0.3001, 0.01), 2)
    truth = np.exp(-20 * eps)
    v, d = pooled_variance(eps, truth, np.full(eps.size, 15))
    assert v == pytest.approx(truth, rel=1e-9)
    assert d[0] == 6 * 15 and d[10] == 11 * 15
    # NaN variances (one-replica eps) do not enter the pool
    v, d = pooled_variance([0.5, 0.51, 0.52], [1.0, np.nan, 1.0], [15, 0, 15])
    assert v == pytest.approx([1.0, 1.0, 1.0]) and list(d) == [30, 30, 30]


def test_reliability_rules():
    assert reliable(6, MIN_POOLED_DOF) and not reliable(6, MIN_POOLED_DOF - 1) and reliable(3, 15)
    assert reliable_single_run(2, 10_000, 1000, 20) and not reliable_single_run(4, 10_000, 1000, 20)
    assert reliable_single_run(6, 100_000, 1600, 20) and not reliable_single_run(2, 10_000, 1000, 10)


def _row(eps, replica, a):
    coefficients = np.zeros(11)
    coefficients[0] = 1
    coefficients[2:7] = a
    errors = np.full(11, np.nan)
    errors[2:11] = 1e-3
    key = round(eps * 1e6)
    return dict(eps_key=key, eps=key / 1e6, replica=replica, coefficients=coefficients,
                coefficient_errors=errors, tau_int=np.full(11, 1.5), samples=1000, accepted_collisions=100,
                rejected_pairs=50, majorant_exceedances=0, warmup_cpp=100.0, sample_interval_cpp=1.0,
                wall_seconds=0.5, finished_utc="2026-01-01T00:00:00Z", version="0.1.0")


def test_aggregate_rows_quote_the_pooled_error_and_keep_the_values():
    rng = np.random.default_rng(5)
    x = _replicas(rng, WINDOW)
    rows = [_row(e, r, x[i, r]) for i, e in enumerate(WINDOW) for r in range(R)]
    params = {"dim": 3, "particles": 10_000, "collisions_per_particle": 1000.0, "seed": 1}
    table = aggregate_rows(rows, params)
    vhat, dof = pooled_variance(WINDOW, x.var(axis=1, ddof=1), np.full(WINDOW.size, R - 1))
    for i, row in enumerate(table):
        assert row["a6"] == pytest.approx(x[i].mean(), rel=1e-12, abs=1e-15)  # values unchanged
        assert row["a6_err"] == pytest.approx(math.sqrt(vhat[i] / R), rel=1e-12)
        assert row["a6_err_replicas"] == pytest.approx(x[i].std(ddof=1) / math.sqrt(R), rel=1e-12)
        assert row["a6_err_dof"] == dof[i] and row["err_source"] == "pooled"
        assert row["a6_reliable"] == (dof[i] >= MIN_POOLED_DOF and row["a6_dominance"] <= MAX_DOMINANCE)
    # one replica 200 sigma out (a rare fast particle) carries the pooled variance of its window: marked
    x[5, 3] = 200 * _sigma(0.5)
    outlier = [_row(e, r, x[i, r]) for i, e in enumerate(WINDOW) for r in range(R)]
    assert all(row["a6_dominance"] > MAX_DOMINANCE and not row["a6_reliable"]
               for row in aggregate_rows(outlier, params))
    # one eps alone: the plain spread, and a4..a6 marked unreliable (15 dof)
    alone = aggregate_rows([r for r in rows if r["eps_key"] == 500_000], params)[0]
    assert alone["a6_err"] == pytest.approx(alone["a6_err_replicas"]) and alone["err_source"] == "replicas"
    assert [alone[f"a{k}_reliable"] for k in range(2, 7)] == [True, True, False, False, False]


def _tasks(rng, m, skewed=False):
    """m synthetic tasks: a2..a6 Gaussian (or the Gamma replicas above) about 0, unit-ish scale."""
    coefficients = np.zeros((m, 11))
    coefficients[:, 2:7] = (rng.gamma(KAPPA, size=(m, 5)) - KAPPA) / math.sqrt(KAPPA) if skewed \
        else rng.normal(size=(m, 5))
    return {"coefficients": coefficients, "coefficient_errors": np.ones((m, 11)), "replica": np.arange(m)}


def test_coverage_against_a_known_truth_and_the_grand_mean():
    from scipy.stats import norm, t

    from error_coverage import coverage, rule_spread

    rng = np.random.default_rng(12)
    data = _tasks(rng, 3200)  # 200 sets of 16 Gaussian replicas
    exact = {lv: t.cdf(lv, R - 1) - t.cdf(-lv, R - 1) for lv in (1.0, 2.0)}  # spread error: Student t, 15 dof
    for truth in (None, np.zeros(5)):
        c = coverage(data, rule_spread, partitions=4, truth=truth)
        for level in (1.0, 2.0):
            p, err = c[level]
            assert np.all(np.abs(p - exact[level]) < 3 * err), (truth, level, p)

    def known_sigma(block):
        return block["coefficients"][:, 2:7].mean(axis=0), np.full(5, 0.25)  # sigma / sqrt(16) exactly

    # a truth off by one set's sigma is missed at the rate a Gaussian predicts
    off = coverage(data, known_sigma, partitions=4, truth=np.full(5, 0.25))
    for level in (1.0, 2.0):
        p, err = off[level]
        assert np.all(np.abs(p - (norm.cdf(level - 1) - norm.cdf(-level - 1))) < 3 * err), (level, p)


def test_rare_event_shift_predicts_the_missed_coverage():
    from scipy.stats import norm

    from error_coverage import rare_event

    x = np.random.default_rng(3).normal(size=320)
    x[17] = x.std() * 47 + x.mean()  # one run 47 sigma out, as a6 at eps = 0.7 (320 quick-size runs)
    r = rare_event(x, replicas=16)
    others = np.delete(x, 17)
    assert r["index"] == 17 and r["z_max"] == pytest.approx((x[17] - others.mean()) / others.std(ddof=1))
    assert r["shift"] == pytest.approx(r["z_max"] * 4 / 320)  # sqrt(16) / 320 per sigma of one run
    assert r["expected_cover2"] == pytest.approx(norm.cdf(2 - r["shift"]) - norm.cdf(-2 - r["shift"]))
    assert r["expected_cover2"] < 0.93  # a shift of ~0.6 set sigma costs ~4 points of 2-sigma coverage
