"""``sonine solve``: the exact homogeneous cooling state on an eps grid (table or JSON)."""

from __future__ import annotations

import sys

import click
import numpy as np

from sonine._validate import ParameterError, check_positive
from sonine.cli._common import EpsGrid, dim_option, json_option, print_json, quiet_option, state_options

__all__ = ["solve", "format_table"]

_COLUMNS = [("eps", "{:.4g}")] + [(f"a{p}", "{:+.9f}") for p in range(2, 7)] + [
    ("mu2", "{:.9f}"), ("tail_b", "{:.4f}"), ("tail_prefactor", "{:.4g}"),
    ("residual", "{:.1e}"), ("refinement_change", "{:.1e}"), ("converged", "{}"), ("seconds", "{:.1f}"),
]


#: a driven state's table: its c^(3/2) tail constant where the cooling state has the exponential tail's b, B
_DRIVEN_COLUMNS = [("tail_A", "{:.4f}") if name == "tail_b" else (name, fmt) for name, fmt in _COLUMNS
                   if name != "tail_prefactor"]


def format_table(rows: list[dict], dim: int, tolerance: float) -> str:
    """Aligned table of ``sonine solve`` rows; a row that is not converged is marked ``NO``."""
    driven = bool(rows) and "state" in rows[0]
    if driven:
        from sonine.theory.states import as_state

        label = as_state(rows[0]["state"], rows[0]["friction"]).label()
        head = [
            f"# sonine solve, d = {dim}, state {label}: exact steady scaled state (deterministic Boltzmann solver,"
            " sonine.theory.boltzmann)",
            "# a_p = moments of f (not fitted); mu2: collisional moment of c^2 (= d xi*^2 - d gamma*);"
            " tail_A: fit of f ~ B exp(-A c^(3/2)) (white noise)",
        ]
    else:
        head = [
            f"# sonine solve, d = {dim}: exact scaled HCS (deterministic Boltzmann solver, sonine.theory.boltzmann)",
            "# a_p = moments of f (not fitted); mu2: cooling rate; tail_b, tail_prefactor: fit of f ~ B exp(-b c)",
        ]
    columns = _DRIVEN_COLUMNS if driven else _COLUMNS
    lines = head + [
        f"# refinement_change: largest change of a2..a6 under one refinement (tolerance {tolerance:g});"
        " converged NO: do not use the numbers",
    ]
    cells = [[name for name, _ in columns]]
    for row in rows:
        line = []
        for name, fmt in columns:
            v = row[name]
            if name == "converged":
                line.append("yes" if v else "NO")
            elif v is None:
                line.append("-")
            else:
                line.append(fmt.format(v))
        cells.append(line)
    widths = [max(len(c[i]) for c in cells) for i in range(len(columns))]
    for c in cells:
        lines.append("  ".join(t.rjust(w) for t, w in zip(c, widths)))
    bad = [r["eps"] for r in rows if not r["converged"]]
    if bad:
        lines.append(f"# NOT converged at eps = {', '.join(f'{e:g}' for e in bad)}")
    return "\n".join(lines)


def _compile_notice(missing: int) -> None:
    """Say on stderr, before a first solve on this machine, that the solver's kernels compile first."""
    from sonine._jit import cache_is_warm
    from sonine.theory.boltzmann import _kernels

    if not cache_is_warm(_kernels.gain_points):
        click.echo("sonine: compiling the exact solver's kernels for this machine (once; about 5 s on 2 cores, "
                   f"then cached), then solving {missing} value(s) of eps ...", err=True)


@click.command("solve")
@click.option("--eps", "eps", type=EpsGrid(), default="0.1:1.0:0.01", show_default=True,
              help="Restitution: a value, a comma list or an inclusive start:stop:step range in (0, 1].")
@dim_option
@click.option("--tolerance", default=None,
              help="Largest accepted refinement change of a2..a6 (default 1e-7 in d = 3, 1e-6 in d = 2).")
@click.option("--nodes", type=click.IntRange(16, 400), default=None,
              help="Chebyshev nodes in c^2 (default: 60 in d = 3 for eps >= 0.5, 90 below; 84 / 112 / 140 in d = 2, below 0.3).")
@click.option("--evolve", is_flag=True,
              help="The exact gas in time instead (one eps; see --times): free cooling from a Maxwellian, or "
                   "with --state white-noise or fokker-planck a drive on a --schedule.")
@click.option("--times", default="0,log:0.05:20:13", show_default=True,
              help="With --evolve: collisions per particle s (free cooling) or times t in initial mean free times "
                   "(driven), a comma list (increasing, >= 0) or log:a:b:n.")
@click.option("--refine-check", "refine_check", is_flag=True,
              help="With --evolve: also solve on the refined grid and report refinement_change (slower).")
@click.option("--schedule", default=None,
              help="With --evolve and a drive: pieces START:TARGET (as sonine evolve --schedule), default 0:1.")
@click.option("--initial", default=None,
              help="With --evolve and a drive: maxwellian (default), a2=X (X >= 0, two Maxwellians) or the drive's "
                   "steady state (steady).")
@click.option("--model", "model_name", type=click.Choice(["smooth", "viscoelastic"]), default="smooth",
              show_default=True,
              help="With --evolve: viscoelastic solves free cooling of viscoelastic particles from a Maxwellian "
                   "(eps of the impact speed, at --dissipation; --eps is not used).")
@click.option("--dissipation", type=float, default=None,
              help="With --model viscoelastic: the reduced dissipation delta0 in [0, 1] at the initial temperature.")
@state_options
@json_option
@quiet_option
def solve(eps, dim, tolerance, nodes, evolve, times, refine_check, schedule, initial, model_name, dissipation, state,
          friction, as_json, quiet):
    """Solve the scaled stationary Boltzmann equation of the HCS exactly for each eps.

    Reduced speed c = v/sqrt(2T/m).  Results are cached on disk by (state, eps, d, resolution)
    in $SONINE_CACHE_DIR (default ~/.cache/sonine/hcs).  A point whose refinement change
    exceeds the tolerance, or whose Newton iteration failed, is printed with converged
    false (exit status 0).  --state white-noise or fokker-planck --friction G: the
    steady state of that drive instead (same collision operator).
    """
    from sonine.theory.boltzmann import DEFAULT_TOLERANCE, Resolution
    from sonine.theory.states import as_state
    from sonine.cache import solve_cached

    st = as_state(state, friction)  # bad input: one line, before any work
    if model_name == "viscoelastic" or dissipation is not None:
        _evolve_viscoelastic(model_name, dissipation, dim, nodes, times, st, evolve, schedule, initial, as_json,
                             refine_check)
        return
    if evolve:
        if st.is_hcs:
            if schedule is not None:
                raise ParameterError("--schedule goes with a drive (--state white-noise or fokker-planck)")
            if initial in (None, "maxwellian"):
                _evolve(eps, dim, nodes, times, st, as_json, refine_check)
            else:  # free cooling from another start: the driven solver with its drive off throughout
                _evolve_driven(eps, dim, nodes, times, as_state("white-noise"), "0:0", initial, as_json, quiet,
                               refine_check, free=True)
        else:
            _evolve_driven(eps, dim, nodes, times, st, schedule, initial, as_json, quiet, refine_check)
        return
    if schedule is not None or initial is not None:
        raise ParameterError("--schedule and --initial go with --evolve")

    tol = DEFAULT_TOLERANCE[dim] if tolerance is None else check_positive(tolerance, "tolerance")
    res = None if nodes is None else Resolution(nodes=nodes)
    bar = None
    if not quiet:
        from tqdm import tqdm

        bar = tqdm(total=len(set(map(float, eps))), unit="eps", file=sys.stderr, delay=2.0, leave=False,
                   desc="sonine solve")
    sols = solve_cached(eps, dim, resolution=res, tolerance=tol, state=st,
                        progress=(lambda s: bar.update(1)) if bar is not None else None,
                        announce=None if quiet else _compile_notice)
    if bar is not None:
        bar.close()
    rows = [s.as_dict() for s in sols]
    if as_json:
        print_json(rows)
    else:
        click.echo(format_table(rows, dim, tol))


def _evolve_driven(eps, dim: int, nodes, times: str, st, schedule, initial, as_json: bool, quiet: bool,
                   refine_check: bool = False, free: bool = False) -> None:
    """``sonine solve --evolve --state ...``: :func:`sonine.theory.boltzmann.solve_transient_driven`
    (``free``: free cooling from ``initial``, the drive off throughout; times t)."""
    from sonine._validate import parse_times
    from sonine.cache import solve_cached
    from sonine.theory.boltzmann import Resolution, drive_pieces, solve_transient_driven

    values = sorted(set(map(float, eps)))
    if len(values) != 1:
        raise ParameterError("--evolve takes one eps value")
    if free and initial == "steady":
        raise ParameterError("--initial steady needs a drive; free cooling starts from maxwellian or a2=X")
    e = values[0]
    pieces = drive_pieces(schedule)
    t = parse_times(times)
    if not quiet:
        click.echo("sonine: preparing the exact solver (once, then cached) ..." if free else
                   f"sonine: the exact {st.name} state at eps = {e:g} (from the cache, or solved once) ...", err=True)
    steady = solve_cached(e, dim, state=st)[0]
    start = None if initial in (None, "maxwellian") else (steady if initial == "steady" else initial)
    out = solve_transient_driven(e, dim, t, state=st.name, friction=st.friction, schedule=pieces, initial=start,
                                 resolution=None if nodes is None else Resolution(nodes=nodes), steady=steady,
                                 refine_check=refine_check)
    names = ["s", "tau", "lnT", "T", *(f"a{k}" for k in range(2, 11)), "collision_frequency", "step_change",
             "refinement_change"]
    series = [{"t": float(x), **{n: float(out[n][i]) for n in names}} for i, x in enumerate(out["t"])]
    switches = [None if not np.isfinite(x) else float(x) for x in np.atleast_1d(out["switch_times"])]
    if as_json:
        print_json({"eps": e, "dim": dim, "state": "hcs" if free else st.name, "friction": st.friction,
                    "schedule": None if free else out["schedule"], "axis": "t",
                    "initial": initial or "maxwellian", "switch_times": switches, "seconds": float(out["seconds"]),
                    "series": series})
        return
    shown = ["s", "T", "a2", "a3", "a4", "collision_frequency", "step_change",
             *(["refinement_change"] if refine_check else [])]
    what = "free cooling" if free else f"{st.name} on the schedule {out['schedule']}"
    lines = [f"# sonine solve --evolve, d = {dim}, eps = {e:g}: exact {what} "
             f"from {initial or 'maxwellian'} (sonine.theory.boltzmann.solve_transient_driven)",
             "# t: initial mean free times; s: collisions per particle; T: T/T0; step_change: largest change "
             "under a 10x tighter integrator tolerance",
             *(f"# switch {k + 1}: " + ("not reached" if x is None else f"t = {x:.8g}") for k, x in enumerate(switches))]
    _echo_series(lines, "t", shown, series)


def _evolve(eps, dim: int, nodes, times: str, st, as_json: bool, refine_check: bool = False) -> None:
    """``sonine solve --evolve``: :func:`sonine.theory.boltzmann.solve_transient`, a table or JSON."""
    from sonine._validate import parse_times
    from sonine.theory.boltzmann import Resolution, solve_transient

    values = sorted(set(map(float, eps)))
    if len(values) != 1:
        raise ParameterError("--evolve takes one eps value")
    if not st.is_hcs:
        raise ParameterError("--evolve: only the cooling state (state hcs) is solved in time so far")
    s = parse_times(times)
    out = solve_transient(values[0], dim, s, resolution=None if nodes is None else Resolution(nodes=nodes),
                          refine_check=refine_check)
    names = ["tau", "lnT", *(f"a{k}" for k in range(2, 11)), "step_change", "refinement_change"]
    series = [{"s": float(x), **{n: float(out[n][i]) for n in names}} for i, x in enumerate(out["s"])]
    if as_json:
        print_json({"eps": values[0], "dim": dim, "state": "hcs", "initial": "maxwellian",
                    "kappa_max": float(out["kappa_max"]), "seconds": float(out["seconds"]), "series": series})
        return
    shown = ["tau", "lnT", "a2", "a3", "a4", "a5", "a6", "step_change",
             *(["refinement_change"] if refine_check else [])]
    lines = [f"# sonine solve --evolve, d = {dim}, eps = {values[0]:g}: exact free cooling from a Maxwellian "
             "(deterministic Boltzmann solver, sonine.theory.boltzmann.solve_transient)",
             "# s: collisions per particle; tau: Int nu0 dt; lnT: ln(T/T0); step_change: largest change of "
             "lnT, a2..a6 under a 10x tighter integrator tolerance; "
             f"kappa_max = {out['kappa_max']:.2g} (grid error measure)"]
    _echo_series(lines, "s", shown, series)


def _evolve_viscoelastic(model_name: str, dissipation, dim: int, nodes, times: str, st, evolve: bool, schedule,
                         initial, as_json: bool, refine_check: bool) -> None:
    """``sonine solve --evolve --model viscoelastic --dissipation D``:
    :func:`sonine.theory.boltzmann.solve_transient_viscoelastic`, a table or JSON."""
    from sonine._validate import parse_times
    from sonine.theory.boltzmann import Resolution, solve_transient_viscoelastic

    if model_name != "viscoelastic":
        raise ParameterError("--dissipation goes with --model viscoelastic")
    if dissipation is None:
        raise ParameterError("--model viscoelastic needs --dissipation (delta0 in [0, 1])")
    if not evolve:
        raise ParameterError("--model viscoelastic: viscoelastic particles have no stationary state; add --evolve "
                             "for their free cooling in time")
    if not st.is_hcs or schedule is not None or initial not in (None, "maxwellian"):
        raise ParameterError("--model viscoelastic: only free cooling from a Maxwellian is solved (no --state, "
                             "--schedule or --initial)")
    s = parse_times(times)
    out = solve_transient_viscoelastic(dissipation, dim, s, resolution=None if nodes is None else
                                       Resolution(nodes=nodes), refine_check=refine_check)
    names = ["t", "delta", "lnT", *(f"a{k}" for k in range(2, 11)), "step_change", "refinement_change"]
    series = [{"s": float(x), **{n: float(out[n][i]) for n in names}} for i, x in enumerate(out["s"])]
    if as_json:
        print_json({"model": "viscoelastic", "dissipation": float(dissipation), "dim": dim, "state": "hcs",
                    "initial": "maxwellian", "seconds": float(out["seconds"]),
                    "initial_slopes": {k: float(v) for k, v in out["initial_slopes"].items()}, "series": series})
        return
    shown = ["t", "delta", "lnT", "a2", "a3", "a4", "step_change", *(["refinement_change"] if refine_check else [])]
    lines = [f"# sonine solve --evolve, d = {dim}: exact free cooling of viscoelastic particles from a Maxwellian, "
             f"delta0 = {float(dissipation):g} (sonine.theory.boltzmann.solve_transient_viscoelastic)",
             "# s: collisions per particle; t: initial mean free times; delta: the reduced dissipation "
             "delta0 (T/T0)^(1/10); lnT: ln(T/T0); step_change: largest change of lnT, a2..a6 under a 10x "
             "tighter integrator tolerance"]
    _echo_series(lines, "s", shown, series)


def _echo_series(header: list, axis: str, shown: list, series: list) -> None:
    """Print ``header`` (comment lines), then the column names and one row per entry of ``series``."""
    lines = [*header, "  ".join(f"{c:>15}" for c in [axis, *shown])]
    for row in series:
        lines.append("  ".join(f"{row[c]:>+15.8e}" if c != axis else f"{row[c]:>15.6g}" for c in [axis, *shown]))
    click.echo("\n".join(lines))
