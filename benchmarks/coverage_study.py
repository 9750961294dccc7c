"""Coverage of the quoted error bars of a2..a6 at quick scale.

    nice -n 10 .venv/bin/python benchmarks/coverage_study.py run --eps 0.5 --tasks 320 --data DIR
    .venv/bin/python benchmarks/coverage_study.py analyse --data DIR [--markdown] [--exact]

``run`` executes independent quick-size tasks (N = 1e4, 1000 cpp, engine defaults, seeds
SeedSequence([1212, eps_key, replica])) one after another in this process and appends them to
DIR/coverage-eps<eps>.npz (resumable: finished replicas are skipped).  ``analyse`` prints the
coverage tables of error_coverage.py (beside this script) for every file in DIR; with ``--exact`` they are also
scored against the exact a_k(inf) of sonine.theory.solve_hcs (independent of the runs, ~30 CPU s
per eps), which tests the finite-N offset too.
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
    from error_coverage import run_tasks

    t0 = time.process_time()

    def progress(i, n):
        if i % 25 == 0 or i == n:
            print(f"eps={args.eps}: {i}/{n} tasks, {time.process_time() - t0:.0f} CPU s", flush=True)

    out = run_tasks(args.eps, range(args.tasks), path=_path(args.data, args.eps), progress=progress)
    print(f"eps={args.eps}: {out['replica'].size} tasks stored, {np.sum(out['cpu_seconds']):.0f} CPU s in tasks")


def cmd_analyse(args) -> None:
    from error_coverage import analyse_file

    paths = sorted(args.data.glob("coverage-eps*.npz"))
    exact = {}
    if args.exact:
        from sonine.theory import solve_hcs

        eps = [float(np.load(p)["eps"]) for p in paths]
        exact = {e: [s.a(k) for k in range(2, 7)] for e, s in zip(eps, solve_hcs(eps, 3))}
    report = {}
    for path in paths:
        report[path.name] = analyse_file(path, replicas=args.replicas, partitions=args.partitions,
                                         exact=exact.get(float(np.load(path)["eps"])))
    report["curvature"] = curvature(paths)
    if args.markdown:
        print(markdown(report))
    else:
        json.dump(report, sys.stdout, indent=1, default=float)
        print()


def markdown(report: dict) -> str:
    """Coverage tables (before: replica spread and batch means; after: pooled) as Markdown."""
    lines = ["| ε | tasks | rule | level | a2 | a3 | a4 | a5 | a6 |", "|---|---|---|---|---|---|---|---|---|"]
    names = {"spread": "replica spread (before)", "batch": "batch means (before)", "pooled": "pooled (after)"}
    files = [d for name, d in report.items() if name != "curvature"]
    for d in files:
        rows = [(names[n], d["rules"][n]) for n in names if n in d["rules"]]
        rows.append(("one run, batch means", d["single_run_batch"]))
        for label, c in rows:
            for lv in ("1", "2"):
                cells = " | ".join(f"{p:.3f} ± {e:.3f}" for p, e in zip(c[f"cover{lv}"], c[f"cover{lv}_err"]))
                groups = c.get("groups", d["tasks"])
                lines.append(f"| {d['eps']:.1f} | {d['tasks']} ({groups}) | {label} | {lv}σ | {cells} |")
        exact_rows = [("replica spread vs exact a_k(∞)", d["rules_exact"]["spread"]),
                      ("pooled vs exact a_k(∞)", d["rules_exact"]["pooled"]),
                      ("pooled, a_k(∞) = a_k − B_k/N (a{k}_inf), vs exact", d["rules_exact"]["pooled_inf"]),
                      ("one run vs exact a_k(∞)", d["single_run_batch_exact"])] if "rules_exact" in d else []
        for label, c in exact_rows:
            for lv in ("1", "2"):
                cells = " | ".join(f"{p:.3f} ± {e:.3f}" for p, e in zip(c[f"cover{lv}"], c[f"cover{lv}_err"]))
                groups = c.get("groups", d["tasks"])
                lines.append(f"| {d['eps']:.1f} | {d['tasks']} ({groups}) | {label} | {lv}σ | {cells} |")
        marked = d["rules"].get("pooled", {}).get("marked")
        if marked and max(marked) > 0:
            lines.append(f"| {d['eps']:.1f} | | pooled: sets marked not reliable | | "
                         + " | ".join(f"{m:.2f}" for m in marked) + " |")
    lines += ["", "| ε | k | skewness | excess kurtosis | below −3σ | above +3σ |", "|---|---|---|---|---|---|"]
    for d in files:
        for k, s in d["shape"].items():
            lines.append(f"| {d['eps']:.1f} | {k} | {s['skewness']:.2f} ± {s['skewness_err']:.2f} | "
                         f"{s['excess_kurtosis']:.1f} ± {s['excess_kurtosis_err']:.1f} | {s['below_-3']:.4f} | "
                         f"{s['above_3']:.4f} |")
    lines += ["", "| ε | k | farthest run (σ of the others) | grand-mean shift (set σ) | Gaussian cover 1σ, 2σ "
              "with that shift | mean − exact a_k(∞) | in set σ |", "|---|---|---|---|---|---|---|"]
    for d in files:
        for j, (k, r) in enumerate(d["rare_event"].items()):
            off = d.get("offset")
            cells = (f"{off['mean_minus_exact'][j]:+.2e} ± {off['err'][j]:.1e} | {off['in_set_sigma'][j]:+.2f}"
                     if off else " | ")
            lines.append(f"| {d['eps']:.1f} | {k} | {r['z_max']:+.1f} | {r['shift']:+.2f} | "
                         f"{r['expected_cover1']:.3f}, {r['expected_cover2']:.3f} | {cells} |")
    cur = report.get("curvature")
    if cur:
        lines += ["", f"Curvature of ln var(a_k) from the robust spread at ε = {cur['eps']}: "
                  + ", ".join(f"a{k}: {c:+.1f}" for k, c in zip(range(2, 7), cur["second_derivative_ln_var"]))
                  + "; relative bias of the pooled σ it causes: "
                  + ", ".join(f"a{k}: {b:+.3f}" for k, b in zip(range(2, 7), cur["sigma_bias"]))]
    return "\n".join(lines)


def curvature(paths) -> dict:
    """Curvature of ln var(a_k) in eps from the files' robust (MAD) spread, and what it does to the
    pooled error: a log-linear fit over the 11 eps of +-0.05 (mean x^2 = 1e-3) misses a curvature
    f'' of ln var at the centre by f'' <x^2> / 2 in ln var, i.e. by f'' <x^2> / 4 in sigma.
    Needs three eps (second divided difference); the robust spread ignores single rare runs."""
    from scipy.stats import median_abs_deviation

    rows = []
    for path in paths:
        with np.load(path) as d:
            rows.append((float(d["eps"]), median_abs_deviation(d["coefficients"][:, 2:7], axis=0, scale="normal")))
    rows.sort(key=lambda r: r[0])
    if len(rows) < 3:
        return {}
    (e0, s0), (e1, s1), (e2, s2) = rows[:3]
    f0, f1, f2 = (2 * np.log(s) for s in (s0, s1, s2))
    second = 2 * ((f2 - f1) / (e2 - e1) - (f1 - f0) / (e1 - e0)) / (e2 - e0)
    x2 = np.mean(np.round(np.arange(-0.05, 0.0501, 0.01), 2) ** 2)
    return {"eps": [e0, e1, e2], "robust_sigma": [s0.tolist(), s1.tolist(), s2.tolist()],
            "second_derivative_ln_var": second.tolist(), "sigma_bias": (second * x2 / 4).tolist()}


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
    ana.add_argument("--exact", action="store_true", help="also score against the exact a_k(inf) (solve_hcs)")
    ana.set_defaults(func=cmd_analyse)
    args = parser.parse_args(argv)
    args.data.mkdir(parents=True, exist_ok=True) if args.cmd == "run" else None
    args.func(args)


if __name__ == "__main__":
    main()
