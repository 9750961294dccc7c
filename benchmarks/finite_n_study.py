"""Finite-N offset of a2..a6: runs at N = 1e4, 2e4, 5e4, 1e5 at equal sampling cost.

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


def _save(path: Path, rows: dict, **meta) -> None:
    """Write the per-run arrays and the file's parameters atomically (a crash keeps the last file)."""
    tmp = Path(str(path) + ".tmp.npz")
    np.savez(tmp, **{**{k: v for k, v in rows.items() if k not in meta}, **meta})
    tmp.replace(path)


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
            _save(path, rows, eps=args.eps)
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


def _grid_path(data: Path, dim: int, particles: int) -> Path:
    return data / f"grid-d{dim}-n{particles}.npz"


def cmd_grid(args) -> None:
    """Runs at one small N over an eps grid, for B_k(eps) = N (a_k(N) - a_k(inf)) against the exact a_k(inf)."""
    from sonine.dsmc import simulate
    from sonine._validate import parse_eps
    from sonine.sweep.tasks import eps_key

    eps_grid = [float(e) for e in parse_eps(args.eps)]
    path = _grid_path(args.data, args.dim, args.particles)
    empty = {"eps": np.zeros(0), "replica": np.zeros(0, int), "cpp": np.zeros(0),
             "coefficients": np.zeros((0, 11)), "cpu_seconds": np.zeros(0)}
    rows = dict(np.load(path)) if path.exists() else empty
    rows = {k: rows[k] for k in empty}
    done = {(eps_key(e), int(r)) for e, r in zip(rows["eps"], rows["replica"])}
    cpp = args.cost / (args.replicas * args.particles)
    t0 = time.process_time()
    for r in range(args.replicas):  # replica-major: an interrupted run has every eps
        for e in eps_grid:
            if (eps_key(e), r) in done:
                continue
            seed = np.random.SeedSequence([SEED, args.dim, args.particles, eps_key(e), r])
            res = simulate(e, args.dim, args.particles, cpp, seed=seed, histogram=False)
            for name, value in (("eps", e), ("replica", r), ("cpp", cpp), ("coefficients", res.coefficients),
                                ("cpu_seconds", res.cpu_seconds)):
                rows[name] = np.concatenate([rows[name], np.asarray(value)[None]])
            _save(path, rows, dim=args.dim, particles=args.particles)
        print(f"d={args.dim} N={args.particles} replica {r}: {time.process_time() - t0:.0f} CPU s", flush=True)


def grid_offsets(path: Path, kmax: int = 6) -> dict:
    """Per eps of a grid file: B_k = N (mean a_k(N) - a_k^exact) and its error (N x the replica-spread
    error of the mean), k = 2..kmax, with the exact a_k of sonine.cache.solve_cached."""
    from sonine.cache import solve_cached

    with np.load(path) as z:
        rows = {k: z[k] for k in z.files}
    dim, n = int(rows["dim"]), int(rows["particles"])
    eps = np.unique(rows["eps"])
    sols = solve_cached(list(eps), dim)
    out = {"dim": dim, "particles": n, "eps": eps.tolist(), "replicas": [], "cpu_seconds": float(rows["cpu_seconds"].sum()),
           "converged": [bool(s.converged) for s in sols], "B": [], "B_err": []}
    for e, sol in zip(eps, sols):
        a = rows["coefficients"][rows["eps"] == e, 2:kmax + 1]
        one = offsets_from_exact([(n, a)], [sol.a(k) for k in range(2, kmax + 1)], kmax)  # one group: its own B
        out["replicas"].append(int(a.shape[0]))
        out["B"].append([one[f"a{k}"]["B"] for k in range(2, kmax + 1)])
        out["B_err"].append([one[f"a{k}"]["B_err"] for k in range(2, kmax + 1)])
    return out


def _table_json(report: dict, command: str) -> str:
    """The package's data/finite_n_offsets.json: what it holds, how it was made, and B_k per d."""
    grids = [f"{name}: d = {t['dim']}, N = {t['particles']}, {min(t['replicas'])}-{max(t['replicas'])} "
             f"replicas per eps, {t['cpu_seconds']:.0f} CPU s" for name, t in report.items()]
    offsets = {str(t["dim"]): {"particles": t["particles"], "eps": [round(e, 6) for e in t["eps"]],
                               "B": [[round(x, 4) for x in row] for row in t["B"]],
                               "B_err": [[round(x, 4) for x in row] for row in t["B_err"]]}
               for t in report.values()}
    data = {"what": "B_k(eps, d), k = 2..6, of sonine.stats.finite_n: the measured finite-N offsets "
                    "a_k(N) - a_k(inf) = B_k / N", "command": command, "grids": grids, "offsets": offsets}
    return json.dumps(data, indent=1) + "\n"


def cmd_table(args) -> None:
    report = {path.name: grid_offsets(path) for path in sorted(args.data.glob("grid-d*-n*.npz"))}
    json.dump(report, sys.stdout, indent=1)
    print()
    if args.write is not None:
        args.write.write_text(_table_json(report, f"benchmarks/finite_n_study.py table --data DIR --write {args.write}"))
    for name, t in report.items():
        print(f"# {name}: d = {t['dim']}, N = {t['particles']}, {t['cpu_seconds']:.0f} CPU s", file=sys.stderr)
        for e, b, s in zip(t["eps"], t["B"], t["B_err"]):
            print(f"{e:.2f} " + " ".join(f"{x:+8.3f}({y:.3f})" for x, y in zip(b, s)), file=sys.stderr)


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
    grid = sub.add_parser("grid", help="runs at one small N over an eps grid (B_k(eps) against the exact a_k)")
    grid.add_argument("--eps", default="0.1:1.0:0.1")
    grid.add_argument("--dim", type=int, default=3)
    grid.add_argument("--particles", type=int, default=1000)
    grid.add_argument("--replicas", type=int, default=32)
    grid.add_argument("--cost", type=float, default=6e8, help="sampling cost per eps in particle-cpp")
    grid.add_argument("--data", type=Path, required=True)
    grid.set_defaults(func=cmd_grid)
    table = sub.add_parser("table", help="B_k(eps) with errors from the grid files, as JSON")
    table.add_argument("--data", type=Path, required=True)
    table.add_argument("--write", type=Path, default=None, help="write the table as the package's JSON data file (src/sonine/data/finite_n_offsets.json)")
    table.set_defaults(func=cmd_table)
    args = parser.parse_args(argv)
    if args.cmd in ("run", "grid"):
        args.data.mkdir(parents=True, exist_ok=True)
    args.func(args)


if __name__ == "__main__":
    main()
