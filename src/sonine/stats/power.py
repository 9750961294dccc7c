r"""The statistical power of a DSMC estimate of a_k against a reference data set of independent velocities.

The reference is Brilliantov & Poeschel's data: 80 independent snapshots of 2e7 particles
(:data:`PAPER_SNAPSHOTS` x :data:`PAPER_PARTICLES` = 1.6e9 velocities).  Their standard error
of a_k is that of the particle mean of the first-order influence function IF_k of the a_k
estimator (:func:`influence_polynomial`):

    sigma_paper(a_k) = sqrt( Var IF_k(c^2) / 1.6e9 ),

its variance taken over the moments (:func:`paper_equivalent_errors`) or over a measured
speed histogram (:func:`paper_power`).  A ratio sigma(a_k) / sigma_paper <= 1 means at least
the reference's statistical power.  Dimensionless, like a_k; any d.
"""

from __future__ import annotations

import numpy as np

from sonine._validate import ParameterError

__all__ = ["PAPER_PARTICLES", "PAPER_SNAPSHOTS", "influence_polynomial", "paper_equivalent_errors", "paper_power"]

#: Particles of one snapshot of the reference data.
PAPER_PARTICLES = 20_000_000
#: Independent snapshots of the reference data.
PAPER_SNAPSHOTS = 80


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
