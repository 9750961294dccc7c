r"""The report of a rough-particle store (``sonine sweep --model rough``): the cooling state against two theories.

Written by :func:`build_rough_report` instead of the stationary report when the store is a rough one,
from its aggregated table (one row per (alpha, beta): alpha = eps the normal and beta the tangential
restitution, :func:`sonine.sweep.rough.aggregate_rough`).  The theories, at the store's d and
kappa = 4I/(m sigma^2):

* the two-temperature (Maxwellian) theory, :func:`sonine.theory.rough.temperature_ratio` and
  :func:`sonine.theory.rough.rough_cooling_rate`: theta and -d ln T/ds with the cumulants left out;
* the first-Sonine cumulant theory: theta, a20,
  a02, a11 and the cooling rate with the cumulants kept to first order (:func:`sonine.theory.rough_cumulants.rough_cumulants`).

Figures (PNG and PDF, :mod:`sonine.report.style`):

* ``rough_theta``: theta = T_rot/T_tr against beta for each alpha, DSMC +- sigma (markers), the
  Maxwellian theta (solid) and the cumulant theory (dashed); lower panel (DSMC - theory)/theory of each;
* ``rough_cumulants``: a20, a02, a11 against beta for each alpha, DSMC +- sigma against the cumulant theory.

summary.md: per point theta against both theories (relative difference and z = (DSMC - theory)/sigma),
the cumulants and the cooling rates against theory, and how far each theory is from DSMC over the
grid (the largest |relative difference| of theta and of the rate, the largest |DSMC - theory| of each
cumulant, with where and z).  sigma: the standard error over the replicas (one replica: the run's
batch means, :mod:`sonine.sweep.rough`).
"""

from __future__ import annotations

import math

import numpy as np

from sonine.report.style import COLORS, new_grid, save_figure

__all__ = ["build_rough_report", "rough_theory", "rough_numbers"]

#: The cumulants, with their axis labels.
CUMULANTS = {"a20": r"$a_{20}$  (translational, $\langle c^4\rangle$)",
             "a02": r"$a_{02}$  (rotational, $\langle w^4\rangle$)",
             "a11": r"$a_{11}$  (cross, $\langle c^2 w^2\rangle$)"}
#: One colour per alpha, in the order of the store's alpha values.
_PALETTE = ("blue", "vermillion", "green", "orange", "purple", "sky", "black", "yellow")
#: Points of each theory curve.
_FINE = 41


def rough_theory(alpha: float, beta, kappa: float, dim: int) -> dict:
    """Both theories at normal restitution ``alpha`` and the roughness values ``beta`` (arrays over beta):
    theta_maxwellian and rate_maxwellian (the two-temperature theory), theta_cumulant, a20_cumulant,
    a02_cumulant, a11_cumulant and rate_cumulant (the first-Sonine theory; NaN where it has no
    physical root)."""
    from sonine.theory.rough import rough_cooling_rate, temperature_ratio
    from sonine.theory.rough_cumulants import rough_cumulants

    b = np.atleast_1d(np.asarray(beta, dtype=float))
    c = rough_cumulants(alpha, b, kappa, dim)
    return {"theta_maxwellian": np.asarray(temperature_ratio(alpha, b, kappa, dim), dtype=float),
            "rate_maxwellian": np.asarray(rough_cooling_rate(alpha, b, kappa, dim), dtype=float),
            "theta_cumulant": c.theta, "a20_cumulant": c.a20, "a02_cumulant": c.a02, "a11_cumulant": c.a11,
            "rate_cumulant": c.cooling_rate}


def _compare(value, err, theory, relative: bool) -> dict:
    """DSMC against one theory value: diff (relative to the theory or absolute) and z = (DSMC - theory)/sigma."""
    if theory is None or value is None or not (math.isfinite(value) and math.isfinite(theory)):
        return {"theory": theory, "diff": None, "diff_err": None, "z": None}
    diff = value - theory
    scale = abs(theory) if relative and theory != 0 else 1.0
    ok = err is not None and math.isfinite(err) and err > 0
    return {"theory": theory, "diff": diff / scale, "diff_err": err / scale if ok else None,
            "z": diff / err if ok else None}


def rough_numbers(rows: list[dict], params: dict) -> dict:
    """The comparison of every point and the largest difference of each theory over the grid."""
    kappa, dim = float(params["inertia"]), int(params["dim"])
    points = []
    for row in rows:
        th = {k: float(v[0]) for k, v in rough_theory(row["eps"], row["roughness"], kappa, dim).items()}
        p = {"alpha": row["eps"], "beta": row["roughness"], "replicas": row["replicas"], "theory": th}
        for name in ("theta", "a20", "a02", "a11", "rate_tr", "rate_rot"):
            p[name], p[f"{name}_err"] = row.get(name), row.get(f"{name}_err")
        p["theta_vs_maxwellian"] = _compare(row["theta"], row["theta_err"], th["theta_maxwellian"], True)
        p["theta_vs_cumulant"] = _compare(row["theta"], row["theta_err"], th.get("theta_cumulant"), True)
        for name in CUMULANTS:
            p[f"{name}_vs_cumulant"] = _compare(row[name], row[f"{name}_err"], th.get(f"{name}_cumulant"), False)
        for rate in ("rate_tr", "rate_rot"):
            for key in ("maxwellian", "cumulant"):
                p[f"{rate}_vs_{key}"] = _compare(row[rate], row[f"{rate}_err"], th.get(f"rate_{key}"), True)
        points.append(p)
    largest = {}
    for name in ("theta_vs_maxwellian", "theta_vs_cumulant", "a20_vs_cumulant", "a02_vs_cumulant",
                 "a11_vs_cumulant", "rate_tr_vs_maxwellian", "rate_tr_vs_cumulant", "rate_rot_vs_maxwellian",
                 "rate_rot_vs_cumulant"):
        known = [p for p in points if p[name]["diff"] is not None]
        if not known:
            largest[name] = None
            continue
        worst = max(known, key=lambda p: abs(p[name]["diff"]))
        zs = [abs(p[name]["z"]) for p in known if p[name]["z"] is not None]
        largest[name] = {"diff": worst[name]["diff"], "alpha": worst["alpha"], "beta": worst["beta"],
                         "z": worst[name]["z"], "mean_abs_diff": float(np.mean([abs(p[name]["diff"]) for p in known])),
                         "max_abs_z": max(zs) if zs else None, "n": len(known)}
    return {"points": points, "largest": largest}


# ---------------------------------------------------------------- figures


def _groups(rows):
    """{alpha: (beta, rows)} in the order of alpha."""
    out: dict = {}
    for row in sorted(rows, key=lambda r: (r["eps"], r["roughness"])):
        out.setdefault(row["eps"], []).append(row)
    return {a: (np.array([r["roughness"] for r in g]), g) for a, g in out.items()}


def _fine(beta: np.ndarray) -> np.ndarray:
    lo, hi = float(beta.min()), float(beta.max())
    pad = 0.05 * max(hi - lo, 0.4)
    return np.linspace(max(lo - pad, -0.98), min(hi + pad, 1.0), _FINE)


def _curves(rows, params) -> dict:
    """{alpha: (fine beta grid, :func:`rough_theory` on it)}."""
    kappa, dim = float(params["inertia"]), int(params["dim"])
    out = {}
    for alpha, (beta, _) in _groups(rows).items():
        grid = _fine(beta)
        out[alpha] = (grid, rough_theory(alpha, grid, kappa, dim))
    return out


def _column(group, name):
    return (np.array([np.nan if r.get(name) is None else r[name] for r in group], dtype=float),
            np.array([np.nan if r.get(f"{name}_err") is None else r[f"{name}_err"] for r in group], dtype=float))


def _legend_styles(ax) -> None:
    from matplotlib.lines import Line2D

    handles, _ = ax.get_legend_handles_labels()
    handles += [Line2D([], [], color="grey", ls="-", label="two-temperature (Maxwellian)"),
                Line2D([], [], color="grey", ls="--", label="first-Sonine cumulant theory")]
    ax.legend(handles=handles, loc="best", fontsize="small")


def _theta_figure(rows, params, curves, numbers):
    kappa, dim = float(params["inertia"]), int(params["dim"])
    top, low = new_grid(2, 1, figsize=(5.6, 6.4), sharex=True)[:, 0]
    theta_all = []
    at = {(p["alpha"], p["beta"]): p["theory"] for p in numbers["points"]}
    for i, (alpha, (beta, group)) in enumerate(_groups(rows).items()):
        colour = COLORS[_PALETTE[i % len(_PALETTE)]]
        theta, err = _column(group, "theta")
        theta_all += [x for x in theta if np.isfinite(x)]
        top.errorbar(beta, theta, yerr=err, fmt="o", ms=4, mfc="white", color=colour, capsize=1.5,
                     label=f"α = {alpha:g}, DSMC ± σ", zorder=5)
        grid, theory = curves[alpha]
        for key, ls, marker, shift in (("theta_maxwellian", "-", "o", -1), ("theta_cumulant", "--", "s", 1)):
            shift *= 0.008 * (grid[-1] - grid[0])  # the two theories' points side by side
            top.plot(grid, theory[key], ls, color=colour, lw=1.1)
            th = np.array([at[(alpha, b)][key] for b in beta])
            low.errorbar(beta + shift, theta / th - 1.0, yerr=err / th, fmt=marker, ms=4, color=colour,
                         mfc=colour if key == "theta_maxwellian" else "white", capsize=1.5)
    if theta_all and max(theta_all) / max(min(theta_all), 1e-300) > 20:
        top.set_yscale("log")
    low.axhline(0.0, color="k", lw=0.6)
    top.set_ylabel(r"$\theta = T_{\rm rot}/T_{\rm tr}$  (cooling state)")
    low.set_ylabel("(DSMC − theory) / theory\n(● Maxwellian, □ cumulant)")
    low.set_xlabel(r"roughness $\beta$ (tangential restitution; −1 smooth, +1 perfectly rough)")
    body = "spheres" if dim == 3 else "disks"
    top.set_title(f"rough {body}, d = {dim}, κ = 4I/(mσ²) = {kappa:g}, N = {params.get('particles')}")
    _legend_styles(top)
    return top.figure


def _cumulant_figure(rows, curves):
    axes = new_grid(3, 1, figsize=(5.6, 7.6), sharex=True)[:, 0]
    for i, (alpha, (beta, group)) in enumerate(_groups(rows).items()):
        colour = COLORS[_PALETTE[i % len(_PALETTE)]]
        grid, theory = curves[alpha]
        for ax, name in zip(axes, CUMULANTS):
            value, err = _column(group, name)
            ax.errorbar(beta, value, yerr=err, fmt="o", ms=4, mfc="white", color=colour, capsize=1.5,
                        label=f"α = {alpha:g}, DSMC ± σ", zorder=5)
            ax.plot(grid, theory[f"{name}_cumulant"], "--", color=colour, lw=1.1,
                    label=f"α = {alpha:g}, cumulant theory")
    for ax, label in zip(axes, CUMULANTS.values()):
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel(label)
    axes[-1].set_xlabel(r"roughness $\beta$ (tangential restitution)")
    axes[0].set_title("cumulants of the cooling state, c = v/√(2T_tr/m), w = ω/√(2T_rot/I)")
    axes[0].legend(loc="best", fontsize="small")
    return axes[0].figure


# ---------------------------------------------------------------- summary


def _pm(value, err, spec=".4g"):
    if value is None or not math.isfinite(value):
        return "—"
    return format(value, spec) + ("" if err is None or not math.isfinite(err) else f" ± {err:.2g}")


def _rel(c: dict) -> str:
    if c["diff"] is None:
        return "— | —"
    z = "—" if c["z"] is None else f"{c['z']:+.1f}"
    return f"{100 * c['diff']:+.2f} % | {z}"


def _theory_cell(c: dict, spec=".4g") -> str:
    return "—" if c["theory"] is None or not math.isfinite(c["theory"]) else format(c["theory"], spec)


def _largest_line(what: str, entry, relative: bool) -> str:
    if entry is None:
        return f"- {what}: not computed (the theory has no value at any point)"
    diff = f"{100 * entry['diff']:+.2f} %" if relative else f"{entry['diff']:+.3g}"
    mean = f"{100 * entry['mean_abs_diff']:.2f} %" if relative else f"{entry['mean_abs_diff']:.3g}"
    z = "—" if entry["z"] is None else f"{entry['z']:+.1f}"
    zmax = "—" if entry["max_abs_z"] is None else f"{entry['max_abs_z']:.1f}"
    return (f"- {what}: largest {'relative ' if relative else ''}difference {diff} at (α, β) = "
            f"({entry['alpha']:g}, {entry['beta']:g}) (z = {z}); mean |difference| {mean}, largest |z| {zmax} "
            f"over {entry['n']} points")


def _summary(params: dict, numbers: dict, notes: list[str]) -> str:
    pts = numbers["points"]
    body = "spheres" if int(params["dim"]) == 3 else "disks"
    lines = ["# Rough-particle sweep report", "",
             f"Rough {body}, d = {params['dim']}, κ = 4I/(mσ²) = {params['inertia']:g}, N = {params['particles']}, "
             f"free cooling from θ0 of the two-temperature theory, averaged over s in [{params['s_from']:g}, "
             f"{params['s_end']:g}] collisions per particle; seed {params.get('seed')}, backend {params.get('backend')}.",
             "",
             "α: normal, β: tangential restitution.  θ = T_rot/T_tr; a20, a02, a11 the cumulants of c = v/√(2T_tr/m) "
             "and w = ω/√(2T_rot/I); rates −d ln T/ds per collision per particle.  σ: the standard error over the "
             "replicas (one replica: the run's batch means).  rel. diff = (DSMC − theory)/theory, "
             "z = (DSMC − theory)/σ.", "",
             "## θ = T_rot/T_tr", "",
             "| α | β | R | θ DSMC ± σ | θ Maxwellian | rel. diff | z | θ cumulant | rel. diff | z |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for p in pts:
        m, c = p["theta_vs_maxwellian"], p["theta_vs_cumulant"]
        lines.append(f"| {p['alpha']:g} | {p['beta']:g} | {p['replicas']} | {_pm(p['theta'], p['theta_err'])} | "
                     f"{_theory_cell(m)} | {_rel(m)} | {_theory_cell(c)} | {_rel(c)} |")
    lines += ["", "## Cumulants (against the first-Sonine cumulant theory)", "",
              "| α | β | a20 DSMC ± σ | theory | a02 DSMC ± σ | theory | a11 DSMC ± σ | theory |",
              "|---|---|---|---|---|---|---|---|"]
    for p in pts:
        cells = [f"{_pm(p[n], p[f'{n}_err'])} | {_theory_cell(p[f'{n}_vs_cumulant'])}" for n in CUMULANTS]
        lines.append(f"| {p['alpha']:g} | {p['beta']:g} | " + " | ".join(cells) + " |")
    lines += ["", "## Cooling rates −d ln T/ds", "",
              "| α | β | T_tr DSMC ± σ | T_rot DSMC ± σ | Maxwellian | cumulant |", "|---|---|---|---|---|---|"]
    for p in pts:
        lines.append(f"| {p['alpha']:g} | {p['beta']:g} | {_pm(p['rate_tr'], p['rate_tr_err'])} | "
                     f"{_pm(p['rate_rot'], p['rate_rot_err'])} | {_theory_cell(p['rate_tr_vs_maxwellian'])} | "
                     f"{_theory_cell(p['rate_tr_vs_cumulant'])} |")
    big = numbers["largest"]
    lines += ["", "## How far each theory is from DSMC over (α, β)", "",
              _largest_line("θ, two-temperature (Maxwellian) theory", big["theta_vs_maxwellian"], True),
              _largest_line("θ, first-Sonine cumulant theory", big["theta_vs_cumulant"], True)]
    lines += [_largest_line(f"{n}, cumulant theory", big[f"{n}_vs_cumulant"], False) for n in CUMULANTS]
    lines += [_largest_line(f"−d ln T_tr/ds, {w} theory", big[k], True)
              for k, w in (("rate_tr_vs_maxwellian", "Maxwellian"), ("rate_tr_vs_cumulant", "cumulant"))]
    lines.append("")
    if notes:
        lines += ["## Notes", ""] + [f"- {n}" for n in notes] + [""]
    return "\n".join(lines)


def build_rough_report(rows: list[dict], params: dict, out_dir, notes=None):
    """Figures rough_theta and rough_cumulants, results.csv (the export table) and summary.md of a rough
    store's aggregated ``rows`` (``Store.aggregate()``) into ``out_dir``.  Returns a
    :class:`sonine.report.ReportResult` whose ``numbers["rough"]`` is :func:`rough_numbers`."""
    from sonine.report import ReportResult, _check_out_dir, _write_summary
    from sonine.sweep.export import write_csv

    out = _check_out_dir(out_dir)
    result = ReportResult(notes=list(notes or []))
    rows = sorted(rows, key=lambda r: (r["eps"], r["roughness"]))
    numbers = rough_numbers(rows, params)
    if not rows:
        result.notes.append("the store holds no finished task: no figures")
    else:
        curves = _curves(rows, params)
        result.paths["rough_theta"] = save_figure(_theta_figure(rows, params, curves, numbers), out, "rough_theta")
        result.paths["rough_cumulants"] = save_figure(_cumulant_figure(rows, curves), out, "rough_cumulants")
    for p in numbers["points"]:
        if not math.isfinite(p["theory"]["theta_cumulant"]):
            result.notes.append(f"(α, β) = ({p['alpha']:g}, {p['beta']:g}): the cumulant theory has no physical "
                                "root there (outside its range)")
    path = out / "results.csv"
    write_csv(rows, path)
    result.paths["results_csv"] = [path]
    result.paths["summary_md"] = _write_summary(out, _summary(params, numbers, result.notes))
    result.numbers = {"rough": numbers}
    return result
