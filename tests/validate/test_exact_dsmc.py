"""Validation (opt-in): quick-scale DSMC meets the exact cooling state (issue 8, "DSMC agrees").

At eps = 0.2, 0.5, 0.8 the quick scale of `sonine paper` (N = 1e4, 1000 cpp, 16 replicas,
seed 2006: the same tasks as `make paper`) and the same sweep at N = 1e3 are compared with the
exact a2..a6 of `sonine solve` (default resolution, disk cache).  The O(1/N) offset is measured,
not assumed: Delta(N) = a^DSMC(N) - a^exact, and at N = 1e4 it must equal Delta(1e3) * 1e3 / 1e4
within 3 sigma (both runs' replica-spread errors), coefficient by coefficient, wherever both
errors are reliable (the a{k}_reliable marks of issue 12).  That is both the "DSMC agrees once
the offset is allowed for" check and a check that the two offsets scale as 1/N.
A few minutes on 2 cores (most of it the N = 1e4 runs and three exact solves).
"""

import math

import pytest

from sonine.paper import SCALES
from sonine.report.compute import reliable
from sonine.sweep import open_store, run_sweep
from sonine.sweep.hcs_cache import solve_cached

EPS = (0.2, 0.5, 0.8)


@pytest.mark.validate
def test_quick_scale_dsmc_meets_the_exact_solution_with_its_measured_offset(tmp_path):
    q = SCALES["quick"]
    exact = {round(s.eps, 6): s for s in solve_cached(list(EPS), 3)}
    assert all(s.converged for s in exact.values())
    big, small = q.particles, q.particles // 10
    tables = {}
    for n in (big, small):
        store = tmp_path / f"n{n}.sqlite"
        run_sweep(",".join(map(str, EPS)), 3, n, q.collisions_per_particle, q.replicas, q.seed, store, quiet=True)
        with open_store(store, mode="r") as db:
            tables[n] = {round(r["eps"], 6): r for r in db.aggregate()}
    compared = 0
    for e in EPS:
        rb, rs = tables[big][e], tables[small][e]
        for p in range(2, 7):
            key = f"a{p}"
            if not (reliable([rb], key)[0] and reliable([rs], key)[0]):
                continue
            d_big = rb[key] - exact[e].a(p)
            d_small = rs[key] - exact[e].a(p)
            offset = d_small * small / big  # the offset measured at N = 1e3, scaled by 1/N to 1e4
            sigma = math.hypot(rb[f"{key}_err"], rs[f"{key}_err"] * small / big)
            print(f"eps={e} {key}: DSMC(1e4) - exact = {d_big:.3e} +- {rb[f'{key}_err']:.1e}, "
                  f"DSMC(1e3) - exact = {d_small:.3e} +- {rs[f'{key}_err']:.1e}, z = {(d_big - offset) / sigma:.2f}")
            assert abs(d_big - offset) <= 3 * sigma, (e, key)
            compared += 1
    assert compared >= 2 * len(EPS)  # at least a2 and a3 everywhere
