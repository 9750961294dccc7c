"""`make bench`: accepted DSMC collisions per second, on one core and on two, and the engine against a base commit.

Times the fast and reference backends and the plain numpy baseline (``numpy_baseline.py``,
a biased disjoint-pair scheme: a speed baseline only) side by side in this process, on
d = 2, 3; N = 1e3 .. 1e6; eps = 0.5, 0.9, and prints the table (``--json`` for the raw numbers,
``--quick`` for a one-minute subset).  Same code as ``sonine bench``.

``--base REV`` also times this tree's engine against the commit REV, checked out in a
temporary git worktree: the fast backend at d = 3, eps = 0.5, N = 1e4, 1e5, 1e6 and the driven
states at N = 1e5, each case in fresh interpreters of the two trees in turn (new, old, new,
old, ...), each rate the best of ``--repeats`` timed runs per CPU second, and prints new/old.

Then the parallel backend (``bench_parallel.py``, same code): at d = 3, eps = 0.5, N = 1e5, 1e6
(``--quick``: 1e5; ``--big``: also 1e7 and 2e7), accepted collisions per wall-clock second of
``fast``, ``parallel`` on 1 thread and on 2, the ratios parallel x1 / fast and parallel x2 / x1, and
the 2-core ceiling measured in the same run (two single-threaded ``fast`` processes at once
against one: the aggregate ratio that x2 / x1 is to be read against); with ``--big`` also the peak
RSS of a run at N = 2e7 (a child process, ``getrusage(RUSAGE_CHILDREN).ru_maxrss``).
``--no-parallel`` skips it.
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


def parallel_section(quick: bool, big: bool) -> dict | None:
    """The parallel table of ``bench_parallel.py`` (and its memory with ``big``); None on one thread."""
    import numba

    if numba.config.NUMBA_NUM_THREADS < 2:
        return None
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import bench_parallel as bp

    def show(row):
        print(f"  parallel N={row['particles']}: x1/fast {row['x1_over_fast']:.3f}, x2/x1 {row['x2_over_x1']:.2f}",
              file=sys.stderr)

    sizes = bp.SIZES[:1] if quick else bp.SIZES + bp.BIG_SIZES if big else bp.SIZES
    out = {"throughput": bp.throughput(sizes, progress=show)}
    if big:
        out["memory"] = bp.memory()
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 1e3, 1e5; eps = 0.5 only")
    parser.add_argument("--base", default=None, help="also time the engine against this commit (a git revision)")
    parser.add_argument("--engine-only", action="store_true", help="with --base: only the engine comparison")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per interpreter (default 3)")
    parser.add_argument("--json", action="store_true", help="print the raw result as JSON")
    parser.add_argument("--no-compile", action="store_true", help="skip the JIT compile-time measurement")
    parser.add_argument("--big", action="store_true",
                        help="the parallel table also at N = 1e7, 2e7, and the peak RSS of a parallel run at 2e7")
    parser.add_argument("--no-parallel", action="store_true", help="skip the parallel backend's table")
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
    if not (args.engine_only or args.no_parallel):
        result["parallel"] = parallel_section(args.quick, args.big)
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
    if "parallel" in result:
        _print_parallel(result["parallel"])
    return 0


def _print_parallel(section: dict | None) -> None:
    if section is None:
        print("# parallel backend: skipped (NUMBA_NUM_THREADS < 2)")
        return
    import bench_parallel as bp

    print(bp.format_throughput(section["throughput"]))
    if "memory" in section:
        print(bp.format_memory(section["memory"]))


if __name__ == "__main__":
    sys.exit(main())
