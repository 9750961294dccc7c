"""Combining replicas: mean, replica-spread error, batch error, reduced chi^2, the flag."""

import math

import numpy as np
import pytest
from scipy import stats

from sonine.sweep.aggregate import P_INCONSISTENT, aggregate_rows, combine_replicas


def test_combine_replicas_exact_arithmetic():
    c = combine_replicas([1.0, 2.0, 3.0, 4.0], [0.5, 0.5, 0.5, 0.5])
    assert c["mean"] == 2.5
    assert c["err"] == pytest.approx(np.std([1, 2, 3, 4], ddof=1) / 2)
    assert c["err_batch"] == pytest.approx(math.sqrt(4 * 0.25) / 4)
    # weighted mean = 2.5, sum of squares 5, / 0.25 = 20, reduced: 20/3
    assert c["chi2"] == pytest.approx(20 / 3)
    assert c["chi2_p"] == pytest.approx(stats.chi2.sf(20, 3))
    assert c["err_source"] == "replicas"


def test_one_replica_falls_back_to_batch_error():
    c = combine_replicas([0.1], [0.02])
    assert c["mean"] == 0.1 and c["err"] == 0.02 and c["err_batch"] == 0.02
    assert math.isnan(c["chi2"]) and math.isnan(c["chi2_p"])
    assert c["err_source"] == "batch"


def test_chi2_uses_inverse_variance_weighted_centre():
    c = combine_replicas([0.0, 1.0], [1.0, 2.0])
    centre = (0.0 / 1 + 1.0 / 4) / (1 + 1 / 4)
    assert c["chi2"] == pytest.approx(centre**2 + (1 - centre) ** 2 / 4)


def test_gaussian_replicas_give_reduced_chi2_near_one():
    """Seeded: 2000 eps x 8 replicas with the stated errors -> mean chi2 = 1 within 4 sigma."""
    rng = np.random.default_rng(11)
    sigma = 0.01
    chi2 = [combine_replicas(rng.normal(0.1, sigma, 8), np.full(8, sigma))["chi2"] for _ in range(2000)]
    # Var(chi2_7 / 7) = 2/7
    assert abs(np.mean(chi2) - 1) < 4 * math.sqrt(2 / 7 / 2000)
    p = np.array([combine_replicas(rng.normal(0, sigma, 8), np.full(8, sigma))["chi2_p"] for _ in range(2000)])
    assert stats.kstest(p, "uniform").pvalue > 1e-3


def _row(key, replica, a, err, **kw):
    coefficients = np.zeros(11)
    coefficients[0] = 1
    coefficients[2:7] = a
    errors = np.full(11, np.nan)
    errors[2:11] = err
    row = dict(eps_key=key, eps=key / 1e6, replica=replica, coefficients=coefficients,
               coefficient_errors=errors, tau_int=np.full(11, 1.5), samples=20, accepted_collisions=100,
               rejected_pairs=50, majorant_exceedances=0, warmup_cpp=100.0, sample_interval_cpp=1.0,
               wall_seconds=0.5, finished_utc=f"2026-01-01T00:00:0{replica}Z", version="0.1.0")
    row.update(kw)
    return row


def test_aggregate_rows_table_and_flag():
    params = {"dim": 3, "particles": 500, "collisions_per_particle": 20.0, "seed": 1}
    rows = [_row(900_000, r, 0.01 + 0.001 * r, 0.001) for r in range(3)]
    rows += [_row(500_000, r, 0.1 + (0.5 if r == 1 else 0.0), 0.001) for r in range(3)]
    rows += [_row(300_000, 0, 0.2, 0.003)]
    table = aggregate_rows(rows, params)
    assert [t["eps"] for t in table] == [0.3, 0.5, 0.9]
    single, bad, good = table
    assert single["replicas"] == 1 and single["err_source"] == "batch" and single["a2_err"] == 0.003
    assert not single["inconsistent"]
    assert bad["inconsistent"] and "a2" in bad["inconsistent_coefficients"] and bad["chi2_p_min"] < P_INCONSISTENT
    assert good["replicas"] == 3 and good["a2"] == pytest.approx(0.011)
    assert good["chi2_a2"] == pytest.approx((0.001**2 * 2) / 0.001**2 / 2)
    assert not good["inconsistent"]
    assert good["accepted_collisions"] == 300 and good["acceptance"] == pytest.approx(2 / 3)
    assert good["wall_seconds"] == 1.5 and good["last_finished_time_utc"].endswith("2Z")
    for k in range(2, 11):
        for name in (f"a{k}", f"a{k}_err", f"a{k}_err_batch", f"chi2_a{k}"):
            assert name in good
    assert list(good)[:5] == ["eps", "dim", "particles", "collisions_per_particle", "replicas"]
