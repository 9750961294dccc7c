"""`make bench`: accepted DSMC collisions per second on one core, and the engine against a base commit.

Times the fast and reference backends and the plain numpy baseline (``numpy_baseline.py``,
a biased disjoint-pair scheme: a speed baseline only) side by side in this process, on
d = 2, 3; N = 1e3 .. 1e6; eps = 0.5, 0.9, and prints the table (``--json`` for the raw numbers,
``--quick`` for a one-minute subset).  Same code as ``sonine bench``.

``--base REV`` also times this tree's engine against the commit REV, checked out in a
temporary git worktree: the fast backend at d = 3, eps = 0.5, N = 1e4, 1e5, 1e6 and the driven
states at N = 1e5, each case in fresh interpreters of the two trees in turn (new, old, new,
old, ...), each rate the best of ``--repeats`` timed runs per CPU second, and prints new/old.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: (d, N, eps, state, friction) of the engine comparison.
ENGINE_CASES = [(3, 10_000, 0.5, None, None), (3, 100_000, 0.5, None, None), (3, 1_000_000, 0.5, None, None),
                (3, 100_000, 0.5, "white-noise", None), (3, 100_000, 0.5, "fokker-planck", 1.0),
                (2, 100_000, 0.5, "white-noise", None)]

_TIMER = """
import json, sys
from sonine.dsmc import simulate
d, n, eps, state, friction, cpp, reps = json.loads(sys.argv[1])
simulate(eps, d, 1000, 2, seed=1, warmup_cpp=1, state=state, friction=friction)  # compile or load
best = 0.0
for rep in range(reps):
    r = simulate(eps, d, n, cpp, seed=rep + 1, warmup_cpp=1, state=state, friction=friction)
    best = max(best, r.accepted_collisions / r.cpu_seconds)
print(best)
"""


def _rate(src: Path, case, cpp: float, reps: int) -> float:
    env = dict(os.environ, PYTHONPATH=str(src))
    out = subprocess.run([sys.executable, "-c", _TIMER, json.dumps([*case, cpp, reps])], env=env, check=True,
                         capture_output=True, text=True, cwd=src.parent)
    return float(out.stdout.strip().splitlines()[-1])


def compare_engine(base: str, rounds: int = 2, reps: int = 3, seconds: float = 1.0) -> list[dict]:
    """new/old accepted collisions per CPU second for :data:`ENGINE_CASES` (see the module notes)."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp) / "base"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(old), base], check=True)
        try:
            for case in ENGINE_CASES:
                d, n, _, state, _ = case
                guess = 1.2e7 if state is None else 2.5e6
                cpp = max(2.0, 2.0 * guess * seconds / n)
                new_rates, old_rates = [], []
                for _ in range(rounds):
                    new_rates.append(_rate(ROOT / "src", case, cpp, reps))
                    old_rates.append(_rate(old / "src", case, cpp, reps))
                row = {"dim": d, "particles": n, "state": state or "hcs", "new": max(new_rates),
                       "old": max(old_rates)}
                row["new_over_old"] = row["new"] / row["old"]
                rows.append(row)
                print(f"  d={d} N={n} {row['state']}: new {row['new']:.3e}/s, old {row['old']:.3e}/s, "
                      f"new/old {row['new_over_old']:.3f}", file=sys.stderr)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old)], check=False)
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 1e3, 1e5; eps = 0.5 only")
    parser.add_argument("--base", default=None, help="also time the engine against this commit (a git revision)")
    parser.add_argument("--engine-only", action="store_true", help="with --base: only the engine comparison")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per interpreter (default 3)")
    parser.add_argument("--json", action="store_true", help="print the raw result as JSON")
    parser.add_argument("--no-compile", action="store_true", help="skip the JIT compile-time measurement")
    args = parser.parse_args(argv)
    result = {}
    if not args.engine_only:
        from sonine.dsmc.bench import FULL, QUICK, format_benchmark, run_benchmark

        grid = QUICK if args.quick else FULL

        def show(row):
            print(f"  d={row['dim']} N={row['particles']} eps={row['eps']}: fast {row['fast']:.3e}/s",
                  file=sys.stderr)

        result = run_benchmark(grid["dims"], grid["sizes"], grid["eps"], grid["seconds"], grid["repeats"],
                               compile=not args.no_compile, progress=show)
    if args.base:
        result["engine"] = {"base": args.base, "rows": compare_engine(args.base, reps=args.repeats)}
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        print()
        return 0
    if not args.engine_only:
        print(format_benchmark(result))
    if args.base:
        print(f"# engine: this tree (new) against {args.base} (old), accepted collisions per CPU second, "
              "best of the runs of fresh interpreters taken in turn")
        print(f"{'d':>2} {'N':>9} {'state':>14} {'new':>10} {'old':>10} {'new/old':>8}")
        for r in result["engine"]["rows"]:
            print(f"{r['dim']:>2} {r['particles']:>9} {r['state']:>14} {r['new'] / 1e6:>10.2f} {r['old'] / 1e6:>10.2f} "
                  f"{r['new_over_old']:>8.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
