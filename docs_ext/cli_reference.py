"""MkDocs hook: the option tables of the command-line reference (mkdocs-click, ``:style: table``).

mkdocs-click prints click's own type names ("text", "integer range (`2` and above)")
and the help text as it is. Two things go wrong with sonine's commands:

* several numeric options are declared as plain text or as a free number and checked
  by sonine itself (``sonine._validate``), so the table called them "text";
* a ``|`` in a help text (``|g.e|``) ends the table cell early and splits the row.

This hook replaces mkdocs-click's row formatter: types in click's metavar style
(FLOAT, INT, INT 2–3, PATH, a list of choices), the value type of the options
sonine checks itself from :data:`VALUE_TYPES`, ``|`` escaped, and the default as
click would show it (``–`` where there is none).
"""

from __future__ import annotations

import click
import mkdocs_click._docs as mkdocs_click_docs

#: Options that click takes as text (or as a free number) and sonine's validation turns
#: into a number: the value type a user must give. tests/docs/test_site.py checks that every
#: such option of the CLI is listed here.
VALUE_TYPES = {
    "--eps": "FLOAT",  # sonine run: one coefficient of restitution
    "--dim": "INT",
    "--particles": "INT",  # 1e5 is accepted for 100000
    "--collisions": "FLOAT",
    "--warmup": "FLOAT",
    "--interval": "FLOAT",
    "--tolerance": "FLOAT",
    "--target-error": "FLOAT",
    "--target-power": "FLOAT",
    "--max-replicas": "INT",
}
#: Text options that really are text: an address, a state's name, a list of times, an initial state.
TEXT_OPTIONS = {"--scheduler", "--state", "--times", "--initial"}

_PIPE = "&#x7C;"  # a "|" that does not end a Markdown table cell


def _range(kind: str, lo, hi) -> str:
    if lo is not None and hi is not None:
        return f"{kind} {lo}–{hi}"
    return f"{kind} ≥ {lo}" if lo is not None else f"{kind} ≤ {hi}"


def option_type(option: click.Option) -> str:
    """The value type of an option as the reference shows it."""
    t = option.type
    name = option.opts[-1]
    if option.is_flag:
        return "flag"
    if isinstance(t, click.Choice):
        return f" {_PIPE} ".join(f"`{choice}`" for choice in t.choices)
    if isinstance(t, click.IntRange):
        return _range("INT", t.min, t.max)
    if isinstance(t, click.FloatRange):
        return _range("FLOAT", t.min, t.max)
    if isinstance(t, click.Path):
        return "PATH"
    if t.name in ("eps", "roughness"):  # sonine.cli._common.EpsGrid, sonine.cli.sweep's roughness grid
        return "FLOAT, list or start:stop:step"
    if t is click.INT:
        return "INT"
    if t is click.FLOAT:
        return "FLOAT"
    if name in VALUE_TYPES and (t is click.STRING or t.name == "number"):
        return VALUE_TYPES[name]
    if t.name == "number":
        return "FLOAT"
    return "TEXT"


def option_default(option: click.Option) -> str:
    """The default as the reference shows it: the value, 'required' or '–'."""
    default = option.default
    if option.required:
        return "required"
    if default is None or type(default).__name__ == "Sentinel" or (option.is_flag and default is False):
        return "–"
    if callable(default):
        return "–"
    return f"`{default}`"


def option_row(option: click.Option) -> str:
    names = ", ".join(f"`{opt}`" for opt in option.opts)
    if option.secondary_opts:
        names += " / " + ", ".join(f"`{opt}`" for opt in option.secondary_opts)
    if option.metavar and not option.is_flag:
        names += f" {option.metavar}"
    description = (option.help or "").replace("|", _PIPE).replace("\n", " ")
    return f"| {names} | {option_type(option)} | {description} | {option_default(option)} |"


def on_config(config):
    mkdocs_click_docs._format_table_option_row = option_row
    return config
