r"""Coverage study: how often the quoted error bars of a2..a6 cover the truth.

The library of ``coverage_study.py`` (and of the tests that check its arithmetic,
``tests/unit/test_uncertainty.py`` and ``tests/validate/test_error_coverage.py``, which import
it from this directory).

Many independent quick-size tasks (one DSMC run each, exactly as a sweep task
runs) are grouped into disjoint sets of R replicas; each set is combined into
a value +- sigma by the sweep's own rule (:func:`sonine.sweep.aggregate.combine_replicas`,
or any other rule passed in).  The truth is the grand mean of all M tasks,
which contains the set itself: the deviation of a set mean from it has
variance sigma_R^2 (1 - R/M), so the interval is compared after dividing the
deviation by sqrt(1 - R/M) (exact for Gaussian means; 0.96 for R = 16, M = 200).

A coverage fraction p-hat from G disjoint sets has the binomial error
sqrt(p (1 - p) / G).  Averaging p-hat over many random partitions of the same
M tasks (``partitions``) is the Rao-Blackwellised estimate: its variance is
at most that of one partition, so the binomial error of G sets is a
conservative error bar for it.

Task seeds are SeedSequence([root, eps_key, replica]) as in a sweep, with a
root (:data:`STUDY_SEED`) that no shipped sweep uses.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = [
    "STUDY_SEED",
    "FINE_BATCHES",
    "run_tasks",
    "load_tasks",
    "coverage",
    "batch_coverage",
    "sampling_shape",
    "rare_event",
    "rule_infinite_n",
]

#: Root seed of the coverage study's tasks (distinct from the paper's 2006).
STUDY_SEED = 1212
#: Batches of the stored per-task moments: 100 blocks of 10 cpp at 1000 cpp, which
#: re-form the engine's 20 (or 10, 50) blocks exactly.
FINE_BATCHES = 100


def _one_task(args) -> dict:
    eps, replica, particles, cpp, seed, dim = args
    from sonine.dsmc import simulate
    from sonine.sweep.tasks import eps_key, task_seed

    res = simulate(eps, dim, particles, cpp, seed=task_seed(seed, eps_key(eps), replica), keep_series=True)
    series = res.extra["moment_series"]
    fine = series.reshape(FINE_BATCHES, -1, series.shape[1]).mean(axis=1) \
        if series.shape[0] % FINE_BATCHES == 0 else np.full((FINE_BATCHES, series.shape[1]), np.nan)
    return {"replica": replica, "coefficients": res.coefficients, "coefficient_errors": res.coefficient_errors,
            "tau_int": res.tau_int, "fine_moments": fine, "cpu_seconds": res.cpu_seconds}


def run_tasks(eps: float, tasks, particles: int = 10_000, collisions_per_particle: float = 1000,
              seed: int = STUDY_SEED, dim: int = 3, path=None, progress=None, workers: int = 1) -> dict:
    """Run the tasks ``tasks`` (replica indices) at ``eps``, as a sweep runs them.

    Each task is ``simulate(eps, dim, particles, collisions_per_particle,
    seed=SeedSequence([seed, eps_key, replica]))`` with the engine's defaults
    (warm-up, 1-cpp snapshots, 20 batches).  Returns (and, with ``path``, saves
    to an .npz, appending to what is there) arrays over tasks: replica,
    coefficients (k = 0..10), coefficient_errors (the engine's batch means),
    tau_int, fine_moments (FINE_BATCHES block means of the snapshot moments),
    cpu_seconds.  ``workers`` > 1 runs them in a process pool (same results).
    """
    from concurrent.futures import ProcessPoolExecutor

    old = load_tasks(path) if path is not None and Path(path).exists() else None
    done = set() if old is None else set(old["replica"].tolist())
    out = {name: [] for name in ("replica", "coefficients", "coefficient_errors", "tau_int", "fine_moments",
                                 "cpu_seconds")}
    todo = [(eps, int(r), particles, collisions_per_particle, seed, dim) for r in tasks if int(r) not in done]
    pool = ProcessPoolExecutor(workers) if workers > 1 else None
    try:
        results = pool.map(_one_task, todo) if pool is not None else map(_one_task, todo)
        for i, one in enumerate(results):
            for name in out:
                out[name].append(one[name])
            if path is not None and ((i + 1) % 25 == 0 or i + 1 == len(todo)):
                _save(path, old, out, eps, particles, collisions_per_particle, seed, dim)
            if progress is not None:
                progress(i + 1, len(todo))
    finally:
        if pool is not None:
            pool.shutdown()
    if path is not None:
        return load_tasks(path)
    return {name: np.array(v) for name, v in out.items()} | {"eps": eps}


def _save(path, old, new, eps, particles, cpp, seed, dim):
    arrays = {name: np.array(v) for name, v in new.items()}
    if old is not None:
        arrays = {name: np.concatenate([old[name], arrays[name]]) for name in arrays}
    tmp = Path(str(path) + ".tmp.npz")
    np.savez(tmp, eps=eps, particles=particles, collisions_per_particle=cpp, seed=seed, dim=dim, **arrays)
    tmp.replace(path)


def load_tasks(path) -> dict:
    """The arrays saved by :func:`run_tasks` (sorted by replica)."""
    with np.load(path) as data:
        out = {name: data[name] for name in data.files}
    order = np.argsort(out["replica"])
    for name in ("replica", "coefficients", "coefficient_errors", "tau_int", "fine_moments", "cpu_seconds"):
        out[name] = out[name][order]
    return out


def _binomial(hits: np.ndarray, groups: int) -> tuple[float, float]:
    p = float(np.mean(hits))
    return p, math.sqrt(max(p * (1 - p), 1e-12) / groups)


def coverage(data: dict, rule, replicas: int = 16, levels=(1.0, 2.0), partitions: int = 200,
             seed: int = 0, kmax: int = 6, truth=None) -> dict:
    """Coverage of mean +- level * sigma of ``rule`` over disjoint sets of ``replicas`` tasks.

    data: per-task arrays as :func:`run_tasks` returns (rows are tasks); ``rule(block)``
    takes the same dict restricted to one set and returns (mean, sigma) over k = 2..kmax;
    a rule with the attribute ``partition_rule`` takes the list of all G sets of a partition
    and returns (G, k) arrays (for rules that pool across sets).
    The truth is the grand mean of ``data["coefficients"][:, 2:kmax+1]``, or ``truth`` (k = 2..kmax:
    an independent value such as the exact a_k(inf) of :func:`sonine.theory.solve_hcs`, then without
    the sqrt(1 - R/M) factor; it then also tests the finite-N offset).  Returns
    {"groups": G, "tasks": M, level: (p, binomial error of G sets) arrays over k, "z": the
    (G, k) normalised deviations of the first partition (tasks in replica order), "marked":
    the fraction of sets whose sigma is NaN (marked not reliable)}.  Coverage is counted
    over the sets that are not marked.
    """
    estimates = np.asarray(data["coefficients"])[:, 2:kmax + 1]
    m = estimates.shape[0]
    groups = m // replicas
    if groups < 2:
        raise ValueError(f"need at least {2 * replicas} tasks, got {m}")
    if truth is None:
        truth, shrink = estimates.mean(axis=0), math.sqrt(1.0 - replicas / m)
    else:
        truth, shrink = np.asarray(truth, dtype=float), 1.0
    rng = np.random.default_rng(seed)
    per_task = {name: np.asarray(v) for name, v in data.items() if np.ndim(v) >= 1 and len(v) == m}
    hits = {lv: [] for lv in levels}
    flagged = []
    first_z = None
    for part in range(partitions):
        order = np.arange(m) if part == 0 else rng.permutation(m)
        blocks = [{name: v[order[g * replicas:(g + 1) * replicas]] for name, v in per_task.items()}
                  for g in range(groups)]
        if getattr(rule, "partition_rule", False):
            mean, sigma = rule(blocks)
        else:
            pairs = [rule(b) for b in blocks]
            mean, sigma = np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])
        zs = (np.asarray(mean) - truth) / (np.asarray(sigma) * shrink)
        if first_z is None:
            first_z = zs
        marked = ~np.isfinite(zs)
        flagged.append(np.mean(marked, axis=0))
        with np.errstate(invalid="ignore"):
            for lv in levels:  # among the sets whose error is trusted
                hits[lv].append(np.sum((np.abs(zs) <= lv) & ~marked, axis=0) / np.maximum(np.sum(~marked, axis=0), 1))
    kept = groups * (1.0 - np.mean(flagged, axis=0))
    out = {"groups": groups, "tasks": m, "z": first_z, "marked": np.mean(flagged, axis=0)}
    for lv in levels:
        p = np.mean(hits[lv], axis=0)
        out[lv] = (p, np.sqrt(np.maximum(p * (1 - p), 1e-12) / np.maximum(kept, 1)))
    return out


def batch_coverage(estimates: np.ndarray, errors: np.ndarray, levels=(1.0, 2.0), truth=None) -> dict:
    """Coverage of one run's own interval a_k +- level * s_k (batch means) of the grand mean
    (or of ``truth``, (K,), e.g. the exact a_k(inf)).

    estimates, errors: (M, K).  The grand mean includes the run, hence the
    sqrt(1 - 1/M) factor (none for ``truth``).  Binomial errors over the M runs.
    """
    m = estimates.shape[0]
    if truth is None:
        truth, shrink = estimates.mean(axis=0), math.sqrt(1.0 - 1.0 / m)
    else:
        truth, shrink = np.asarray(truth, dtype=float), 1.0
    z = (estimates - truth) / (errors * shrink)
    out = {"tasks": m, "z": z}
    for lv in levels:
        p = np.mean(np.abs(z) <= lv, axis=0)
        out[lv] = (p, np.sqrt(np.maximum(p * (1 - p), 1e-12) / m))
    return out


def sampling_shape(x: np.ndarray) -> dict:
    """Shape of a sampling distribution: mean, std, skewness, excess kurtosis (with their
    standard errors under normality, sqrt(6/M) and sqrt(24/M)), and the fraction of
    standardised values beyond -3, -2, +2, +3 (normal: 0.00135, 0.0228, 0.0228, 0.00135)."""
    from scipy.stats import kurtosis, skew

    x = np.asarray(x, dtype=float)
    m = x.size
    z = (x - x.mean()) / x.std(ddof=1)
    return {"n": m, "mean": float(x.mean()), "std": float(x.std(ddof=1)),
            "skewness": float(skew(x)), "skewness_err": math.sqrt(6.0 / m),
            "excess_kurtosis": float(kurtosis(x)), "excess_kurtosis_err": math.sqrt(24.0 / m),
            "below_-3": float(np.mean(z < -3)), "below_-2": float(np.mean(z < -2)),
            "above_2": float(np.mean(z > 2)), "above_3": float(np.mean(z > 3))}


def _coefficients_of_blocks(fine_moments: np.ndarray, blocks: int, dim: int = 3) -> np.ndarray:
    """a_k of ``blocks`` contiguous blocks per task from the FINE_BATCHES block moments: (R, blocks, 11)."""
    from sonine.theory.polynomials import coefficients_from_moments

    r, fine, kk = fine_moments.shape
    merged = fine_moments.reshape(r, blocks, fine // blocks, kk).mean(axis=2)
    return coefficients_from_moments(merged, dim)


def rule_spread(block: dict, kmax: int = 6):
    """The plain replica spread: replica mean +- std(ddof=1) / sqrt(R)."""
    from sonine.sweep.aggregate import combine_replicas

    cs = [combine_replicas(block["coefficients"][:, k], block["coefficient_errors"][:, k]) for k in range(2, kmax + 1)]
    return np.array([c["mean"] for c in cs]), np.array([c["err"] for c in cs])


def rule_batch(block: dict, kmax: int = 6):
    """The sweep's cross-check: replica mean +- sqrt(sum s_i^2) / R (batch means, 20 per run)."""
    from sonine.sweep.aggregate import combine_replicas

    cs = [combine_replicas(block["coefficients"][:, k], block["coefficient_errors"][:, k]) for k in range(2, kmax + 1)]
    return np.array([c["mean"] for c in cs]), np.array([c["err_batch"] for c in cs])


def rule_spread_t(block: dict, kmax: int = 6, level: float = 1.0):
    """Replica spread times the Student-t factor t_{R-1}(Phi(level)) / level."""
    from scipy.stats import norm, t

    mean, err = rule_spread(block, kmax)
    r = block["coefficients"].shape[0]
    return mean, err * t.ppf(norm.cdf(level), r - 1) / level


def rule_blocks(block: dict, kmax: int = 6, blocks: int = 20):
    """Replica mean +- the standard error of all R x blocks block estimates about their
    grand mean, sqrt(sum (A - mean)^2 / (RB (RB - 1))) (one pooled batch-means error)."""
    a = _coefficients_of_blocks(block["fine_moments"], blocks)[:, :, 2:kmax + 1].reshape(-1, kmax - 1)
    return block["coefficients"][:, 2:kmax + 1].mean(axis=0), a.std(axis=0, ddof=1) / math.sqrt(a.shape[0])


def rule_max(block: dict, kmax: int = 6):
    """max(replica spread, batch means) per coefficient."""
    mean, s1 = rule_spread(block, kmax)
    _, s2 = rule_batch(block, kmax)
    return mean, np.maximum(s1, s2)


def rule_pooled(blocks: list, kmax: int = 6, spacing: float = 0.01):
    """The sweep's rule (:func:`sonine.stats.uncertainty.pooled_variance`), the G sets of a partition
    standing in for G neighbouring eps on a grid of ``spacing`` (same true variance: an eps
    window of +-0.05 pools 11 sets by the local log-linear fit, fewer at the ends)."""
    from sonine.stats.uncertainty import dominance, pooled_variance, reliable

    a = np.array([b["coefficients"][:, 2:kmax + 1] for b in blocks])  # (G, R, K)
    r = a.shape[1]
    eps = np.arange(len(blocks)) * spacing
    dof = np.full(len(blocks), r - 1)
    vhat, pooled_dof = pooled_variance(eps, a.var(axis=1, ddof=1), dof)
    share = dominance(eps, list(a - a.mean(axis=1, keepdims=True)), vhat)
    sigma = np.sqrt(vhat / r)
    for j, k in enumerate(range(2, kmax + 1)):  # NaN: marked not reliable (no z-statement)
        sigma[:, j] = np.where(reliable(k, pooled_dof[:, j], share[:, j]), sigma[:, j], np.nan)
    return a.mean(axis=1), sigma


rule_pooled.partition_rule = True


def rule_infinite_n(rule, eps: float, dim: int, particles: int, kmax: int = 6):
    """``rule`` with the finite-N offset removed: mean - B_k/N and sigma (+) sigma_B/N, as
    :func:`sonine.stats.finite_n.infinite_n_estimate` forms the columns a{k}_inf of a sweep's table;
    to be scored against the exact a_k(inf)."""
    from sonine.stats.finite_n import finite_n_offset

    b = np.array([finite_n_offset(eps, dim, k, particles) for k in range(2, kmax + 1)])  # (K, 2)

    def corrected(blocks):
        mean, sigma = rule(blocks)
        return np.asarray(mean) - b[:, 0] / particles, np.hypot(sigma, b[:, 1] / particles)

    corrected.partition_rule = getattr(rule, "partition_rule", False)
    return corrected


#: The rules :func:`analyse_file` compares (name -> rule(block) -> (mean, sigma) over k = 2..6).
RULES = {
    "spread": rule_spread,
    "spread_t": rule_spread_t,
    "batch": rule_batch,
    "blocks20": rule_blocks,
    "max": rule_max,
    "pooled": rule_pooled,
}


def rare_event(x: np.ndarray, replicas: int = 16) -> dict:
    """The run farthest from the others and what it does to the grand mean of M runs.

    x: (M,) one coefficient of M runs.  Returns its index, its distance from the mean of the
    other M - 1 in their standard deviations (z_max), and the shift of the grand mean it causes
    in units of one R-replica set's error, (x_max - mean_others) / M / (std_others / sqrt(R)).
    A set without that run, centred on the others, misses a grand-mean truth by this shift:
    for a Gaussian set mean the 1 and 2 sigma coverage becomes Phi(l - s) - Phi(-l - s)
    (``expected_cover1``, ``expected_cover2``).
    """
    from scipy.stats import norm

    x = np.asarray(x, dtype=float)
    i = int(np.argmax(np.abs(x - np.median(x))))
    others = np.delete(x, i)
    z = float((x[i] - others.mean()) / others.std(ddof=1))
    shift = float((x[i] - others.mean()) / x.size / (others.std(ddof=1) / math.sqrt(replicas)))
    return {"index": i, "z_max": z, "shift": shift,
            **{f"expected_cover{lv}": float(norm.cdf(lv - abs(shift)) - norm.cdf(-lv - abs(shift))) for lv in (1, 2)}}


def analyse_file(path, replicas: int = 16, partitions: int = 200, rules=None, exact=None) -> dict:
    """Coverage tables of every rule (16-replica sets), of one run's batch-means interval,
    and the sampling shape of one task's a2..a6, for one file of :func:`run_tasks`.

    ``exact``: a2..a6 at infinite N (:func:`sonine.theory.solve_hcs`); with it the spread and
    pooled rules and one run's batch means are also scored against it (``rules_exact``,
    ``single_run_batch_exact``), and ``offset`` gives (grand mean - exact) with its error and in
    units of one set's error."""
    data = load_tasks(path)
    rules = RULES if rules is None else rules
    out = {"eps": float(data["eps"]), "tasks": int(data["replica"].size),
           "cpu_seconds": float(np.sum(data["cpu_seconds"])), "rules": {}}
    for name, rule in rules.items():
        c = coverage(data, rule, replicas=replicas, partitions=partitions)
        out["rules"][name] = {"groups": c["groups"], "marked": c["marked"].tolist(),
                              **{f"cover{lv:g}": c[lv][0].tolist() for lv in (1.0, 2.0)},
                              **{f"cover{lv:g}_err": c[lv][1].tolist() for lv in (1.0, 2.0)}}
    single = batch_coverage(data["coefficients"][:, 2:7], data["coefficient_errors"][:, 2:7])
    out["single_run_batch"] = {**{f"cover{lv:g}": single[lv][0].tolist() for lv in (1.0, 2.0)},
                               **{f"cover{lv:g}_err": single[lv][1].tolist() for lv in (1.0, 2.0)}}
    out["shape"] = {f"a{k}": sampling_shape(data["coefficients"][:, k]) for k in range(2, 7)}
    out["rare_event"] = {f"a{k}": rare_event(data["coefficients"][:, k], replicas) for k in range(2, 7)}
    if exact is not None:
        exact = np.asarray(exact, dtype=float)
        out["rules_exact"] = {}
        dim, n = int(data.get("dim", 3)), int(data["particles"])
        for name in ("spread", "pooled"):  # as quoted, and as the a{k}_inf estimate of the sweep's table
            for label, rule in ((name, rules[name]), (f"{name}_inf", rule_infinite_n(rules[name], out["eps"], dim, n))):
                c = coverage(data, rule, replicas=replicas, partitions=partitions, truth=exact)
                z = np.where(np.isfinite(c["z"]), c["z"], np.nan)
                out["rules_exact"][label] = {"groups": c["groups"], "marked": c["marked"].tolist(),
                                             "chi2_per_set": np.nanmean(z**2, axis=0).tolist(),
                                             **{f"cover{lv:g}": c[lv][0].tolist() for lv in (1.0, 2.0)},
                                             **{f"cover{lv:g}_err": c[lv][1].tolist() for lv in (1.0, 2.0)}}
        single = batch_coverage(data["coefficients"][:, 2:7], data["coefficient_errors"][:, 2:7], truth=exact)
        out["single_run_batch_exact"] = {**{f"cover{lv:g}": single[lv][0].tolist() for lv in (1.0, 2.0)},
                                         **{f"cover{lv:g}_err": single[lv][1].tolist() for lv in (1.0, 2.0)}}
        a = data["coefficients"][:, 2:7]
        diff = a.mean(axis=0) - exact
        out["offset"] = {"exact": exact.tolist(), "mean_minus_exact": diff.tolist(),
                         "err": (a.std(axis=0, ddof=1) / math.sqrt(a.shape[0])).tolist(),
                         "in_set_sigma": (diff / (a.std(axis=0, ddof=1) / math.sqrt(replicas))).tolist()}
    # how well one run's batch error predicts the true spread of single runs
    out["batch_over_true"] = (np.sqrt(np.mean(data["coefficient_errors"][:, 2:7] ** 2, axis=0))
                              / data["coefficients"][:, 2:7].std(axis=0, ddof=1)).tolist()
    return out
