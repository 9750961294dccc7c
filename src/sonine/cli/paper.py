"""``sonine paper``: the paper's figures reproduced end to end (sweep, then report)."""

from __future__ import annotations

from pathlib import Path

import click

from sonine.cli._common import json_option, print_json, quiet_option

__all__ = ["paper"]


@click.command()
@click.option("--scale", type=click.Choice(["quick", "full"]), default="quick", show_default=True,
              help="quick: the full eps grid in <= 10 min on 2 cores; full: the paper's statistical power.")
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), default=Path("paper-output"),
              show_default=True, help="Directory for the store, the figures, results.csv and summary.md.")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="Local worker processes [default: all cores].")
@click.option("--scheduler", default=None, metavar="tcp://HOST:PORT", help="Run the sweep on this Dask scheduler.")
@quiet_option
@json_option
def paper(scale, out, workers, scheduler, quiet, as_json):
    """Reproduce the paper's Figs. 1-3 (and sonine's Figs. 4-7) for eps = 0.10 ... 1.00, d = 3.

    The sweep is stored in OUT/sweep-SCALE.sqlite and resumes after a crash:
    rerunning the command runs only what is missing.
    """
    from sonine.paper import SCALES, run_paper
    from sonine.sweep.runner import check_scheduler, default_workers

    if workers is not None and scheduler is not None:
        raise click.UsageError("--workers and --scheduler exclude each other")
    check_scheduler(scheduler)  # bad input: one line, before the header and before anything is written
    cfg = SCALES[scale]
    if not (quiet or as_json):
        click.echo(
            f"sonine paper --scale {scale}: eps = {cfg.eps}, d = {cfg.dim}, N = {cfg.particles}, "
            f"{cfg.collisions_per_particle:g} cpp x "
            + (f"{cfg.first_replicas} replicas per eps first, more (up to {cfg.replicas}) where "
               f"sigma(a_k)/sigma_paper > {cfg.target_power:g}" if cfg.target_power is not None
               else f"{cfg.replicas} replicas per eps")
            + f", seed {cfg.seed}",
            err=True,
        )
        if cfg.target_power is not None:  # the cost, measured: 9 eps of the full scale run to the end
            from sonine.paper import FULL_SCALE_TASKS, FULL_SCALE_WORKER_RATE, full_scale_hours, full_scale_task_collisions

            rate = f"{FULL_SCALE_WORKER_RATE[0]:.3g}-{FULL_SCALE_WORKER_RATE[1]:.3g}"
            if scheduler is None:
                n = workers or default_workers()
                low, high = full_scale_hours(n)
                where = f"{low:.2g}-{high:.2g} h with {n} local worker{'s' if n != 1 else ''}"
            else:
                where = "on the cluster: that divided by its cores"
            click.echo(f"expect about {FULL_SCALE_TASKS[0]}-{FULL_SCALE_TASKS[1]} tasks of "
                       f"{full_scale_task_collisions():.3g} collisions each: "
                       f"{where}, at the {rate} collisions/s per worker measured on 2 vCPUs (9 eps run to the "
                       "end); interrupted, the same command resumes", err=True)
    result = run_paper(scale, out, workers=workers, scheduler=scheduler, quiet=quiet or as_json)
    if as_json:
        print_json(result)
        return
    sweep = result["sweep"]
    click.echo(f"sweep: {sweep.get('tasks_run')} tasks run, {sweep.get('tasks_done_before')} already stored, "
               f"{sweep.get('wall_seconds', 0):.0f} s")
    for name, paths in result["report"].items():
        for p in paths:
            click.echo(f"wrote {p}")
    power = result["paper_power"]
    largest = power["max_ratio_batch"]
    click.echo(f"wrote {power['file']}: sigma(a_k)/sigma_paper (batch means) <= 1 at "
               f"{power['eps_at_least_paper']}/{power['eps_total']} eps"
               + (f", largest {largest:.2f}" if largest is not None else ""))
