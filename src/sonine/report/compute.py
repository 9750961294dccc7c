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
    "EXACT_STEP",
    "ExactSettings",
    "exact_grid",
    "exact_solutions",
    "exact_curves",
    "exact_at",
    "exact_interpolation_error",
]

#: The restitution values of Figs. 4 and 5 (issue 3, issue 4).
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
    column of the aggregation (issue 12); True where a table has no such column."""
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


# --- the exact cooling state (issue 8) --------------------------------------------------------

#: eps step of the exact solutions a report solves, per scale of ``sonine paper``: quick every
#: 0.05 (19 solves from 0.1 to 1), full the paper's grid (every 0.01).
EXACT_STEP = {"quick": 0.05, "full": 0.01}


class ExactSettings:
    """How a report gets the exact HCS (:func:`sonine.theory.solve_hcs` through the disk cache
    :func:`sonine.sweep.hcs_cache.solve_cached`): eps ``step`` of the grid, solver ``resolution``
    (None: the solver's default per eps), refinement ``tolerance`` (None: the solver's default,
    1e-7 in d = 3, 1e-6 in d = 2) and cache ``directory`` (None: the solver's cache directory)."""

    def __init__(self, step: float = EXACT_STEP["quick"], resolution=None, tolerance: float | None = None,
                 directory=None):
        from sonine._validate import check_positive

        self.step = float(check_positive(step, "exact step"))
        self.resolution, self.tolerance, self.directory = resolution, tolerance, directory

    @classmethod
    def from_environment(cls, step: float = EXACT_STEP["quick"], environ=None) -> "ExactSettings | None":
        """The settings with ``step``, overridden field by field by ``$SONINE_EXACT``
        ("step=0.1,nodes=16,radial=6,angular=6,tolerance=0.01", any subset; resolution fields
        not given keep :class:`sonine.theory.Resolution`'s defaults), or None for "off"."""
        import os

        from sonine._validate import ParameterError
        from sonine.theory import Resolution

        text = (os.environ if environ is None else environ).get("SONINE_EXACT", "").strip()
        if text.lower() in ("off", "none", "0"):
            return None
        fields, res = {}, {}
        for part in filter(None, (x.strip() for x in text.split(","))):
            name, _, value = part.partition("=")
            name = name.strip()
            try:
                if name in ("step", "tolerance"):
                    fields[name] = float(value)
                elif name in ("nodes", "radial", "angular"):
                    res[name] = int(value)
                elif name in ("panel", "weight_cut"):
                    res[name] = float(value)
                else:
                    raise ValueError
            except ValueError:
                raise ParameterError(f"SONINE_EXACT: cannot read {part!r} (step, tolerance, nodes, radial, angular, "
                                     "panel, weight_cut = value, or off)") from None
        return cls(step=fields.get("step", step), resolution=Resolution(**res) if res else None,
                   tolerance=fields.get("tolerance"))

    def describe(self) -> str:
        res = "the solver's default resolution" if self.resolution is None else f"resolution {self.resolution.key()}"
        tol = "the default tolerance" if self.tolerance is None else f"tolerance {self.tolerance:g}"
        return f"every {self.step:g} in ε, {res}, refinement {tol}"


def exact_grid(rows: list[dict], step: float, eps_values=HIGHLIGHT_EPS) -> np.ndarray:
    """eps = 1, 1 - step, 1 - 2 step, ... down to the smallest table eps (rounded down to the grid, at
    least ``step``), with the highlighted eps of that range; empty for an empty table."""
    data = column(rows, "eps")
    data = data[np.isfinite(data)]
    if data.size == 0:
        return np.zeros(0)
    lo = float(data.min())
    n = int(math.ceil((1.0 - lo) / step - 1e-9))
    grid = np.round(1.0 - step * np.arange(n + 1), 10)
    grid = np.concatenate([grid[grid > 1e-9], [e for e in eps_values if lo - 1e-9 <= e <= 1.0]])
    return np.unique(np.round(grid, 10))


def exact_solutions(eps, dim: int, settings: ExactSettings, state=None) -> tuple[dict, list[str]]:
    """({eps: HCSSolution} of the converged solutions, [notes on the others]); cached on disk.

    ``state``: a driven state's exact steady state instead (:func:`sonine.theory.hcs.solve_hcs`)."""
    from sonine.sweep.hcs_cache import solve_cached
    from sonine.theory.states import as_state

    e = np.asarray(eps, dtype=float)
    if e.size == 0:
        return {}, []
    st = as_state(state)
    sols = solve_cached(e, dim, resolution=settings.resolution, tolerance=settings.tolerance,
                        directory=settings.directory, state=st)
    good, notes = {}, []
    name = "HCS" if st.is_hcs else f"{st.label()} state"
    for s in sols:
        if s.converged:
            good[float(s.eps)] = s
        else:
            notes.append(f"exact {name} at ε = {s.eps:.3g} left out (not converged: {s.message})")
    return good, notes


def exact_curves(solutions: dict) -> dict[str, np.ndarray]:
    """The exact solutions as arrays on their eps (sorted): eps, a2..a10, mu2, tail_b,
    tail_prefactor (NaN where no tail), refinement_change."""
    keys = sorted(solutions)
    out = {"eps": np.array(keys, dtype=float)}
    for p in range(2, 11):
        out[f"a{p}"] = np.array([solutions[e].coefficients[p] for e in keys], dtype=float)
    for name in ("mu2", "tail_b", "tail_prefactor", "refinement_change"):
        out[name] = np.array([_float(getattr(solutions[e], name)) for e in keys], dtype=float)
    return out


def exact_at(curves: dict, eps, key: str) -> np.ndarray:
    """curves[key] at ``eps``: the solved value at a grid point, a cubic spline (not-a-knot) through
    the grid in between, NaN outside the grid or with fewer than 4 points off the grid."""
    from scipy.interpolate import CubicSpline

    e = np.atleast_1d(np.asarray(eps, dtype=float))
    grid = np.asarray(curves["eps"], dtype=float)
    values = np.asarray(curves[key], dtype=float)
    out = np.full(e.shape, np.nan)
    if grid.size == 0:
        return out
    spline = CubicSpline(grid, values) if grid.size >= 4 else None
    for i, x in enumerate(e):
        j = np.flatnonzero(np.abs(grid - x) <= 1e-9)
        if j.size:
            out[i] = values[j[0]]
        elif spline is not None and grid[0] <= x <= grid[-1]:
            out[i] = float(spline(x))
    return out


def exact_interpolation_error(curves: dict, key: str) -> float:
    """Largest leave-one-out error of the spline of :func:`exact_at` at the interior grid points
    (an upper estimate: the point left out sees twice the spacing); NaN with fewer than 6 points."""
    from scipy.interpolate import CubicSpline

    grid, values = np.asarray(curves["eps"], dtype=float), np.asarray(curves[key], dtype=float)
    if grid.size < 6:
        return math.nan
    worst = 0.0
    for i in range(1, grid.size - 1):
        keep = np.arange(grid.size) != i
        worst = max(worst, abs(float(CubicSpline(grid[keep], values[keep])(grid[i])) - values[i]))
    return worst
