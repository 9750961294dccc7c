"""The paper's figures end to end: a sweep over its epsilon grid, then the report.

Brilliantov & Poeschel ran DSMC with 2e7 particles, 80 independent snapshots
per epsilon, for epsilon = 0.10 ... 1.00 in steps of 0.01.
sonine reaches that statistical power from long runs of smaller systems,
averaging many correlated snapshots (spaced 1 collision per particle) and
several independent replicas; the standard errors come from the spread of the
replicas (cross-checked against batch means within each run).

Two scales:

* ``quick`` - the full 91-value grid on 2 cores in at most 10 minutes, with
  sigma(a2) <= 3e-4 at every epsilon (``make paper``);
* ``full`` - at least the paper's statistical power at every epsilon: standard
  errors no larger than 80 independent snapshots of 2e7 particles would give
  (see :mod:`sonine.stats.power`).  An adaptive sweep
  (``run_sweep(target_power=1)``): 8 replicas per epsilon first, then more, in
  rounds, only where sigma(a_k)/sigma_paper > 1 for some k = 2..6, so each
  epsilon gets the fewest replicas that reach the paper's power (at most 32).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

from sonine._validate import ParameterError
from sonine.stats._moved import forward
from sonine.stats.power import PAPER_PARTICLES, PAPER_SNAPSHOTS

__all__ = ["PaperScale", "SCALES", "run_paper", "PAPER_SNAPSHOTS", "PAPER_PARTICLES"]

# The equivalent-error model lives in sonine.stats.power; the old names here warn and forward.
__getattr__ = forward(__name__, {name: "sonine.stats.power"
                                 for name in ("influence_polynomial", "paper_equivalent_errors", "paper_power")})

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


#: The full scale's cost, measured by running 9 of the 91 eps to the end (documentation, page
#: 'Speed', section 'Sweeps'):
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
    from sonine.report.exact import EXACT_STEP, ExactSettings

    # the exact HCS: every 0.05 at quick scale, the paper's grid at full scale (cached on disk)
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
    """Write paper_power.csv (see :func:`sonine.stats.power.paper_power`) for the sweep in ``store``."""
    from sonine.stats.power import paper_power
    from sonine.sweep import open_store
    from sonine.sweep.export import write_csv

    with open_store(store, mode="r") as db:
        rows = db.aggregate()
        dim = int(db.params["dim"])
        histograms = {float(r["eps"]): db.histograms(r["eps"]) for r in rows}
    power = paper_power(rows, histograms, dim)
    write_csv(power, out / "paper_power.csv")
    return power
