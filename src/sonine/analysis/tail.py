r"""The high-energy tail of f~(c): crossover speed c*, the fit B exp(-b c), and theory's b(eps).

Theory (eq:tail): f~(c) ~ B exp(-b c) for c >> 1 with
b = pi^{(d-1)/2} d / (Gamma((d+1)/2) mu_2); in d = 3 with the Maxwellian mu_2,
b = 3 pi / (sqrt(2 pi) (1 - eps^2)).

The rules, all automatic and applied to the pooled speed histogram
(:func:`sonine.analysis.distribution.distribution_from_histogram`):

1. **End of the data** c_hi: scanning outwards from c = 1, the lower edge of
   the first bin with fewer than ``min_counts`` (25) pooled counts; the last
   edge if there is none.
2. **Crossover speed** c* (:func:`crossover_speed`): the lower edge of the
   outermost run of adjacent bins, all at c >= ``c_start`` (1) and reaching
   c_hi, in which the measured f~/phi exceeds the truncated Sonine form
   1 + sum_{p=2}^{K} a_p S_p(c^2) with the measured a_2..a_K
   (K = ``sonine_order``, 3) by more than ``rel_tol`` (10%) of the Sonine value
   (a Sonine form <= 0 counts as exceeded), provided at least ``consecutive``
   (3) bins of that run exceed it by more than ``k_sigma`` (3) combined
   standard errors (data and the propagated errors of the a_p).  The relative
   condition keeps the tiny but significant bulk residuals of a truncated
   series from being mistaken for the tail.  If no such run exists, c* > c_hi
   (only a lower bound is reported) and no tail is resolved.
3. **Tail window** [c_lo, c_hi] (:func:`tail_window`): c_lo is the smallest bin
   edge >= c* for which a pure exponential fits the window acceptably: the
   Poisson deviance divided by the overdispersion of the histogram (1 with one
   replica) has a chi^2 p-value >= ``p_min`` (0.01), with at least
   ``min_bins`` (5) bins in the window.  None found: no fit.
4. **Fit** (:func:`fit_exponential_tail`): Poisson maximum likelihood of the
   pooled counts against the exact bin integrals of N B exp(-b c) over the
   shells; b from the profile likelihood, sigma_b from its curvature (Poisson)
   and, with R >= 2 replicas, from the leave-one-replica-out jackknife; the
   reported sigma_b is the larger of the two (Poisson is a lower bound for
   correlated snapshots).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize
from scipy.stats import chi2 as chi2_dist

from sonine._validate import ParameterError, check_dim
from sonine.analysis.distribution import (
    Distribution,
    _coefficient_dict,
    distribution_from_histogram,
    sonine_ratio,
    sphere_area,
)
from sonine.stats.fits import weighted_line

__all__ = [
    "TAIL_RULES",
    "TailFit",
    "Crossover",
    "TailAnalysis",
    "data_end",
    "crossover_speed",
    "fit_exponential_tail",
    "tail_window",
    "analyse_tail",
    "predicted_tail_exponents",
]

# The defaults of the rules in the module docstring, in one place (they are echoed in reports).
TAIL_RULES = {
    "min_counts": 25,
    "c_start": 1.0,
    "sonine_order": 3,
    "k_sigma": 3.0,
    "rel_tol": 0.10,
    "consecutive": 3,
    "min_bins": 5,
    "min_width": 1.0,
    "p_min": 0.01,
}

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(16)


@dataclass(frozen=True)
class TailFit:
    """A fit of f~(c) = B exp(-b c) over [c_lo, c_hi].

    b_err is max(b_err_poisson, b_err_jackknife) (jackknife NaN with one replica).
    deviance is the Poisson deviance of the pooled counts, dof = bins - 2;
    p_value is that of deviance / overdispersion.  B is per unit d^d c.
    """

    b: float
    b_err: float
    b_err_poisson: float
    b_err_jackknife: float
    B: float
    c_lo: float
    c_hi: float
    bins: int
    counts: float
    deviance: float
    dof: int
    p_value: float
    replicas: int

    def density(self, c):
        """The fitted B exp(-b c)."""
        return self.B * np.exp(-self.b * np.asarray(c, dtype=float))


@dataclass(frozen=True)
class Crossover:
    """c* of rule 2 (NaN when the data never part from the Sonine form below c_hi)."""

    c_star: float
    c_hi: float
    order: int

    @property
    def resolved(self) -> bool:
        return bool(np.isfinite(self.c_star))

    @property
    def lower_bound(self) -> float:
        """c* itself when resolved, else c_hi (c* > c_hi)."""
        return self.c_star if self.resolved else self.c_hi


@dataclass(frozen=True)
class TailAnalysis:
    """Everything the tail rules produce for one histogram."""

    distribution: Distribution
    crossover: Crossover
    fit: TailFit | None
    reason: str
    rules: dict = field(default_factory=dict)


def _window_bins(edges: np.ndarray, c_lo: float, c_hi: float) -> np.ndarray:
    tol = 1e-9 * max(1.0, float(edges[-1]))
    return np.flatnonzero((edges[:-1] >= c_lo - tol) & (edges[1:] <= c_hi + tol))


def data_end(dist: Distribution, min_counts: float = 25, c_start: float = 1.0) -> float:
    """Rule 1: the lower edge of the first bin at c >= c_start with < min_counts pooled counts."""
    e = dist.edges
    scan = np.flatnonzero(e[:-1] >= c_start)
    sparse = scan[dist.counts[scan] < min_counts]
    return float(e[sparse[0]]) if sparse.size else float(e[-1])


def crossover_speed(
    dist: Distribution,
    coefficients,
    errors=None,
    order: int | None = None,
    k_sigma: float = 3.0,
    rel_tol: float = 0.10,
    consecutive: int = 3,
    c_start: float = 1.0,
    min_counts: float = 25,
) -> Crossover:
    r"""Rule 2: where the data and the Sonine form 1 + sum_{p=2}^{K} a_p S_p(c^2) part ways.

    ``coefficients``/``errors``: {p: a_p} or (a_2, ..., a_Kmax) with standard
    errors; K = ``order`` (default: the highest given).  Returns a
    :class:`Crossover` whose c_star is NaN when the data never part below c_hi.
    """
    c_hi = data_end(dist, min_counts, c_start)
    a = _coefficient_dict(coefficients)
    K = max(a) if order is None else int(order)
    errs = {p: 0.0 for p in a} if errors is None else _coefficient_dict(errors)
    model, model_err = sonine_ratio(dist.centres, a, dist.dim, order=K, errors=errs)
    sigma = np.hypot(dist.ratio_err, model_err)
    excess = dist.ratio - model
    with np.errstate(invalid="ignore"):
        # central value in excess: the Sonine form is <= 0, or the data exceed it by > rel_tol
        above = (excess > 0) & ((model <= 0) | (excess > rel_tol * np.abs(model)))
        significant = above & (excess > k_sigma * sigma)
    e = dist.edges
    inside = np.flatnonzero((e[:-1] >= c_start) & (e[1:] <= c_hi + 1e-12))
    # the outermost run of bins in excess, reaching the end of the data c_hi
    run = 0
    for i in inside[::-1]:
        if not above[i]:
            break
        run += 1
    if run and np.count_nonzero(significant[inside[-run:]]) >= consecutive:
        return Crossover(c_star=float(e[inside[-run]]), c_hi=c_hi, order=K)
    return Crossover(c_star=math.nan, c_hi=c_hi, order=K)


def _bin_integrals(lo: np.ndarray, hi: np.ndarray, b: float, c0: float, dim: int):
    """g_i, dg_i/db, d2g_i/db2 of g_i(b) = S_d int_{lo_i}^{hi_i} c^{d-1} exp(-b (c - c0)) dc."""
    half = 0.5 * (hi - lo)
    c = 0.5 * (hi + lo)[:, None] + half[:, None] * _GL_NODES[None, :]
    w = half[:, None] * _GL_WEIGHTS[None, :] * sphere_area(dim) * c ** (dim - 1) * np.exp(-b * (c - c0))
    x = c - c0
    return w.sum(axis=1), -(w * x).sum(axis=1), (w * x * x).sum(axis=1)


def _profile_fit(lo, hi, n, dim, c0):
    """Poisson ML of counts n_i = A g_i(b): returns (b, A, curvature of the profile -log L)."""
    N = n.sum()

    def nll(b):
        g, _, _ = _bin_integrals(lo, hi, b, c0, dim)
        with np.errstate(divide="ignore"):
            return float(-np.sum(np.where(n > 0, n * np.log(g), 0.0)) + N * np.log(g.sum()))

    # a log-linear least-squares start, then a bracketed 1-d minimisation (convex in b)
    mid = 0.5 * (lo + hi)
    ok = n > 0
    if ok.sum() >= 2:
        y = np.log(n[ok] / ((hi - lo)[ok] * mid[ok] ** (dim - 1)))
        slope = weighted_line(mid[ok], y, np.sqrt(n[ok])).slope
        b0 = float(np.clip(-slope, 1e-3, 500.0))
    else:
        b0 = 1.0
    res = optimize.minimize_scalar(nll, bounds=(max(1e-4, 0.2 * b0), 5.0 * b0 + 1.0), method="bounded",
                                   options={"xatol": 1e-10 * max(1.0, b0)})
    b = float(res.x)
    g, g1, g2 = _bin_integrals(lo, hi, b, c0, dim)
    G, G1, G2 = g.sum(), g1.sum(), g2.sum()
    curvature = float(-np.sum(n * (g2 / g - (g1 / g) ** 2)) + N * (G2 / G - (G1 / G) ** 2))
    return b, N / G, curvature, g


def fit_exponential_tail(
    edges, counts, dim: int, c_lo: float, c_hi: float, total=None, overdispersion: float | None = None
) -> TailFit:
    r"""Rule 4: Poisson maximum-likelihood fit of f~(c) = B exp(-b c) over the bins inside [c_lo, c_hi].

    Expected pooled counts mu_i = N B \int_{shell i} exp(-b c) d^d c, integrated exactly
    per bin (16-point Gauss-Legendre in c), so wide or log-spaced bins carry no
    bias.  ``counts``: (nbins,) or (replicas, nbins); ``total``: N per replica as in
    :func:`distribution_from_histogram`.  ``overdispersion`` scales the deviance
    for the p-value (default: the histogram's, 1 with one replica).  b in units of
    1/(reduced speed); valid for any window with >= 3 bins and >= 2 occupied.
    """
    dim = check_dim(dim)
    dist = distribution_from_histogram(edges, counts, dim, total=total)
    return _fit_tail(dist, c_lo, c_hi, overdispersion)


def _fit_tail(dist: Distribution, c_lo: float, c_hi: float, overdispersion: float | None) -> TailFit:
    idx = _window_bins(dist.edges, c_lo, c_hi)
    if idx.size < 3:
        raise ParameterError(f"tail window [{c_lo:g}, {c_hi:g}] holds {idx.size} bins; need >= 3")
    lo, hi = dist.edges[idx], dist.edges[idx + 1]
    c0 = float(lo[0])
    n = dist.counts[idx]
    if np.count_nonzero(n) < 2:
        raise ParameterError(f"tail window [{c_lo:g}, {c_hi:g}] has fewer than 2 occupied bins")
    dim = dist.dim
    b, A, curv, g = _profile_fit(lo, hi, n, dim, c0)
    b_err_poisson = 1.0 / math.sqrt(curv) if curv > 0 else math.inf
    R = dist.replicas
    b_err_jack = math.nan
    if R >= 2:
        loo = []
        for r in range(R):
            rest = dist.counts[idx] - dist.replica_counts[r, idx]
            if np.count_nonzero(rest) < 2:
                loo = []
                break
            loo.append(_profile_fit(lo, hi, rest, dim, c0)[0])
        if loo:
            loo = np.asarray(loo)
            b_err_jack = float(math.sqrt((R - 1) / R * np.sum((loo - loo.mean()) ** 2)))
    b_err = max(b_err_poisson, b_err_jack) if np.isfinite(b_err_jack) else b_err_poisson
    mu = A * g
    with np.errstate(divide="ignore", invalid="ignore"):
        dev = float(2.0 * np.sum(np.where(n > 0, n * np.log(n / mu), 0.0) - (n - mu)))
    dof = int(idx.size - 2)
    od = dist.overdispersion if overdispersion is None else float(overdispersion)
    od = od if np.isfinite(od) and od > 0 else 1.0
    p = float(chi2_dist.sf(dev / od, dof)) if dof > 0 else math.nan
    return TailFit(
        b=b,
        b_err=b_err,
        b_err_poisson=b_err_poisson,
        b_err_jackknife=b_err_jack,
        B=float(A * math.exp(b * c0) / dist.total),
        c_lo=c0,
        c_hi=float(hi[-1]),
        bins=int(idx.size),
        counts=float(n.sum()),
        deviance=dev,
        dof=dof,
        p_value=p,
        replicas=R,
    )


def tail_window(
    dist: Distribution,
    crossover: Crossover,
    min_bins: int = 5,
    min_width: float = 1.0,
    p_min: float = 0.01,
    overdispersion: float | None = None,
):
    """Rule 3: (c_lo, c_hi, fit, reason); c_lo the first edge >= c* whose exponential fit is acceptable.

    Returns fit = None with the reason when no window qualifies.
    """
    if not crossover.resolved:
        return None, crossover.c_hi, None, (
            f"no tail resolved: the data do not exceed the Sonine form (K = {crossover.order}) "
            f"significantly up to c_hi = {crossover.c_hi:.2f}"
        )
    e = dist.edges
    c_hi = crossover.c_hi
    starts = np.flatnonzero((e[:-1] >= crossover.c_star - 1e-12) & (e[:-1] < c_hi))
    last = None
    for i in starts:
        if _window_bins(e, e[i], c_hi).size < min_bins or c_hi - e[i] < min_width - 1e-12:
            break
        fit = _fit_tail(dist, float(e[i]), c_hi, overdispersion)
        last = fit
        if fit.p_value >= p_min:
            return fit.c_lo, c_hi, fit, "ok"
    if last is None:
        return None, c_hi, None, (
            f"tail window too short: c* = {crossover.c_star:.2f} to c_hi = {c_hi:.2f} is less than "
            f"{min_width:g} wide or holds fewer than {min_bins} bins"
        )
    return None, c_hi, None, (
        f"no window from c* = {crossover.c_star:.2f} to c_hi = {c_hi:.2f} at least {min_width:g} wide "
        f"is fitted by a pure exponential (p >= {p_min})"
    )


def analyse_tail(
    edges,
    counts,
    dim: int,
    coefficients,
    errors=None,
    total=None,
    **rules,
) -> TailAnalysis:
    """Rules 1-4 on one histogram; ``rules`` override :data:`TAIL_RULES` (same names)."""
    unknown = set(rules) - set(TAIL_RULES)
    if unknown:
        raise ParameterError(f"unknown tail rule(s) {sorted(unknown)}; allowed: {sorted(TAIL_RULES)}")
    r = {**TAIL_RULES, **rules}
    dist = distribution_from_histogram(edges, counts, dim, total=total)
    coeff = _coefficient_dict(coefficients)
    errs = None if errors is None else _coefficient_dict(errors)
    order = min(int(r["sonine_order"]), max(coeff))
    cross = crossover_speed(
        dist, coeff, errs, order=order, k_sigma=r["k_sigma"], rel_tol=r["rel_tol"],
        consecutive=int(r["consecutive"]), c_start=r["c_start"], min_counts=r["min_counts"],
    )
    _, _, fit, reason = tail_window(
        dist, cross, min_bins=int(r["min_bins"]), min_width=r["min_width"], p_min=r["p_min"]
    )
    return TailAnalysis(distribution=dist, crossover=cross, fit=fit, reason=reason, rules=r)


def predicted_tail_exponents(eps, dim: int = 3) -> dict:
    r"""b(eps) of (eq:tail) with the Maxwellian mu_2 and with the mu_2 of the a2-a3 theory.

    mu_2 of the a2-a3 theory is the linear form mu_2^{Maxwell} (1 + 3 a2/16 + a3/64)
    with (a2, a3) from (eq:a3lin) (``sonine.theory.predictions.a2_a3_linear``).
    Returns {"b_maxwell": ..., "b_a2a3": ...}, arrays over eps.
    """
    from sonine.theory import predictions as th

    dim = check_dim(dim)
    eps = np.asarray(eps, dtype=float)
    a2, a3 = th.a2_a3_linear(eps, dim)
    mu2 = th.cooling_rate(eps, dim, a2=a2, a3=a3)
    with np.errstate(divide="ignore"):
        return {
            "b_maxwell": np.asarray(th.tail_exponent(eps, dim), dtype=float),
            "b_a2a3": np.asarray(th.tail_exponent(eps, dim, mu2=mu2), dtype=float),
        }
