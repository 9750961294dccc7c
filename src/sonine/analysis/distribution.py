r"""The scaled velocity distribution f~(c) from a DSMC speed histogram.

Conventions: reduced speed c = |v| / v_T, v_T = sqrt(2T/m);
f~ is a probability density on the d-dimensional c-space,

    \int d^d c  f~(c) = 1,   \int d^d c  c^2 f~(c) = d/2,                (eq:defScalf)

and the Maxwellian is phi(c) = pi^{-d/2} exp(-c^2) (the paper prints pi^{+d/2}:
a misprint; pi^{-d/2} normalises it).  A speed histogram counts (particle, snapshot)
pairs with c in [c_i, c_{i+1}); the shell of that bin has the exact volume

    V_i = S_d / d * (c_{i+1}^d - c_i^d),    S_d = 2 pi^{d/2} / Gamma(d/2),

so the bin-averaged density is f_i = n_i / (N V_i), N the total number of
(particle, snapshot) pairs.  The Maxwellian probability of the same bin is
exact too, P_i = Q(d/2, c_i^2) - Q(d/2, c_{i+1}^2) with Q the regularised upper
incomplete gamma function, and the ratio f~/phi of a bin is reported as
(n_i / N) / P_i: the ratio of the bin averages, exact whenever f~/phi is
constant across the bin and free of the large bias that evaluating phi at the
bin centre gives where phi is steep.

The truncated Sonine form (eq:Sonexp) is f~/phi = 1 + sum_{p=2}^{K} a_p S_p(c^2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import gammaincc, gammaln

from sonine._validate import ParameterError, check_dim
from sonine.theory.polynomials import sonine_polynomial

__all__ = [
    "Distribution",
    "shell_volumes",
    "sphere_area",
    "maxwell_bin_probabilities",
    "maxwellian",
    "distribution_from_histogram",
    "histogram_moments",
    "sonine_ratio",
    "chi2_against",
    "rebin",
]


def sphere_area(dim: int) -> float:
    """S_d = 2 pi^{d/2} / Gamma(d/2): the area of the unit sphere in d dimensions (4 pi, 2 pi)."""
    dim = check_dim(dim)
    return float(2.0 * np.exp(0.5 * dim * np.log(np.pi) - gammaln(0.5 * dim)))


def shell_volumes(edges, dim: int) -> np.ndarray:
    """Exact volumes S_d/d (c_{i+1}^d - c_i^d) of the spherical shells between speed bin edges."""
    e = _check_edges(edges)
    return sphere_area(dim) / dim * (e[1:] ** dim - e[:-1] ** dim)


def maxwell_bin_probabilities(edges, dim: int) -> np.ndarray:
    r"""Probability of each speed bin under the Maxwellian phi(c) = pi^{-d/2} exp(-c^2).

    P_i = \int_{shell i} phi d^d c = Q(d/2, c_i^2) - Q(d/2, c_{i+1}^2), Q the
    regularised upper incomplete gamma function (no cancellation in the tail).
    """
    e = _check_edges(edges)
    dim = check_dim(dim)
    q = gammaincc(0.5 * dim, e**2)
    return q[:-1] - q[1:]


def maxwellian(c, dim: int):
    """phi(c) = pi^{-d/2} exp(-c^2), the normalised Maxwellian in reduced speed (valid for d = 2, 3)."""
    dim = check_dim(dim)
    c = np.asarray(c, dtype=float)
    return np.pi ** (-0.5 * dim) * np.exp(-(c**2))


@dataclass(frozen=True)
class Distribution:
    r"""f~(c) and f~(c)/phi(c) per speed bin, with standard errors.

    Attributes
    ----------
    edges : (nbins + 1,) speed bin edges in c.
    centres : (nbins,) bin midpoints, where the points are drawn.
    counts : (nbins,) counts pooled over replicas.
    replica_counts : (replicas, nbins) the counts per replica.
    replica_totals : (replicas,) N_r, the samples of each replica.
    total : N = sum_r N_r, the number of (particle, snapshot) pairs the density is normalised by.
    f, f_err : bin-averaged density n_i / (N V_i) in units of (reduced speed)^{-d}.
    phi : bin-averaged Maxwellian P_i / V_i.
    ratio, ratio_err : f~/phi of the bin, (n_i/N) / P_i.
    error_kind : "replicas" (spread between replicas, floored at the Poisson
        error of the pooled counts) or "poisson" (one replica: sqrt(n_i), with
        sqrt(1) for empty bins).  Counts of one run are correlated between
        snapshots, so the Poisson error is a lower bound there.
    overdispersion : mean ratio of the replica-spread variance to the Poisson
        variance over bins with >= 100 counts (NaN with one replica); about 1
        for independent samples, larger when snapshots are correlated.
    """

    edges: np.ndarray
    centres: np.ndarray
    counts: np.ndarray
    replica_counts: np.ndarray
    replica_totals: np.ndarray
    total: float
    dim: int
    f: np.ndarray
    f_err: np.ndarray
    phi: np.ndarray
    ratio: np.ndarray
    ratio_err: np.ndarray
    error_kind: str
    overdispersion: float

    @property
    def replicas(self) -> int:
        return int(self.replica_counts.shape[0])

    @property
    def widths(self) -> np.ndarray:
        return np.diff(self.edges)

    def integral(self) -> float:
        """sum_i f_i V_i: 1 when the histogram covers every sample (the normalisation check)."""
        return float(np.sum(self.f * shell_volumes(self.edges, self.dim)))


def _check_edges(edges) -> np.ndarray:
    e = np.asarray(edges, dtype=float)
    if e.ndim != 1 or e.size < 2:
        raise ParameterError("histogram edges must be a 1-d array of at least 2 speeds")
    if not np.all(np.isfinite(e)) or e[0] < 0 or np.any(np.diff(e) <= 0):
        raise ParameterError("histogram edges must be finite, >= 0 and strictly increasing")
    return e


def _check_counts(counts, nbins: int) -> np.ndarray:
    n = np.asarray(counts, dtype=float)
    if n.ndim == 1:
        n = n[None, :]
    if n.ndim != 2 or n.shape[1] != nbins:
        raise ParameterError(
            f"histogram counts must have shape (nbins,) or (replicas, nbins) with nbins = {nbins}, "
            f"got {np.shape(counts)}"
        )
    if not np.all(np.isfinite(n)) or np.any(n < 0):
        raise ParameterError("histogram counts must be finite and >= 0")
    if n.sum() <= 0:
        raise ParameterError("histogram is empty (no counts)")
    return n


def distribution_from_histogram(edges, counts, dim: int, total=None) -> Distribution:
    r"""f~(c) and f~(c)/phi(c) with errors from a speed histogram (module docstring for formulas).

    Parameters
    ----------
    edges : (nbins + 1,) reduced-speed bin edges, strictly increasing, edges[0] >= 0.
    counts : (nbins,) or (replicas, nbins) counts of (particle, snapshot) pairs.
    dim : 2 or 3.
    total : optional N per replica (scalar or (replicas,)), the number of samples
        including any outside the histogram range; default: the counts' sum per
        replica, which normalises the histogram to \sum_i f_i V_i = 1.

    Notes
    -----
    Errors: with R >= 2 replicas, the standard error of the pooled estimate from
    the spread of the per-replica estimates, Var = R/(R-1) sum_r w_r^2 (x_r - x)^2
    with weights w_r = N_r / sum N, floored at the Poisson error of the pooled
    counts; with one replica, Poisson sqrt(max(n_i, 1)).
    """
    dim = check_dim(dim)
    e = _check_edges(edges)
    n = _check_counts(counts, e.size - 1)
    per_replica_total = n.sum(axis=1) if total is None else np.broadcast_to(
        np.asarray(total, dtype=float), (n.shape[0],)
    ).astype(float)
    if np.any(per_replica_total < n.sum(axis=1)) or np.any(per_replica_total <= 0):
        raise ParameterError("total must be >= the number of counts in the histogram of every replica")
    N = float(per_replica_total.sum())
    vol = shell_volumes(e, dim)
    pm = maxwell_bin_probabilities(e, dim)
    pooled = n.sum(axis=0)
    prob = pooled / N
    poisson = np.sqrt(np.maximum(pooled, 1.0)) / N
    R = n.shape[0]
    if R >= 2:
        w = per_replica_total / N
        prob_r = n / per_replica_total[:, None]
        spread = np.sqrt(R / (R - 1) * np.sum((w[:, None] * (prob_r - prob[None, :])) ** 2, axis=0))
        rich = pooled >= 100
        overdispersion = float(np.mean(spread[rich] ** 2 / (pooled[rich] / N**2))) if rich.any() else np.nan
        prob_err = np.maximum(spread, poisson)
        kind = "replicas"
    else:
        prob_err = poisson
        overdispersion = np.nan
        kind = "poisson"
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(pm > 0, prob / pm, np.nan)
        ratio_err = np.where(pm > 0, prob_err / pm, np.nan)
    return Distribution(
        edges=e,
        centres=0.5 * (e[1:] + e[:-1]),
        counts=pooled,
        replica_counts=n,
        replica_totals=per_replica_total,
        total=N,
        dim=dim,
        f=prob / vol,
        f_err=prob_err / vol,
        phi=pm / vol,
        ratio=ratio,
        ratio_err=ratio_err,
        error_kind=kind,
        overdispersion=overdispersion,
    )


def histogram_moments(edges, counts, *, kmax: int = 6) -> np.ndarray:
    r"""<c^{2k}>, k = 0..kmax, of a speed histogram with equal bins of width h (pooled over replicas).

    Raw moments m_r of the bin midpoints with Sheppard's corrections,

        <c^r> = sum_j C(r, 2j) (2^{1-2j} - 1) B_{2j} h^{2j} m_{r-2j}     (B_{2j}: Bernoulli numbers),

    which remove the grouping error (<c^2> = m_2 - h^2/12, ...) of a density that
    vanishes smoothly at both ends.  The speed density c^{d-1} f~(c^2) does at
    c = 0: in d = 3 the correction is exact to round-off for any such f~, in d = 2
    it leaves O(h^{2k+2}) in <c^{2k}> (relative 3e-9 at h = 0.02 for a2 = 0.1,
    a3 = -0.05; the exact shell average of a constant density per shell leaves
    O(h^2), 6e-4: tests/unit/test_analysis_distribution.py).  Counts beyond the
    last edge are not included.  ``kmax`` is keyword-only.
    """
    from scipy.special import bernoulli, comb

    e = _check_edges(edges)
    n = _check_counts(counts, e.size - 1).sum(axis=0)
    widths = np.diff(e)
    h = float(widths[0])
    if not np.allclose(widths, h, rtol=1e-9, atol=0.0):
        raise ParameterError("histogram_moments needs equal bin widths (Sheppard's corrections)")
    kmax = int(kmax)
    if kmax < 0:
        raise ParameterError(f"kmax must be >= 0, got {kmax}")
    mid = 0.5 * (e[1:] + e[:-1])
    p = n / n.sum()
    raw = np.array([np.sum(p * mid ** (2 * k)) for k in range(kmax + 1)])
    b = bernoulli(2 * kmax)
    out = np.zeros(kmax + 1)
    for k in range(kmax + 1):
        r = 2 * k
        out[k] = sum(comb(r, 2 * j, exact=True) * (2.0 ** (1 - 2 * j) - 1.0) * b[2 * j] * h ** (2 * j)
                     * raw[k - j] for j in range(k + 1))
    return out


def sonine_ratio(c, coefficients, dim: int, order: int | None = None, errors=None):
    r"""The truncated Sonine form f~/phi = 1 + sum_{p=2}^{K} a_p S_p(c^2) (eq:Sonexp).

    Parameters
    ----------
    c : reduced speeds.
    coefficients : mapping {p: a_p} or a sequence (a_2, a_3, ..., a_Kmax).
    order : K (>= 1); default the highest coefficient given.  K = 1 is the Maxwellian.
    errors : optional standard errors in the same layout; then returns
        (ratio, sigma) with sigma^2 = sum_p sigma_p^2 S_p(c^2)^2 (covariances neglected).
    """
    dim = check_dim(dim)
    a = _coefficient_dict(coefficients)
    K = max(a) if order is None else int(order)
    if K < 1:
        raise ParameterError(f"Sonine order must be >= 1, got {order}")
    x = np.asarray(c, dtype=float) ** 2
    ratio = np.ones_like(x)
    var = np.zeros_like(x)
    s = None if errors is None else _coefficient_dict(errors)
    for p in range(2, K + 1):
        if p not in a or not np.isfinite(a[p]):
            raise ParameterError(f"Sonine order {K} needs a finite a_{p}")
        Sp = sonine_polynomial(p, x, dim)
        ratio = ratio + a[p] * Sp
        if s is not None:
            var = var + (s.get(p, 0.0) * Sp) ** 2
    return ratio if errors is None else (ratio, np.sqrt(var))


def _coefficient_dict(coefficients) -> dict[int, float]:
    """{p: a_p} from a mapping or from the sequence (a_2, a_3, ...)."""
    if isinstance(coefficients, dict):
        return {int(p): float(v) for p, v in coefficients.items()}
    values = np.atleast_1d(np.asarray(coefficients, dtype=float))
    return {p + 2: float(v) for p, v in enumerate(values)}


def chi2_against(dist: Distribution, model_ratio=None, min_expected: float = 25.0):
    r"""Pearson chi^2 of the histogram against a model of f~/phi (default: 1, the Maxwellian).

    chi^2 = sum_i (n_i - E_i)^2 / E_i over bins with E_i = N P_i r_i >= min_expected,
    where r_i is the model ratio at the bin centre, plus one lumped cell for all
    other samples (sparse bins, outside the edges) when it expects >= 5.  Returns
    (chi2, dof, p_value) with dof = cells - 1 (the total is fixed).  Poisson statistics: valid for
    independent samples (one snapshot per particle); snapshots of one run are
    correlated and inflate chi^2 by the overdispersion.
    """
    from scipy.stats import chi2 as chi2_dist

    pm = maxwell_bin_probabilities(dist.edges, dist.dim)
    r = np.ones_like(pm) if model_ratio is None else np.broadcast_to(
        np.asarray(model_ratio(dist.centres) if callable(model_ratio) else model_ratio, dtype=float),
        pm.shape,
    )
    expected = dist.total * pm * r
    use = expected >= min_expected
    if use.sum() < 2:
        raise ParameterError(f"chi2 needs at least 2 bins with >= {min_expected} expected counts")
    observed = list(dist.counts[use])
    wanted = list(expected[use])
    # everything else (sparse bins and samples outside the edges) as one lumped cell
    rest_expected = dist.total - float(np.sum(expected[use]))
    if rest_expected >= 5.0:
        observed.append(dist.total - float(np.sum(dist.counts[use])))
        wanted.append(rest_expected)
    o = np.asarray(observed)
    w = np.asarray(wanted)
    chi2 = float(np.sum((o - w) ** 2 / w))
    dof = int(o.size - 1)
    return chi2, dof, float(chi2_dist.sf(chi2, dof))


def rebin(edges, counts, factor: int):
    """Merge every ``factor`` adjacent bins: (edges, counts) with counts (..., nbins // factor).

    Trailing bins that do not fill a group are dropped (their counts are lost;
    pass ``total`` to :func:`distribution_from_histogram` to keep the normalisation).
    """
    e = _check_edges(edges)
    n = np.asarray(counts)
    factor = int(factor)
    if factor < 1:
        raise ParameterError(f"rebin factor must be an integer >= 1, got {factor}")
    if n.shape[-1] != e.size - 1:
        raise ParameterError(f"counts must have nbins = {e.size - 1} in the last axis, got {n.shape}")
    groups = (e.size - 1) // factor
    if groups < 1:
        raise ParameterError(f"rebin factor {factor} exceeds the number of bins {e.size - 1}")
    used = groups * factor
    merged = n[..., :used].reshape(n.shape[:-1] + (groups, factor)).sum(axis=-1)
    return e[: used + 1 : factor], merged
