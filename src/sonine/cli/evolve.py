"""``sonine evolve``: a gas in time by DSMC, free or driven, from any initial state, with errors over replicas."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import click

from sonine._validate import ParameterError, check_restitution
from sonine.cli._common import json_option, print_json, quiet_option, to_jsonable

#: The series' columns in the table and the CSV, in order.
_COLUMNS = ("s", "t", "T", "lnT", "a2", "a3", "a4", "a5", "a6", "collision_frequency", "energy_loss")


def _columns(result) -> tuple:
    """The columns of ``result``: :data:`_COLUMNS`, then the spin series of rough particles."""
    from sonine.dsmc.transient import SPIN_NAMES

    return _COLUMNS + tuple(x for x in SPIN_NAMES if x in result.values)


def format_series(result) -> str:
    """The readable table of an :class:`~sonine.dsmc.transient.EvolveResult` (value +- error)."""
    drive = result.drive
    what = "free cooling" if drive["state"] == "hcs" else f"{drive['state']} on the schedule {drive['schedule']}"
    model = drive.get("model", {"model": "smooth"})
    particles = (f"eps = {result.restitution:g}" if model["model"] == "smooth"
                 else ", ".join(f"{k} {v:g}" if k != "model" else str(v) for k, v in model.items()))
    initial = ", ".join(f"{k}={v}" for k, v in result.initial.items() if k != "initial")
    lines = [
        f"# sonine evolve: {what} by DSMC, {result.backend} backend, {particles}, d = {result.dim}, "
        f"N = {result.particles}, {result.replicas} replicas, seed = {result.seed}, initial "
        + (f"{result.initial['initial']} ({initial})" if initial else result.initial["initial"]),
        "# s: collisions per particle; t: time in units of the initial Maxwellian mean free time; T: T/T0;",
        "# collision_frequency: omega/omega_M(T0); errors: standard error over the replicas",
    ]
    for k, sw in enumerate(drive.get("switch_times", [])):
        at = "not reached" if sw["t"] is None else f"t = {sw['t']:.6g}" + (
            f" ± {sw['t_err']:.2g}" if sw["t_err"] is not None else "")
        lines.append(f"# switch {k + 1}: {at} ({sw['replicas_switched']} of {result.replicas} replicas)")
    if "theta0" in drive:
        lines.append(f"# rough particles: spins Maxwellian at T_rot/T_tr = {drive['theta0']:g} at t = 0; T_tr, T_rot "
                     "in units of T0; a20, a02, a11 the cumulants of velocity and spin")
    cs = drive.get("cooling_state")
    if cs is not None:
        cells = [f"{k} = " + ("none" if cs[k] is None else f"{cs[k]:.5g}" + (
            f" ± {cs[k + '_err']:.2g}" if cs[k + "_err"] is not None else ""))
            for k in cs if k not in ("s_from", "samples") and not k.endswith("_err")]
        lines.append(f"# cooling state (samples with s >= {cs['s_from']:g}, at least {cs['samples']} per replica): "
                     + ", ".join(cells))
    axis = result.axis
    columns = (axis, *(c for c in _columns(result) if c != axis))
    lines.append("  ".join(f"{c:>20}" if c != axis else f"{c:>8}" for c in columns))
    for row in result.series():
        cells = [f"{row[axis]:>8.4g}"]
        for c in columns[1:]:
            err = row[f"{c}_err"]
            if row[c] is None:
                cells.append(f"{'-':>20}")
            else:
                cells.append(f"{row[c]:>11.5g} ± {err:<7.2g}" if err is not None else f"{row[c]:>20.6g}")
        lines.append("  ".join(cells))
    return "\n".join(lines)


def _model(ctx, name: str, dissipation, roughness=None, inertia=None, theta0=None):
    """The collision model of the options (None: smooth, from --eps)."""
    from click.core import ParameterSource

    if dissipation is not None and name != "viscoelastic":
        raise ParameterError("--dissipation goes with --model viscoelastic")
    for flag, value in (("--roughness", roughness), ("--inertia", inertia), ("--theta0", theta0)):
        if value is not None and name != "rough":
            raise ParameterError(f"{flag} goes with --model rough")
    if name == "smooth":
        return None
    if name == "rough":
        if roughness is None:
            raise ParameterError("--model rough needs --roughness (the tangential restitution beta in [-1, 1])")
        from sonine.models import Rough

        return Rough(check_restitution(ctx.params["eps"], "eps"), roughness, inertia)
    if ctx.get_parameter_source("eps") is not ParameterSource.DEFAULT:
        raise ParameterError("--eps does not apply to --model viscoelastic (its restitution depends on the impact "
                             "speed); give --dissipation")
    if dissipation is None:
        raise ParameterError("--model viscoelastic needs --dissipation (delta0 >= 0)")
    from sonine.models import Viscoelastic

    return Viscoelastic(dissipation)


def _announce(message: str) -> None:
    click.echo(f"sonine: {message} ...", err=True)


def _run_preset(preset, eps_list, dim, particles, replicas, seed, out_dir, as_json, quiet, state="hcs") -> None:
    """``eps_list``: the preset's numbers (eps, or the viscoelastic dissipation), None for its own."""
    import functools

    from sonine._validate import check_particles
    from sonine.dsmc.transient import evolve as run_evolve
    from sonine.report.presets import preset_replica_times, run_preset

    eps = ",".join(f"{x:g}" for x in eps_list or ())
    if preset in ("mpemba", "kovacs") and eps_list is not None and len(eps_list) != 1:
        raise ParameterError(f"--eps: the {preset} preset takes one eps, got {eps}")
    if preset != "haff" and eps_list is not None and eps_list[0] == 1.0:
        raise ParameterError(f"--eps: the {preset} preset needs an inelastic gas, eps in (0, 1), got 1")
    n = 100_000 if particles is None else check_particles(particles, "particles")
    out = Path(f"evolve-{preset}") if out_dir is None else out_dir
    announce = None if quiet else _announce
    runner = functools.partial(run_evolve, announce=announce)
    bar = None
    if not (quiet or as_json):
        from tqdm import tqdm

        bar = tqdm(total=preset_replica_times(preset, replicas, eps_list), unit="replica-time", file=sys.stderr,
                   delay=1.0, leave=False, desc=f"sonine evolve --preset {preset}")
    try:
        summary = run_preset(preset, out, dim=dim, particles=n, replicas=replicas, seed=seed, eps=eps_list,
                             evolve=runner, progress=bar.update if bar is not None else None, state=state)
    finally:
        if bar is not None:
            bar.close()
    (out / f"{preset}.json").write_text(json.dumps(to_jsonable(summary), indent=2, allow_nan=False) + "\n")
    if as_json:
        print_json(summary)
    else:
        click.echo(format_preset(summary))


def format_preset(summary: dict) -> str:
    """A few lines that state a preset's numbers (the figure and the JSON hold the rest)."""
    name = summary["preset"]
    head = (f"# sonine evolve --preset {name}: d = {summary['dim']}, N = {summary['particles']}, "
            f"{summary['replicas']} replicas, seed = {summary['seed']}; figures: {', '.join(summary['figures'])}")
    lines = [head]

    def pm(x, e):
        return f"{x:.5g}" + (f" ± {e:.2g}" if e is not None else "")

    if name == "haff":
        for row in summary["eps"]:
            lines.append(f"eps = {row['eps']:g}: at t = {row['t_end']:.4g}, T/T_Haff = "
                         f"{pm(row['T_over_haff'], row['T_over_haff_err'])} (Sonine {row['T_over_haff_theory']:.5g}); "
                         f"a2 = {pm(row['a2_end'], row['a2_end_err'])} (exact steady "
                         + ("none" if row["a2_exact_steady"] is None else f"{row['a2_exact_steady']:.5g}") + ")")
    elif name == "mpemba":
        lines.append(f"eps = {summary['eps']:g}, x0 = ln(T_A/T_B) = {summary['x0']:.4g}, Delta a2 = {summary['delta']:g}")
        for case, c in summary["cases"].items():
            when = ("no crossing" if c["crossing_time"] is None
                    else f"crossing at t = {pm(c['crossing_time'], c['crossing_time_err'])}")
            theory = "none" if c["theory_crossing_time"] is None else f"{c['theory_crossing_time']:.4g}"
            pairs = ("the mean curve" if c["replica_pairs_crossing"] is None
                     else f"{c['replica_pairs_crossing']} of {summary['replicas']} replica pairs")
            lines.append(f"{case}: {when} ({pairs}); "
                         f"Sonine: {theory}")
    elif name == "viscoelastic":
        m, th, e = summary["a2_minimum_dsmc"], summary["a2_minimum_theory"], summary["T_t53_end"]
        ex = summary["a2_minimum_exact"]
        lines.append(f"dissipation {summary['dissipation']:g}: a2 minimum {pm(m['a2'], m['err'])} at s = {m['s']:.3g} "
                     f"(exact {ex['a2']:.4g} at s = {ex['s']:.3g}, first Sonine {th['a2']:.4g} at s = {th['s']:.3g}); "
                     f"at t = {e['t']:.3g}, T t^(5/3) = {pm(e['dsmc'], e['err'])} (exact {e['exact']:.5g}, "
                     f"first Sonine {e['theory']:.5g})")
    else:
        h, t = summary["hump_dsmc"], summary["hump_theory"]
        lines.append(f"eps = {summary['eps']:g}: switch at t_w = {pm(summary['switch_time'], summary['switch_time_err'])}"
                     f" (Sonine {summary['switch_time_theory']:.5g})")
        lines.append(f"hump: DSMC {pm(h['value'], h['err'])} at t - t_w = {h['time']:.3g}; Sonine {t['kind']} "
                     f"{t['value']:.3g} at {t['time']:.3g}" + ("" if summary["resolved"] else
                                                             " (not resolved: more particles or replicas)"))
    return "\n".join(lines)


def write_csv(result, path: Path) -> None:
    names = [x for c in _columns(result) for x in ((c,) if c == result.axis else (c, f"{c}_err"))]
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=names)
        writer.writeheader()
        for row in result.series():
            writer.writerow({k: row[k] for k in names})


@click.command("evolve")
@click.option("--eps", "eps", default="0.5", show_default=True, help="Coefficient of restitution in (0, 1].")
@click.option("--dim", type=click.IntRange(2, 3), default=3, show_default=True, help="2 (disks) or 3 (spheres).")
@click.option("--particles", default=None, help="Number of particles N >= 2 (default 1e4, or the N of an --initial file).")
@click.option("--replicas", type=click.IntRange(min=1), default=4, show_default=True,
              help="Independent runs; the errors are the standard errors over them.")
@click.option("--times", default="0,log:0.05:20:13", show_default=True,
              help="Sampling times: s in collisions per particle (free cooling) or t in initial mean free times "
                   "(driven); a comma list (increasing, >= 0) with log:a:b:n groups (n log-spaced from a to b).")
@click.option("--initial", default="maxwellian", show_default=True,
              help="maxwellian; a2=X (a density with that a2, X >= -2/(d+2)); a stationary state hcs, white-noise "
                   "or fokker-planck=G, optionally @EPS0 (default the run's eps) and :dsmc (default: sampled from "
                   "the exact solution); or a .npy file of (N, d) velocities.")
@click.option("--state", type=click.Choice(["hcs", "white-noise", "fokker-planck"]), default="hcs",
              show_default=True, help="hcs: free cooling; white-noise or fokker-planck: a drive switched on at t = 0.")
@click.option("--friction", type=float, default=None,
              help="The bath's reduced friction gamma* >= 0 (with --state fokker-planck).")
@click.option("--schedule", default=None,
              help="Driven runs: pieces START:TARGET, START a time t or T=x (when T/T0 first reaches x), TARGET "
                   "the steady T/T0 the drive holds (0: off); e.g. 0:0,T=0.5:0.5 (Kovacs). Default 0:1.")
@click.option("--seed", default=1, type=click.IntRange(min=0), show_default=True, help="Random seed (>= 0).")
@click.option("--backend", type=click.Choice(["fast", "reference", "parallel"]), default="fast", show_default=True,
              help="fast: the exact law of the collision direction; reference: plain random pairs; parallel: the "
                   "counter-based chain on --threads threads (free, driven or rough; the same result for any "
                   "thread count).")
@click.option("--threads", type=int, default=None,
              help="With --backend parallel: threads >= 1 (default all cores); the result does not depend on it.")
@click.option("--csv", "csv_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also write the series to this CSV file.")
@click.option("--model", "model_name", type=click.Choice(["smooth", "viscoelastic", "rough"]), default="smooth",
              show_default=True, help="smooth: constant --eps; viscoelastic: eps of the impact speed (--dissipation); "
                                      "rough: spheres or disks with a spin, normal --eps and --roughness (free cooling, "
                                      "times t).")
@click.option("--dissipation", type=float, default=None,
              help="Viscoelastic particles: the reduced dissipation delta0 >= 0 at the initial temperature.")
@click.option("--roughness", type=float, default=None,
              help="Rough particles: the tangential restitution beta in [-1, 1] (-1 smooth, 1 perfectly rough).")
@click.option("--inertia", type=float, default=None,
              help="Rough particles: kappa = 4I/(m sigma^2) > 0 (default 2/5 for spheres, 1/2 for disks).")
@click.option("--theta0", type=float, default=None,
              help="Rough particles: the initial T_rot/T_tr >= 0 (default 1); the spins start Maxwellian.")
@click.option("--s-stationary", "s_stationary", type=float, default=None,
              help="Also report the late-time (cooling-state) values: each replica's mean over its samples with "
                   "s >= this, the error over the replicas.")
@click.option("--preset", type=click.Choice(["haff", "mpemba", "kovacs", "viscoelastic"]), default=None,
              help="A classic experiment with its figure, DSMC against the Sonine theory: haff (T/T_Haff and a2 at "
                   "3 eps), mpemba (a crossing and its control; with --state white-noise under white noise), "
                   "kovacs (the hump after a switch), viscoelastic (T t^(5/3) and a2 through its minimum, at "
                   "--dissipation, default 0.1). Uses --dim, "
                   "--particles (default 1e5), --replicas, --seed and --eps (default the preset's).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Directory for a preset's figure and summary (default evolve-PRESET).")
@json_option
@quiet_option
@click.pass_context
def evolve(ctx, eps, dim, particles, replicas, times, initial, seed, backend, threads, state, friction, schedule,
           csv_path,
           model_name, dissipation, roughness, inertia, theta0, s_stationary, preset, out_dir, as_json, quiet):
    """A gas in time from an initial state, free or driven: T/T0, a2..a6 and the collision frequency.

    Time is counted as s, collisions per particle, and as t, in units of the initial
    Maxwellian mean free time; T/T0 is the temperature of the unscaled gas.  Free cooling is
    sampled at times s, driven runs (--state white-noise or fokker-planck, with a --schedule)
    at times t.  --json prints one object with a "series" list (s, t, T, lnT, a2..a6,
    collision_frequency, energy_loss and each value's _err).  Rough particles (--model rough) cool
    freely on the physical clock, sampled at times t, and add T_tr, T_rot, theta = T_rot/T_tr, the
    energy and the cumulants a20, a02, a11.
    """
    from sonine._validate import check_particles
    from sonine.dsmc.initial import as_initial
    from sonine.dsmc.transient import evolve as run_evolve
    from sonine._validate import parse_times

    if preset == "viscoelastic":  # its number is the dissipation (default 0.1), not an eps
        if model_name not in ("smooth", "viscoelastic"):
            raise ParameterError(f"--preset viscoelastic runs viscoelastic particles; leave out --model {model_name}")
        from sonine.models import Viscoelastic

        delta = None if dissipation is None else [Viscoelastic(dissipation).dissipation]  # checked >= 0
        return _run_preset(preset, delta, dim, particles, replicas, seed, out_dir, as_json, quiet)
    model = _model(ctx, model_name, dissipation, roughness, inertia, theta0)
    if preset is not None:
        from click.core import ParameterSource

        if model is not None:
            raise ParameterError(f"--preset runs smooth particles; leave out --model {model_name}")
        if state != "hcs" and not (preset == "mpemba" and state == "white-noise"):
            raise ParameterError("--state: of the presets only mpemba takes a drive (--state white-noise)")
        given = ctx.get_parameter_source("eps") is not ParameterSource.DEFAULT  # else the preset's own eps
        eps_list = [check_restitution(x.strip(), "eps") for x in str(eps).split(",") if x.strip()] if given else None
        return _run_preset(preset, eps_list, dim, particles, replicas, seed, out_dir, as_json, quiet, state)
    if out_dir is not None:
        raise ParameterError("--out goes with --preset (a single run writes --csv)")
    eps_v = None if model is not None else check_restitution(eps, "eps")
    init = as_initial(initial)
    n = None if particles is None else check_particles(particles, "particles")
    s = parse_times(times)
    if hasattr(init, "check"):
        init.check(dim)
    if csv_path is not None and not csv_path.parent.is_dir():
        raise ParameterError(f"--csv: the directory of {csv_path} does not exist")
    from sonine.dsmc.models import as_drive
    from sonine.dsmc.schedule import as_schedule

    drive = as_drive(state, friction)
    if model is not None and model.carries_spin and not drive.is_cooling:
        raise ParameterError(f"--state {state}: drives are not supported for rough particles (the thermostats act on "
                             "the velocities only); leave out --state")
    if schedule is not None:
        if drive.is_cooling:
            raise ParameterError("--schedule needs a drive: --state white-noise or fokker-planck")
        as_schedule(schedule)
    announce = None if quiet else _announce

    bar = None
    if not (quiet or as_json):
        from tqdm import tqdm

        bar = tqdm(total=replicas * s.size, unit="replica-time", file=sys.stderr, delay=1.0, leave=False,
                   desc="sonine evolve")
    try:
        result = run_evolve(eps_v, dim, n, s, replicas=replicas, seed=seed, initial=init, backend=backend,
                            progress=bar.update if bar is not None else None, announce=announce,
                            state=drive, schedule=schedule, model=model, theta0=theta0, s_stationary=s_stationary,
                            threads=threads)
    finally:
        if bar is not None:
            bar.close()
    if csv_path is not None:
        write_csv(result, csv_path)
    if as_json:
        print_json(result.to_dict())
    else:
        click.echo(format_series(result))
