"""Coverage of the quoted error bars of a2..a6 at quick scale (issue 12).

    nice -n 10 .venv/bin/python benchmarks/coverage_study.py run --eps 0.5 --tasks 320 --data DIR
    .venv/bin/python benchmarks/coverage_study.py analyse --data DIR [--markdown]

``run`` executes independent quick-size tasks (N = 1e4, 1000 cpp, engine defaults, seeds
SeedSequence([1212, eps_key, replica])) one after another in this process and appends them to
DIR/coverage-eps<eps>.npz (resumable: finished replicas are skipped).  ``analyse`` prints the
coverage tables of sonine.sweep.coverage for every file in DIR.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np


def _path(data: Path, eps: float) -> Path:
    return data / f"coverage-eps{eps:.3f}.npz"


def cmd_run(args) -> None:
    from sonine.sweep.coverage import run_tasks

    t0 = time.process_time()

    def progress(i, n):
        if i % 25 == 0 or i == n:
            print(f"eps={args.eps}: {i}/{n} tasks, {time.process_time() - t0:.0f} CPU s", flush=True)

    out = run_tasks(args.eps, range(args.tasks), path=_path(args.data, args.eps), progress=progress)
    print(f"eps={args.eps}: {out['replica'].size} tasks stored, {np.sum(out['cpu_seconds']):.0f} CPU s in tasks")


def cmd_analyse(args) -> None:
    from sonine.sweep.coverage import analyse_file

    report = {}
    for path in sorted(args.data.glob("coverage-eps*.npz")):
        report[path.name] = analyse_file(path, replicas=args.replicas, partitions=args.partitions)
    if args.markdown:
        print(markdown(report))
    else:
        json.dump(report, sys.stdout, indent=1, default=float)
        print()


def markdown(report: dict) -> str:
    """Coverage tables (before: replica spread and batch means; after: pooled) as Markdown."""
    lines = ["| ε | tasks | rule | level | a2 | a3 | a4 | a5 | a6 |", "|---|---|---|---|---|---|---|---|---|"]
    names = {"spread": "replica spread (before)", "batch": "batch means (before)", "pooled": "pooled (after)"}
    for d in report.values():
        rows = [(names[n], d["rules"][n]) for n in names if n in d["rules"]]
        rows.append(("one run, batch means", d["single_run_batch"]))
        for label, c in rows:
            for lv in ("1", "2"):
                cells = " | ".join(f"{p:.3f} ± {e:.3f}" for p, e in zip(c[f"cover{lv}"], c[f"cover{lv}_err"]))
                groups = c.get("groups", d["tasks"])
                lines.append(f"| {d['eps']:.1f} | {d['tasks']} ({groups}) | {label} | {lv}σ | {cells} |")
        marked = d["rules"].get("pooled", {}).get("marked")
        if marked and max(marked) > 0:
            lines.append(f"| {d['eps']:.1f} | | pooled: sets marked not reliable | | "
                         + " | ".join(f"{m:.2f}" for m in marked) + " |")
    lines += ["", "| ε | k | skewness | excess kurtosis | below −3σ | above +3σ |", "|---|---|---|---|---|---|"]
    for d in report.values():
        for k, s in d["shape"].items():
            lines.append(f"| {d['eps']:.1f} | {k} | {s['skewness']:.2f} ± {s['skewness_err']:.2f} | "
                         f"{s['excess_kurtosis']:.1f} ± {s['excess_kurtosis_err']:.1f} | {s['below_-3']:.4f} | "
                         f"{s['above_3']:.4f} |")
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="cmd", required=True)
    run = sub.add_parser("run")
    run.add_argument("--eps", type=float, required=True)
    run.add_argument("--tasks", type=int, default=320)
    run.add_argument("--data", type=Path, required=True)
    run.set_defaults(func=cmd_run)
    ana = sub.add_parser("analyse")
    ana.add_argument("--data", type=Path, required=True)
    ana.add_argument("--replicas", type=int, default=16)
    ana.add_argument("--partitions", type=int, default=200)
    ana.add_argument("--markdown", action="store_true", help="print the coverage tables as Markdown")
    ana.set_defaults(func=cmd_analyse)
    args = parser.parse_args(argv)
    args.data.mkdir(parents=True, exist_ok=True) if args.cmd == "run" else None
    args.func(args)


if __name__ == "__main__":
    main()
