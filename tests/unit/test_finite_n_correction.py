"""The finite-N correction a_k(inf) = a_k - B_k/N (sonine.stats.finite_n): the table, its use,
and the columns that carry it beside the measured values."""

import json
import math

import numpy as np
import pytest

from sonine.stats.finite_n import FINITE_N_OFFSETS, OFFSET_K, finite_n_offset, infinite_n_estimate
from sonine.sweep.aggregate import aggregate_rows


def test_the_table_is_measured_for_the_cooling_state_in_both_dimensions():
    for dim in (2, 3):
        t = FINITE_N_OFFSETS[dim]
        eps = np.asarray(t["eps"])
        assert eps[0] <= 0.1 + 1e-9 and eps[-1] == pytest.approx(1.0) and np.all(np.diff(eps) > 0)
        assert np.shape(t["B"]) == np.shape(t["B_err"]) == (eps.size, len(OFFSET_K))
        assert np.all(np.asarray(t["B_err"]) > 0)


@pytest.mark.parametrize("dim", [2, 3])
def test_the_measured_elastic_offset_is_the_microcanonical_one(dim):
    # at eps = 1 a DSMC of N particles samples the microcanonical ensemble: a2(N) = -2/(d(N-1)+2)
    t = FINITE_N_OFFSETS[dim]
    n = t["particles"]
    b, s = finite_n_offset(1.0, dim, 2)
    expected = -2.0 * n / (dim * (n - 1) + 2)
    assert abs(b - expected) <= 3 * s, (b, s, expected)
    assert s < 0.2 * abs(expected)  # resolved


@pytest.mark.parametrize("dim", [2, 3])
def test_the_inelastic_offset_of_a2_is_resolved_and_negative(dim):
    # the offset of a2 is O(1) in units of 1/N: resolved at 4 sigma at eps = 0.5
    b, s = finite_n_offset(0.5, dim, 2)
    assert b < -4 * s


def test_interpolation_and_domain():
    t = FINITE_N_OFFSETS[3]
    e0, e1 = t["eps"][2], t["eps"][3]
    b0, b1 = t["B"][2][0], t["B"][3][0]
    assert finite_n_offset(e0, 3, 2) == (pytest.approx(b0), pytest.approx(t["B_err"][2][0]))
    assert finite_n_offset(0.5 * (e0 + e1), 3, 2)[0] == pytest.approx(0.5 * (b0 + b1))
    for args in ((0.5, 4, 2), (0.5, 3, 7), (0.05, 3, 2), (math.nan, 3, 2)):
        assert all(math.isnan(x) for x in finite_n_offset(*args)), args


def test_infinite_n_estimate_removes_the_offset_and_carries_its_error():
    b, s = finite_n_offset(0.5, 3, 2)
    value, error = infinite_n_estimate(0.01, 2e-4, 0.5, 3, 10_000, 2)
    assert value == pytest.approx(0.01 - b / 10_000, abs=0, rel=1e-15)
    assert error == pytest.approx(math.hypot(2e-4, s / 10_000), rel=1e-15)
    assert error > 2e-4
    # no extrapolation of the 1/N law below the N of the measurement
    n0 = FINITE_N_OFFSETS[3]["particles"]
    assert all(math.isnan(x) for x in infinite_n_estimate(0.01, 2e-4, 0.5, 3, n0 - 1, 2))
    assert math.isfinite(infinite_n_estimate(0.01, 2e-4, 0.5, 3, n0, 2)[0])


def _rows(n_particles):
    rng = np.random.default_rng(4)
    rows = []
    for key, e in ((500_000, 0.5), (800_000, 0.8)):
        for r in range(4):
            c = np.zeros(11)
            c[2:7] = [0.01, -0.002, 0.0005, 0.0001, -0.0001] + 1e-4 * rng.standard_normal(5)
            rows.append({"eps_key": key, "eps": e, "replica": r, "coefficients": c, "coefficient_errors": np.full(11, 1e-4),
                         "tau_int": None, "accepted_collisions": 1, "rejected_pairs": 1, "majorant_exceedances": 0,
                         "samples": 100, "warmup_cpp": 5.0, "wall_seconds": 1.0, "finished_utc": "x", "version": "v"})
    return rows


def test_a_cooling_table_carries_the_infinite_n_columns_beside_the_measured_ones():
    params = {"dim": 3, "particles": 10_000, "collisions_per_particle": 1000, "seed": 1}
    table = aggregate_rows(_rows(10_000), params)
    for row in table:
        for k in OFFSET_K:
            b, s = finite_n_offset(row["eps"], 3, k)
            assert row[f"a{k}_inf"] == pytest.approx(row[f"a{k}"] - b / 10_000, rel=1e-14, abs=1e-18)
            assert row[f"a{k}_inf_err"] == pytest.approx(math.hypot(row[f"a{k}_err"], s / 10_000), rel=1e-14)
    driven = aggregate_rows(_rows(10_000), {**params, "state": "white-noise"})
    assert not any(k.endswith("_inf") or k.endswith("_inf_err") for row in driven for k in row)


def test_sonine_run_json_names_its_backend_and_the_infinite_n_estimate(capsys):
    from sonine.cli import main

    assert main(["run", "--eps", "0.5", "--particles", "2000", "--collisions", "20", "--warmup", "5", "--seed", "3",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["backend"] == "fast"
    b, s = finite_n_offset(0.5, 3, 2)
    assert out["a2_inf"] == pytest.approx(out["a2"] - b / 2000, rel=1e-12)
    assert out["a2_inf_err"] == pytest.approx(math.hypot(out["a2_err"], s / 2000), rel=1e-12)
    assert main(["run", "--eps", "0.5", "--particles", "2000", "--collisions", "20", "--warmup", "5", "--seed", "3",
                 "--state", "white-noise", "--json"]) == 0
    assert "a2_inf" not in json.loads(capsys.readouterr().out)
