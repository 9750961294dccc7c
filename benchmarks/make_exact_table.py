"""Write the package's table of the exact HCS, src/sonine/data/exact_hcs.json.

    SONINE_CACHE_DIR=$(mktemp -d) .venv/bin/python benchmarks/make_exact_table.py

Solves what `sonine solve --dim D --eps 0.1:1.0:0.01` solves, for D = 3 and 2: the cooling
state at the solver's default resolution and tolerance, through the same disk cache (an empty
SONINE_CACHE_DIR makes every solution a fresh one; a filled one makes this instant).  The header
of the file records the package version, the settings, this command and the
solver's seconds per d (the sum over the solutions, wherever they were solved).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EPS = "0.1:1.0:0.01"
COMMAND = "SONINE_CACHE_DIR=$(mktemp -d) python benchmarks/make_exact_table.py"


def main(argv=None) -> int:
    from sonine._validate import parse_eps
    from sonine._version import __version__
    from sonine.cache import solve_cached
    from sonine.theory.boltzmann import DEFAULT_TOLERANCE, Resolution
    from sonine.theory.boltzmann.table import TABLE_DIMS, TABLE_FILE, write_table

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "src" / "sonine" / TABLE_FILE)
    args = parser.parse_args(argv)
    eps = parse_eps(EPS)
    solutions, seconds = [], {}
    for dim in sorted(TABLE_DIMS, reverse=True):
        sols = solve_cached(eps, dim, progress=lambda s: print(f"d = {s.dim}, eps = {s.eps:g}: {s.seconds:.1f} s",
                                                                 file=sys.stderr))
        seconds[str(dim)] = round(sum(s.seconds for s in sols), 1)
        bad = [s.eps for s in sols if not s.converged]
        if bad:
            print(f"d = {dim}: not converged at eps = {bad}; no table written", file=sys.stderr)
            return 1
        solutions += sols
    nodes = {str(d): sorted({Resolution.default(d, e).nodes for e in eps}) for d in TABLE_DIMS}
    header = {
        "what": "exact scaled HCS f(c), c = v/sqrt(2T/m), of the deterministic Boltzmann solver "
                "(sonine.theory.boltzmann.solve_hcs, path 1), state hcs",
        "version": __version__, "eps": EPS, "dims": list(TABLE_DIMS), "state": "hcs",
        "resolution": "Resolution.default(d, eps)", "nodes": nodes,
        "stored": "the refined solve, as solve_hcs returns it (Resolution.default(d, eps).refined(), the row's "
                  "resolution); refinement_change: its change against the default resolution",
        "resolution_fields": dict(Resolution.default(3, 1.0).__dict__, nodes="per d and eps"),
        "tolerance": {str(d): DEFAULT_TOLERANCE[d] for d in TABLE_DIMS},
        "solved_as": f"sonine solve --dim D --eps {EPS} (sonine.cache.solve_cached: one continuation from eps = 1)",
        "command": COMMAND, "solve_seconds": seconds,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_table(args.out, solutions, header)
    print(f"{args.out}: {len(solutions)} solutions, {args.out.stat().st_size / 1024:.0f} KiB", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
