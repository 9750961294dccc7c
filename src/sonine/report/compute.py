r"""The numbers behind the figures and the summary, from plain data.

Inputs are the aggregated table (a list of dicts, one per eps, sorted by eps,
as :meth:`sonine.sweep.store.Store.aggregate` returns it: keys eps, dim,
a2, a2_err, ..., a6, a6_err, chi2_a2, chi2_p_a2, ..., inconsistent, ...) and
the speed histograms ({eps: (edges, counts)} with counts of shape
(replicas, nbins)).  Nothing here reads a store or draws.
"""

from __future__ import annotations

import math

import numpy as np

from sonine.analysis.distribution import rebin
from sonine.analysis.tail import TAIL_RULES, analyse_tail
from sonine.stats._moved import forward

__all__ = [
    "HIGHLIGHT_EPS",
    "COEFFICIENTS",
    "HIERARCHY_ORDERS",
    "TAIL_BIN_WIDTH",
    "column",
    "find_row",
    "highlight_rows",
    "theory_grid",
    "theory_curves",
    "hierarchy_solutions",
    "coefficients_of",
    "tail_table",
]

#: The restitution values of Figs. 4 and 5 and of the summary's tables.
HIGHLIGHT_EPS = (0.9, 0.7, 0.5, 0.3, 0.1)
#: The Sonine coefficients every table carries.
COEFFICIENTS = (2, 3, 4, 5, 6)
#: The hierarchy orders of Fig. 7.
HIERARCHY_ORDERS = tuple(range(3, 11))
#: Speed bin width (reduced units) the histograms are merged to for the tail analysis and Fig. 5.
TAIL_BIN_WIDTH = 0.1
#: Tolerance when matching a requested eps to a table row.
EPS_TOL = 5e-4


def _float(value) -> float:
    if value is None:
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def column(rows: list[dict], key: str) -> np.ndarray:
    """rows[i][key] as floats (NaN where missing or None)."""
    return np.array([_float(row.get(key)) for row in rows], dtype=float)


def reliable(rows: list[dict], key: str) -> np.ndarray:
    """Whether the error of ``key`` (e.g. "a6") is trusted in each row: the ``{key}_reliable``
    column of the aggregation; True where a table has no such column."""
    out = []
    for row in rows:
        flag = row.get(f"{key}_reliable")
        out.append(not (flag is False or str(flag).strip().lower() in ("false", "0")) if flag is not None else True)
    return np.array(out, dtype=bool)


def trusted_error(rows: list[dict], key: str) -> np.ndarray:
    """``{key}_err`` as floats, NaN where the error is not trusted (:func:`reliable`): the
    error every z-based statement of the summary uses, so unreliable values make none."""
    err = column(rows, f"{key}_err")
    return np.where(reliable(rows, key), err, np.nan)


def find_row(rows: list[dict], eps: float, tol: float = EPS_TOL) -> dict | None:
    """The row whose eps is within ``tol`` of ``eps`` (None if there is none)."""
    for row in rows:
        if abs(_float(row.get("eps")) - float(eps)) <= tol:
            return row
    return None


def highlight_rows(rows: list[dict], eps_values=HIGHLIGHT_EPS) -> tuple[dict[float, dict], list[float]]:
    """({eps: row} for the requested eps found in the table, [eps missing])."""
    found, missing = {}, []
    for eps in eps_values:
        row = find_row(rows, eps)
        if row is None:
            missing.append(float(eps))
        else:
            found[float(eps)] = row
    return found, missing


def theory_grid(rows: list[dict], step: float = 0.005, eps_min: float = 0.1) -> np.ndarray:
    """A fine eps grid from min(eps_min, smallest table eps) to 1, with the table's eps included."""
    data = column(rows, "eps")
    data = data[np.isfinite(data)]
    lo = min([eps_min] + list(data))
    n = int(round((1.0 - lo) / step))
    grid = np.concatenate([1.0 - step * np.arange(n + 1), data, [lo]])
    grid = np.unique(np.round(grid, 12))
    return grid[(grid > 0) & (grid <= 1.0)]


def theory_curves(eps, dim: int) -> dict[str, np.ndarray]:
    """The paper's theories on ``eps``: a2 (vNE, non-linear), (a2, a3) linear and non-linear, b(eps).

    Keys: eps, a2_vne, a2_nonlinear, a2a3_linear_a2, a2a3_linear_a3,
    a2a3_nonlinear_a2, a2a3_nonlinear_a3, mu2_a2a3, b_maxwell, b_a2a3 (eq:tail; inf at eps = 1).
    """
    from sonine.theory import predictions as th

    e = np.asarray(eps, dtype=float)
    l2, l3 = th.a2_a3_linear(e, dim)
    n2, n3 = th.a2_a3_nonlinear(e, dim)
    mu2 = th.cooling_rate(e, dim, a2=l2, a3=l3)
    return {
        "eps": e,
        "a2_vne": np.asarray(th.a2_van_noije_ernst(e, dim), dtype=float),
        "a2_nonlinear": np.asarray(th.a2_nonlinear(e, dim), dtype=float),
        "a2a3_linear_a2": np.asarray(l2, dtype=float),
        "a2a3_linear_a3": np.asarray(l3, dtype=float),
        "a2a3_nonlinear_a2": np.asarray(n2, dtype=float),
        "a2a3_nonlinear_a3": np.asarray(n3, dtype=float),
        "mu2_a2a3": np.asarray(mu2, dtype=float),
        "b_maxwell": np.asarray(th.tail_exponent(e, dim), dtype=float),
        "b_a2a3": np.asarray(th.tail_exponent(e, dim, mu2=mu2), dtype=float),
    }


def hierarchy_solutions(eps, dim: int, max_order: int = 10) -> dict:
    """{k0: HierarchySolution} of the non-linear order-k0 hierarchy, k0 = 2..max_order, on ``eps`` < 1.

    eps = 1 (the Maxwellian, all a_k = 0) is left out of the solver's grid.
    """
    from sonine.theory.hierarchy import solve_hierarchies

    e = np.asarray(eps, dtype=float)
    e = np.unique(e[(e > 0) & (e < 1.0)])
    return solve_hierarchies(e, dim, max_order)


def coefficients_of(row: dict) -> tuple[dict[int, float], dict[int, float]]:
    """({p: a_p}, {p: sigma_p}) of a table row for the consecutive finite a_2, a_3, ... up to a_6."""
    a, s = {}, {}
    for p in COEFFICIENTS:
        value, err = _float(row.get(f"a{p}")), _float(row.get(f"a{p}_err"))
        if not math.isfinite(value):
            break
        a[p] = value
        s[p] = err if math.isfinite(err) else 0.0
    return a, s


def _merge_bins(edges: np.ndarray, counts: np.ndarray, width: float):
    widths = np.diff(edges)
    if width is None or not np.allclose(widths, widths[0], rtol=1e-6):
        return edges, counts
    factor = max(1, int(round(width / widths[0])))
    return rebin(edges, counts, factor) if factor > 1 else (edges, counts)


def tail_table(rows: list[dict], histograms: dict, dim: int, bin_width: float = TAIL_BIN_WIDTH,
               theory: dict | None = None, **rules) -> tuple[list[dict], dict]:
    r"""The tail rules of :mod:`sonine.analysis.tail` at every eps that has a histogram.

    ``histograms``: {eps: (edges, counts)} or {eps: (edges, counts, overflow)}
    (overflow: samples beyond the last edge per replica, which then count in the
    normalisation); uniform bins are merged to ``bin_width``.  ``theory``: :func:`theory_curves` on the same eps (computed
    if None).  Returns (table, analyses): one dict per eps with eps, c_star
    (NaN if not resolved), c_hi, c_lo, b, b_err, b_err_poisson,
    b_err_jackknife, p_value, bins, b_maxwell, b_a2a3, reason; and
    {eps: (TailAnalysis, coefficients, errors)} for Fig. 5.
    """
    table, analyses = [], {}
    keys = sorted(float(k) for k in histograms)
    if not keys:
        return table, analyses
    th = theory if theory is not None else theory_curves(np.asarray(keys), dim)
    for eps in keys:
        row = find_row(rows, eps)
        entry_data = histograms[_match_key(histograms, eps)]
        edges, counts = entry_data[0], entry_data[1]
        overflow = entry_data[2] if len(entry_data) > 2 and entry_data[2] is not None else 0
        entry = {"eps": eps, "c_star": math.nan, "c_hi": math.nan, "c_lo": math.nan, "b": math.nan,
                 "b_err": math.nan, "b_err_poisson": math.nan, "b_err_jackknife": math.nan,
                 "p_value": math.nan, "bins": 0}
        i = int(np.argmin(np.abs(np.asarray(th["eps"]) - eps)))
        entry["b_maxwell"] = float(th["b_maxwell"][i]) if abs(th["eps"][i] - eps) <= EPS_TOL else math.nan
        entry["b_a2a3"] = float(th["b_a2a3"][i]) if abs(th["eps"][i] - eps) <= EPS_TOL else math.nan
        a, s = coefficients_of(row) if row is not None else ({}, {})
        if len(a) < 2:
            entry["reason"] = "no a2, a3 in the table for this eps"
            table.append(entry)
            continue
        raw = np.atleast_2d(np.asarray(counts))
        total = raw.sum(axis=1) + np.broadcast_to(np.asarray(overflow, dtype=float), (raw.shape[0],))
        e, n = _merge_bins(np.asarray(edges, dtype=float), raw, bin_width)
        if n.sum() == 0:
            entry["reason"] = "empty histogram"
            table.append(entry)
            continue
        result = analyse_tail(e, n, dim, a, s, total=total, **rules)
        analyses[eps] = (result, a, s)
        entry["c_star"] = result.crossover.c_star
        entry["c_hi"] = result.crossover.c_hi
        entry["reason"] = result.reason
        if result.fit is not None:
            f = result.fit
            entry.update(c_lo=f.c_lo, b=f.b, b_err=f.b_err, b_err_poisson=f.b_err_poisson,
                         b_err_jackknife=f.b_err_jackknife, p_value=f.p_value, bins=f.bins)
        table.append(entry)
    return table, analyses


def _match_key(histograms: dict, eps: float):
    for key in histograms:
        if abs(float(key) - eps) <= 1e-12:
            return key
    raise KeyError(eps)


#: Names of the rules as echoed in the summary.
RULES = dict(TAIL_RULES, bin_width=TAIL_BIN_WIDTH)


# The exact solution's settings, grid and curves live in sonine.report.exact.
__getattr__ = forward(__name__, {name: "sonine.report.exact" for name in (
    "EXACT_STEP", "ExactSettings", "exact_grid", "exact_solutions", "exact_curves", "exact_at",
    "exact_interpolation_error")})
