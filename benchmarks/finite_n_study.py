"""Finite-N offset of a2..a6: runs at N = 1e4, 2e4, 5e4, 1e5 at equal sampling cost (issue 12).

    nice -n 10 .venv/bin/python benchmarks/finite_n_study.py run --eps 0.5 --cost 1.6e9 --data DIR
    .venv/bin/python benchmarks/finite_n_study.py fit --data DIR
    .venv/bin/python benchmarks/finite_n_study.py exact --data DIR

``run``: at each N, R = 16 replicas of cost / (R N) cpp each (engine defaults otherwise;
seeds SeedSequence([1213, N, eps_key, replica])), saved per run to DIR/finite-n-eps<eps>.npz
(resumable).  ``fit``: per eps and k, the weighted least-squares fit a_k(N) = a_k(inf) + B_k / N
with the replica-spread errors, chi^2 and the errors of the fit parameters.  ``exact``: the same
with a_k(inf) fixed at the exact value of sonine.theory.solve_hcs (precise to ~1e-7, independent of
the runs), so that each N gives B_k = N (mean a_k(N) - a_k(inf)) on its own; their weighted mean,
and chi^2 of the N-values about it (a test of the B_k / N law).  The coverage study's runs in the
same DIR (coverage-eps<eps>.npz, N = 1e4, 1000 cpp) enter as one more N = 1e4 point.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

SIZES = (10_000, 20_000, 50_000, 100_000)
REPLICAS = 16
SEED = 1213


def _path(data: Path, eps: float) -> Path:
    return data / f"finite-n-eps{eps:.3f}.npz"


def cmd_run(args) -> None:
    from sonine.dsmc import simulate
    from sonine.sweep.tasks import eps_key

    path = _path(args.data, args.eps)
    rows = dict(np.load(path)) if path.exists() else {"n": np.zeros(0, int), "replica": np.zeros(0, int),
                                                       "cpp": np.zeros(0), "coefficients": np.zeros((0, 11)),
                                                       "coefficient_errors": np.zeros((0, 11)),
                                                       "cpu_seconds": np.zeros(0)}
    done = set(zip(rows["n"].tolist(), rows["replica"].tolist()))
    key = eps_key(args.eps)
    t0 = time.process_time()
    for r in range(REPLICAS):  # replica-major: an interrupted run has every N
        for n in SIZES:
            if (n, r) in done:
                continue
            cpp = args.cost / (REPLICAS * n)
            res = simulate(args.eps, 3, n, cpp, seed=np.random.SeedSequence([SEED, n, key, r]), histogram=False)
            for name, value in (("n", n), ("replica", r), ("cpp", cpp), ("coefficients", res.coefficients),
                                ("coefficient_errors", res.coefficient_errors), ("cpu_seconds", res.cpu_seconds)):
                rows[name] = np.concatenate([rows[name], np.asarray(value)[None]])
            tmp = Path(str(path) + ".tmp.npz")
            np.savez(tmp, eps=args.eps, **{k: v for k, v in rows.items() if k != "eps"})
            tmp.replace(path)
            print(f"eps={args.eps} N={n} replica {r}: {time.process_time() - t0:.0f} CPU s", flush=True)


def fit_offsets(rows: dict, kmax: int = 6) -> dict:
    """Per k, a_k(inf), B_k with errors from a weighted fit of the per-N replica means."""
    sizes = np.unique(rows["n"])
    out = {"sizes": sizes.tolist()}
    for k in range(2, kmax + 1):
        means, errs, counts = [], [], []
        for n in sizes:
            a = rows["coefficients"][rows["n"] == n, k]
            means.append(a.mean())
            errs.append(a.std(ddof=1) / np.sqrt(a.size))
            counts.append(a.size)
        means, errs = np.array(means), np.array(errs)
        design = np.stack([np.ones(sizes.size), 1.0 / sizes], axis=1) / errs[:, None]
        coef, *_ = np.linalg.lstsq(design, means / errs, rcond=None)
        cov = np.linalg.inv(design.T @ design)
        chi2 = float(np.sum((design @ coef - means / errs) ** 2))
        out[f"a{k}"] = {"mean": means.tolist(), "err": errs.tolist(), "replicas": counts,
                        "a_inf": float(coef[0]), "a_inf_err": float(np.sqrt(cov[0, 0])),
                        "B": float(coef[1]), "B_err": float(np.sqrt(cov[1, 1])),
                        "chi2": chi2, "dof": int(sizes.size - 2)}
    return out


def offsets_from_exact(groups: list[tuple[int, np.ndarray]], exact, kmax: int = 6) -> dict:
    """B_k = N (mean a_k(N) - a_k(inf)) per group of runs and their weighted mean.

    groups: (N, (runs, kmax - 1) array of a_2..a_kmax); exact: a_2..a_kmax at infinite N.
    Per k: per-group B and error (N times the standard error of the mean), the weighted mean
    B_k with its error, chi^2 of the groups about it and its dof, and its upper-tail p-value.
    """
    from scipy.stats import chi2 as chi2_dist

    out = {"sizes": [int(n) for n, _ in groups], "runs": [int(a.shape[0]) for _, a in groups]}
    for j, k in enumerate(range(2, kmax + 1)):
        b = np.array([n * (a[:, j].mean() - exact[j]) for n, a in groups])
        e = np.array([n * a[:, j].std(ddof=1) / np.sqrt(a.shape[0]) for n, a in groups])
        w = 1.0 / e**2
        mean = float(np.sum(w * b) / np.sum(w))
        chi2 = float(np.sum(w * (b - mean) ** 2))
        out[f"a{k}"] = {"exact": float(exact[j]), "B_per_group": b.tolist(), "B_err_per_group": e.tolist(),
                        "B": mean, "B_err": float(1.0 / np.sqrt(np.sum(w))), "chi2": chi2,
                        "dof": len(groups) - 1, "p": float(chi2_dist.sf(chi2, len(groups) - 1))}
    return out


def cmd_exact(args) -> None:
    from sonine.theory import solve_hcs

    paths = sorted(args.data.glob("finite-n-eps*.npz"))
    eps = [float(np.load(p)["eps"]) for p in paths]
    exact = {e: [s.a(k) for k in range(2, 7)] for e, s in zip(eps, solve_hcs(eps, 3))}
    report = {}
    for path, e in zip(paths, eps):
        rows = dict(np.load(path))
        groups = [(int(n), rows["coefficients"][rows["n"] == n, 2:7]) for n in np.unique(rows["n"])]
        cov = args.data / f"coverage-eps{e:.3f}.npz"
        if cov.exists():
            with np.load(cov) as c:
                groups.append((int(c["particles"]), c["coefficients"][:, 2:7]))
        report[path.name] = offsets_from_exact(groups, exact[e])
    json.dump(report, sys.stdout, indent=1)
    print()


def cmd_fit(args) -> None:
    report = {}
    for path in sorted(args.data.glob("finite-n-eps*.npz")):
        rows = dict(np.load(path))
        report[path.name] = fit_offsets(rows)
        report[path.name]["cpu_seconds"] = float(rows["cpu_seconds"].sum())
    json.dump(report, sys.stdout, indent=1)
    print()


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="cmd", required=True)
    run = sub.add_parser("run")
    run.add_argument("--eps", type=float, required=True)
    run.add_argument("--cost", type=float, default=1.6e9, help="sampling cost per N in particle-cpp")
    run.add_argument("--data", type=Path, required=True)
    run.set_defaults(func=cmd_run)
    fit = sub.add_parser("fit")
    fit.add_argument("--data", type=Path, required=True)
    fit.set_defaults(func=cmd_fit)
    exact = sub.add_parser("exact")
    exact.add_argument("--data", type=Path, required=True)
    exact.set_defaults(func=cmd_exact)
    args = parser.parse_args(argv)
    if args.cmd == "run":
        args.data.mkdir(parents=True, exist_ok=True)
    args.func(args)


if __name__ == "__main__":
    main()
