r"""The finite-N offset of the cooling state's a_k, and the estimate of a_k at infinite N.

A DSMC of N particles (momentum and energy conserved in every collision) does not sample
the Boltzmann HCS itself: its Sonine coefficients carry an O(1/N) offset,

    a_k(N) = a_k(inf) + B_k(eps, d) / N + O(1/N^2),

(in the elastic limit the microcanonical shell gives a_2(N) = -2/(d(N - 1) + 2), B_2 = -2/d; the
snapshots, taken every fixed number of collisions, weight the shell by the total collision rate,
which adds a few % to that offset: tests/statistical/test_finite_n.py).
B_k is measured, not modelled: DSMC at N = 1000 on an eps grid (32 replicas, 4e8
particle-cpp per eps) against the exact a_k(inf) of :func:`sonine.theory.solve_hcs`,
B_k = N (mean a_k(N) - a_k(inf)), with the replica-spread error times N
(``benchmarks/finite_n_study.py grid`` and ``table``; the numbers are in
:mod:`sonine.stats._finite_n_table`).  Between grid points B_k is interpolated linearly in eps.

The estimate at infinite N and its error, k = 2..6:

    a_k(inf) ~ a_k(N) - B_k(eps) / N,   sigma_inf^2 = sigma^2 + (sigma_B / N)^2.

It is reported beside the measured a_k(N), never in its place (columns ``a{k}_inf`` and
``a{k}_inf_err``).  Valid for the cooling state (``state = "hcs"``), eps on the measured
grid's range, the dimensions measured and N at least the N of the measurement (1000: the
1/N law is not extrapolated to smaller N, where O(1/N^2) grows); elsewhere NaN.
Dimensionless, like a_k.
"""

from __future__ import annotations

import math

import numpy as np

from sonine.stats._finite_n_table import FINITE_N_OFFSETS

__all__ = ["FINITE_N_OFFSETS", "finite_n_offset", "infinite_n_estimate", "OFFSET_K"]

#: The coefficients whose offset is tabulated.
OFFSET_K = range(2, 7)


def finite_n_offset(eps: float, dim: int, k: int, particles: int | None = None) -> tuple[float, float]:
    """(B_k, sigma_B) at ``eps`` in ``dim`` dimensions: a_k(N) - a_k(inf) = B_k / N.

    Linear interpolation in eps of the measured table; (NaN, NaN) outside its eps range,
    for a dimension or k it does not hold, and for ``particles`` (the N it is to be applied
    at, if given) below the N it was measured at."""
    table = FINITE_N_OFFSETS.get(int(dim))
    if table is None or k not in OFFSET_K or not math.isfinite(eps):
        return math.nan, math.nan
    if particles is not None and particles < table["particles"]:
        return math.nan, math.nan
    grid = np.asarray(table["eps"], dtype=float)
    if not grid[0] - 1e-9 <= eps <= grid[-1] + 1e-9:
        return math.nan, math.nan
    j = k - OFFSET_K.start
    b = np.interp(eps, grid, np.asarray(table["B"], dtype=float)[:, j])
    s = np.interp(eps, grid, np.asarray(table["B_err"], dtype=float)[:, j])
    return float(b), float(s)


def infinite_n_estimate(value: float, error: float, eps: float, dim: int, particles: int,
                        k: int) -> tuple[float, float]:
    """(a_k(inf) estimate, its error) from a measured a_k(N) +- error at ``particles`` = N:
    a_k(N) - B_k / N and sqrt(error^2 + (sigma_B / N)^2).  NaN where :func:`finite_n_offset` is."""
    b, s = finite_n_offset(eps, dim, k, particles)
    n = float(particles)
    return float(value - b / n), float(math.hypot(error, s / n))
