"""Shared pieces of the command line: options, error handling, output."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click
import numpy as np

from sonine._json import jsonable
from sonine._validate import ParameterError, parse_eps

__all__ = ["EpsGrid", "json_option", "quiet_option", "dim_option", "state_options", "store_option", "print_json", "to_jsonable"]


class EpsGrid(click.ParamType):
    """``--eps``: a value, a comma list or an inclusive start:stop:step range in (0, 1]."""

    name = "eps"

    def convert(self, value, param, ctx):
        if isinstance(value, np.ndarray):
            return value
        try:
            return parse_eps(value)
        except ParameterError as err:
            raise click.BadParameter(str(err), ctx=ctx, param=param) from None


json_option = click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON on stdout.")
quiet_option = click.option("--quiet", is_flag=True, help="No progress bar.")
dim_option = click.option(
    "--dim", type=click.IntRange(2, 3), default=3, show_default=True,
    help="Spatial dimension: 2 (disks) or 3 (spheres).",
)


def state_options(func):
    """``--state`` and ``--friction`` (checked by :func:`sonine.theory.states.as_state`: one-line errors)."""
    func = click.option(
        "--friction", type=float, default=None, metavar="G",
        help="Reduced friction gamma* = gamma/nu0 >= 0 of the fokker-planck bath (that state only).",
    )(func)
    return click.option(
        "--state", default="hcs", show_default=True, metavar="STATE",
        help="Homogeneous state: hcs (cooling), white-noise (stochastic thermostat) or fokker-planck (bath).",
    )(func)


def store_option(help_text: str):
    """``--store FILE``, the sweep's SQLite results store: one declaration for every command that takes it."""
    return click.option("--store", "store", type=click.Path(dir_okay=False, path_type=Path), required=True,
                        help=help_text)


def to_jsonable(value):
    """Convert numpy scalars/arrays and non-finite floats (-> null) for JSON output."""
    return jsonable(value, nonfinite_to_none=True)


def print_json(obj) -> None:
    """Write ``obj`` as JSON (NaN/inf become null) to stdout."""
    json.dump(to_jsonable(obj), sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")
