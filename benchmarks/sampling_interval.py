"""How often to sample: the variance of a_k per CPU second against the sampling interval.

One run samples every 0.25 cpp (``keep_series``); a_k of each snapshot gives the
autocorrelation rho_k(t) of a_k on that grid, summed up to its first negative value.  The
variance of the time mean of a run of fixed length, sampled every D cpp, is proportional to

    V_k(D) = D (1 + 2 sum_{m >= 1} rho_k(m D))

(D = 0.25, 0.5, 1, 2, 4; the run's own data, subsampled).  A second run of the same length
samples every cpp; the two CPU times give the cost of one snapshot pass, p, and of the
collisions, so that a run sampled every D cpp costs t(D) = t(1) + (1/D - 1) p.  Printed per
k: tau_int (cpp), V_k(D)/V_k(1) and the variance per CPU second, V_k(D) t(D) / (V_k(1) t(1)),
below 1 where sampling every D cpp would pay.  The sweeps sample every cpp.

    python benchmarks/sampling_interval.py [--eps 0.1,0.5,0.9] [--particles 1e4] [--cpp 20000] [--seed 5] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from sonine import simulate
from sonine.theory import coefficients_from_moments

FINE = 0.25  # cpp between the snapshots of the main run
INTERVALS = (1, 2, 4, 8, 16)  # in units of FINE


def _cpu_run(eps, particles, cpp, seed, interval, keep):
    start = time.process_time()
    result = simulate(restitution=eps, dim=3, particles=particles, collisions_per_particle=cpp, seed=seed,
                      sample_interval_cpp=interval, keep_series=keep)
    return result, time.process_time() - start


def study(eps: float, particles: int, cpp: float, seed: int) -> dict:
    fine, t_fine = _cpu_run(eps, particles, cpp, seed, FINE, True)
    _, t_one = _cpu_run(eps, particles, cpp, seed, 1.0, False)
    per_pass = (t_fine - t_one) / 3.0  # 3 extra snapshots per cpp
    series = np.array([coefficients_from_moments(row, 3) for row in fine.extra["moment_series"]])
    rows = {}
    for k in range(2, 7):
        x = series[:, k] - series[:, k].mean()
        n, var = len(x), float(x.var())
        lags = min(400, n // 10)
        rho = np.array([np.dot(x[: n - lag], x[lag:]) / ((n - lag) * var) for lag in range(lags)])
        cut = int(np.argmax(rho < 0)) if (rho < 0).any() else lags
        rho = rho[:cut]
        v = {s * FINE: s * FINE * (1.0 + 2.0 * rho[s::s].sum()) for s in INTERVALS}
        cost = {dt: t_one + (1.0 / dt - 1.0) * per_pass for dt in v}
        rows[k] = {
            "tau_int_cpp": FINE * (0.5 + float(rho[1:].sum())),
            "variance_ratio": {dt: v[dt] / v[1.0] for dt in v},
            "variance_per_cpu_ratio": {dt: v[dt] * cost[dt] / (v[1.0] * cost[1.0]) for dt in v},
        }
    return {"eps": eps, "particles": particles, "cpp": cpp, "seed": seed, "cpu_seconds_every_cpp": t_one,
            "cpu_seconds_every_quarter_cpp": t_fine, "pass_share_every_cpp": per_pass / t_one, "k": rows}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--eps", default="0.1,0.5,0.9")
    parser.add_argument("--particles", type=float, default=1e4)
    parser.add_argument("--cpp", type=float, default=20000.0)
    parser.add_argument("--seed", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    out = [study(float(e), int(args.particles), args.cpp, args.seed) for e in args.eps.split(",")]
    if args.json:
        print(json.dumps(out, indent=1))
        return
    dts = [s * FINE for s in INTERVALS]
    print("# d = 3, N = %d, %g cpp; V(D)/V(1): variance of the mean at fixed run length; "
          "per CPU: V(D) t(D) / (V(1) t(1))" % (int(args.particles), args.cpp))
    print(" eps  k tau_int |" + "".join(f"  V({dt:g})" for dt in dts) + " |" + "".join(f" cpu({dt:g})" for dt in dts))
    for res in out:
        for k, row in res["k"].items():
            print(f"{res['eps']:4.2f} {k:2d} {row['tau_int_cpp']:7.2f} |"
                  + "".join(f" {row['variance_ratio'][dt]:7.3f}" for dt in dts) + " |"
                  + "".join(f" {row['variance_per_cpu_ratio'][dt]:7.3f}" for dt in dts))
        print(f"#  eps {res['eps']:g}: the snapshot pass is {100 * res['pass_share_every_cpp']:.1f} % of the CPU "
              f"time when sampling every cpp ({res['cpu_seconds_every_cpp']:.1f} s)")


if __name__ == "__main__":
    main()
