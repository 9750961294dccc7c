"""Adaptive precision of a sweep: targets, and the rounds that add replicas until they are met.

A target is either E, the largest quoted sigma(a2) allowed at an eps, or P, the largest
ratio sigma(a_k) / sigma_paper allowed for k = 2..6 (sigma_paper: the standard error that the
paper's 80 x 2e7 independent velocities give, :func:`sonine.stats.power.paper_power`).  Round 1
runs the first replicas at every eps; after each complete round an eps short of the target
gets :func:`next_replicas`.  Every decision is a function of stored results only
(:func:`plan_adaptive` replays the rounds from them), so an interrupted sweep resumes into
the same rounds and the same final store.
"""

from __future__ import annotations

import math

import numpy as np

from sonine._validate import ParameterError, SonineError, check_positive
from sonine.stats import power
from sonine.sweep.aggregate import aggregate_rows
from sonine.sweep.tasks import check_count, eps_from_key, eps_key

__all__ = ["DEFAULT_MAX_REPLICAS", "check_targets", "evaluate_targets", "next_replicas", "plan_adaptive", "replan",
           "short_eps", "adaptive_summary"]

#: Replicas per eps of an adaptive sweep when --max-replicas is not given.
DEFAULT_MAX_REPLICAS = 64
#: The most an eps's replica count grows in one round (a noisy sigma cannot overshoot by more).
_GROWTH = 2


def check_targets(target_error, target_power, max_replicas, replicas) -> tuple[float | None, float | None, int | None]:
    """Checked (target_error, target_power, max_replicas) of an adaptive sweep; ParameterError otherwise.

    At most one target; a target is a finite number > 0; max_replicas an integer >= 1
    (default :data:`DEFAULT_MAX_REPLICAS`) and >= the first round's replicas; without a
    target max_replicas is refused (it would mean nothing).
    """
    if target_error is not None and target_power is not None:
        raise ParameterError("give at most one of target_error and target_power")
    if target_error is None and target_power is None:
        if max_replicas is not None:
            raise ParameterError("max_replicas needs target_error or target_power")
        return None, None, None
    if target_error is not None:
        target_error = check_positive(target_error, "target_error")
    if target_power is not None:
        target_power = check_positive(target_power, "target_power")
    max_replicas = DEFAULT_MAX_REPLICAS if max_replicas is None else check_count(max_replicas, "max_replicas")
    if replicas > max_replicas:
        raise ParameterError(f"max_replicas must be >= replicas ({replicas}), got {max_replicas}")
    return target_error, target_power, max_replicas


def _histograms(rows) -> dict:
    """{eps: (edges, counts of shape (replicas, nbins))} of the given task rows (as Store.histograms)."""
    groups: dict[float, list[dict]] = {}
    for row in rows:
        groups.setdefault(float(row["eps"]), []).append(row)
    out = {}
    for eps, group in groups.items():
        if group[0].get("histogram_counts") is None:
            raise SonineError(f"the stored runs at eps={eps:g} hold no velocity histogram (needed for target_power)")
        out[eps] = (np.asarray(group[0]["histogram_edges"], dtype=float),
                    np.stack([np.asarray(row["histogram_counts"], dtype=np.int64) for row in group]))
    return out


def evaluate_targets(rows, params: dict, target_error=None, target_power=None) -> dict[int, dict]:
    """Per eps key, how far the stored ``rows`` are from the target.

    The errors are the sweep's quoted ones, :func:`sonine.sweep.aggregate.aggregate_rows`
    (``a{k}_err``, pooled over neighbouring eps).  target_error: ratio = a2_err / E.
    target_power: ratio = max over k = 2..6 of sigma(a_k)/sigma_paper / P, with sigma_paper
    from :func:`sonine.stats.power.paper_power` and sigma(a_k) the larger of the two errors there:
    the quoted one (``ratio_a{k}``) and the batch-means one (``ratio_batch_a{k}``, which
    decides ``at_least_paper``).  The larger, because a rule that stops on one noisy
    estimate stops where it happens to fall low (the quoted ratio of R replicas scatters by
    about 1/sqrt(2(R - 1)), 13-18 % for R = 16-32).  Each entry: {"eps", "replicas", "ratio",
    "met" (ratio <= 1), "sigma" {a2..a6}, and for power "power" {a2..a6} (the larger ratio),
    "power_quoted", "power_batch" and "limiting_k"}.
    """
    rows = list(rows)
    table = aggregate_rows(rows, params)
    by_eps = {}
    if target_power is not None:
        for entry in power.paper_power(table, _histograms(rows), int(params["dim"])):
            by_eps[entry["eps"]] = entry
    out = {}
    for row in table:
        sigma = {f"a{k}": float(row[f"a{k}_err"]) for k in range(2, 7)}
        entry = {"eps": row["eps"], "replicas": int(row["replicas"]), "sigma": sigma}
        if target_power is None:
            ratio = sigma["a2"] / target_error
        else:
            p = by_eps[float(row["eps"])]
            quoted = {k: p[f"ratio_a{k}"] for k in range(2, 7)}
            batch = {k: p[f"ratio_batch_a{k}"] for k in range(2, 7)}
            # the larger of the two; where one is NaN (a run of one batch has no batch error) the other
            larger = {k: quoted[k] if math.isnan(batch[k]) else batch[k] if math.isnan(quoted[k])
                      else max(quoted[k], batch[k]) for k in range(2, 7)}
            entry["power"] = {f"a{k}": larger[k] for k in range(2, 7)}
            entry["power_quoted"] = {f"a{k}": quoted[k] for k in range(2, 7)}
            entry["power_batch"] = {f"a{k}": batch[k] for k in range(2, 7)}
            entry["limiting_k"] = max(range(2, 7), key=lambda k: -math.inf if math.isnan(larger[k]) else larger[k])
            ratios = list(larger.values())
            ratio = math.nan if any(math.isnan(r) for r in ratios) else max(ratios) / target_power
        entry["ratio"] = float(ratio)
        entry["met"] = bool(ratio <= 1.0)  # NaN (no error yet) is not met
        out[eps_key(row["eps"])] = entry
    return out


def next_replicas(replicas: int, ratio: float, max_replicas: int) -> int:
    """Replicas for the next round of an eps at ``ratio`` = sigma/target with ``replicas`` now.

    sigma falls as 1/sqrt(R), so R * ratio^2 replicas meet the target; a round adds at
    least one and at most doubles R (a noisy sigma from few replicas must not overshoot far),
    and never passes max_replicas.  ratio <= 1: unchanged.
    """
    if ratio <= 1.0:
        return replicas
    want = replicas * ratio**2 if math.isfinite(ratio) else _GROWTH * replicas
    want = math.ceil(want * (1 - 1e-12))
    return int(min(max_replicas, max(replicas + 1, min(_GROWTH * replicas, want))))


def plan_adaptive(rows, keys, params: dict, first: int, max_replicas: int,
                  target_error=None, target_power=None) -> dict:
    """Replay an adaptive sweep's rounds from its stored task ``rows``; the round to run now.

    Round 1 runs replicas 0..first-1 at every eps.  When a round is complete, each eps
    gets :func:`next_replicas` from :func:`evaluate_targets` of the rows of that round and
    before (replica < its count), so a decision depends only on results that any run of
    the sweep stores identically (each task's seed is fixed): an interrupted sweep
    resumes into the same rounds.  Returns {"targets" {key: replicas}, "round",
    "finished", "evaluation" (of the last complete round; None before), "history"
    (the targets of every round so far)}.
    """
    rows = [row for row in rows if row["eps_key"] in set(keys)]
    done = {(row["eps_key"], row["replica"]) for row in rows}
    targets = {k: first for k in keys}
    evaluation = None
    history = [targets]
    while True:
        if any((k, r) not in done for k in keys for r in range(targets[k])):
            return {"targets": targets, "round": len(history), "finished": False, "evaluation": evaluation,
                    "history": history}
        used = [row for row in rows if row["replica"] < targets[row["eps_key"]]]
        evaluation = evaluate_targets(used, params, target_error, target_power)
        new = {k: next_replicas(targets[k], evaluation[k]["ratio"], max_replicas) for k in keys}
        if new == targets:
            return {"targets": targets, "round": len(history), "finished": True, "evaluation": evaluation,
                    "history": history}
        targets = new
        history.append(targets)


def short_eps(plan: dict) -> list[float]:
    """The eps still short of the target (all of them before the first evaluation)."""
    if plan["evaluation"] is None:
        return [eps_from_key(k) for k in sorted(plan["targets"])]
    return [e["eps"] for k, e in sorted(plan["evaluation"].items()) if not e["met"]]


def replan(db, keys, first: int, max_replicas: int, target_error, target_power) -> dict:
    """:func:`plan_adaptive` of what the open store ``db`` holds now (its rows at ``keys``)."""
    wanted = set(keys)
    rows = [row for row in db.rows() if row["eps_key"] in wanted]
    return plan_adaptive(rows, keys, db.params, first, max_replicas, target_error, target_power)


def adaptive_summary(plan: dict, first: int, max_replicas: int, target_error, target_power) -> dict:
    """The ``adaptive`` entry of a sweep's summary from its last :func:`plan_adaptive`."""
    evaluation = plan["evaluation"]
    return {
        "target_error": target_error,
        "target_power": target_power,
        "max_replicas": max_replicas,
        "first_replicas": first,
        "rounds": plan["round"],
        "replicas_per_round": [[t[k] for k in sorted(t)] for t in plan["history"]],
        "all_met": all(e["met"] for e in evaluation.values()),
        "eps_short": short_eps(plan),
        "eps": [evaluation[k] for k in sorted(evaluation)],
    }
