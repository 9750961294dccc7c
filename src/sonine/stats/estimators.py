r"""Estimators: moments -> Sonine coefficients, batch-means errors, tau_int, histogram edges.

Pure functions of arrays; no randomness.

* Snapshots s = 1..S give m_s[k] = <c^{2k}>_s (k = 0..K, c^2 = v^2/(2T_s),
  eq:ckT).  The estimate of a_k is the linear map (eq:ckak for any d,
  :func:`sonine.theory.coefficients_from_moments`) of the mean moments, which
  equals the mean of the per-snapshot a_k.
* Standard errors by batch means: the S snapshots are cut into B contiguous
  blocks; with A_b the a_k of block b,
  sigma = sqrt( sum_b (A_b - mean A)^2 / (B (B - 1)) ).
  Valid when the blocks are much longer than tau_int.
* tau_int (Sokal's convention): tau = 1/2 + sum_{t>=1} rho(t) in samples,
  summed up to the smallest window M >= 5 tau(M); reported in cpp
  (times the sampling interval).  Then var(mean) ~ 2 tau var / (S dt).
"""

from __future__ import annotations

import math

import numpy as np

from sonine.theory.polynomials import coefficients_from_moments

__all__ = [
    "batch_layout",
    "batch_means",
    "coefficient_errors",
    "integrated_autocorrelation_time",
    "speed_edges",
]


def batch_layout(n_samples: int, batches: int) -> np.ndarray:
    """Batch index of each snapshot: B contiguous blocks of floor(S/B), the last one takes the rest."""
    if batches < 1 or n_samples < 1:
        raise ValueError("need at least one sample and one batch")
    length = n_samples // batches
    idx = np.minimum(np.arange(n_samples) // max(length, 1), batches - 1)
    return idx.astype(np.int64)


def batch_means(samples: np.ndarray, batch_index: np.ndarray, batches: int) -> np.ndarray:
    """Mean of ``samples`` (S, K) within each batch -> (B, K)."""
    samples = np.asarray(samples, dtype=float)
    out = np.zeros((batches, samples.shape[1]))
    counts = np.bincount(batch_index, minlength=batches).astype(float)
    np.add.at(out, batch_index, samples)
    return out / counts[:, None]


def coefficient_errors(batch_moments: np.ndarray, dim: int) -> np.ndarray:
    """Batch-means standard errors of a_0..a_K from per-batch mean moments (B, K+1).

    NaN where fewer than two batches exist.
    """
    bm = np.asarray(batch_moments, dtype=float)
    n_batches = bm.shape[0]
    if n_batches < 2:
        return np.full(bm.shape[1], np.nan)
    coeffs = coefficients_from_moments(bm, dim)
    return coeffs.std(axis=0, ddof=1) / math.sqrt(n_batches)


def integrated_autocorrelation_time(series: np.ndarray, window_factor: float = 5.0) -> float:
    """Sokal's tau_int = 1/2 + sum_{t=1}^{M} rho(t) (in samples) with automatic window.

    ``series`` is 1-d; returns NaN when it has fewer than 4 points or no variance.
    """
    x = np.asarray(series, dtype=float)
    n = x.size
    if n < 4:
        return math.nan
    x = x - x.mean()
    var = float(np.dot(x, x)) / n
    if not var > 0.0 or not math.isfinite(var):
        return math.nan
    size = 1 << (2 * n - 1).bit_length()
    spec = np.fft.rfft(x, size)
    acf = np.fft.irfft(spec * np.conj(spec), size)[:n] / (n * var)
    tau = 0.5
    for m in range(1, n):
        tau += acf[m]
        if m >= window_factor * tau:
            break
    return float(tau)


def speed_edges(c_max: float = 12.0, dc: float = 0.02) -> np.ndarray:
    """The default histogram edges of the reduced speed c: 0, dc, ..., c_max."""
    nbins = round(c_max / dc)
    return np.arange(nbins + 1) * dc


# The speed histogram's density and moments: sonine.analysis.distribution
# (distribution_from_histogram, histogram_moments).
