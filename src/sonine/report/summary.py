r"""summary.md: the paper's claims (SPEC section 5) and issue 4's questions, answered with numbers.

Every sentence is generated from the data passed in; nothing is asserted that
the numbers do not show.  Deviations are in units of the DSMC standard error
sigma (z = (a^DSMC - a^theory) / sigma); "agrees" means |z| <= K_SIGMA (3).
"""

from __future__ import annotations

import math

import numpy as np

from sonine.report.compute import HIERARCHY_ORDERS, HIGHLIGHT_EPS, RULES, column, find_row, trusted_error

__all__ = [
    "K_SIGMA",
    "agreement",
    "theory_agreement",
    "a3_versus_a2",
    "high_order_growth",
    "inconsistent_eps",
    "hierarchy_convergence",
    "tail_comparison",
    "summary_numbers",
    "render_summary",
    "EXACT_REL",
    "EXACT_ABS",
    "HIERARCHY_AGREE",
    "theory_versus_exact",
    "hierarchy_versus_exact",
    "dsmc_offset",
    "finite_n_scaling",
    "tail_delta",
    "exact_tail",
    "exact_numbers",
]

K_SIGMA = 3.0
#: Significance (in sigma) a coefficient needs before ratios of coefficients are quoted.
SIGNIFICANT = 5.0


def _runs(eps: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """Maximal runs of consecutive (sorted) eps where ``mask`` holds, as (lo, hi)."""
    order = np.argsort(eps)
    runs, start, prev = [], None, None
    for i in order:
        if mask[i]:
            start = eps[i] if start is None else start
            prev = eps[i]
        elif start is not None:
            runs.append((float(start), float(prev)))
            start = None
    if start is not None:
        runs.append((float(start), float(prev)))
    return runs


def _fmt_runs(runs) -> str:
    if not runs:
        return "none"
    return ", ".join(f"{lo:.2f}" if lo == hi else f"{lo:.2f}–{hi:.2f}" for lo, hi in runs)


def _at(theory: dict, eps: np.ndarray, key: str) -> np.ndarray:
    """theory[key] at the given eps (NaN where the theory grid lacks them)."""
    grid = np.asarray(theory["eps"], dtype=float)
    values = np.asarray(theory[key], dtype=float)
    out = np.full(eps.shape, np.nan)
    for i, e in enumerate(eps):
        j = np.flatnonzero(np.abs(grid - e) <= 5e-4)
        if j.size:
            out[i] = values[j[0]]
    return out


def agreement(eps, value, error, model, k: float = K_SIGMA, split: float = 0.6) -> dict:
    """Where a theory agrees with DSMC within k sigma, scanning down from the largest eps.

    Returns eps_agree (the smallest eps of the run of |z| <= k that starts at the
    largest eps; None if the largest already deviates), max_z_agree (max |z| in
    that run), first_deviation (the largest eps with |z| > k), max_z (max |z| over
    all eps) with eps_max_z and delta_max_z (a^DSMC - a^theory there), n_agree, n, and
    max_z_above / max_delta_above (eps >= split, the paper's range of agreement) and
    max_z_below / max_delta_below (eps < split).
    """
    eps, value, error, model = (np.asarray(x, dtype=float) for x in (eps, value, error, model))
    ok = np.isfinite(value) & np.isfinite(model) & np.isfinite(error) & (error > 0)
    e, z, d = eps[ok], (value[ok] - model[ok]) / error[ok], value[ok] - model[ok]
    out = {"n": int(e.size), "n_agree": int(np.sum(np.abs(z) <= k)), "eps_agree": None, "max_z_agree": None,
           "first_deviation": None, "max_z": None, "eps_max_z": None, "delta_max_z": None,
           "max_z_above": None, "max_delta_above": None, "max_z_below": None, "max_delta_below": None}
    if e.size == 0:
        return out
    order = np.argsort(e)[::-1]
    run = []
    for i in order:
        if abs(z[i]) > k:
            out["first_deviation"] = float(e[i])
            break
        run.append(i)
    if run:
        out["eps_agree"] = float(e[run[-1]])
        out["max_z_agree"] = float(np.max(np.abs(z[run])))
    j = int(np.argmax(np.abs(z)))
    out.update(max_z=float(abs(z[j])), eps_max_z=float(e[j]), delta_max_z=float(d[j]))
    for name, part in (("above", e >= split - 1e-9), ("below", e < split - 1e-9)):
        out[f"max_z_{name}"] = float(np.max(np.abs(z[part]))) if part.any() else None
        out[f"max_delta_{name}"] = float(np.max(np.abs(d[part]))) if part.any() else None
    return out


#: (DSMC key, theory key, description) of the comparisons of claim 2.
COMPARISONS = (
    ("a2", "a2_vne", "a2, linear theory (van Noije & Ernst)"),
    ("a2", "a2_nonlinear", "a2, non-linear a2 theory"),
    ("a2", "a2a3_linear_a2", "a2, a2–a3 theory (eq:a3lin)"),
    ("a2", "a2a3_nonlinear_a2", "a2, a2–a3 theory, non-linear"),
    ("a3", "a2a3_linear_a3", "a3, a2–a3 theory (eq:a3lin)"),
    ("a3", "a2a3_nonlinear_a3", "a3, a2–a3 theory, non-linear"),
)


def theory_agreement(rows: list[dict], theory: dict) -> list[dict]:
    """Claim 2 for each comparison of :data:`COMPARISONS`."""
    eps = column(rows, "eps")
    out = []
    for key, model, text in COMPARISONS:
        if model not in theory:
            continue
        result = agreement(eps, column(rows, key), trusted_error(rows, key), _at(theory, eps, model))
        out.append({"coefficient": key, "theory": model, "description": text, **result})
    return out


def a3_versus_a2(rows: list[dict]) -> dict:
    """Claim 1: |a3/a2| where both are significant (> SIGNIFICANT sigma), and at the highlighted eps."""
    eps = column(rows, "eps")
    a2, a3 = column(rows, "a2"), column(rows, "a3")
    s2, s3 = trusted_error(rows, "a2"), trusted_error(rows, "a3")
    sig = (np.abs(a2) > SIGNIFICANT * s2) & (np.abs(a3) > SIGNIFICANT * s3)
    ratio = np.abs(a3) / np.abs(a2)
    out = {"n_significant": int(sig.sum()), "highlight": []}
    if sig.any():
        r = ratio[sig]
        out.update(ratio_min=float(r.min()), ratio_median=float(np.median(r)), ratio_max=float(r.max()),
                   eps_ratio_min=float(eps[sig][np.argmin(r)]), eps_ratio_max=float(eps[sig][np.argmax(r)]),
                   same_order_fraction=float(np.mean((r >= 0.1) & (r <= 10.0))))
    for e in HIGHLIGHT_EPS:
        row = find_row(rows, e)
        if row is None:
            continue
        i = int(np.argmin(np.abs(eps - e)))
        out["highlight"].append({"eps": float(eps[i]), "a2": float(a2[i]), "a2_err": float(s2[i]),
                                 "a3": float(a3[i]), "a3_err": float(s3[i]),
                                 "ratio": float(ratio[i]) if a2[i] != 0 else math.nan})
    return out


def high_order_growth(rows: list[dict]) -> dict:
    r"""Claim 3: size of a4..a6 against a2, a3, and where |a_p| grows with p.

    ``grows`` at an eps: |a4| < |a5| < |a6| (central values) and |a6| - |a4| >
    K_SIGMA sqrt(sigma_4^2 + sigma_6^2).  ``ratio`` = max(|a4|,|a5|,|a6|) / max(|a2|,|a3|),
    quoted where max(|a2|,|a3|) exceeds SIGNIFICANT sigma.
    """
    eps = column(rows, "eps")
    a = {p: np.abs(column(rows, f"a{p}")) for p in range(2, 7)}
    s = {p: trusted_error(rows, f"a{p}") for p in range(2, 7)}
    have = np.all([np.isfinite(a[p]) for p in range(2, 7)], axis=0) if rows else np.zeros(0, bool)
    grows = have & (a[4] < a[5]) & (a[5] < a[6]) & (a[6] - a[4] > K_SIGMA * np.hypot(s[4], s[6]))
    low = np.maximum(a[2], a[3])
    low_err = np.where(a[2] >= a[3], s[2], s[3])
    high = np.maximum(np.maximum(a[4], a[5]), a[6])
    significant = have & (low > SIGNIFICANT * low_err)
    ratio = np.where(significant, high / np.where(low > 0, low, np.nan), np.nan)
    out = {"grows_runs": _runs(eps, grows), "n_grows": int(grows.sum()), "n": int(have.sum()),
           "eps_grows_max": float(eps[grows].max()) if grows.any() else None,
           "small_runs": _runs(eps, significant & (ratio < 0.5)),
           "large_runs": _runs(eps, significant & (ratio > 1.0)),
           "highlight": []}
    # the contiguous run from the smallest eps upwards where |a_p| grows
    order = np.argsort(eps)
    top = None
    for i in order:
        if not grows[i]:
            break
        top = float(eps[i])
    out["grows_from_smallest_up_to"] = top
    for e in HIGHLIGHT_EPS:
        j = np.flatnonzero(np.abs(eps - e) <= 5e-4)
        if j.size:
            i = j[0]
            out["highlight"].append({"eps": float(eps[i]), "ratio": float(ratio[i]), "grows": bool(grows[i]),
                                     **{f"a{p}": float(column(rows, f"a{p}")[i]) for p in range(2, 7)}})
    return out


def inconsistent_eps(rows: list[dict]) -> list[dict]:
    """The eps the aggregation flags (replica chi^2 p < 1e-3), with the coefficients and min p."""
    out = []
    for row in rows:
        flag = row.get("inconsistent")
        if flag is None:  # older tables: recompute from the p-values
            p = [row.get(f"chi2_p_a{k}") for k in range(2, 7)]
            p = [float(x) for x in p if x is not None and math.isfinite(float(x))]
            flag = bool(p) and min(p) < 1e-3
        if flag:
            out.append({"eps": float(row["eps"]), "coefficients": row.get("inconsistent_coefficients", ""),
                        "chi2_p_min": row.get("chi2_p_min"),
                        "chi2": {f"a{k}": row.get(f"chi2_a{k}") for k in range(2, 7)}})
    return out


def hierarchy_convergence(rows: list[dict], hierarchy: dict, orders=HIERARCHY_ORDERS) -> dict:
    r"""Issue 4: does the order-k0 hierarchy approach DSMC as k0 grows, and where not?

    For each DSMC eps < 1 and k0: dev(k0) = max_{p = 2..min(k0, 6)} |z_p| (NaN where
    the branch does not exist).  ``converged`` at an eps: the two highest orders
    (k0 = 9, 10 by default) both exist and have dev <= K_SIGMA.  Otherwise the reason:
    "no solution" (the k0 = max branch ends above this eps) or "deviates".
    """
    orders = [k for k in orders if k in hierarchy]
    eps = column(rows, "eps")
    keep = np.isfinite(eps) & (eps < 1.0 - 1e-12)
    eps = eps[keep]
    sub = [row for row, k in zip(rows, keep) if k]
    data = {p: (column(sub, f"a{p}"), trusted_error(sub, f"a{p}")) for p in range(2, 7)}
    dev = np.full((eps.size, len(orders)), np.nan)
    for j, k in enumerate(orders):
        sol = hierarchy[k]
        for i, e in enumerate(eps):
            m = np.flatnonzero(np.abs(sol.eps - e) <= 5e-4)
            if m.size == 0 or not sol.valid[m[0]]:
                continue
            z = [abs(sol.coefficient(p)[m[0]] - data[p][0][i]) / data[p][1][i]
                 for p in range(2, min(k, 6) + 1) if np.isfinite(data[p][0][i]) and data[p][1][i] > 0]
            if z:
                dev[i, j] = max(z)
    top = orders[-2:]
    idx = [orders.index(k) for k in top]
    finite_top = np.all(np.isfinite(dev[:, idx]), axis=1) if idx else np.zeros(eps.size, bool)
    converged = finite_top & np.all(np.nan_to_num(dev[:, idx], nan=np.inf) <= K_SIGMA, axis=1)
    deviates = finite_top & ~converged
    missing = ~finite_top
    per_order = []
    for j, k in enumerate(orders):
        sol = hierarchy[k]
        ok = np.isfinite(dev[:, j])
        run_low = None
        for i in np.argsort(eps)[::-1]:
            if not ok[i] or dev[i, j] > K_SIGMA:
                break
            run_low = float(eps[i])
        per_order.append({"order": k, "eps_break": sol.eps_break, "reason": sol.reason, "eps_agree": run_low,
                          "n_agree": int(np.sum(dev[ok, j] <= K_SIGMA)), "n": int(ok.sum())})
    best = np.full(eps.size, np.nan)
    for i in range(eps.size):
        if np.isfinite(dev[i]).any():
            best[i] = orders[int(np.nanargmin(dev[i]))]
    return {"orders": orders, "eps": eps, "dev": dev, "top_orders": top,
            "converged_runs": _runs(eps, converged), "deviates_runs": _runs(eps, deviates),
            "missing_runs": _runs(eps, missing), "per_order": per_order, "best_order": best,
            "n_converged": int(converged.sum()), "n": int(eps.size)}


def tail_comparison(tails: list[dict]) -> dict:
    """Issue 4: fitted b against (eq:tail) with the Maxwellian and the a2-a3 mu_2."""
    eps = np.array([t["eps"] for t in tails], dtype=float)
    b = np.array([t["b"] for t in tails], dtype=float)
    err = np.array([t["b_err"] for t in tails], dtype=float)
    ok = np.isfinite(b)
    out = {"n": int(eps.size), "n_resolved": int(ok.sum()), "resolved_runs": _runs(eps, ok)}
    for key in ("b_maxwell", "b_a2a3"):
        th = np.array([t[key] for t in tails], dtype=float)
        good = ok & np.isfinite(th)
        if good.any():
            ratio = b[good] / th[good]
            z = (b[good] - th[good]) / err[good]
            out[key] = {"ratio_min": float(ratio.min()), "ratio_max": float(ratio.max()),
                        "z_min": float(z.min()), "z_max": float(z.max()),
                        "n_within": int(np.sum(np.abs(z) <= K_SIGMA))}
    c_star = np.array([t["c_star"] for t in tails], dtype=float)
    res = np.isfinite(c_star)
    out["c_star_runs"] = _runs(eps, res)
    if res.any():
        out["c_star_min"], out["c_star_max"] = float(c_star[res].min()), float(c_star[res].max())
    return out


# --- against the exact solution (issue 8) -----------------------------------------------------

#: Thresholds of "within" against the exact a2, a3: 1 % relative and 1e-3 absolute (issue 8).
EXACT_REL = 0.01
EXACT_ABS = 1e-3
#: Absolute floor of the relative test: at eps = 1 theory and exact both vanish (0/0), and the exact
#: a_p there are round-off (~1e-16), so a theory that gives 0 counts as within 1 %.
REL_FLOOR = 1e-12
#: The hierarchy "agrees with" the exact a_2..a_6 where its largest distance is at most this.
HIERARCHY_AGREE = 1e-6

#: (theory key, coefficient, description) of the theories measured against the exact a2, a3.
EXACT_THEORIES = (
    ("a2_vne", 2, "linear a2 (van Noije & Ernst)"),
    ("a2_nonlinear", 2, "non-linear a2"),
    ("a2a3_linear_a2", 2, "a2–a3 theory, linear (eq:a3lin)"),
    ("a2a3_nonlinear_a2", 2, "a2–a3 theory, non-linear"),
    ("a2a3_linear_a3", 3, "a2–a3 theory, linear (eq:a3lin)"),
    ("a2a3_nonlinear_a3", 3, "a2–a3 theory, non-linear"),
)


def _from_top(eps: np.ndarray, mask: np.ndarray):
    """The smallest eps of the run of ``mask`` that starts at the largest eps (None if it fails there)."""
    low = None
    for i in np.argsort(eps)[::-1]:
        if not mask[i]:
            break
        low = float(eps[i])
    return low


def _within(eps, model, exact) -> dict:
    d = np.abs(np.asarray(model, float) - np.asarray(exact, float))
    have = np.isfinite(d)
    rel = have & (d <= EXACT_REL * np.abs(exact) + REL_FLOOR)
    ab = have & (d <= EXACT_ABS)
    e = eps[have]
    return {"rel_from": _from_top(e, rel[have]), "rel_runs": _runs(e, rel[have]),
            "abs_from": _from_top(e, ab[have]), "abs_runs": _runs(e, ab[have]), "n": int(have.sum()),
            "max_abs": float(np.max(d[have])) if have.any() else None,
            "eps_max_abs": float(e[np.argmax(d[have])]) if have.any() else None}


def _hierarchy_at(sol, eps: np.ndarray, p: int) -> np.ndarray:
    """a_p of one order-k0 hierarchy at ``eps`` (0 at eps = 1, NaN where the branch does not exist)."""
    out = np.full(eps.shape, np.nan)
    values = np.where(sol.valid, sol.coefficient(p), np.nan)
    for i, e in enumerate(eps):
        if abs(e - 1.0) <= 1e-12:
            out[i] = 0.0
            continue
        m = np.flatnonzero(np.abs(sol.eps - e) <= 5e-4)
        if m.size:
            out[i] = values[m[0]]
    return out


def theory_versus_exact(theory: dict, hierarchy: dict | None, exact: dict) -> list[dict]:
    """Where each theory is within 1 % (EXACT_REL) and within 1e-3 (EXACT_ABS) of the exact a2 and a3.

    On the exact grid (the solved eps only; no interpolation).  For each theory and coefficient:
    rel_from / abs_from (the smallest eps of the run that starts at the largest eps; None if the
    largest already fails), rel_runs / abs_runs (every run), max_abs and where.  The hierarchy
    enters at each order k0 (a3 from k0 = 3).
    """
    eps = np.asarray(exact["eps"], dtype=float)
    out = []
    for key, p, text in EXACT_THEORIES:
        if theory is not None and key in theory:
            out.append({"theory": text, "key": key, "coefficient": f"a{p}",
                        **_within(eps, _at(theory, eps, key), exact[f"a{p}"])})
    for k in sorted(hierarchy or {}):
        for p in (2, 3):
            if p <= k:
                out.append({"theory": f"hierarchy k0 = {k}", "key": f"hierarchy_{k}", "coefficient": f"a{p}",
                            **_within(eps, _hierarchy_at(hierarchy[k], eps, p), exact[f"a{p}"])})
    return out


def hierarchy_versus_exact(exact: dict, hierarchy: dict, orders=HIERARCHY_ORDERS) -> dict:
    r"""Does the order-k0 hierarchy converge to the exact a_k as k0 grows?  Per exact eps.

    distance[i, j] = max_{p = 2..min(k0_j, 6)} |a_p^(k0_j) - a_p^exact| (NaN: no branch).  The verdict
    uses k0 >= 6 (all five a_2..a_6 compared): "agrees" where the highest order is within
    HIERARCHY_AGREE (1e-6); "approaching" where the distance shrinks at every step of
    k0 = 6, 8, 10 (the highest order and the even ones below it) but is larger; "not converging" where
    it does not shrink; "no solution" where the branch of the highest order has ended.
    """
    orders = [k for k in orders if k in hierarchy]
    eps = np.asarray(exact["eps"], dtype=float)
    dist = np.full((eps.size, len(orders)), np.nan)
    for j, k in enumerate(orders):
        parts = [np.abs(_hierarchy_at(hierarchy[k], eps, p) - np.asarray(exact[f"a{p}"]))
                 for p in range(2, min(k, 6) + 1)]
        dist[:, j] = np.max(parts, axis=0)
    top = orders[-1] if orders else None
    steps = [k for k in (top - 4, top - 2, top) if k in orders and k >= 6] if top else []
    verdict = []
    for i in range(eps.size):
        d = [dist[i, orders.index(k)] for k in steps]
        if not steps or not np.isfinite(d[-1]):
            verdict.append("no solution")
        elif d[-1] <= HIERARCHY_AGREE:
            verdict.append("agrees")
        elif all(np.isfinite(d)) and all(b < a for a, b in zip(d, d[1:])):
            verdict.append("approaching")
        else:
            verdict.append("not converging")
    verdict = np.array(verdict, dtype=object)
    runs = {v: _runs(eps, verdict == v) for v in ("agrees", "approaching", "not converging", "no solution")}
    return {"orders": orders, "eps": eps, "distance": dist, "steps": steps, "verdict": verdict, "runs": runs,
            "agree_from": _from_top(eps, verdict == "agrees")}


def dsmc_offset(rows: list[dict], exact: dict, p: int) -> dict:
    r"""a_p^DSMC - a_p^exact at the table's eps (trusted sigma only; the exact value off its grid is
    the spline of :func:`sonine.report.compute.exact_at`).

    Returns n, mean (sigma-weighted) +- mean_err, chi2_zero and chi2_mean (of the z about 0 and about
    the mean, with n and n - 1 degrees of freedom), n_within (|z| <= K_SIGMA about 0), the particle
    number N and N * mean, and at eps = 0.3 (the issue's reference point) delta +- sigma.
    """
    from sonine.report.compute import exact_at

    eps = column(rows, "eps")
    delta = column(rows, f"a{p}") - exact_at(exact, eps, f"a{p}")
    err = trusted_error(rows, f"a{p}")
    ok = np.isfinite(delta) & np.isfinite(err) & (err > 0)
    n_part = column(rows, "particles")
    out = {"p": p, "n": int(ok.sum()), "mean": None}
    if not ok.any():
        return out
    w = 1.0 / err[ok] ** 2
    mean = float(np.sum(w * delta[ok]) / np.sum(w))
    z = delta[ok] / err[ok]
    N = np.unique(n_part[ok & np.isfinite(n_part)])
    out.update(mean=mean, mean_err=float(1.0 / np.sqrt(np.sum(w))), chi2_zero=float(np.sum(z**2)),
               chi2_mean=float(np.sum(((delta[ok] - mean) / err[ok]) ** 2)),
               n_within=int(np.sum(np.abs(z) <= K_SIGMA)), max_abs_z=float(np.max(np.abs(z))),
               eps_max_abs_z=float(eps[ok][np.argmax(np.abs(z))]),
               particles=[int(x) for x in N])
    if N.size == 1:
        out["n_times_mean"] = float(N[0] * mean)
        out["n_times_mean_err"] = float(N[0] * out["mean_err"])
    j = np.flatnonzero(ok & (np.abs(eps - 0.3) <= 5e-4))
    if j.size:
        out["at_0.3"] = {"delta": float(delta[j[0]]), "sigma": float(err[j[0]])}
    # the same with the measured B_p/N removed (the a{p}_inf columns): chi^2 about 0 tests the correction
    if any(f"a{p}_inf" in r for r in rows):
        d_inf = column(rows, f"a{p}_inf") - exact_at(exact, eps, f"a{p}")
        e_inf = column(rows, f"a{p}_inf_err")
        ok_inf = ok & np.isfinite(d_inf) & np.isfinite(e_inf) & (e_inf > 0)
        if ok_inf.any():
            z_inf = d_inf[ok_inf] / e_inf[ok_inf]
            out.update(n_inf=int(ok_inf.sum()), chi2_zero_inf=float(np.sum(z_inf**2)),
                       n_within_inf=int(np.sum(np.abs(z_inf) <= K_SIGMA)))
    return out


def finite_n_scaling(rows: list[dict]) -> dict:
    """Whether the table can measure the 1/N scaling of the offset: it needs runs at two N."""
    n = column(rows, "particles")
    sizes = sorted({int(x) for x in n[np.isfinite(n)]})
    return {"particles": sizes, "measured": len(sizes) >= 2}


def tail_delta(solution, b: float, window=None) -> dict:
    r"""SPEC section 7's hypothesis f ~ B c^(-delta) e^(-b c): fit ln f + b c = ln B' - delta ln c
    on the exact solution's tail window (least squares on 41 points), on the whole window and on
    its two halves (the halves agreeing is what a pure power looks like).  ``b``: the asymptotic
    exponent (eq:tail) with the exact mu_2.  Returns delta, delta_low, delta_high (the halves),
    prefactor (B'), rms (of the fit, in ln f) and the window."""
    lo, hi = solution.tail_window if window is None else window

    def fit(a, z):
        c = np.linspace(a, z, 41)
        f = solution(c)
        slope, intercept = np.polyfit(np.log(c), np.log(f) + b * c, 1)
        resid = np.log(f) + b * c - (intercept + slope * np.log(c))
        return -float(slope), float(math.exp(intercept)), float(np.sqrt(np.mean(resid**2)))

    mid = 0.5 * (lo + hi)
    delta, pref, rms = fit(lo, hi)
    return {"delta": delta, "delta_low": fit(lo, mid)[0], "delta_high": fit(mid, hi)[0], "prefactor": pref,
            "rms": rms, "window": (float(lo), float(hi))}


def exact_tail(solutions: dict, dim: int) -> list[dict]:
    r"""The exact tail at every eps where the solution has one: the fitted b and B (ln f = ln B - b c on
    the solver's window) against (eq:tail) with the exact mu_2 (b_eq, the asymptotic value), with the
    Maxwellian mu_2 and with the a2-a3 mu_2; and the sub-leading power (:func:`tail_delta`) against
    delta_spec = d - 4(d-1)/[(1+eps)(3-eps)] (SPEC section 7).  A pure exponential fitted to
    B c^(-delta) e^(-b c) has local exponent b + delta/c: ``b_shift`` = b_fit - b_eq is compared with
    delta / c_mid (``b_shift_power``)."""
    from sonine.theory import predictions as th

    out = []
    for e in sorted(solutions):
        sol = solutions[e]
        if sol.tail_b is None or sol.tail_window is None or e >= 1.0:
            continue
        b_eq = float(th.tail_exponent(e, dim, mu2=sol.mu2))
        l2, l3 = th.a2_a3_linear(e, dim)
        b_a2a3 = float(th.tail_exponent(e, dim, mu2=th.cooling_rate(e, dim, a2=l2, a3=l3)))
        power = tail_delta(sol, b_eq)
        c_mid = 0.5 * sum(sol.tail_window)
        spec = dim - 4.0 * (dim - 1) / ((1 + e) * (3 - e))
        out.append({"eps": float(e), "b": float(sol.tail_b), "B": float(sol.tail_prefactor), "b_eq": b_eq,
                    "b_maxwell": float(th.tail_exponent(e, dim)), "b_a2a3": b_a2a3, "ratio": sol.tail_b / b_eq,
                    "mu2": float(sol.mu2), "window": tuple(sol.tail_window), "b_shift": sol.tail_b - b_eq,
                    "b_shift_power": power["delta"] / c_mid, "delta_spec": spec, **{f"power_{k}": v for k, v in power.items()}})
    return out


def _finite_max(values):
    """max of the finite values (None if there are none: e.g. solved without refinement)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.max()) if v.size else None


def exact_numbers(rows: list[dict], theory: dict, hierarchy: dict | None, exact: dict, solutions: dict,
                  dim: int, settings_text: str = "") -> dict:
    """The numbers of the summary's sections against the exact solution (issue 8)."""
    from sonine.report.compute import exact_interpolation_error

    grid = np.asarray(exact["eps"], dtype=float)
    out = {"settings": settings_text, "n": int(grid.size),
           "eps_min": float(grid.min()) if grid.size else None, "eps_max": float(grid.max()) if grid.size else None,
           "max_refinement_change": _finite_max(exact["refinement_change"]),
           "interpolation_error": {f"a{p}": exact_interpolation_error(exact, f"a{p}") for p in range(2, 7)},
           "theories": theory_versus_exact(theory, hierarchy, exact),
           "offsets": [dsmc_offset(rows, exact, p) for p in range(2, 7)] if rows else [],
           "finite_n": finite_n_scaling(rows),
           "tail": exact_tail(solutions, dim),
           "highlight": []}
    for e in HIGHLIGHT_EPS:
        j = np.flatnonzero(np.abs(grid - e) <= 5e-4)
        if j.size:
            s = solutions[float(grid[j[0]])]
            out["highlight"].append({"eps": e, **{f"a{p}": float(exact[f"a{p}"][j[0]]) for p in range(2, 7)},
                                     "mu2": float(exact["mu2"][j[0]]), "refinement_change": s.refinement_change})
    if hierarchy:
        h = hierarchy_versus_exact(exact, hierarchy)
        out["hierarchy"] = {"orders": h["orders"], "steps": h["steps"], "runs": h["runs"],
                            "agree_from": h["agree_from"]}
        out["_hierarchy_detail"] = h
    verdict = _delta_verdict(out["tail"])
    if verdict is not None:
        out["delta_verdict"] = verdict
    return out


#: The power law "is supported" where delta fitted on the two halves of the window agree with each
#: other and with delta_spec within this (absolute).
DELTA_TOL = 0.1


def _delta_verdict(tail: list[dict]) -> dict | None:
    if not tail:
        return None
    flat = [abs(t["power_delta_low"] - t["power_delta_high"]) <= DELTA_TOL for t in tail]
    near = [abs(t["power_delta"] - t["delta_spec"]) <= DELTA_TOL for t in tail]
    both = [a and b for a, b in zip(flat, near)]
    eps = np.array([t["eps"] for t in tail])
    return {"n": len(tail), "n_power_law": int(sum(flat)), "n_matches_spec": int(sum(near)), "n_supports": int(sum(both)),
            "supports_runs": _runs(eps, np.array(both)), "power_law_runs": _runs(eps, np.array(flat)),
            "max_abs_diff": float(max(abs(t["power_delta"] - t["delta_spec"]) for t in tail)),
            "supports": bool(all(both))}


def summary_numbers(rows, theory, hierarchy, tails) -> dict:
    """All the numbers of the summary, as plain data (also printed by ``sonine report --json``)."""
    numbers = {
        "n_eps": len(rows),
        "eps_min": float(np.nanmin(column(rows, "eps"))) if rows else None,
        "eps_max": float(np.nanmax(column(rows, "eps"))) if rows else None,
        "theory_agreement": theory_agreement(rows, theory) if theory is not None else [],
        "a3_versus_a2": a3_versus_a2(rows),
        "high_order_growth": high_order_growth(rows),
        "inconsistent": inconsistent_eps(rows),
        "tail": tail_comparison(tails) if tails else None,
    }
    if hierarchy:
        h = hierarchy_convergence(rows, hierarchy)
        numbers["hierarchy"] = {key: h[key] for key in ("orders", "top_orders", "converged_runs", "deviates_runs",
                                                        "missing_runs", "per_order", "n_converged", "n")}
        numbers["_hierarchy_detail"] = h
    return numbers


def _float_text(x) -> str:
    try:
        return f"{float(x):g}"
    except (TypeError, ValueError):
        return "?"


def _g(x, digits=3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return f"{x:.{digits}g}"


def _unreliable_text(rows) -> str:
    """'a5 at eps 0.10-0.20; a6 at ...' for the coefficients whose ``a{k}_reliable`` is false."""
    from sonine.report.compute import reliable

    eps = column(rows, "eps")
    parts = []
    for p in range(2, 7):
        bad = ~reliable(rows, f"a{p}") & np.isfinite(column(rows, f"a{p}"))
        if bad.any():
            parts.append(f"a{p} at ε = {_fmt_runs(_runs(eps, bad))}")
    return "; ".join(parts)


def render_summary(rows, numbers: dict, tails: list[dict], notes: list[str], params: dict | None = None) -> str:
    """The Markdown text of summary.md."""
    L = []
    add = L.append
    add("# sonine report: Sonine coefficients of the homogeneous cooling state\n")
    if not rows:
        add("The store holds no finished task: nothing to summarise.\n")
    else:
        from sonine.dsmc.finite_n import finite_n_offset

        p = params or {}
        dim = rows[0].get("dim", p.get("dim"))
        b2_03 = finite_n_offset(0.3, int(dim), 2)[0]
        reps = column(rows, "replicas")
        lo, hi = int(np.nanmin(reps)), int(np.nanmax(reps))
        add(f"DSMC: d = {dim}, {rows[0].get('particles')} particles, "
            f"{_float_text(rows[0].get('collisions_per_particle'))} collisions per particle sampled per run, "
            f"{len(rows)} values of ε from {numbers['eps_min']:.2f} to {numbers['eps_max']:.2f}, "
            f"{lo if lo == hi else f'{lo}–{hi}'} replicas per ε. "
            f"Errors σ are standard errors from the spread between replicas, "
            f"its variance pooled over the ε within ±0.05 (README, errors); "
            f"median σ(a2) = {_g(float(np.nanmedian(column(rows, 'a2_err'))), 2)}. "
            f"\"Agrees\" means |z| ≤ {K_SIGMA:g} with z = (DSMC − theory)/σ. "
            f"σ is statistical only: a DSMC of N particles also carries an O(1/N) offset, "
            f"a2(N) − a2(∞) = B2/N with B2 = {_g(b2_03, 3)} at ε = 0.3 (measured at N = 1000, "
            f"`sonine.dsmc.finite_n`), here ≈ {_g(b2_03 / float(rows[0].get('particles') or np.nan), 2)}"
            + ("; results.csv carries a_k(∞) = a_k − B_k(ε)/N beside a_k (columns a{k}_inf, a{k}_inf_err, "
               "the measured B_k's error carried; `sonine.dsmc.finite_n`). The statements below use the "
               "measured a_k(N)" if any("a2_inf" in r for r in rows) else "") + ".\n")
        fragile = _unreliable_text(rows)
        if fragile:
            add(f"Errors not reliable at this scale (kept out of every z-based statement below): {fragile}.\n")
    # claim 2
    add("## Theory against DSMC (SPEC §5, claim 2)\n")
    agree = numbers.get("theory_agreement") or []
    if not agree:
        add("No theory values were available.\n")
    else:
        add("| quantity | agrees within 3σ for ε ≥ | max \\|z\\| there | largest ε deviating | "
            "ε ≥ 0.6: max \\|z\\|, max \\|Δ\\| | ε < 0.6: max \\|z\\|, max \\|Δ\\| | ε within 3σ |")
        add("|---|---|---|---|---|---|---|")
        for a in agree:
            add(f"| {a['description']} | {_g(a['eps_agree'], 3)} | {_g(a['max_z_agree'], 2)} | "
                f"{_g(a['first_deviation'], 3)} | {_g(a['max_z_above'], 3)}, {_g(a['max_delta_above'], 2)} | "
                f"{_g(a['max_z_below'], 3)}, {_g(a['max_delta_below'], 2)} | {a['n_agree']}/{a['n']} |")
        add("")
        lines = []
        for a in agree:
            if a["eps_agree"] is None:
                lines.append(f"- {a['description']}: deviates already at the most elastic ε "
                             f"(|z| up to {_g(a['max_z'], 3)}).")
            elif a["first_deviation"] is None:
                lines.append(f"- {a['description']}: agrees with DSMC at every ε (max |z| = {_g(a['max_z_agree'], 2)}).")
            else:
                lines.append(f"- {a['description']}: agrees for ε ≥ {a['eps_agree']:.2f} (max |z| = "
                             f"{_g(a['max_z_agree'], 2)}); deviates from ε = {a['first_deviation']:.2f} down, "
                             f"by up to {_g(a['max_z'], 3)} σ (Δ = {_g(a['delta_max_z'], 2)} at ε = "
                             f"{_g(a['eps_max_z'], 3)}).")
        L.extend(lines)
        add("\nThe paper claims agreement for 0.6 ≲ ε < 1 and noticeable deviations at larger inelasticity. "
            "Against that claim: " + "; ".join(
                (f"{a['description']} agrees down to ε = {a['eps_agree']:.2f}" if a["eps_agree"] is not None
                 else f"{a['description']} deviates even at the most elastic ε") for a in agree)
            + ". Δ = DSMC − theory; with σ this small even percent-level differences count as deviations.\n")
    # claim 1
    add("## a3 against a2 (claim 1)\n")
    c1 = numbers["a3_versus_a2"]
    if c1.get("n_significant"):
        add(f"Where both exceed {SIGNIFICANT:g}σ ({c1['n_significant']} values of ε), |a3/a2| ranges from "
            f"{_g(c1['ratio_min'], 2)} (ε = {_g(c1['eps_ratio_min'], 2)}) to {_g(c1['ratio_max'], 2)} "
            f"(ε = {_g(c1['eps_ratio_max'], 2)}), median {_g(c1['ratio_median'], 2)}; "
            f"{100 * c1['same_order_fraction']:.0f}% of them lie within a factor 10 of each other (same order of magnitude).\n")
    else:
        add("No ε has both a2 and a3 significant; the ratio is not quoted.\n")
    if c1["highlight"]:
        add("| ε | a2 | a3 | \\|a3/a2\\| |")
        add("|---|---|---|---|")
        for h in c1["highlight"]:
            add(f"| {h['eps']:.2f} | {h['a2']:.4g} ± {h['a2_err']:.1g} | {h['a3']:.4g} ± {h['a3_err']:.1g} | {_g(h['ratio'], 2)} |")
        add("")
    # claim 3
    add("## Higher coefficients and the breakdown of the series (claim 3)\n")
    c3 = numbers["high_order_growth"]
    if c3["n"] == 0:
        add("The table has no a4..a6.\n")
    else:
        add(f"The magnitude of a_p grows with p (|a4| < |a5| < |a6| and |a6| − |a4| > {K_SIGMA:g}σ) at "
            f"{c3['n_grows']} of {c3['n']} ε: "
            f"{_fmt_runs(c3['grows_runs'])}. ")
        if c3["grows_from_smallest_up_to"] is not None:
            add(f"From the smallest ε it holds without interruption up to ε = {c3['grows_from_smallest_up_to']:.2f}"
                f" (the paper: ε ≲ 0.6).")
        else:
            add("It does not hold at the smallest ε of the table.")
        add(f"\nmax(|a4|,|a5|,|a6|)/max(|a2|,|a3|) is below 0.5 at ε in {_fmt_runs(c3['small_runs'])} and above 1 at "
            f"ε in {_fmt_runs(c3['large_runs'])} (quoted where max(|a2|,|a3|) > {SIGNIFICANT:g}σ).\n")
        if c3["highlight"]:
            add("| ε | a2 | a3 | a4 | a5 | a6 | ratio | grows |")
            add("|---|---|---|---|---|---|---|---|")
            for h in c3["highlight"]:
                add(f"| {h['eps']:.2f} | " + " | ".join(f"{h[f'a{p}']:.3g}" for p in range(2, 7))
                    + f" | {_g(h['ratio'], 2)} | {'yes' if h['grows'] else 'no'} |")
            add("")
    # inconsistent
    add("## Replica consistency\n")
    bad = numbers["inconsistent"]
    if bad:
        add(f"{len(bad)} ε flagged inconsistent (replica χ² p < 1e-3; reported, not dropped):\n")
        for b in bad:
            add(f"- ε = {b['eps']:.2f}: {b['coefficients'] or 'see chi2 columns'} (min p = {_g(b['chi2_p_min'], 2)})")
        add("")
    else:
        add("No ε is flagged: the reduced χ² of the replicas about their mean is consistent everywhere "
            "(p ≥ 1e-3 for a2..a6).\n")
    # hierarchy
    add("## The Sonine hierarchy at order k0 against DSMC (issue 4)\n")
    h = numbers.get("hierarchy")
    if not h:
        add("The hierarchy was not evaluated.\n")
    else:
        top = ", ".join(str(k) for k in h["top_orders"])
        add(f"dev(k0) = max over p = 2..min(k0, 6) of |z_p|. Converged means dev ≤ {K_SIGMA:g} at k0 = {top}.\n")
        add(f"- converges to DSMC at ε in: {_fmt_runs(h['converged_runs'])} ({h['n_converged']} of {h['n']} ε < 1);")
        add(f"- a solution exists at the highest orders but deviates at ε in: {_fmt_runs(h['deviates_runs'])};")
        add(f"- no solution at the highest orders (the branch has ended) at ε in: {_fmt_runs(h['missing_runs'])}.\n")
        add("| k0 | branch ends at ε | reason | agrees (dev ≤ 3) for ε ≥ | ε agreeing |")
        add("|---|---|---|---|---|")
        for o in h["per_order"]:
            add(f"| {o['order']} | {_g(o['eps_break'], 3)} | {o['reason'] or '–'} | {_g(o['eps_agree'], 3)} | "
                f"{o['n_agree']}/{o['n']} |")
        add("")
        detail = numbers.get("_hierarchy_detail")
        if detail is not None:
            add("dev(k0) at the highlighted ε:\n")
            add("| ε | " + " | ".join(f"k0={k}" for k in detail["orders"]) + " |")
            add("|---|" + "---|" * len(detail["orders"]))
            for e in HIGHLIGHT_EPS:
                i = np.flatnonzero(np.abs(detail["eps"] - e) <= 5e-4)
                if i.size:
                    add(f"| {e:.2f} | " + " | ".join(_g(v, 3) for v in detail["dev"][i[0]]) + " |")
            add("")
    # tail
    add("## The high-energy tail (issue 4)\n")
    t = numbers.get("tail")
    if not t:
        add("No velocity histograms in the store: the tail was not analysed.\n")
    else:
        r = RULES
        add(f"Rules: histograms merged to bins of Δc = {r['bin_width']:g}; the data end at c_hi, the lower edge of the "
            f"first bin beyond c = {r['c_start']:g} with < {r['min_counts']} counts; c* is the start of the outermost run "
            f"of bins, reaching c_hi, where f̃/φ exceeds the Sonine form with "
            f"{'a2, a3' if r['sonine_order'] == 3 else 'a2..a' + str(r['sonine_order'])} by > "
            f"{100 * r['rel_tol']:.0f}% (or that form is ≤ 0), with ≥ {r['consecutive']} of them by > "
            f"{r['k_sigma']:g}σ; the fit window [c_lo, c_hi] starts at the first bin edge ≥ c* where a pure exponential "
            f"fits (Poisson deviance p ≥ {r['p_min']:g}, ≥ {r['min_bins']} bins, width ≥ {r['min_width']:g}); "
            "b from a Poisson likelihood of the bin-integrated B e^(−bc), σ_b the larger of the Poisson and the "
            "leave-one-replica-out jackknife errors. The fitted b is a local exponent over the window; (eq:tail) is "
            "the asymptotic c → ∞ value.\n")
        add(f"Tail resolved (fit) at {t['n_resolved']} of {t['n']} ε: {_fmt_runs(t['resolved_runs'])}.")
        for key, text in (("b_maxwell", "Maxwellian μ2"), ("b_a2a3", "μ2 of the a2–a3 theory")):
            if key in t:
                v = t[key]
                add(f"- b / b_theory ({text}) ranges from {v['ratio_min']:.3f} to {v['ratio_max']:.3f}; "
                    f"z = (b − b_theory)/σ from {v['z_min']:.1f} to {v['z_max']:.1f}; {v['n_within']} within 3σ.")
        if "c_star_min" in t:
            add(f"- c* is resolved at ε in {_fmt_runs(t['c_star_runs'])}, between {t['c_star_min']:.2f} and "
                f"{t['c_star_max']:.2f}; elsewhere only c* > c_hi is known.")
        add("")
        add("At the highlighted ε (every ε: tail.csv):\n")
        add("| ε | c* | window | b ± σ | b (Maxwell μ2) | b (a2–a3 μ2) | note |")
        add("|---|---|---|---|---|---|---|")
        for row in tails:
            if not any(abs(row["eps"] - e) <= 5e-4 for e in HIGHLIGHT_EPS):
                continue
            if np.isfinite(row["b"]):
                window = f"[{row['c_lo']:.2f}, {row['c_hi']:.2f}]"
                bb = f"{row['b']:.3f} ± {row['b_err']:.3f}"
                note = f"p = {row['p_value']:.2g}"
            else:
                window, bb, note = "–", "–", row.get("reason", "")
            cs = f"{row['c_star']:.2f}" if np.isfinite(row["c_star"]) else (
                f"> {row['c_hi']:.2f}" if np.isfinite(row["c_hi"]) else "–")
            add(f"| {row['eps']:.2f} | {cs} | {window} | {bb} | {_g(row['b_maxwell'], 4)} | {_g(row['b_a2a3'], 4)} | {note} |")
        add("")
    if numbers.get("exact"):
        _render_exact(numbers["exact"], add)
    if notes:
        add("## Not drawn or not computed\n")
        for n in notes:
            add(f"- {n}")
        add("")
    return "\n".join(L) + "\n"


def _fmt_from(x) -> str:
    return "none" if x is None else f"ε ≥ {x:.2f}"


def _render_exact(x: dict, add) -> None:
    """The sections of summary.md against the exact solution (issue 8)."""
    add("## The exact cooling state (issue 8)\n")
    add(f"The scaled HCS Boltzmann equation solved deterministically (`sonine solve`, sonine.theory.solve_hcs, "
        f"cached on disk): {x['n']} values of ε from {_g(x['eps_min'], 3)} to {_g(x['eps_max'], 3)} "
        f"({x['settings']}); largest refinement change of a2..a6 {_g(x['max_refinement_change'], 2)}. "
        "Exact values at a table ε off this grid are a cubic spline through it; its leave-one-out error "
        "(an upper estimate) is " + ", ".join(f"{k} {_g(v, 2)}" for k, v in x["interpolation_error"].items()) + ".\n")
    if x["highlight"]:
        add("| ε | a2 | a3 | a4 | a5 | a6 | μ2 | refinement change |")
        add("|---|---|---|---|---|---|---|---|")
        for h in x["highlight"]:
            add(f"| {h['eps']:.2f} | " + " | ".join(f"{h[f'a{p}']:.8f}" for p in range(2, 7))
                + f" | {h['mu2']:.8f} | {_g(h['refinement_change'], 2)} |")
        add("")
    add("### Which theory describes the cooling state, and where\n")
    add(f"Within {100 * EXACT_REL:g} % means |theory − exact| ≤ {EXACT_REL:g} |exact|; within {EXACT_ABS:g} means "
        f"|theory − exact| ≤ {EXACT_ABS:g}; judged on the exact grid. \"from the top\" is the range that starts at the "
        "most elastic ε without a gap; all runs follow.\n")
    add("| theory | coefficient | within 1 %: from the top | within 1 %: all ε | within 1e-3: from the top | "
        "within 1e-3: all ε | max \\|Δ\\| (at ε) |")
    add("|---|---|---|---|---|---|---|")
    for t in x["theories"]:
        add(f"| {t['theory']} | {t['coefficient']} | {_fmt_from(t['rel_from'])} | {_fmt_runs(t['rel_runs'])} | "
            f"{_fmt_from(t['abs_from'])} | {_fmt_runs(t['abs_runs'])} | {_g(t['max_abs'], 2)} ({_g(t['eps_max_abs'], 3)}) |")
    add("")
    h = x.get("hierarchy")
    detail = x.get("_hierarchy_detail")
    add("### Does the truncated hierarchy converge to the exact a_k?\n")
    if not h:
        add("The hierarchy was not evaluated.\n")
    else:
        steps = ", ".join(str(k) for k in h["steps"])
        add(f"dist(k0) = max over p = 2..min(k0, 6) of |a_p^(k0) − a_p^exact|. Per ε: \"agrees\" where dist at the "
            f"highest order is ≤ {HIERARCHY_AGREE:g}; \"approaching\" where dist shrinks at every step of k0 = {steps} "
            "but is larger; \"not converging\" where it does not shrink; \"no solution\" where the branch of the "
            "highest order has ended.\n")
        for v in ("agrees", "approaching", "not converging", "no solution"):
            add(f"- {v}: ε in {_fmt_runs(h['runs'][v])}")
        add(f"\nThe hierarchy agrees with the exact a2..a6 from the most elastic ε down to "
            f"{_g(h['agree_from'], 3)}.\n" if h["agree_from"] is not None else
            "\nThe hierarchy does not agree with the exact a2..a6 at the most elastic ε of the grid.\n")
        if detail is not None:
            add("dist(k0) at the highlighted ε:\n")
            add("| ε | " + " | ".join(f"k0={k}" for k in detail["orders"]) + " | verdict |")
            add("|---|" + "---|" * (len(detail["orders"]) + 1))
            for e in HIGHLIGHT_EPS:
                i = np.flatnonzero(np.abs(detail["eps"] - e) <= 5e-4)
                if i.size:
                    add(f"| {e:.2f} | " + " | ".join(_g(v, 2) for v in detail["distance"][i[0]])
                        + f" | {detail['verdict'][i[0]]} |")
            add("")
    add("### DSMC against the exact solution: the finite-N offset (Fig. 8)\n")
    offs = [o for o in x["offsets"] if o.get("mean") is not None]
    inf = [o for o in offs if "n_inf" in o]
    if not offs:
        add("No DSMC value with a trusted σ has an exact value to compare with.\n")
    else:
        add("Δ = a_p^DSMC − a_p^exact at every table ε with a trusted σ; mean: σ-weighted over ε (the offset "
            "depends on ε, so this is its typical size); χ² of z = Δ/σ about 0 (n dof) and about the mean (n − 1).\n")
        add("| coefficient | n | weighted mean Δ | N × mean | χ² about 0 | χ² about mean | within 3σ of 0 | "
            "max \\|z\\| (at ε) | Δ at ε = 0.3 |")
        add("|---|---|---|---|---|---|---|---|---|")
        for o in offs:
            at = o.get("at_0.3")
            nm = (f"{o['n_times_mean']:.3g} ± {o['n_times_mean_err']:.2g}" if "n_times_mean" in o else "–")
            add(f"| a{o['p']} | {o['n']} | {o['mean']:.3g} ± {o['mean_err']:.2g} | {nm} | {o['chi2_zero']:.1f} | "
                f"{o['chi2_mean']:.1f} | {o['n_within']}/{o['n']} | {o['max_abs_z']:.2f} ({o['eps_max_abs_z']:.2f}) | "
                + (f"{at['delta']:.3g} ± {at['sigma']:.2g}" if at else "–") + " |")
        add("")
        if inf:
            add("With the measured offset removed (the a{p}_inf columns of results.csv: a_p − B_p(ε)/N, B_p "
                "measured against the exact solution at N = 1000 and its error carried, `sonine.dsmc.finite_n`), "
                "z = (a_p(∞) − a_p^exact)/σ_∞ should be standard normal: "
                + "; ".join(f"a{o['p']}: χ² = {o['chi2_zero_inf']:.1f} for {o['n_inf']} dof, "
                            f"{o['n_within_inf']}/{o['n_inf']} within 3σ" for o in inf) + ".\n")
    fn = x["finite_n"]
    if fn["measured"]:
        add(f"The table holds runs at N = {', '.join(map(str, fn['particles']))}.\n")
    elif inf:
        add(f"The table holds runs at a single N ({', '.join(map(str, fn['particles']))}); the 1/N scaling is tested "
            "against the runs at N = 1000 behind B_p(ε): if the offset falls as 1/N, Δ here equals B_p(ε)/N within "
            "the combined error, which is the χ² of a_p(∞) − a_p^exact above. tests/validate/test_exact_dsmc.py "
            "measures it at two N of its own (`make validate`).\n")
    else:
        add(f"The 1/N scaling of the offset is not measured here: the table holds runs at a single N "
            f"({', '.join(map(str, fn['particles'])) or '?'}). tests/validate/test_exact_dsmc.py measures it "
            "(`make validate`).\n")
    add("### The exact tail against (eq:tail), and the sub-leading power\n")
    tail = x["tail"]
    if not tail:
        add("No exact solution of the grid reaches its asymptotic tail inside the domain (the solver reports a tail "
            "only where its window starts beyond b/2 and c = 3).\n")
        return
    add("b, B: the solver's fit ln f̃ = ln B − b c on its window; b_eq = d β1/μ2 with the exact μ2 (eq:tail, the "
        "c → ∞ exponent); a pure exponential fitted to B c^(−δ) e^(−bc) has local exponent b + δ/c, so b − b_eq "
        "is compared with δ_fit/c_mid. δ_fit: ln f̃ + b_eq c = ln B′ − δ ln c fitted on the same window, and on its "
        "two halves (δ_low, δ_high); δ_SPEC = d − 4(d−1)/[(1+ε)(3−ε)] (SPEC §7's hypothesis).\n")
    add("| ε | window | b | B | b_eq | b/b_eq | b (Maxwell μ2) | b (a2–a3 μ2) | b − b_eq | δ_fit/c_mid | δ_fit | "
        "δ_low | δ_high | δ_SPEC | B′ |")
    add("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for t in tail:
        add(f"| {t['eps']:.2f} | [{t['window'][0]:.1f}, {t['window'][1]:.1f}] | {t['b']:.4f} | {t['B']:.4g} | "
            f"{t['b_eq']:.4f} | {t['ratio']:.4f} | {t['b_maxwell']:.4f} | {t['b_a2a3']:.4f} | {t['b_shift']:.4f} | "
            f"{t['b_shift_power']:.4f} | {t['power_delta']:.3f} | {t['power_delta_low']:.3f} | "
            f"{t['power_delta_high']:.3f} | {t['delta_spec']:.3f} | {t['power_prefactor']:.4g} |")
    add("")
    v = x.get("delta_verdict")
    if v:
        add(f"Verdict on c^(−δ) (δ_low and δ_high within {DELTA_TOL:g} of each other, and δ_fit within {DELTA_TOL:g} "
            f"of δ_SPEC): a power law fits at {v['n_power_law']} of {v['n']} ε, δ_fit matches δ_SPEC at "
            f"{v['n_matches_spec']} of {v['n']} (largest |δ_fit − δ_SPEC| = {v['max_abs_diff']:.3f}); the solution "
            + ("supports the hypothesis at every ε with a tail." if v["supports"] else
               f"supports it at {v['n_supports']} of {v['n']} ε (ε in {_fmt_runs(v['supports_runs'])}; a power law "
               f"fits at ε in {_fmt_runs(v['power_law_runs'])}), so not at every ε.") + "\n")
