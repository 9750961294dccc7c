"""Adaptive sweeps (--target-error / --target-power): where they stop, the replica cap, resuming after kill -9."""

import os
import sys

import pytest

from sonine.cli import main
from sonine.sweep import open_store, run_sweep
from sonine.sweep.adaptive import evaluate_targets, next_replicas, plan_adaptive

sys.path.insert(0, os.path.dirname(__file__))
from test_sweep_kill import kill_9_once_stored  # noqa: E402

EPS, N, CPP, WARMUP, SEED = "0.3,0.6,0.9", 500, 40, 5, 11
TINY = dict(warmup_cpp=WARMUP, workers=1, quiet=True)


def _first_sigma(tmp_path) -> dict:
    """The batch-means sigma(a2) of 2 replicas per eps (steadier than the spread of 2): sets the target's scale."""
    path = tmp_path / "probe.sqlite"
    run_sweep(EPS, 3, N, CPP, 2, SEED, path, **TINY)
    with open_store(path) as db:
        return {row["eps"]: row["a2_err_batch"] for row in db.aggregate()}


def _check_rounds(store, summary, target_error=None, target_power=None):
    """Replay the rounds from the store with the public pieces: each round adds replicas exactly where
    the round before was short of the target (by next_replicas), and the last round is met or capped."""
    ad = summary["adaptive"]
    with open_store(store) as db:
        rows = list(db.rows())
        params = db.params
        counts = {}
        for row in rows:
            counts[row["eps_key"]] = counts.get(row["eps_key"], 0) + 1
    keys = sorted(counts)
    rounds = [dict(zip(keys, r)) for r in ad["replicas_per_round"]]
    assert rounds[-1] == counts  # the store holds exactly the tasks the rounds asked for
    assert rounds[0] == {k: ad["first_replicas"] for k in keys}
    for before, after in zip(rounds, rounds[1:] + [None]):
        used = [row for row in rows if row["replica"] < before[row["eps_key"]]]
        ev = evaluate_targets(used, params, target_error, target_power)
        for k in keys:
            wanted = next_replicas(before[k], ev[k]["ratio"], ad["max_replicas"])
            if after is None:  # the last round: nothing more to add
                assert wanted == before[k]
                assert ev[k]["met"] or before[k] == ad["max_replicas"]
            else:
                assert after[k] == wanted
                assert (after[k] > before[k]) == (not ev[k]["met"] and before[k] < ad["max_replicas"])
    return rounds, ev


def test_target_error_stops_where_met_with_the_quoted_error(tmp_path):
    sigma = _first_sigma(tmp_path)
    target = 0.6 * max(sigma.values())  # about 3 times the replicas of round 1 at the worst eps
    store = tmp_path / "adaptive.sqlite"
    summary = run_sweep(EPS, 3, N, CPP, 2, SEED, store, target_error=target, max_replicas=20, **TINY)
    ad = summary["adaptive"]
    assert ad["all_met"] and ad["eps_short"] == [] and ad["rounds"] >= 2
    rounds, last = _check_rounds(store, summary, target_error=target)
    assert all(2 <= n < 20 for n in rounds[-1].values()) and max(rounds[-1].values()) > 2
    with open_store(store) as db:  # the reported sigma is the sweep's quoted error of the final store
        table = {row["eps"]: row for row in db.aggregate()}
    for entry in ad["eps"]:
        assert entry["sigma"]["a2"] == table[entry["eps"]]["a2_err"] <= target
        assert entry["replicas"] == table[entry["eps"]]["replicas"]
        assert entry["met"] and entry["ratio"] == pytest.approx(entry["sigma"]["a2"] / target)
    assert any(rounds[-1][k] > rounds[-2][k] for k in rounds[-1])  # the last round was needed
    # rerunning is a no-op: the decisions come from the stored results only
    again = run_sweep(EPS, 3, N, CPP, 2, SEED, store, target_error=target, max_replicas=20, **TINY)
    assert again["tasks_run"] == 0 and again["adaptive"]["eps"] == ad["eps"]


def test_target_power_and_max_replicas_cap(tmp_path):
    store = tmp_path / "power.sqlite"
    # the paper's power is far out of reach at N = 500: every eps stops at the cap
    summary = run_sweep(EPS, 3, N, CPP, 2, SEED, store, target_power=1.0, max_replicas=5, **TINY)
    ad = summary["adaptive"]
    assert not ad["all_met"] and ad["eps_short"] == [0.3, 0.6, 0.9]
    assert ad["replicas_per_round"] == [[2, 2, 2], [4, 4, 4], [5, 5, 5]]
    rounds, last = _check_rounds(store, summary, target_power=1.0)
    assert all(entry["replicas"] == 5 and entry["ratio"] > 1 and entry["limiting_k"] in range(2, 7)
               for entry in ad["eps"])
    # the decision takes the larger of the quoted and the batch-means ratio of paper_power, for every k
    from sonine.stats.power import paper_power
    from sonine.sweep.adaptive import _histograms

    with open_store(store) as db:
        rows = list(db.rows())
        power = {p["eps"]: p for p in paper_power(db.aggregate(), _histograms(rows), 3)}
    for entry in ad["eps"]:
        p = power[entry["eps"]]
        for k in range(2, 7):
            assert entry["power_quoted"][f"a{k}"] == p[f"ratio_a{k}"]
            assert entry["power_batch"][f"a{k}"] == p[f"ratio_batch_a{k}"]
            assert entry["power"][f"a{k}"] == max(p[f"ratio_a{k}"], p[f"ratio_batch_a{k}"])
        assert entry["ratio"] == max(entry["power"].values())
        assert entry["power"][f"a{entry['limiting_k']}"] == entry["ratio"]
    with open_store(store) as db:
        assert len(db) == 15
    # a reachable power: P at 0.7 of the first round's worst ratio
    with open_store(store) as db:
        plan = plan_adaptive(list(db.rows()), sorted(rounds[0]), db.params, 2, 2, target_power=1.0)
    assert plan["finished"] and plan["targets"] == rounds[0]  # capped at 2: round 1 is all
    worst = max(e["ratio"] for e in plan["evaluation"].values())
    reach = tmp_path / "reach.sqlite"
    summary = run_sweep(EPS, 3, N, CPP, 2, SEED, reach, target_power=0.7 * worst, max_replicas=30, **TINY)
    assert summary["adaptive"]["all_met"]
    _check_rounds(reach, summary, target_power=0.7 * worst)
    with open_store(reach) as db:  # met by both errors, so also by the batch error of at_least_paper
        rows = list(db.rows())
        for p in paper_power(db.aggregate(), _histograms(rows), 3):
            assert all(max(p[f"ratio_a{k}"], p[f"ratio_batch_a{k}"]) <= 0.7 * worst for k in range(2, 7))


def test_target_power_falls_back_to_the_quoted_ratio_where_the_batch_one_is_nan(tmp_path, monkeypatch):
    """A run of one batch has no batch-means error: the decision then takes the quoted ratio alone."""
    import math

    import sonine.stats.power

    store = tmp_path / "nan.sqlite"
    run_sweep(EPS, 3, N, CPP, 2, SEED, store, **TINY)
    with open_store(store) as db:
        rows, params = list(db.rows()), db.params
    both = evaluate_targets(rows, params, target_power=1.0)
    real = sonine.stats.power.paper_power

    def no_batch(*args, **kwargs):
        out = real(*args, **kwargs)
        for entry in out:
            entry["ratio_batch_a3"] = math.nan
        return out

    monkeypatch.setattr(sonine.stats.power, "paper_power", no_batch)
    for key, entry in evaluate_targets(rows, params, target_power=1.0).items():
        assert entry["power"]["a3"] == entry["power_quoted"]["a3"] == both[key]["power_quoted"]["a3"]
        assert math.isfinite(entry["ratio"]) and entry["power"]["a2"] == both[key]["power"]["a2"]


def test_bad_targets_exit_2_one_line_and_write_nothing(tmp_path, capsys):
    base = ["sweep", "--eps", "0.5", "--particles", "500", "--collisions", "20", "--warmup", "5", "--workers", "1"]
    for extra, word in [
        (["--target-error", "0"], "target_error"),
        (["--target-error", "-1e-3"], "target_error"),
        (["--target-error", "nan"], "target-error"),
        (["--target-power", "0"], "target_power"),
        (["--target-error", "1e-3", "--max-replicas", "0"], "max_replicas"),
        (["--target-error", "1e-3", "--max-replicas", "2.5"], "max_replicas"),
        (["--target-error", "1e-3", "--target-power", "1"], "at most one"),
        (["--max-replicas", "4"], "needs target_error"),
        (["--target-error", "1e-3", "--replicas", "5", "--max-replicas", "4"], "max_replicas"),
    ]:
        store = tmp_path / "bad.sqlite"
        assert main([*base, "--store", str(store), *extra]) == 2, extra
        out, err = capsys.readouterr()
        lines = err.strip().splitlines()
        assert out == "" and len(lines) == 1 and word in lines[0], (extra, err)
        assert list(tmp_path.iterdir()) == []


def test_kill_9_in_a_later_round_then_resume_equals_uninterrupted(tmp_path):
    eps, n, cpp, first, cap = "0.4,0.6,0.8", 2000, 400, 2, 4
    args = ["sweep", "--eps", eps, "--dim", "3", "--particles", str(n), "--collisions", str(cpp),
            "--replicas", str(first), "--seed", str(SEED), "--warmup", str(WARMUP), "--quiet",
            "--target-error", "1e-9", "--max-replicas", str(cap)]
    store = tmp_path / "killed.sqlite"
    kill_9_once_stored(args, store, tmp_path / "sweep.log", rows=3 * first + 1, poll=0.005)  # inside round 2
    with open_store(store) as db:
        done = len(db)
    assert 3 * first < done < 3 * cap, "the kill did not land inside round 2"

    kwargs = dict(warmup_cpp=WARMUP, quiet=True, target_error=1e-9, max_replicas=cap)
    resumed = run_sweep(eps, 3, n, cpp, first, SEED, store, workers=1, **kwargs)
    assert resumed["tasks_done_before"] == done and resumed["tasks_run"] == 3 * cap - done
    reference = tmp_path / "reference.sqlite"
    straight = run_sweep(eps, 3, n, cpp, first, SEED, reference, workers=1, **kwargs)
    assert resumed["adaptive"]["eps"] == straight["adaptive"]["eps"]
    assert resumed["adaptive"]["replicas_per_round"] == [[2, 2, 2], [4, 4, 4]]
    with open_store(store) as a, open_store(reference) as b:
        assert a.result_texts() == b.result_texts()
