"""The paper's figures end to end: a sweep over its epsilon grid, then the report.

Brilliantov & Poeschel ran DSMC with 2e7 particles, 80 independent snapshots
per epsilon, for epsilon = 0.10 ... 1.00 in steps of 0.01 (SPEC section 4).
sonine reaches that statistical power from long runs of smaller systems,
averaging many correlated snapshots (spaced 1 collision per particle) and
several independent replicas; the standard errors come from the spread of the
replicas (cross-checked against batch means within each run).

Two scales:

* ``quick`` - the full 91-value grid on 2 cores in at most 10 minutes, with
  sigma(a2) <= 3e-4 at every epsilon (``make paper``);
* ``full`` - at least the paper's statistical power at every epsilon: standard
  errors no larger than 80 independent snapshots of 2e7 particles would give
  (see :func:`paper_equivalent_errors`).  An adaptive sweep
  (``run_sweep(target_power=1)``): 8 replicas per epsilon first, then more, in
  rounds, only where sigma(a_k)/sigma_paper > 1 for some k = 2..6, so each
  epsilon gets the fewest replicas that reach the paper's power (at most 32).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from sonine._validate import ParameterError

__all__ = ["PaperScale", "SCALES", "run_paper", "paper_equivalent_errors", "paper_power", "PAPER_SNAPSHOTS", "PAPER_PARTICLES"]

PAPER_PARTICLES = 20_000_000
PAPER_SNAPSHOTS = 80
PAPER_EPS = "0.1:1.0:0.01"


@dataclass(frozen=True)
class PaperScale:
    """Sweep parameters of one scale of ``sonine paper`` (d = 3, the paper's grid)."""

    name: str
    particles: int
    collisions_per_particle: float
    replicas: int
    eps: str = PAPER_EPS
    dim: int = 3
    seed: int = 2006
    #: adaptive scales: first_replicas in round 1, then more until sigma(a_k)/sigma_paper <= target_power,
    #: at most ``replicas`` per eps
    target_power: float | None = None
    first_replicas: int | None = None


SCALES = {
    # sigma(a2) ~ 1.9e-4 at the worst eps (var x 2 tau_int ~ 4.4 measured at eps = 0.1, N = 1e4);
    # 16 replicas keep the replica-spread error estimate within ~40% of that at 4 sigma.
    "quick": PaperScale("quick", particles=10_000, collisions_per_particle=1000, replicas=16),
    # at most N x cpp x R = 9.6e9 snapshot-velocities >= 1.6e9 x 2 tau_int with tau_int(a2) <= 2.6 cpp
    # (its largest measured value, at eps = 1).  The quick run's power ratios 4.9-6.8 (16 x 1e7)
    # put the paper's power at ~13-25 replicas of 3e8 per eps: found adaptively, from 8.
    "full": PaperScale("full", particles=100_000, collisions_per_particle=3000, replicas=32,
                       target_power=1.0, first_replicas=8),
}


#: The full scale's cost, measured (README: "The full scale, measured to the end at 9 eps"):
#: tasks for the 91 eps (19.6 to 22.6 replicas each) and the collisions/s of one worker of a
#: 2-worker sweep on the 2 vCPUs of the development machine (2.15e7 and 2.76e7 for the two runs).
FULL_SCALE_TASKS = (1790, 2050)
FULL_SCALE_WORKER_RATE = (1.08e7, 1.38e7)


def full_scale_task_collisions() -> float:
    """Accepted collisions of one full-scale task: N/2 per cpp over the sampled and the default warm-up cpp."""
    from sonine.dsmc.engine import DEFAULT_WARMUP_CPP

    cfg = SCALES["full"]
    return cfg.particles / 2 * (cfg.collisions_per_particle + DEFAULT_WARMUP_CPP)


def full_scale_hours(workers: int) -> tuple[float, float]:
    """(fewest, most) hours of ``sonine paper --scale full`` on ``workers`` workers as fast as those measured."""
    per_task = full_scale_task_collisions()
    low = FULL_SCALE_TASKS[0] * per_task / (workers * FULL_SCALE_WORKER_RATE[1])
    high = FULL_SCALE_TASKS[1] * per_task / (workers * FULL_SCALE_WORKER_RATE[0])
    return low / 3600.0, high / 3600.0


def influence_polynomial(k: int, moments, dim: int) -> np.ndarray:
    r"""Coefficients h_0..h_k of the first-order influence function IF_k(u) of a_k, u = c^2.

    A snapshot estimates a_k = sum_p w_p <c^{2p}>, w_p = (-1)^p C(k,p) / M_p, M_p =
    Gamma(p+d/2)/Gamma(d/2) (eq:ckak inverted), with c^2 = v^2 / (2 T_hat) normalised by the
    snapshot's own temperature (eq:ckT).  To first order its error is the particle mean of
    IF_k(u) = sum_{p>=2} w_p u^p - (sum_{p>=2} w_p p m_p / M_1) u, m_p = <c^{2p}>; the p = 1
    term drops out because T_hat is measured.  ``moments`` holds m_0..m_k (or more).
    """
    from scipy.special import binom

    from sonine.theory.polynomials import maxwell_moment

    m = np.asarray(moments, dtype=float)
    p = np.arange(k + 1)
    w = np.where(p % 2 == 0, 1.0, -1.0) * binom(k, p) / maxwell_moment(p, dim)
    h = np.zeros(k + 1)
    h[2:] = w[2:]
    h[1] = -np.sum(w[2:] * p[2:] * m[2 : k + 1]) / maxwell_moment(1, dim)
    return h


def paper_equivalent_errors(moments, dim: int, kmax: int | None = None) -> np.ndarray:
    r"""Standard errors of a_2..a_kmax that the paper's data (80 snapshots x 2e7 particles) would have.

    sigma(a_k) = sqrt(Var IF_k / 1.6e9) with IF_k of :func:`influence_polynomial`: the
    paper's 80 x 2e7 velocities are independent.  Var IF_k needs m_j = <c^{2j}> up to j = 2k.
    ``moments`` holds m_0..m_J (1-d); kmax defaults to J // 2.  Returns k = 2..kmax.
    """
    m = np.asarray(moments, dtype=float)
    kmax = (m.size - 1) // 2 if kmax is None else kmax
    if 2 * kmax > m.size - 1:
        raise ParameterError(f"kmax must be <= {(m.size - 1) // 2} with these moments, got {kmax}")
    out = []
    for k in range(2, kmax + 1):
        h = influence_polynomial(k, m, dim)
        second = sum(h[i] * h[j] * m[i + j] for i in range(k + 1) for j in range(k + 1))
        first = float(h @ m[: k + 1])
        out.append(np.sqrt(max(second - first**2, 0.0) / (PAPER_PARTICLES * PAPER_SNAPSHOTS)))
    return np.array(out)


def paper_power(rows: list[dict], histograms: dict, dim: int, kmax: int = 6) -> list[dict]:
    """Per eps, the ratio of sonine's standard error of a_k to the paper's (k = 2..kmax).

    The paper-equivalent error is sqrt(Var IF_k / 1.6e9) (:func:`influence_polynomial`), with
    IF_k built from the measured moments (eq:ckak of the measured a_0..a_10) and its variance
    evaluated over the pooled speed histogram (bin by bin at the bin's mean c^2, which avoids
    the cancellation of high moments).  A ratio <= 1 means at least the paper's statistical
    power.  Two ratios per coefficient: ``ratio_batch_a{k}`` uses the batch-means error (the
    measured variance and autocorrelation of every run, R x batches degrees of freedom) and
    decides ``at_least_paper``; ``ratio_a{k}`` uses the replica-spread error (R - 1 degrees of
    freedom, so it scatters by ~1/sqrt(2(R-1)) about the first).
    """
    from sonine.theory.polynomials import moments_from_coefficients

    out = []
    for row in rows:
        hist = histograms.get(float(row["eps"]))
        if hist is None:
            continue
        edges, counts = np.asarray(hist[0], float), np.asarray(hist[1])
        pooled = counts.reshape(-1, edges.size - 1).sum(axis=0)
        prob = pooled / pooled.sum()
        # mean c^2 over each shell for a density constant across it
        lo, hi = edges[:-1], edges[1:]
        u = dim * (hi ** (dim + 2) - lo ** (dim + 2)) / ((dim + 2) * (hi**dim - lo**dim))
        coeffs = [1.0, 0.0] + [float(row.get(f"a{k}", np.nan)) for k in range(2, 11)]
        m = moments_from_coefficients(coeffs, dim)
        entry = {"eps": float(row["eps"])}
        ratios = []
        for k in range(2, kmax + 1):
            values = np.polynomial.polynomial.polyval(u, influence_polynomial(k, m, dim))
            var = float(prob @ values**2 - (prob @ values) ** 2)
            paper = np.sqrt(var / (PAPER_PARTICLES * PAPER_SNAPSHOTS))
            entry[f"paper_err_a{k}"] = float(paper)
            entry[f"ratio_a{k}"] = float(row[f"a{k}_err"]) / paper
            entry[f"ratio_batch_a{k}"] = float(row[f"a{k}_err_batch"]) / paper
            ratios.append(entry[f"ratio_batch_a{k}"])
        entry["at_least_paper"] = bool(np.all(np.array(ratios) <= 1.0))
        out.append(entry)
    return out


def run_paper(scale: str, out_dir, workers=None, scheduler=None, quiet=False) -> dict:
    """Run the sweep of ``scale`` into ``out_dir/sweep-SCALE.sqlite`` (resuming it) and write the report there.

    Returns {"scale", "params", "sweep" (the run_sweep summary), "report" (written paths),
    "numbers" (the report's headline numbers)}.
    """
    from sonine.report import key_numbers, write_report
    from sonine.sweep import run_sweep
    from sonine.sweep.runner import check_scheduler

    if scale not in SCALES:
        raise ParameterError(f"scale must be one of {', '.join(SCALES)}, got {scale!r}")
    if workers is not None and scheduler is not None:
        raise ParameterError("give at most one of workers and scheduler")
    check_scheduler(scheduler)  # before anything is written
    cfg = SCALES[scale]
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"out must be a directory, got the file {out}")
    out.mkdir(parents=True, exist_ok=True)
    store = out / f"sweep-{cfg.name}.sqlite"
    adaptive = cfg.target_power is not None
    summary = run_sweep(
        cfg.eps, cfg.dim, cfg.particles, cfg.collisions_per_particle,
        cfg.first_replicas if adaptive else cfg.replicas, cfg.seed, store,
        workers=workers, scheduler=scheduler, quiet=quiet,
        **({"target_power": cfg.target_power, "max_replicas": cfg.replicas} if adaptive else {}),
    )
    from sonine.report.compute import EXACT_STEP, ExactSettings

    # the exact HCS (issue 8): every 0.05 at quick scale, the paper's grid at full scale (cached on disk)
    report = write_report(store, out, exact=ExactSettings.from_environment(EXACT_STEP[cfg.name]))
    power = _write_power(store, out)
    return {
        "scale": cfg.name,
        "params": asdict(cfg),
        "sweep": summary,
        "report": {k: [str(p) for p in v] for k, v in report.paths.items()},
        "numbers": key_numbers(report),
        "paper_power": {
            "file": str(out / "paper_power.csv"),
            "max_ratio_batch": max((max(v for k, v in p.items() if k.startswith("ratio_batch_")) for p in power),
                                   default=None),
            "max_ratio_replicas": max((max(v for k, v in p.items() if k.startswith("ratio_a")) for p in power),
                                      default=None),
            "eps_at_least_paper": sum(p["at_least_paper"] for p in power),
            "eps_total": len(power),
        },
    }


def _write_power(store, out: Path) -> list[dict]:
    """Write paper_power.csv (see :func:`paper_power`) for the sweep in ``store``."""
    from sonine.sweep import open_store
    from sonine.sweep.export import write_csv

    with open_store(store, mode="r") as db:
        rows = db.aggregate()
        dim = int(db.params["dim"])
        histograms = {float(r["eps"]): db.histograms(r["eps"]) for r in rows}
    power = paper_power(rows, histograms, dim)
    write_csv(power, out / "paper_power.csv")
    return power
