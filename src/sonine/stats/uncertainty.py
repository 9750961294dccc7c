r"""The uncertainty rule of sonine's a_k: replica variances pooled across neighbouring eps.

Why.  a5 and a6 rest on <c^10> and <c^12>, which rare fast particles carry: at
N = 1e4, 1000 cpp, eps = 0.5 the sampling distribution of one run's a6 has
skewness 2.98 and excess kurtosis 13.3 over 320 runs (``benchmarks/coverage_study.py``).  The
variance of R = 16 such replicas is then itself a noisy estimate, and it is
small exactly when the replicas missed the rare large values, i.e. when their
mean is off: the interval mean +- s/sqrt(R) under-covers.  The variance of one
replica varies smoothly with eps, so it is estimated from the replicas of all
eps within ``half_width`` of eps_i (a weighted local log-linear fit in eps, weights
the degrees of freedom R_j - 1), which has ~10x the degrees of freedom and is
almost independent of the mean at eps_i:

    sigma_k(eps_i) = sqrt( vhat_k(eps_i) / R_i ),   vhat_k(eps_i) = exp(alpha),
    sum_{|eps_j - eps_i| <= h} (R_j - 1) (s_kj^2 / mu_j - 1) (1, eps_j - eps_i) = 0,
    mu_j = exp(alpha + beta (eps_j - eps_i)),

with s_kj^2 = var(a_k^(r), ddof=1) over the replicas at eps_j: a log-linear
trend, because the variance of a6 falls by a factor ~500 from eps = 0.5 to 0.7,
fitted by the gamma-family estimating equations, which are unbiased for sample
variances (a least-squares fit of log s^2 is not).  Fewer than three distinct
eps in the window fall back to the weighted mean of the s_kj^2 (a single eps to
its own spread).  The pooled degrees of
freedom sum_j (R_j - 1) are reported; below :data:`MIN_POOLED_DOF` the rule is
not trusted for k >= :data:`FIRST_FRAGILE_K`, nor where one replica carries more
than half of the pooled variance (:func:`dominance`, :func:`reliable`).

Units: those of a_k (dimensionless).  Valid for any grid; the coverage that
justifies it was measured at the quick scale (see the documentation, page
'Error bars', section 'Coverage at the quick scale').
"""

from __future__ import annotations

import numpy as np

__all__ = ["POOL_HALF_WIDTH", "MIN_POOLED_DOF", "FIRST_FRAGILE_K", "RELIABLE_RUN_SIZE", "MIN_BATCHES", "MAX_DOMINANCE",
           "dominance", "pooled_variance", "reliable", "reliable_single_run"]

#: Half-width in eps of the window whose replica variances are pooled (11 values of the paper's 0.01 grid).
POOL_HALF_WIDTH = 0.05
#: Pooled degrees of freedom below which the error of a_k, k >= FIRST_FRAGILE_K, is not trusted.
MIN_POOLED_DOF = 60
#: The lowest k whose per-run sampling distribution is too skewed for a 15-dof variance (a4: skewness 0.6).
FIRST_FRAGILE_K = 4
#: N x cpp of one run (particle-collisions per particle) from which its batch-means error of a_k,
#: k >= FIRST_FRAGILE_K, is trusted: the size of the verified 16-replica quick-scale estimate.
RELIABLE_RUN_SIZE = 1.6e8
#: Largest share of the pooled variance one replica may carry (:func:`dominance`).
MAX_DOMINANCE = 0.5
#: Fewest batch-means blocks of one run whose error is trusted (the engine's default for >= 400 snapshots).
MIN_BATCHES = 20


def pooled_variance(eps, variances, dof, half_width: float = POOL_HALF_WIDTH, at=None):
    """Pooled per-replica variance at every eps and its degrees of freedom (see the module notes).

    eps: (n,) restitution values; variances: (n,) or (n, K) replica variances s^2
    (NaN where unknown); dof: (n,) degrees of freedom R_j - 1.  Returns
    (vhat, pooled_dof), shapes like ``variances`` and (n,) or (n, K); ``at``: indices of the
    eps to evaluate (default all; the others are NaN / 0).
    """
    e = np.asarray(eps, dtype=float)
    v = np.asarray(variances, dtype=float)
    squeeze = v.ndim == 1
    v = v[:, None] if squeeze else v
    w_all = np.asarray(dof, dtype=float)
    out = np.full(v.shape, np.nan)
    out_dof = np.zeros(v.shape)
    for i in range(e.size) if at is None else np.atleast_1d(at):
        near = np.abs(e - e[i]) <= half_width + 1e-9
        for k in range(v.shape[1]):
            use = near & np.isfinite(v[:, k]) & (w_all > 0)
            if not use.any():
                continue
            x, y, w = e[use] - e[i], v[use, k], w_all[use]
            value = float(np.sum(w * y) / np.sum(w))
            if np.unique(x).size >= 3 and value > 0:
                value = _log_linear_intercept(x, y, w, value)
            out[i, k] = value
            out_dof[i, k] = float(np.sum(w))
    return (out[:, 0], out_dof[:, 0]) if squeeze else (out, out_dof)


def _log_linear_intercept(x, y, w, start: float, iterations: int = 100) -> float:
    """exp(alpha) of the gamma-family fit y ~ exp(alpha + beta x) with weights w (Newton, else Fisher scoring).

    Solves sum w (y / mu - 1) (1, x) = 0, mu = exp(alpha + beta x): estimating
    equations that are unbiased for sample variances (E s^2 = mu), unlike a fit
    of log s^2.  (The root is still a non-linear function of the s^2: for replicas
    as skewed as a6's it is low by a few per cent, see tests/unit/test_uncertainty.py.)
    """
    theta = np.array([np.log(start), 0.0])
    design = np.stack([np.ones_like(x), x], axis=1)
    fisher = design.T @ (w[:, None] * design)  # expected information: safe, linear convergence
    newton = True
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for _ in range(iterations):
            r = w * y / np.exp(design @ theta)
            score = design.T @ (r - w)
            hess = design.T @ (r[:, None] * design) if newton else fisher
            step = np.linalg.solve(hess, score) if np.all(np.isfinite(hess)) else np.full(2, np.nan)
            if newton and not (np.all(np.isfinite(step)) and np.max(np.abs(step)) < 5.0):
                newton = False  # far from the root: fall back to Fisher scoring
                step = np.linalg.solve(fisher, score)
            if not np.all(np.isfinite(step)):
                return start
            theta = theta + step
            if np.max(np.abs(step)) < 1e-13:
                break
    value = float(np.exp(theta[0]))
    return value if np.isfinite(value) and value > 0 else start


def dominance(eps, deviations, vhat, half_width: float = POOL_HALF_WIDTH) -> np.ndarray:
    """Largest share of one replica in the pooled variance of each eps's window, D in (0, 1].

    deviations: per eps an (R_j, K) array of a_k^(r) - mean_j; vhat: (n, K) pooled variances
    (:func:`pooled_variance`).  With z_rj = deviation / sqrt(vhat_j) over the window,
    D = max z^2 / sum z^2.  About 2 ln(n) / n for Gaussian replicas (0.06 for 176 of them);
    0.14 for a6 at eps = 0.5 (320 quick-size runs), 0.87 at eps = 0.7, where one run of 320
    lies 47 standard deviations of the others above their mean: one rare fast particle
    carries the variance, and the error cannot be trusted (:data:`MAX_DOMINANCE`).
    """
    e = np.asarray(eps, dtype=float)
    v = np.asarray(vhat, dtype=float)
    out = np.full(v.shape, np.nan)
    for i in range(e.size):
        near = np.flatnonzero(np.abs(e - e[i]) <= half_width + 1e-9)
        with np.errstate(invalid="ignore", divide="ignore"):  # zero variance: NaN, not a mark
            z2 = [np.asarray(deviations[j], dtype=float) ** 2 / v[j] for j in near
                  if deviations[j] is not None and len(deviations[j]) >= 2]
            if z2:
                z2 = np.concatenate(z2, axis=0)
                finite = np.isfinite(z2).any(axis=0)
                top = np.max(np.where(np.isfinite(z2), z2, -np.inf), axis=0)
                total = np.sum(np.where(np.isfinite(z2), z2, 0.0), axis=0)
                out[i] = np.where(finite & (total > 0), top / np.where(total > 0, total, 1.0), np.nan)
    return out


def reliable(k: int, pooled_dof, dominance_share=0.0) -> np.ndarray:
    """Whether the pooled error of a_k is trusted: no replica carries more than MAX_DOMINANCE of
    the pooled variance, and k < FIRST_FRAGILE_K or pooled dof >= MIN_POOLED_DOF."""
    d = np.asarray(pooled_dof, dtype=float)
    share = np.nan_to_num(np.asarray(dominance_share, dtype=float), nan=0.0)
    return ((k < FIRST_FRAGILE_K) | (d >= MIN_POOLED_DOF)) & (share <= MAX_DOMINANCE)


def reliable_single_run(k: int, particles: int, collisions_per_particle: float, batches: int) -> bool:
    """Whether one run's batch-means error of a_k is trusted (``sonine run``, one-replica rows).

    Needs at least :data:`MIN_BATCHES` batches (the engine's default layout for
    >= 400 snapshots; with fewer the error has too few degrees of freedom), and
    for a_k, k >= FIRST_FRAGILE_K, N x cpp >= RELIABLE_RUN_SIZE: below it the
    measured coverage of one quick-size run (N x cpp = 1e7) is too low (see the
    documentation, page 'Error bars', section 'Coverage at the quick scale').
    """
    if batches < MIN_BATCHES:
        return False
    return k < FIRST_FRAGILE_K or particles * collisions_per_particle >= RELIABLE_RUN_SIZE
