"""`make bench`: accepted DSMC collisions per second on one core (issue 5).

Times the fast backend (old), the buckets backend (new, with new/old), the reference
backend and the plain numpy baseline (``numpy_baseline.py``, a biased disjoint-pair
scheme: a speed baseline only) side by side in this process, on d = 2, 3; N = 1e3 .. 1e6;
eps = 0.5, 0.9, and prints the table (``--json`` for the raw numbers, ``--quick`` for a
one-minute subset, ``--engine`` for issue 10's cases: d = 3, eps = 0.5, N = 1e4, 1e5, 1e6).
Same code as ``sonine bench``.
"""

from __future__ import annotations

import argparse
import json
import sys

from sonine.dsmc.bench import ENGINE, FULL, QUICK, format_benchmark, run_benchmark


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 1e3, 1e5; eps = 0.5 only")
    parser.add_argument("--engine", action="store_true",
                        help="d = 3, eps = 0.5, N = 1e4, 1e5, 1e6 only (old vs new engine; no driven states)")
    parser.add_argument("--json", action="store_true", help="print the raw result as JSON")
    parser.add_argument("--no-compile", action="store_true", help="skip the JIT compile-time measurement")
    args = parser.parse_args(argv)
    grid = ENGINE if args.engine else QUICK if args.quick else FULL

    def show(row):
        print(f"  d={row['dim']} N={row['particles']} eps={row['eps']}: fast {row['fast']:.3e}/s, "
              f"buckets {row['buckets']:.3e}/s", file=sys.stderr)

    result = run_benchmark(grid["dims"], grid["sizes"], grid["eps"], grid["seconds"], grid["repeats"],
                           compile=not args.no_compile, progress=show, driven=not args.engine)
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        print()
    else:
        print(format_benchmark(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
