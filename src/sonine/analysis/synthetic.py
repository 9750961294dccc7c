r"""Synthetic reduced-speed distributions with a known exponential tail (for tests and demos).

Two families of isotropic densities f~(c) on the d-dimensional c-space:

* ``exponential``: f~(c) = B exp(-b c) for every c.  The speed then follows a
  Gamma(d, 1/b) law, sampled exactly.  With b = sqrt(2(d+1)) its
  temperature is the reduced one, <c^2> = d/2.
* ``crossover``: f~(c) proportional to exp(-b (sqrt(c^2 + s^2) - s)), a Gaussian
  core exp(-b c^2 / (2 s)) for c << s that crosses over to the exact tail
  B exp(-b c) for c >> s.  s is solved so that <c^2> = d/2 (eq:Tdef), so the
  tail exponent in reduced units is exactly b.  This mimics the homogeneous
  cooling state: Maxwell-like bulk, exponential tail beyond c ~ s.

Samples are drawn from a ``numpy.random.Generator`` built from the seed
(int, SeedSequence or Generator); no global state.
"""

from __future__ import annotations

import numpy as np
from scipy import integrate, optimize
from scipy.special import gammainc, gammaln

from sonine._validate import ParameterError, check_dim, check_positive
from sonine.theory.polynomials import coefficients_from_moments

__all__ = [
    "as_generator",
    "exponential_tail_speeds",
    "crossover_parameter",
    "crossover_density",
    "crossover_speeds",
    "crossover_coefficients",
    "maxwell_speeds",
    "exponential_bin_probabilities",
    "crossover_bin_probabilities",
    "multinomial_histogram",
]


def as_generator(seed) -> np.random.Generator:
    """A Generator from an int, a SeedSequence or a Generator (returned as is)."""
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, np.random.SeedSequence):
        return np.random.default_rng(seed)
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        return np.random.default_rng(np.random.SeedSequence(int(seed)))
    raise ParameterError(f"seed must be an int, a numpy SeedSequence or a Generator, got {seed!r}")


def maxwell_speeds(dim: int, size: int, seed) -> np.ndarray:
    """Reduced speeds of the Maxwellian phi(c) = pi^{-d/2} exp(-c^2): c^2 ~ Gamma(d/2, 1)."""
    dim = check_dim(dim)
    return np.sqrt(as_generator(seed).gamma(0.5 * dim, 1.0, size=int(size)))


def exponential_tail_speeds(b: float, dim: int, size: int, seed) -> np.ndarray:
    """Speeds of f~(c) = B exp(-b c) in d dimensions: c ~ Gamma(shape=d, scale=1/b), exact."""
    dim = check_dim(dim)
    b = check_positive(b, "b")
    return as_generator(seed).gamma(float(dim), 1.0 / b, size=int(size))


def _log_density(c, b, s):
    return -b * (np.sqrt(c * c + s * s) - s)


def _radial_moment(k2: float, b: float, s: float, dim: int) -> float:
    """int_0^inf c^{d-1+k2} exp(-b(sqrt(c^2+s^2)-s)) dc, by quadrature."""
    upper = s + 80.0 / b + 10.0
    f = lambda c: c ** (dim - 1 + k2) * np.exp(_log_density(c, b, s))
    return integrate.quad(f, 0.0, upper, limit=400, epsabs=0.0, epsrel=1e-12)[0] + integrate.quad(
        f, upper, np.inf, limit=200
    )[0]


def crossover_parameter(b: float, dim: int) -> float:
    """The core width s of the crossover family for which <c^2> = d/2, given the tail exponent b.

    Needs b > sqrt(2(d+1)) (the pure exponential's value, reached as s -> 0).
    """
    dim = check_dim(dim)
    b = check_positive(b, "b")
    b_min = np.sqrt(2.0 * (dim + 1))
    if b <= b_min * (1 + 1e-9):
        raise ParameterError(f"b must exceed sqrt(2(d+1)) = {b_min:.4f} for the crossover family, got {b}")

    def excess(log_s):
        s = np.exp(log_s)
        return _radial_moment(2, b, s, dim) / _radial_moment(0, b, s, dim) - 0.5 * dim

    return float(np.exp(optimize.brentq(excess, np.log(1e-6), np.log(10.0 * b + 10.0), xtol=1e-13)))


def crossover_density(c, b: float, dim: int, s: float | None = None):
    """The normalised crossover density f~(c) (per d^d c), s from :func:`crossover_parameter`."""
    dim = check_dim(dim)
    s = crossover_parameter(b, dim) if s is None else float(s)
    area = 2.0 * np.exp(0.5 * dim * np.log(np.pi) - gammaln(0.5 * dim))
    norm = area * _radial_moment(0, b, s, dim)
    return np.exp(_log_density(np.asarray(c, dtype=float), b, s)) / norm


def crossover_coefficients(b: float, dim: int, kmax: int = 6, s: float | None = None) -> np.ndarray:
    """The exact Sonine coefficients a_0..a_kmax of the crossover density (from its moments <c^{2k}>)."""
    dim = check_dim(dim)
    s = crossover_parameter(b, dim) if s is None else float(s)
    z = _radial_moment(0, b, s, dim)
    m = np.array([_radial_moment(2 * k, b, s, dim) / z for k in range(kmax + 1)])
    return coefficients_from_moments(m, dim)


def crossover_speeds(b: float, dim: int, size: int, seed, s: float | None = None) -> np.ndarray:
    """Speeds drawn from the crossover density by inverting its radial CDF on a fine grid.

    The grid (2e5 points up to where the density has fallen by e^-60 below its
    peak) makes the CDF accurate to ~1e-9; linear interpolation between nodes.
    """
    dim = check_dim(dim)
    s = crossover_parameter(b, dim) if s is None else float(s)
    c_max = s + 70.0 / b + np.sqrt(70.0) + 5.0
    grid = np.linspace(0.0, c_max, 200_001)
    log_w = (dim - 1) * np.log(np.maximum(grid, 1e-300)) + _log_density(grid, b, s)
    w = np.exp(log_w - log_w.max())
    w[0] = 0.0 if dim > 1 else w[0]
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(grid))])
    cdf /= cdf[-1]
    u = as_generator(seed).random(int(size))
    return np.interp(u, cdf, grid)


def exponential_bin_probabilities(edges, b: float, dim: int) -> np.ndarray:
    """Exact probability of each speed bin under f~(c) = B exp(-b c): Gamma(d, 1/b) CDF differences."""
    dim = check_dim(dim)
    b = check_positive(b, "b")
    return np.diff(gammainc(float(dim), b * np.asarray(edges, dtype=float)))


def crossover_bin_probabilities(edges, b: float, dim: int, s: float | None = None) -> np.ndarray:
    """Probability of each speed bin under the crossover density (adaptive quadrature per bin)."""
    dim = check_dim(dim)
    s = crossover_parameter(b, dim) if s is None else float(s)
    e = np.asarray(edges, dtype=float)
    f = lambda c: c ** (dim - 1) * np.exp(_log_density(c, b, s))
    z = _radial_moment(0, b, s, dim)
    return np.array(
        [integrate.quad(f, lo, hi, epsabs=0.0, epsrel=1e-12)[0] for lo, hi in zip(e[:-1], e[1:])]
    ) / z


def multinomial_histogram(probabilities, size: int, seed, replicas: int = 1) -> np.ndarray:
    """Counts (replicas, nbins) of ``size`` independent samples per replica in bins of the given probabilities.

    Distributed exactly as histogramming ``size`` i.i.d. draws; the probability
    outside the bins (1 - sum) goes to an overflow that is dropped.  One
    independent stream per replica from SeedSequence(seed).spawn.
    """
    p = np.asarray(probabilities, dtype=float)
    rest = max(0.0, 1.0 - float(p.sum()))
    full = np.append(p, rest)
    full = full / full.sum()
    root = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(
        int(seed) if not isinstance(seed, np.random.Generator) else int(seed.integers(2**63))
    )
    return np.array([np.random.default_rng(ss).multinomial(int(size), full)[:-1] for ss in root.spawn(replicas)])
