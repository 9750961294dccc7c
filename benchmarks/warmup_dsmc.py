"""Relaxation from the Maxwellian start: how long must the DSMC warm-up be?

For each eps, R independent runs start from a Maxwellian and sample
a2..a6 every cpp without warm-up.  The mean over replicas of a_k in windows
of collision time [t0, t1) is compared with the same replicas' stationary
mean over [60, T) cpp (paired differences, so the replica-to-replica
scatter cancels); printed as deviation / sigma and as deviation.

    .venv/bin/python benchmarks/warmup_dsmc.py --dim 3 --particles 1e5 --replicas 16 --cpp 160 \
        --eps 0.01,0.05,0.2,0.5,0.9
"""

from __future__ import annotations

import argparse

import numpy as np

from sonine.dsmc import simulate
from sonine.theory.polynomials import coefficients_from_moments

WINDOWS = [(0, 2), (2, 4), (4, 6), (6, 8), (8, 10), (10, 15), (15, 20), (20, 30), (30, 40), (40, 60)]


def relaxation(eps: float, dim: int, particles: int, replicas: int, cpp: int, seed: int = 5000) -> dict:
    """Per-window paired deviations of a2..a6 from the stationary [60, cpp) mean, with errors."""
    series = []
    for r in range(replicas):
        res = simulate(eps, dim, particles, cpp, seed=seed + r, warmup_cpp=0, histogram=False, keep_series=True)
        series.append(coefficients_from_moments(res.extra["moment_series"], dim)[:, 2:7])
    a = np.array(series)
    ref = a[:, 60:].mean(axis=1)
    rows = []
    for lo, hi in WINDOWS:
        diff = a[:, lo:hi].mean(axis=1) - ref
        rows.append((lo, hi, diff.mean(axis=0), diff.std(axis=0, ddof=1) / np.sqrt(replicas)))
    return {"stationary": ref.mean(axis=0), "stationary_err": ref.std(axis=0, ddof=1) / np.sqrt(replicas),
            "windows": rows}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dim", type=int, default=3)
    p.add_argument("--particles", type=float, default=1e5)
    p.add_argument("--replicas", type=int, default=16)
    p.add_argument("--cpp", type=int, default=160)
    p.add_argument("--eps", default="0.01,0.05,0.2,0.5,0.9")
    args = p.parse_args(argv)
    for eps in (float(x) for x in args.eps.split(",")):
        out = relaxation(eps, args.dim, int(args.particles), args.replicas, args.cpp)
        print(f"eps={eps} d={args.dim}: stationary a2..a6 = {np.array2string(out['stationary'], precision=4)}")
        for lo, hi, m, e in out["windows"]:
            print(f"  [{lo:3d},{hi:3d}) cpp: dev/sigma = " + " ".join(f"{x:+6.1f}" for x in m / e)
                  + "   dev = " + " ".join(f"{x:+.1e}" for x in m))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
