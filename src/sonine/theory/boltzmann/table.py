r"""The exact HCS shipped with the package: :func:`solve_hcs`'s solutions on a fixed eps grid.

``sonine/data/exact_hcs.json`` holds, for d = 2 and 3 and eps = 0.10, 0.11, ..., 1.00, the
solution of the cooling state at the solver's default resolution (:meth:`Resolution.default`)
with the default refinement tolerance: a2..a10, <c^2k>, mu2, lambda, the tail fit
ln f = ln B - b c (b, B, the window), the residual, the refinement change, and h at the
Chebyshev nodes (with the weight exponent and the domain end), from which f(c) is evaluated
exactly as the solver's own solution evaluates it.  Floats are written with ``repr``, so a
tabulated solution is the solved one to the last bit.  The header records the package version,
the settings and the command that wrote the file.

A tabulated solution is what a solve at the same (eps, d) and default resolution returns, up to
the Newton tolerance of the continuation path (< 1e-9 in a_p and mu2).
"""

from __future__ import annotations

import functools
import json
from importlib import resources

import numpy as np

from sonine.theory.boltzmann.basis import ChebyshevBasis, Resolution, weight
from sonine.theory.boltzmann.solution import HCSSolution

__all__ = ["TABLE_FILE", "TABLE_DIMS", "table_header", "tabulated", "tabulated_eps", "table_row", "write_table"]

#: the table's file inside the package
TABLE_FILE = "data/exact_hcs.json"
#: the dimensions the table holds
TABLE_DIMS = (2, 3)

#: the scalar fields of one row (an HCSSolution's attributes)
_SCALARS = ("eps", "dim", "mu2", "lam", "tail_b", "tail_prefactor", "residual", "refinement_change",
            "newton_converged", "seconds", "weight_b", "length")


def _key(eps: float) -> int | None:
    """eps as hundredths when it is on the 0.01 grid (within 1e-9), else None."""
    n = round(float(eps) * 100)
    return int(n) if abs(float(eps) * 100 - n) <= 1e-7 else None


def _plain(value):
    """A scalar for JSON: a non-finite float as its text ("inf": the weight exponent at eps = 1)."""
    if isinstance(value, float) and not np.isfinite(value):
        return repr(value)
    return value


def _number(value):
    return float(value) if isinstance(value, str) else value


def table_row(sol: HCSSolution) -> dict:
    """One solution as a row of the table (plain JSON types)."""
    row = {k: _plain(getattr(sol, k)) for k in _SCALARS}
    row["eps"], row["dim"], row["newton_converged"] = float(sol.eps), int(sol.dim), bool(sol.newton_converged)
    row["coefficients"] = {str(p): float(v) for p, v in sol.coefficients.items()}
    row["moments"] = {str(k): float(v) for k, v in sol.moments.items()}
    row["tail_window"] = None if sol.tail_window is None else [float(x) for x in sol.tail_window]
    row["resolution"] = dict(sol.resolution.__dict__)
    row["h"] = [float(x) for x in sol.h]
    return row


def write_table(path, solutions, header: dict) -> None:
    """Write ``solutions`` (HCSSolution of the cooling state) with ``header`` to ``path``: one JSON
    object, one row per line (so that a change to the table diffs by (d, eps))."""
    rows = [json.dumps(table_row(s), allow_nan=False, separators=(",", ":"))
            for s in sorted(solutions, key=lambda s: (s.dim, -s.eps))]
    head = json.dumps(header, allow_nan=False, sort_keys=True)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write('{"header": ' + head + ',\n "rows": [\n' + ",\n".join(rows) + "\n]}\n")


def _solution(row: dict) -> HCSSolution:
    res = Resolution(**row["resolution"])
    h = np.array(row["h"], dtype=float)
    c = ChebyshevBasis(res.nodes, row["length"]).c.copy()
    kw = {k: _number(row[k]) for k in _SCALARS}
    kw["dim"] = int(kw["dim"])
    return HCSSolution(
        c=c, f=np.exp(-weight(c, kw["weight_b"])) * h, h=h,
        coefficients={int(p): v for p, v in row["coefficients"].items()},
        moments={int(k): v for k, v in row["moments"].items()},
        tail_window=None if row["tail_window"] is None else tuple(row["tail_window"]),
        resolution=res, converged=bool(row["newton_converged"]), **kw,
    )


@functools.lru_cache(maxsize=1)
def _load() -> tuple[dict, dict]:
    text = resources.files("sonine").joinpath(TABLE_FILE).read_text(encoding="utf-8")
    data = json.loads(text)
    rows = {(int(r["dim"]), _key(r["eps"])): r for r in data["rows"]}
    return data["header"], rows


def table_header() -> dict:
    """The table's header: package version, settings, the generating command."""
    return dict(_load()[0])


def tabulated_eps(dim: int) -> np.ndarray:
    """The eps of the table in dimension ``dim`` (ascending; empty for a dimension it lacks)."""
    return np.array(sorted(k / 100 for d, k in _load()[1] if d == int(dim)))


def tabulated(eps: float, dim: int) -> HCSSolution | None:
    """The tabulated solution at (eps, dim), judged against nothing yet (``converged``: the Newton
    iteration converged; apply :meth:`HCSSolution.with_tolerance`), or None off the table's grid."""
    k = _key(eps)
    row = None if k is None else _load()[1].get((int(dim), k))
    return None if row is None else _solution(row)
