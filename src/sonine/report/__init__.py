r"""Figures, results.csv, tail.csv and summary.md of a sweep.

    build_report(rows, histograms, dim, out_dir, ...) -> ReportResult   # plain data in
    write_report(store_path, out_dir, ...) -> ReportResult              # opens the store

``rows`` is the aggregated table (one dict per eps, sorted by eps, as
``Store.aggregate()`` returns it); ``histograms`` is {eps: (edges, counts)}
with counts of shape (replicas, nbins).  Whatever cannot be drawn (an eps
missing from a small sweep, no histograms) is skipped and named in summary.md.

The numbers come from :mod:`sonine.report.compute` (the table, theory curves, tail table),
:mod:`sonine.report.compare` and :mod:`sonine.report.claims` (DSMC against theory, the paper's
claims) and :mod:`sonine.report.exact` (the exact solution); the text from
:mod:`sonine.report.render`; the figures from :mod:`sonine.report.figures`.  A driven store's
report is :func:`sonine.report.driven.build_driven_report`, a transient store's
:func:`sonine.report.transient.build_transient_report`, a rough store's
:func:`sonine.report.rough.build_rough_report`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sonine._validate import ParameterError, SonineError

__all__ = ["ReportResult", "build_report", "write_report", "key_numbers"]


@dataclass
class ReportResult:
    """What :func:`build_report` wrote and found.

    paths: {name: [files]} with the figure names (PNG and PDF each), "results_csv",
    "tail_csv" (the tail table of every eps) and "summary_md"; numbers: the summary's numbers
    (:func:`sonine.report.claims.summary_numbers`);
    tails: the tail table; notes: what was skipped and why.
    """

    paths: dict = field(default_factory=dict)
    numbers: dict = field(default_factory=dict)
    tails: list = field(default_factory=list)
    notes: list = field(default_factory=list)

    @property
    def files(self) -> list[Path]:
        return [p for group in self.paths.values() for p in group]


def _check_out_dir(out_dir) -> Path:
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise SonineError(f"--out {out} exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise SonineError(f"--out: cannot create {out}: {err.strerror}") from None
    return out


def _write_tables(out: Path, rows: list[dict], tails: list[dict]) -> dict[str, list[Path]]:
    """results.csv (the columns of `sonine export --csv`) and tail.csv into ``out``."""
    from sonine.sweep.export import write_csv

    paths = {}
    for key, name, table in (("results_csv", "results.csv", rows), ("tail_csv", "tail.csv", tails)):
        path = out / name
        try:
            write_csv(table, path)
        except OSError as err:
            raise SonineError(f"cannot write {path}: {err.strerror}") from None
        paths[key] = [path]
    return paths


def _write_summary(out: Path, text: str) -> list[Path]:
    """summary.md (UTF-8) into ``out``."""
    path = out / "summary.md"
    path.write_text(text, encoding="utf-8")
    return [path]


def build_report(rows: list[dict], histograms: dict | None, dim: int, out_dir, params: dict | None = None,
                 hierarchy: bool = True, notes: list[str] | None = None, exact=None) -> ReportResult:
    """Draw the figures, write results.csv, tail.csv and summary.md into ``out_dir``; plain data in.

    ``hierarchy=False`` skips the order-k0 solver (Fig. 7 and its summary section).  ``exact``: the
    exact HCS as {eps: HCSSolution}, or :class:`sonine.report.exact.ExactSettings` to solve it
    (through the disk cache) on :func:`sonine.report.exact.exact_grid`; None: no exact solution
    (no Fig. 8, Figs. 1-3, 5, 7 and the summary as without it).
    """
    from sonine.report import compute, figures
    from sonine.report import exact as ex
    from sonine.report.claims import summary_numbers
    from sonine.report.render import render_summary

    out = _check_out_dir(out_dir)
    result = ReportResult(notes=list(notes or []))
    rows = sorted(rows, key=lambda r: float(r["eps"]))
    settings_text = "given"
    if isinstance(exact, ex.ExactSettings):
        settings_text = exact.describe()
        exact, exact_notes = ex.solve_for_table(rows, dim, exact)
        result.notes.extend(exact_notes)
    elif exact:
        exact = {float(e): s for e, s in exact.items()}
    curves = ex.exact_curves(exact) if exact else None
    grid = compute.theory_grid(rows)
    if curves is not None:
        grid = np.unique(np.round(np.concatenate([grid, curves["eps"]]), 12))
    theory = compute.theory_curves(grid, dim)
    sols = compute.hierarchy_solutions(grid, dim, max(compute.HIERARCHY_ORDERS)) if hierarchy else None
    if not hierarchy:
        result.notes.append("fig7_hierarchy: the hierarchy was not evaluated (hierarchy=False)")
    tails, analyses = compute.tail_table(rows, histograms or {}, dim, theory=theory)
    result.tails = tails
    found, missing = compute.highlight_rows(rows, compute.HIGHLIGHT_EPS)
    missing_text = ", ".join(f"{e:.1f}" for e in missing)

    def draw(name, make, skip_reason=None):
        if skip_reason:
            result.notes.append(f"{name}: not drawn ({skip_reason})")
            return
        result.paths[name] = figures.save(make(), out, name)

    has = lambda key: bool(rows) and any(r.get(key) is not None for r in rows)
    draw("fig1_a2", lambda: figures.plot_a2(rows, theory, exact=curves), None if has("a2") else "no a2 in the table")
    draw("fig2_a3", lambda: figures.plot_a3(rows, theory, exact=curves), None if has("a3") else "no a3 in the table")
    draw("fig3_a456", lambda: figures.plot_a456(rows, exact=curves),
         None if any(has(f"a{p}") for p in (4, 5, 6)) else "no a4..a6 in the table")
    draw("fig4_breakdown", lambda: figures.plot_breakdown(rows),
         None if found else "none of eps = 0.9, 0.7, 0.5, 0.3, 0.1 is in the table")
    if found and missing:
        result.notes.append(f"fig4_breakdown: eps = {missing_text} not in the table, left out")
    present5 = [e for e in compute.HIGHLIGHT_EPS if figures._lookup(analyses, e) is not None]
    draw("fig5_distribution", lambda: figures.plot_distribution(analyses, exact=exact),
         None if present5 else "no velocity histogram at eps = 0.9, 0.7, 0.5, 0.3, 0.1")
    absent5 = [e for e in compute.HIGHLIGHT_EPS if e not in present5]
    if present5 and absent5:
        result.notes.append("fig5_distribution: no histogram at eps = " + ", ".join(f"{e:.1f}" for e in absent5)
                            + ", left out")
    draw("fig5b_sonine_band", lambda: figures.plot_sonine_band(rows, exact=exact),
         None if any(r.get("covariance") is not None for r in rows) else "no covariance of the a_p")
    draw("fig6_tail", lambda: figures.plot_tail(tails, theory, exact=curves, dim=dim),
         None if tails else "no velocity histograms")
    draw("fig7_hierarchy", lambda: figures.plot_hierarchy(rows, sols, exact=curves),
         None if (sols and rows) else ("no table rows" if not rows else "hierarchy not evaluated"))
    draw("fig8_offset", lambda: figures.plot_offset(rows, curves),
         None if (curves is not None and has("a2")) else
         ("no exact solution" if curves is None else "no a2 in the table"))

    result.paths.update(_write_tables(out, rows, tails))
    numbers = summary_numbers(rows, theory, sols, tails)
    if curves is not None:
        numbers["exact"] = ex.exact_numbers(rows, theory, sols, curves, exact, dim, settings_text)
    result.paths["summary_md"] = _write_summary(out, render_summary(rows, numbers, tails, result.notes, params))
    numbers.pop("_hierarchy_detail", None)
    if "exact" in numbers:
        numbers["exact"].pop("_hierarchy_detail", None)
    result.numbers = numbers
    return result


def write_report(store_path, out_dir, hierarchy: bool = True, cooling_store=None, exact="auto") -> ReportResult:
    """Open the store read-only, read its table and histograms, and :func:`build_report`.

    ``cooling_store``: an hcs store of the same d whose DSMC a2, a3 a driven store's summary
    compares with at the same eps (driven stores only).
    ``exact``: "auto" solves the exact HCS every 0.05 in eps at the solver's default resolution
    (:meth:`sonine.report.exact.ExactSettings.from_environment`: ``$SONINE_EXACT`` may change
    that, or turn it "off"); otherwise as :func:`build_report`'s ``exact``.  A driven store gets its
    own state's exact steady state, and the cooling state's at the same eps for comparison
    ("auto", :class:`sonine.report.exact.ExactSettings` or None only).
    """
    from sonine.sweep import StoreError, open_store

    notes = []
    if Path(out_dir).exists() and not Path(out_dir).is_dir():  # fail before reading the store
        raise SonineError(f"--out {out_dir} exists and is not a directory")
    with open_store(store_path, mode="r") as store:
        if store.transient:  # time series (sonine.report.transient)
            return _transient_report(store, out_dir, cooling_store, exact)
        if store.kind == "rough":  # the cooling state of rough particles (sonine.report.rough)
            return _rough_report(store, out_dir, cooling_store)
        rows = store.aggregate()
        params = store.params
        histograms = {}
        for row in rows:
            try:
                edges, counts = store.histograms(row["eps"])
                overflow = store.histogram_overflow(row["eps"]) if hasattr(store, "histogram_overflow") else None
                histograms[float(row["eps"])] = (edges, counts, overflow)
            except StoreError as err:
                notes.append(f"eps = {float(row['eps']):.2f}: {err}")
                break
    if not rows:
        notes.append("the store holds no finished task")
    from sonine.report.driven import build_driven_report, is_driven
    from sonine.report.exact import ExactSettings

    if cooling_store is not None and not is_driven(params):
        raise ParameterError(f"--cooling-store applies only to a driven store; {store_path} is a cooling-state store")
    if isinstance(exact, str) and exact == "auto":
        exact = ExactSettings.from_environment()
    if is_driven(params):  # a driven state has its own theories and tail (sonine.report.driven)
        cooling_rows = _cooling_rows(cooling_store, int(params.get("dim", 3))) if cooling_store is not None else None
        if exact is not None and not isinstance(exact, ExactSettings):
            raise ParameterError("exact: a driven store takes \"auto\", ExactSettings or None (it solves its own state)")
        result = build_driven_report(rows, histograms, params, out_dir, cooling_rows, exact=exact)
        result.notes[:0] = notes
        return result
    dim = int(params.get("dim", 3))
    return build_report(rows, histograms, dim, out_dir, params=params, hierarchy=hierarchy, notes=notes,
                        exact=exact)


def _transient_report(store, out_dir, cooling_store, exact) -> ReportResult:
    """The report of an open transient store."""
    from sonine.report.exact import ExactSettings
    from sonine.report.transient import build_transient_report

    if cooling_store is not None:
        raise ParameterError(f"--cooling-store applies only to a driven store; {store.path} is a transient store")
    if isinstance(exact, str) and exact == "auto":
        exact = ExactSettings.from_environment()
    if exact is not None and not isinstance(exact, ExactSettings):
        raise ParameterError("exact: a transient store takes \"auto\", ExactSettings or None")
    return build_transient_report(list(store.rows()), store.params, out_dir, exact=exact)


def _rough_report(store, out_dir, cooling_store) -> ReportResult:
    """The report of an open rough store (no exact solution: ``exact`` does not apply)."""
    from sonine.report.rough import build_rough_report

    if cooling_store is not None:
        raise ParameterError(f"--cooling-store applies only to a driven store; {store.path} is a rough store")
    return build_rough_report(store.aggregate(), store.params, out_dir)


def _cooling_rows(path, dim: int) -> list[dict]:
    """The aggregated rows of the cooling-state store at ``path`` (its d must be ``dim``)."""
    from sonine.report.driven import is_driven
    from sonine.sweep import open_store

    with open_store(path, mode="r") as store:
        params = store.params
        if is_driven(params):
            raise ParameterError(f"--cooling-store must be a cooling-state (hcs) store, {path} holds "
                                 f"{params.get('state')!r}")
        if int(params.get("dim", 3)) != dim:
            raise ParameterError(f"--cooling-store must have d = {dim}, {path} has d = {params.get('dim')}")
        return store.aggregate()


def key_numbers(result: ReportResult) -> dict:
    """The headline numbers of a report (for ``sonine report --json``)."""
    n = result.numbers
    if "transient" in n:  # a transient store (sonine.report.transient)
        return {"transient": n["transient"], "notes": list(result.notes)}
    if "rough" in n:  # a rough store (sonine.report.rough)
        return {"rough": {"points": len(n["rough"]["points"]), "largest": n["rough"]["largest"]},
                "notes": list(result.notes)}
    out = {"n_eps": n.get("n_eps"), "eps_min": n.get("eps_min"), "eps_max": n.get("eps_max")}
    out["agreement"] = {
        f"{a['coefficient']}:{a['theory']}": {"agrees_for_eps_ge": a["eps_agree"], "max_sigma_there": a["max_z_agree"],
                                              "max_sigma": a["max_z"], "at_eps": a["eps_max_z"]}
        for a in n.get("theory_agreement", [])
    }
    g = n.get("high_order_growth", {})
    out["ap_grows_with_p_up_to_eps"] = g.get("grows_from_smallest_up_to")
    out["ap_grows_with_p_runs"] = g.get("grows_runs")
    out["inconsistent_eps"] = [b["eps"] for b in n.get("inconsistent", [])]
    h = n.get("hierarchy")
    if h:
        out["hierarchy_converged_runs"] = h["converged_runs"]
        out["hierarchy_deviates_runs"] = h["deviates_runs"]
        out["hierarchy_missing_runs"] = h["missing_runs"]
    t = n.get("tail")
    if t:
        out["tail_resolved_runs"] = t["resolved_runs"]
        out["tail_b_over_b_maxwell"] = [t["b_maxwell"]["ratio_min"], t["b_maxwell"]["ratio_max"]] if "b_maxwell" in t else None
        out["tail_b_over_b_a2a3"] = [t["b_a2a3"]["ratio_min"], t["b_a2a3"]["ratio_max"]] if "b_a2a3" in t else None
    if "table" in n:  # a driven store (sonine.report.driven)
        out["state"], out["friction"] = n["state"], n["friction"]
        out["driven"] = n["table"]
        out["tail_fits"] = n["tails"]
    x = n.get("exact")
    if x:  # against the exact solution
        out["exact"] = {
            "n_eps": x["n"], "settings": x["settings"], "max_refinement_change": x["max_refinement_change"],
            "within_1pct_for_eps_ge": {f"{t['coefficient']}:{t['key']}": t["rel_from"] for t in x["theories"]},
            "within_1e-3_for_eps_ge": {f"{t['coefficient']}:{t['key']}": t["abs_from"] for t in x["theories"]},
            "hierarchy_agrees_for_eps_ge": (x.get("hierarchy") or {}).get("agree_from"),
            "dsmc_offset": {f"a{o['p']}": [o.get("mean"), o.get("mean_err")] for o in x["offsets"]},
            "delta_supported": (x.get("delta_verdict") or {}).get("supports"),
        }
    out["notes"] = list(result.notes)
    return out
