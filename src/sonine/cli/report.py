"""``sonine report`` (figures, results.csv and summary.md of a store) and ``sonine paper``.

``paper`` (sweep + report at a named scale) is added by the lead below; this
module only provides ``report`` and a placeholder that says so.
"""

from __future__ import annotations

from pathlib import Path

import click

from sonine.cli._common import json_option, print_json

__all__ = ["report", "paper"]


@click.command()
@click.option("--store", "store", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="The sweep's SQLite results store (read only).")
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Directory for the figures (PNG and PDF), results.csv, tail.csv and summary.md.")
@json_option
def report(store, out, as_json):
    """Draw the report of a sweep: fig1..fig7 (PNG + PDF), results.csv, tail.csv and summary.md.

    fig1_a2, fig2_a3, fig3_a456, fig4_breakdown (issue 3); fig5_distribution,
    fig6_tail, fig7_hierarchy (issue 4).  Whatever a small sweep cannot support
    (a missing eps, no histograms) is skipped and named in summary.md.  With
    --json, prints the written files and the key numbers of the summary.
    """
    from sonine.report import key_numbers, write_report

    result = write_report(store, out)
    if as_json:
        print_json({"out": str(out), "files": [str(p) for p in result.files], "summary": key_numbers(result)})
        return
    figures = [name for name in result.paths if name.startswith("fig")]
    click.echo(f"{out}: {len(figures)} figures, results.csv, tail.csv and summary.md written")
    for note in result.notes:
        click.echo(f"  note: {note}")


# ---------------------------------------------------------------- `sonine paper`
# The lead adds the sweep-then-report command here (issue 3: `sonine paper --scale
# quick|full --out DIR`).  It should run the sweep into DIR and then call
# sonine.report.write_report(store, DIR).  Until then the command says so.


@click.command()
@click.option("--scale", type=click.Choice(["quick", "full"]), default="quick", show_default=True)
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), required=True)
def paper(scale, out):
    """Run the paper's sweep and its report (not implemented in this module yet)."""
    from sonine._validate import SonineError

    raise SonineError("`sonine paper` is not implemented yet; run `sonine sweep` and then `sonine report`")
