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
  (checked after the run from the measured variances and autocorrelation
  times; see :func:`paper_equivalent_errors`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from sonine._validate import ParameterError

__all__ = ["PaperScale", "SCALES", "run_paper", "paper_equivalent_errors", "PAPER_SNAPSHOTS", "PAPER_PARTICLES"]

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


SCALES = {
    "quick": PaperScale("quick", particles=10_000, collisions_per_particle=1500, replicas=8),
    "full": PaperScale("full", particles=100_000, collisions_per_particle=8000, replicas=8),
}


def paper_equivalent_errors(moments, dim: int, kmax: int = 5) -> np.ndarray:
    r"""Standard errors of a_2..a_kmax that the paper's data (80 snapshots x 2e7 particles) would have.

    Each a_k is the mean over particles of X_k = sum_{p=0}^{k} (-1)^p C(k,p) c^{2p} / M_p with
    M_p = Gamma(p+d/2)/Gamma(d/2) (eq:ckak inverted), so for 1.6e9 independent velocities
    sigma(a_k) = sqrt(Var X_k / 1.6e9).  Var X_k needs <c^{2j}> up to j = 2k, hence
    kmax <= 5 with the moments up to c^20 that the engine records.  ``moments`` holds
    <c^{2j}>, j = 0..10 (shape (..., 11)); returns shape (..., kmax - 1) for k = 2..kmax.
    """
    from scipy.special import binom

    from sonine.theory.polynomials import maxwell_moment

    m = np.asarray(moments, dtype=float)
    if 2 * kmax > m.shape[-1] - 1:
        raise ParameterError(f"kmax must be <= {(m.shape[-1] - 1) // 2} with these moments, got {kmax}")
    out = []
    for k in range(2, kmax + 1):
        p = np.arange(k + 1)
        w = np.where(p % 2 == 0, 1.0, -1.0) * binom(k, p) / maxwell_moment(p, dim)
        # E[X_k^2] = sum_{p,q} w_p w_q <c^{2(p+q)}>
        second = sum(w[i] * w[j] * m[..., i + j] for i in range(k + 1) for j in range(k + 1))
        first = sum(w[i] * m[..., i] for i in range(k + 1))
        out.append(np.sqrt(np.maximum(second - first**2, 0.0) / (PAPER_PARTICLES * PAPER_SNAPSHOTS)))
    return np.stack(out, axis=-1)


def run_paper(scale: str, out_dir, workers=None, scheduler=None, quiet=False) -> dict:
    """Run the sweep of ``scale`` into ``out_dir/sweep.sqlite`` (resuming it) and write the report there.

    Returns {"scale", "params", "sweep" (the run_sweep summary), "report" (written paths),
    "numbers" (the report's headline numbers)}.
    """
    from sonine.report import key_numbers, write_report
    from sonine.sweep import run_sweep

    if scale not in SCALES:
        raise ParameterError(f"scale must be one of {', '.join(SCALES)}, got {scale!r}")
    cfg = SCALES[scale]
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"out must be a directory, got the file {out}")
    out.mkdir(parents=True, exist_ok=True)
    store = out / f"sweep-{cfg.name}.sqlite"
    summary = run_sweep(
        cfg.eps, cfg.dim, cfg.particles, cfg.collisions_per_particle, cfg.replicas, cfg.seed, store,
        workers=workers, scheduler=scheduler, quiet=quiet,
    )
    report = write_report(store, out)
    return {
        "scale": cfg.name,
        "params": asdict(cfg),
        "sweep": summary,
        "report": {k: [str(p) for p in v] for k, v in report.paths.items()},
        "numbers": key_numbers(report),
    }
