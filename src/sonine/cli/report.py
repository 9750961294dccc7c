"""``sonine report``: the figures, results.csv, tail.csv and summary.md of a store."""

from __future__ import annotations

from pathlib import Path

import click

from sonine.cli._common import json_option, print_json, store_option

__all__ = ["report"]


@click.command()
@store_option("The sweep's SQLite results store (read only).")
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Directory for the figures (PNG and PDF), results.csv, tail.csv and summary.md.")
@click.option("--cooling-store", "cooling_store", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="A driven store's summary compares its a2, a3 with this cooling-state (hcs) store's DSMC "
                   "at the same eps (same d).")
@json_option
def report(store, out, cooling_store, as_json):
    """Draw the report of a sweep: fig1..fig7 (PNG + PDF), results.csv, tail.csv and summary.md.

    fig1_a2, fig2_a3, fig3_a456 (the paper's), fig4_breakdown, fig5_distribution,
    fig6_tail, fig7_hierarchy.  A transient store gets transient_* figures, a rough store (sonine
    sweep --model rough) rough_theta and rough_cumulants.  Whatever a small sweep cannot support
    (a missing eps, no histograms) is skipped and named in summary.md.  With
    --json, prints the written files and the key numbers of the summary.
    """
    from sonine.report import key_numbers, write_report

    result = write_report(store, out, cooling_store=cooling_store)
    if as_json:
        print_json({"out": str(out), "files": [str(p) for p in result.files], "summary": key_numbers(result)})
        return
    figures = [name for name in result.paths if name.startswith(("fig", "transient", "rough"))]
    tables = ", tail.csv" if "tail_csv" in result.paths else ""
    click.echo(f"{out}: {len(figures)} figures, results.csv{tables} and summary.md written")
    for note in result.notes:
        click.echo(f"  note: {note}")


# `sonine paper` (sweep, then this report) lives in sonine.cli.paper and calls
# sonine.report.write_report(store, out) as `report` does.
