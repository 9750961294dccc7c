"""``sonine theory``: the analytic predictions on an eps grid, as a table or JSON."""

from __future__ import annotations

import click

from sonine.cli._common import EpsGrid, dim_option, json_option, print_json, state_options

__all__ = ["theory", "format_table"]

_HEADER = (
    "# sonine theory, d = {dim}: reduced speed c = v/sqrt(2T/m); linear a2-a3 theory = BP06 (eq:a3lin)\n"
    "# a2_vne: van Noije & Ernst (linear a2); a2_nonlin: cubic root (Brilliantov & Poeschel 2000); "
    "*_bp06nl: a2-a3 theory with full quadratic mu4, mu6; mu2: reduced cooling rate of the linear "
    "a2-a3 theory; tail_b: b of (eq:tail) with the Maxwellian mu2"
)

#: (row key, column title, format) of the table's columns.
_COLUMNS = [
    ("eps", "eps", "{:.4g}"),
    *((key, title, "{:+.6f}") for key, title in (
        ("a2_vne", "a2_vne"), ("a2_nonlinear", "a2_nonlin"), ("a2_bp06", "a2_bp06"), ("a3_bp06", "a3_bp06"),
        ("a2_bp06_nonlinear", "a2_bp06nl"), ("a3_bp06_nonlinear", "a3_bp06nl"))),
    ("mu2", "mu2", "{:.6f}"),
    ("tail_b", "tail_b", "{:.4f}"),
]


def _cell(value, fmt: str) -> str:
    if value is None:
        return "-"
    return fmt.format(value)


_DRIVEN_HEADER = (
    "# sonine theory, d = {dim}, state {state}: reduced speed c = v/sqrt(2T/m); the state's moment closure "
    "in every theory\n"
    "# a2_lin: linear a2 (a3 = 0); a2_nonlin: non-linear a2; *_bp06: linear a2-a3 theory; *_bp06nl: with full "
    "quadratic mu4, mu6; mu2: collisional cooling rate of the linear a2-a3 theory; tail_A: A of exp(-A c^1.5) "
    "(white noise); tail_k: k of exp(-k c^2) (bath)"
)


def format_table(rows: list[dict], dim: int, order: int | None = None) -> str:
    """The aligned text table of :func:`sonine.theory.theory_table` rows (None prints as '-')."""
    columns = list(_COLUMNS)
    lines = [_HEADER.format(dim=dim)]
    if rows and "state" in rows[0]:
        label = rows[0]["state"] + (f" (friction {rows[0]['friction']:g})" if rows[0]["friction"] is not None else "")
        lines = [_DRIVEN_HEADER.format(dim=dim, state=label)]
        columns = [(k, "a2_lin" if k == "a2_vne" else t, f) for k, t, f in columns if k != "tail_b"]
        columns += [("tail_A", "tail_A", "{:.4f}"), ("tail_bath_k", "tail_k", "{:.4f}")]
    if order is not None:
        columns += [(f"a{k}_order_{order}", f"a{k}_k{order}", "{:+.6f}") for k in range(2, order + 1)]
        broken = [r["eps"] for r in rows if r.get(f"a2_order_{order}") is None]
        lines.append(
            f"# a<k>_k{order}: non-linear Sonine hierarchy truncated at k0 = {order} (full quadratic mu_p), "
            "followed from eps = 1; '-' where that solution branch does not exist"
            + (f" (eps <= {max(broken):g} here)" if broken else "")
        )
    cells = [[title for _key, title, _fmt in columns]]
    cells += [[_cell(row[key], fmt) for key, _title, fmt in columns] for row in rows]
    widths = [max(len(line[i]) for line in cells) for i in range(len(columns))]
    for line in cells:
        lines.append("  ".join(text.rjust(width) for text, width in zip(line, widths)))
    return "\n".join(lines)


@click.command("theory")
@click.option(
    "--eps", "eps", type=EpsGrid(), default="0.1:1.0:0.01", show_default=True,
    help="Restitution: a value, a comma list or an inclusive start:stop:step range in (0, 1].",
)
@dim_option
@click.option(
    "--order", type=click.IntRange(2, 10), default=None,
    help="Also solve the non-linear Sonine hierarchy truncated at k0 = ORDER (2..10).",
)
@state_options
@json_option
def theory(eps, dim, order, state, friction, as_json):
    """Print the paper's theories for a2, a3, mu2 and the tail exponent b(eps).

    Reduced speed c = v/sqrt(2T/m).  The linear a2-a3 theory is Brilliantov &
    Poeschel (eq:a3lin), evaluated for any d from the exactly verified
    collisional moments; --order K adds the order-K Sonine hierarchy.  --state
    white-noise or fokker-planck --friction G: the same theories with that
    driven state's closure, plus its tail constant.
    """
    from sonine.theory.predictions import theory_table
    from sonine.theory.states import as_state

    st = as_state(state, friction)
    rows = theory_table(eps, dim, order=order, state=st)
    if as_json:
        print_json(rows)
    else:
        click.echo(format_table(rows, dim, order))
