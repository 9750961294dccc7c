"""The snapshot power sums: sonine's IEEE sums in index order against a fastmath (reassociated, SIMD) copy.

    .venv/bin/python benchmarks/bench_power_sums.py [--particles 100000] [--repeats 2000]

sonine.dsmc.kernels._power_sums is not fastmath since the reassociated sums followed the CPU's SIMD
width (other last bits on AVX2 than on AVX-512).  This prints what that costs per snapshot, both
kernels timed in the same run on the same array, and whether they agree to rounding.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numba import njit

from sonine.dsmc.kernels import _power_sums


#: The baseline: sonine's own loop compiled with the fastmath flags it had (reassociated, vectorised).
power_sums_fastmath = njit(fastmath={"reassoc", "nsz", "contract", "arcp"}, cache=False)(_power_sums.py_func)


def _time(f, q, repeats: int) -> float:
    out = np.zeros(11)
    f(q, 1.0, out)  # compile
    best = np.inf
    for _ in range(5):
        t = time.perf_counter()
        for _ in range(repeats // 5):
            f(q, 1.0, out)
        best = min(best, (time.perf_counter() - t) / (repeats // 5))
    return best


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--particles", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=2000)
    args = parser.parse_args(argv)
    q = np.random.default_rng(1).chisquare(3, args.particles) / 2.0  # c^2 of a Maxwellian, d = 3
    ieee, fast = _time(_power_sums, q, args.repeats), _time(power_sums_fastmath, q, args.repeats)
    a, b = np.zeros(11), np.zeros(11)
    _power_sums(q, 1.0, a)
    power_sums_fastmath(q, 1.0, b)
    print(f"N = {args.particles}: IEEE (sonine) {ieee * 1e3:.3f} ms, fastmath {fast * 1e3:.3f} ms per snapshot, "
          f"ratio {ieee / fast:.2f}; largest relative difference {np.max(np.abs(a[1:] / b[1:] - 1)):.1e}")


if __name__ == "__main__":
    main()
