"""``sonine evolve``: free cooling in time by DSMC, from any initial state, with errors over replicas."""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import click

from sonine._validate import ParameterError, check_restitution
from sonine.cli._common import json_option, print_json, quiet_option

#: The series' columns in the table and the CSV, in order.
_COLUMNS = ("s", "t", "T", "lnT", "a2", "a3", "a4", "a5", "a6", "collision_frequency", "energy_loss")


def format_series(result) -> str:
    """The readable table of an :class:`~sonine.dsmc.transient.EvolveResult` (value +- error)."""
    lines = [
        f"# sonine evolve: free cooling by DSMC, {result.backend} backend, eps = {result.restitution:g}, "
        f"d = {result.dim}, N = {result.particles}, {result.replicas} replicas, seed = {result.seed}, "
        "initial " + ", ".join(f"{k}={v}" for k, v in result.initial.items() if k != "initial")
        if len(result.initial) > 1 else f"initial {result.initial['initial']}",
        "# s: collisions per particle; t: time in units of the initial Maxwellian mean free time; T: T/T0;",
        "# collision_frequency: omega/omega_M(T0); errors: standard error over the replicas",
        "  ".join(f"{c:>20}" if c != "s" else f"{c:>8}" for c in _COLUMNS),
    ]
    for row in result.series():
        cells = [f"{row['s']:>8.4g}"]
        for c in _COLUMNS[1:]:
            err = row[f"{c}_err"]
            cells.append(f"{row[c]:>11.5g} ± {err:<7.2g}" if err is not None else f"{row[c]:>20.6g}")
        lines.append("  ".join(cells))
    return "\n".join(lines)


def write_csv(result, path: Path) -> None:
    names = [x for c in _COLUMNS for x in ((c,) if c == "s" else (c, f"{c}_err"))]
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
@click.option("--times", default="0,0.5,1,2,5,10", show_default=True,
              help="Times s in collisions per particle: a comma list (increasing, >= 0) or log:a:b:n.")
@click.option("--initial", default="maxwellian", show_default=True,
              help="maxwellian, a2=X (a density with that a2, X >= -2/(d+2)) or a .npy file of (N, d) velocities.")
@click.option("--seed", default=1, type=click.IntRange(min=0), show_default=True, help="Random seed (>= 0).")
@click.option("--backend", type=click.Choice(["fast", "reference"]), default="fast", show_default=True,
              help="fast: the exact law of the collision direction; reference: plain random pairs.")
@click.option("--csv", "csv_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also write the series to this CSV file.")
@json_option
@quiet_option
def evolve(eps, dim, particles, replicas, times, initial, seed, backend, csv_path, as_json, quiet):
    """Free cooling from an initial state: T/T0, a2..a6 and the collision frequency at chosen times.

    Time is counted as s, collisions per particle, and as t, in units of the initial
    Maxwellian mean free time; T/T0 is the temperature of the unscaled gas.  --json prints
    one object with a "series" list (s, t, T, lnT, a2..a6, collision_frequency,
    energy_loss and each value's _err).
    """
    from sonine._validate import check_particles
    from sonine.dsmc.initial import as_initial
    from sonine.dsmc.transient import evolve as run_evolve
    from sonine._validate import parse_times

    eps_v = check_restitution(eps, "eps")
    init = as_initial(initial)
    n = None if particles is None else check_particles(particles, "particles")
    s = parse_times(times)
    if hasattr(init, "check"):
        init.check(dim)
    if csv_path is not None and not csv_path.parent.is_dir():
        raise ParameterError(f"--csv: the directory of {csv_path} does not exist")
    bar = None
    if not (quiet or as_json):
        from tqdm import tqdm

        bar = tqdm(total=replicas * s.size, unit="replica-time", file=sys.stderr, delay=1.0, leave=False,
                   desc="sonine evolve")
    try:
        result = run_evolve(eps_v, dim, n, s, replicas=replicas, seed=seed, initial=init, backend=backend,
                            progress=bar.update if bar is not None else None,
                            announce=None if quiet else lambda m: click.echo(f"sonine: {m} ...", err=True))
    finally:
        if bar is not None:
            bar.close()
    if csv_path is not None:
        write_csv(result, csv_path)
    if as_json:
        print_json(result.to_dict())
    else:
        click.echo(format_series(result))
