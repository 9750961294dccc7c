"""Rough-particle sweeps (`sonine sweep --model rough`): identity and seeds, the store, resume, export, report,
bad input, and one physics check against the two-temperature theory."""

import csv
import json
import math

import numba
import numpy as np
import pytest

from sonine.cli import main
from sonine.sweep import open_store
from sonine.sweep.rough import (
    RoughParams, RoughTask, clock_times, make_rough_tasks, normalize_roughness, roughness_key, window_values,
)
from sonine.sweep.rough_run import run_rough_sweep
from sonine.sweep.tasks import SweepParams, Task, TransientParams, TransientTask, initial_identity, normalize_eps

BASE = ["sweep", "--model", "rough", "--eps", "0.9,0.7", "--roughness", "0,0.5", "--particles", "500",
        "--s-from", "22", "--s-end", "27", "--seed", "5", "--workers", "1", "--quiet"]


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    path = tmp_path_factory.mktemp("rough") / "r.sqlite"
    assert main([*BASE, "--replicas", "2", "--store", str(path)]) == 0
    return path


def test_the_seed_of_a_task_names_its_model_and_sampling_not_its_place():
    p = RoughParams(3, 500, 5, s_from=22, s_end=27)
    entropy = RoughTask(900_000, 500_000, 1, p).seed_entropy
    assert entropy[:6] == [5, 900_000, 1, 0, 0, 2] and len(entropy) == 10 and all(0 <= w < 2**32 for w in entropy)
    tasks = make_rough_tasks(normalize_eps("0.9,0.7"), normalize_roughness("0,0.5"), 2, p)
    again = make_rough_tasks(normalize_eps("0.7,0.9"), normalize_roughness([0.5, 0.0]), 2, p)
    assert {tuple(t.seed_entropy) for t in tasks} == {tuple(t.seed_entropy) for t in again}
    assert len({tuple(t.seed_entropy) for t in tasks}) == 8
    # the model's parameters and the sampling are in the seed; the averaging window and N are not
    for other in (RoughParams(3, 500, 5, inertia=0.5, s_from=22, s_end=27), RoughParams(3, 500, 5, s_from=22, s_end=28)):
        assert RoughTask(900_000, 500_000, 1, other).seed_entropy != entropy
    assert RoughTask(900_000, 500_000, 1, RoughParams(3, 800, 5, s_from=20, s_end=27)).seed_entropy == entropy
    assert RoughTask(900_000, 0, 1, p).seed_entropy != entropy
    # no smooth, driven or transient task has a rough task's entropy; theirs are as they were
    assert Task(900_000, 1, SweepParams(3, 500, 5.0, 5)).seed_entropy == [5, 900_000, 1]
    driven = Task(900_000, 1, SweepParams(3, 500, 5.0, 5, state="white-noise")).seed_entropy
    transient = TransientTask(900_000, initial_identity("maxwellian"), 1, TransientParams(3, 500, (0.0, 1.0), 5))
    assert driven == [5, 900_000, 1, 1, 0] and transient.seed_entropy[5] == 1 and entropy[5] == 2
    assert p.inertia == 0.4 and RoughParams(2, 500, 5).inertia == 0.5  # the uniform sphere and disk, resolved


def test_roughness_keys_and_lists():
    assert normalize_roughness("-0.5:1:0.5") == [-500_000, 0, 500_000, 1_000_000]
    assert normalize_roughness("0.30, 0.1") == [100_000, 300_000] and roughness_key(-0.0) == 0
    for bad, message in (("1.5", r"\[-1, 1\]"), ("0.5,0.50", "more than once"), ("x", "start:stop:step"),
                         ("0.1234567", "multiple of 1e-6")):
        with pytest.raises(ValueError, match=message):
            normalize_roughness(bad)


def test_the_sampling_times_are_the_two_temperature_cooling_state():
    from sonine.theory.rough import evolve_rough, temperature_ratio

    t = clock_times(0.9, 0.0, 0.4, 3, 40.0, 1.0)
    theory = evolve_rough(0.9, 0.0, 0.4, 3, np.arange(41.0), theta0=float(temperature_ratio(0.9, 0.0, 0.4, 3)))["t"]
    assert t.size == 41 and t[0] == 0.0
    np.testing.assert_allclose(t, theory, rtol=1e-9)
    np.testing.assert_array_equal(clock_times(1.0, 1.0, 0.4, 3, 5.0, 1.0), np.arange(6.0))  # elastic: t = s


def test_window_values_are_the_means_and_rates_over_the_window():
    s = np.arange(0.0, 21.0)
    series = {"s": s, "lnT": -0.2 * s, "T_rot": 0.5 * np.exp(-0.2 * s), **{n: np.full(s.size, 0.1) for n in (
        "a20", "a02", "a11", "a2", "a3", "a4", "a5", "a6")}, "theta": 0.5 + 0.01 * (s >= 10) * (s % 2)}
    out = window_values(series, 10.0)
    assert out["samples"] == 11
    assert out["rate_tr"] == pytest.approx(0.2, rel=1e-12) and out["rate_rot"] == pytest.approx(0.2, rel=1e-12)
    assert out["rate_tr_err"] == pytest.approx(0.0, abs=1e-12) and out["a20"] == pytest.approx(0.1)
    assert out["theta"] == pytest.approx(0.5 + 0.01 * 5 / 11) and out["theta_err"] > 0
    assert window_values(series, 25.0)["theta"] is None


def test_a_task_is_one_replica_of_rough_free_cooling_with_its_own_seed(store):
    from sonine.dsmc.transient import evolve
    from sonine.models import Rough
    from sonine.theory.rough import temperature_ratio

    with open_store(store) as db:
        assert db.kind == "rough" and not db.transient and len(db) == 2 * 2 * 2
        assert db.done() == {(e, b, r) for e in (700_000, 900_000) for b in (0, 500_000) for r in (0, 1)}
        row = next(r for r in db.rows() if (r["eps"], r["roughness"], r["replica"]) == (0.9, 0.5, 1))
        params = db.sweep_params
        assert db.params == RoughParams(3, 500, 5, s_from=22, s_end=27).to_dict()
    task = RoughTask(900_000, 500_000, 1, params)
    assert row["seed"] == task.seed_entropy and row["model"] == {"model": "rough", "restitution": 0.9,
                                                                  "roughness": 0.5, "inertia": 0.4}
    direct = evolve(model=Rough(0.9, 0.5, 0.4), dim=3, particles=500, times=clock_times(0.9, 0.5, 0.4, 3, 27.0, 1.0),
                    replicas=1, seed=task.seed_sequence(), theta0=float(temperature_ratio(0.9, 0.5, 0.4, 3)),
                    s_stationary=22.0)
    for name in ("s", "t", "lnT", "T_rot", "theta", "a20", "a02", "a11", "a2", "a6"):
        assert np.array_equal(row["series"][name], direct.values[name][0])
    state = row["cooling_state"]
    for name in ("theta", "a20", "a02", "a11"):
        assert state[name] == pytest.approx(direct.drive["cooling_state"][name], rel=1e-12)
        assert state[f"{name}_err"] > 0
    assert state["samples"] == direct.drive["cooling_state"]["samples"] >= 4
    assert row["theta0"] == pytest.approx(float(temperature_ratio(0.9, 0.5, 0.4, 3)))


def test_a_resumed_sweep_and_two_workers_give_the_single_run_store(store, tmp_path, capsys):
    capsys.readouterr()
    assert main([*BASE, "--replicas", "2", "--store", str(store)]) == 0  # the same command: nothing to run
    assert "(0 now, 8 before)" in capsys.readouterr().out
    grown = tmp_path / "grown.sqlite"
    kw = dict(eps=[0.7, 0.9], roughness="0.5,0", dim=3, particles=500, seed=5, s_from=22, s_end=27, quiet=True)
    assert run_rough_sweep(replicas=1, store=grown, workers=1, **kw)["tasks_run"] == 4
    second = run_rough_sweep(replicas=2, store=grown, workers=2, **kw)
    assert second["tasks_run"] == 4 and second["tasks_done_before"] == 4 and second["kind"] == "rough"
    with open_store(store) as a, open_store(grown) as b:
        assert a.result_texts() == b.result_texts()


def test_a_store_of_one_kind_refuses_the_tasks_of_another(store, tmp_path, capsys):
    with open_store(store) as db:
        before = db.result_texts()
    for flag, value in (("--particles", "600"), ("--s-from", "23")):
        argv = list(BASE)
        argv[argv.index(flag) + 1] = value
        capsys.readouterr()
        assert main([*argv, "--replicas", "2", "--store", str(store)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "other parameters" in err
    assert main([*BASE, "--inertia", "0.5", "--store", str(store)]) == 2
    assert "inertia: store 0.4, asked 0.5" in capsys.readouterr().err
    assert main(["sweep", "--eps", "0.5", "--particles", "500", "--collisions", "5", "--store", str(store),
                 "--quiet"]) == 2
    assert "holds a rough-particle sweep (sonine sweep --model rough), not a stationary sweep" in capsys.readouterr().err
    stationary = tmp_path / "s.sqlite"
    assert main(["sweep", "--eps", "0.5", "--particles", "500", "--collisions", "5", "--warmup", "2",
                 "--workers", "1", "--store", str(stationary), "--quiet"]) == 0
    assert main([*BASE, "--store", str(stationary)]) == 2
    assert "holds a stationary sweep, not a rough-particle sweep" in capsys.readouterr().err
    with open_store(store) as db:
        assert db.result_texts() == before
        with pytest.raises(Exception, match="no velocity histograms"):
            db.histograms(0.9)


@pytest.mark.parametrize("extra, message", [
    (["--roughness", "1.5"], r"must lie in \[-1, 1\]"),
    (["--roughness", "-1"], "no cooling state"),
    (["--inertia", "-0.4"], "inertia .* must be a finite number > 0"),
    (["--s-from", "10"], r"s_from 10 is below 3 relaxation times of theta at \(eps, roughness\) = \(0.7, 0\)"),
    (["--s-end", "23"], "s_end must exceed s_from"),
    (["--collisions", "10"], "--collisions does not apply to --model rough"),
    (["--evolve", "--times", "0,1"], "a transient sweep"),
    (["--state", "white-noise"], "does not apply to --model rough"),
    (["--backend", "reference"], "--backend reference does not apply to --model rough"),
    (["--threads-per-task", "2"], "threads_per_task goes with backend 'parallel', got backend 'fast'"),
])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, extra, message):
    import re

    argv = list(BASE)
    for flag in ("--roughness", "--s-from", "--s-end"):
        if flag in extra:
            i = argv.index(flag)
            del argv[i:i + 2]
    path = tmp_path / "x.sqlite"
    assert main([*argv, *extra, "--store", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and re.search(message, err), err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv, message", [
    (["--roughness", "0.5"], "--roughness goes with --model rough"),
    (["--inertia", "0.4"], "--inertia goes with --model rough"),
    (["--model", "rough"], "--model rough needs --roughness"),
    (["--model", "viscoelastic"], "viscoelastic particles have no cooling state"),
])
def test_model_options_without_their_model_are_refused(tmp_path, capsys, argv, message):
    path = tmp_path / "x.sqlite"
    assert main(["sweep", "--eps", "0.5", "--particles", "500", "--collisions", "5", "--store", str(path),
                 "--quiet", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert not path.exists()


def test_export_has_one_row_per_eps_and_roughness_with_errors(store, tmp_path, capsys):
    capsys.readouterr()
    out_csv = tmp_path / "r.csv"
    assert main(["export", "--store", str(store), "--json", "--csv", str(out_csv)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["kind"] == "rough" and data["params"]["inertia"] == 0.4
    rows = data["rows"]
    assert [(r["eps"], r["roughness"]) for r in rows] == [(0.7, 0.0), (0.7, 0.5), (0.9, 0.0), (0.9, 0.5)]
    for row in rows:
        assert row["replicas"] == 2 and row["err_source"] == "replicas" and row["samples"] >= 4
        for name in ("theta", "a20", "a02", "a11", "rate_tr", "rate_rot", "a2", "a3", "a4", "a5", "a6"):
            assert math.isfinite(row[name]) and row[f"{name}_err"] > 0 and f"{name}_err_batch" in row
    with open_store(store) as db:  # replicas -> the mean and its standard error
        theta = [r["cooling_state"]["theta"] for r in db.rows() if (r["eps"], r["roughness"]) == (0.9, 0.0)]
    assert rows[2]["theta"] == pytest.approx(np.mean(theta)) and rows[2]["theta_err"] == pytest.approx(
        np.std(theta, ddof=1) / np.sqrt(2))
    with open(out_csv, newline="") as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == 4 and float(table[1]["theta"]) == rows[1]["theta"]


def test_the_report_draws_theta_and_the_cumulants_against_both_theories(store, tmp_path, capsys):
    from sonine.theory.rough import temperature_ratio
    from sonine.theory.rough_cumulants import rough_cumulants

    out = tmp_path / "report"
    capsys.readouterr()
    assert main(["report", "--store", str(store), "--out", str(out), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for name in ("rough_theta", "rough_cumulants"):
        assert (out / f"{name}.png").stat().st_size > 0 and (out / f"{name}.pdf").stat().st_size > 0
    rough = data["summary"]["rough"]
    assert rough["points"] == 4 and rough["largest"]["theta_vs_maxwellian"]["n"] == 4
    text = (out / "summary.md").read_text()
    table = [line for line in text.splitlines() if line.startswith("| 0.")]
    assert len(table) == 3 * 4  # theta, cumulants, rates: one row per point
    maxwellian = float(temperature_ratio(0.9, 0.5, 0.4, 3))
    assert any(line.startswith("| 0.9 | 0.5 | 2 |") and f"| {maxwellian:.4g} |" in line for line in table)
    assert f"{rough_cumulants(0.9, 0.5, 0.4, 3).a02:.4g}" in text
    assert "θ, two-temperature (Maxwellian) theory: largest relative difference" in text
    assert "θ, first-Sonine cumulant theory: largest relative difference" in text
    with open(out / "results.csv", newline="") as fh:
        assert len(list(csv.DictReader(fh))) == 4


def test_theta_at_0_9_0_is_the_two_temperature_theory_within_five_sigma_and_ten_percent(tmp_path):
    from sonine.theory.rough import temperature_ratio

    path = tmp_path / "p.sqlite"
    run_rough_sweep(0.9, 0.0, replicas=2, dim=3, particles=2000, seed=11, store=path, s_from=20, s_end=40, workers=1,
                    quiet=True)
    with open_store(path) as db:
        (row,) = db.aggregate()
    theory = float(temperature_ratio(0.9, 0.0, 0.4, 3))
    assert row["samples"] >= 15
    assert abs(row["theta"] - theory) < 5 * row["theta_err"] + 0.10 * theory, (row["theta"], row["theta_err"], theory)
    assert row["rate_tr"] == pytest.approx(row["rate_rot"], rel=0.1)  # one cooling rate in the cooling state


def test_a_rough_sweep_on_the_parallel_backend_is_the_same_bits_for_one_and_two_threads(tmp_path, capsys):
    two = str(min(2, numba.config.NUMBA_NUM_THREADS))
    argv = [*BASE, "--replicas", "1", "--backend", "parallel"]
    paths = [tmp_path / "p1.sqlite", tmp_path / "p2.sqlite"]
    for path, threads in zip(paths, ("1", two)):
        assert main([*argv, "--threads-per-task", threads, "--store", str(path)]) == 0
    with open_store(paths[0]) as a, open_store(paths[1]) as b:
        assert len(a) == 4 and a.result_texts() == b.result_texts()
        assert a.params["backend"] == "parallel" and {r["backend"] for r in a.rows()} == {"parallel"}
    # the backend is part of the store: a resume with another is refused, one without --backend continues
    assert main([*argv[:-2], "--backend", "fast", "--store", str(paths[0])]) == 2
    assert "backend" in capsys.readouterr().err
    assert main([*argv[:-2], "--store", str(paths[0])]) == 0


def test_old_stores_open_as_stationary_stores():
    from pathlib import Path

    fixture = Path(__file__).resolve().parents[1] / "fixtures" / "hcs_store_v010.sqlite"
    with open_store(fixture) as db:
        assert db.kind == "stationary" and not db.transient and "threads" not in next(db.rows())


def test_a_stopped_sweep_keeps_its_finished_tasks_and_resumes_to_the_same_store(tmp_path):
    from sonine.dsmc.transient import evolve
    from sonine.sweep import SweepTaskError

    calls = []

    def stopped_at_the_third(**kw):
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("stopped")
        return evolve(**kw)

    kw = dict(eps="0.9", roughness="0,0.5", dim=3, particles=300, seed=2, s_from=22, s_end=25, quiet=True, workers=1)
    path = tmp_path / "k.sqlite"
    with pytest.raises(SweepTaskError, match="stopped"):
        run_rough_sweep(replicas=2, store=path, _evolve=stopped_at_the_third, **kw)
    with open_store(path) as db:
        assert len(db) == 2
    again = run_rough_sweep(replicas=2, store=path, **kw)
    assert again["tasks_run"] == 2 and again["tasks_done_before"] == 2
    run_rough_sweep(replicas=2, store=tmp_path / "once.sqlite", **kw)
    with open_store(path) as a, open_store(tmp_path / "once.sqlite") as b:
        assert a.result_texts() == b.result_texts()
