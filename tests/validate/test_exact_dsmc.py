"""Validation (opt-in): quick-scale DSMC meets the exact cooling state (issue 8, "DSMC agrees").

At eps = 0.2, 0.5, 0.8 the quick scale of `sonine paper` (N = 1e4, 1000 cpp, 16 replicas,
seed 2006: the same tasks as `make paper`) and the same sweep at N = 1e3 are compared with the
exact a2..a6 of `sonine solve` (default resolution, disk cache).  The O(1/N) offset is measured,
not assumed: Delta(N) = a^DSMC(N) - a^exact, and at N = 1e4 it must equal Delta(1e3) * 1e3 / 1e4
within 3 sigma (both runs' errors), coefficient by coefficient.  That is both the "DSMC agrees
once the offset is allowed for" check and a check that the two offsets scale as 1/N.
The errors are those of the quick scale (issue 12): replica variances pooled over the eps within
0.05 of each value on the paper's 0.01 grid, so each value is swept with its ten neighbours
(33 eps per N).  Three isolated eps would leave a4..a6 with 15 pooled degrees of freedom
(never trusted) and let one rare replica carry the whole spread: seed 2006, eps = 0.5,
replica 8 lies 6.0 sd of the other 15 above their mean in a2.  Every a2..a6 at every eps
must have a trusted error and be compared.  About 6 minutes on 2 cores.

The second test is the two-N check of issue 8's validation tier at eps = 0.3: DSMC at N = 1e4
and 1e5 with sigma(a2) ~ 2e-5 each, the offsets against the exact a2 scaling as 1/N.
"""

import math

import numpy as np
import pytest

import sonine
from sonine.paper import SCALES
from sonine.report.compute import reliable
from sonine.sweep import open_store, run_sweep
from sonine.cache import solve_cached

EPS = (0.2, 0.5, 0.8)
#: each eps with the neighbours its quick-scale error is pooled over (|eps' - eps| <= 0.05, step 0.01)
GRID = sorted({round(e + 0.01 * j, 2) for e in EPS for j in range(-5, 6)})


@pytest.mark.validate
def test_quick_scale_dsmc_meets_the_exact_solution_with_its_measured_offset(tmp_path):
    q = SCALES["quick"]
    exact = {round(s.eps, 6): s for s in solve_cached(list(EPS), 3)}
    assert all(s.converged for s in exact.values())
    big, small = q.particles, q.particles // 10
    tables = {}
    for n in (big, small):
        store = tmp_path / f"n{n}.sqlite"
        run_sweep(GRID, 3, n, q.collisions_per_particle, q.replicas, q.seed, store, quiet=True)
        with open_store(store, mode="r") as db:
            tables[n] = {round(r["eps"], 6): r for r in db.aggregate()}
    compared = 0
    for e in EPS:
        rb, rs = tables[big][e], tables[small][e]
        for p in range(2, 7):
            key = f"a{p}"
            assert reliable([rb], key)[0] and reliable([rs], key)[0], (e, key)
            d_big = rb[key] - exact[e].a(p)
            d_small = rs[key] - exact[e].a(p)
            offset = d_small * small / big  # the offset measured at N = 1e3, scaled by 1/N to 1e4
            sigma = math.hypot(rb[f"{key}_err"], rs[f"{key}_err"] * small / big)
            print(f"eps={e} {key}: DSMC(1e4) - exact = {d_big:.3e} +- {rb[f'{key}_err']:.1e}, "
                  f"DSMC(1e3) - exact = {d_small:.3e} +- {rs[f'{key}_err']:.1e}, z = {(d_big - offset) / sigma:.2f}")
            assert abs(d_big - offset) <= 3 * sigma, (e, key)
            compared += 1
    assert compared == 5 * len(EPS)


@pytest.mark.validate
def test_a2_offset_against_the_exact_solution_scales_as_one_over_n():
    """DSMC at N = 1e4 and 1e5 (eps = 0.3, d = 3) against the exact a2: Delta(N) = B2 / N.

    Both N get the same statistical weight, N x cpp x R = 32 x 2.8e8 particle-cpp (32 replicas,
    cpp = 2.8e8 / N, default warm-up of 100 cpp), sized from a run with 4e8 (per-run sd(a2) x
    sqrt(N cpp) = 1.94 at N = 1e4 and 1.98 at 1e5) for sigma(a2) ~ 2.1e-5 at both N: with
    B2 ~ -1.44, Delta(1e4) - Delta(1e5) ~ -1.3e-4 is then ~4.4 sigma of the difference
    (measured: sigma = 2.5e-5 and 2.2e-5, Delta(1e4) - Delta(1e5) = -1.60e-4, 4.7 sigma).
    sigma is the replica spread of each run set.  Asserts (a) Delta(1e4) resolved and negative,
    (b) N Delta(N) equal at both N within 3 sigma (the 1/N law), (c) Delta(1e4) != Delta(1e5) by
    at least 3 sigma (the test can tell 1/N from a constant offset).
    About 4.6e9 collisions: 10.8 CPU minutes measured (one process; 12 min wall on a shared
    2-core machine).
    """
    eps, replicas, weight = 0.3, 32, 2.8e8
    (exact,) = solve_cached([eps], 3)
    assert exact.converged
    delta, sigma = {}, {}
    for n in (10_000, 100_000):
        a2 = np.array([sonine.simulate(restitution=eps, dim=3, particles=n, collisions_per_particle=weight / n,
                                       seed=np.random.SeedSequence([8, 3, n, r])).coefficients[2]
                       for r in range(replicas)])
        delta[n] = float(a2.mean() - exact.a(2))
        sigma[n] = float(a2.std(ddof=1) / math.sqrt(replicas))
        print(f"N = {n}: DSMC a2 = {a2.mean():.6f} +- {sigma[n]:.1e} (per-run sd x sqrt(N cpp) = "
              f"{a2.std(ddof=1) * math.sqrt(weight):.2f}), exact a2 = {exact.a(2):.8f} "
              f"(refinement change {exact.refinement_change:.1e}), Delta = {delta[n]:.3e}, "
              f"N Delta = {n * delta[n]:.3f} +- {n * sigma[n]:.3f}")
    n1, n2 = 10_000, 100_000
    assert exact.refinement_change < 0.01 * min(sigma.values())  # the exact value carries no error here
    law = n1 * delta[n1] - n2 * delta[n2]
    law_sigma = math.hypot(n1 * sigma[n1], n2 * sigma[n2])
    step = delta[n1] - delta[n2]
    step_sigma = math.hypot(sigma[n1], sigma[n2])
    b2 = (n1 * delta[n1] / (n1 * sigma[n1]) ** 2 + n2 * delta[n2] / (n2 * sigma[n2]) ** 2) / (
        1 / (n1 * sigma[n1]) ** 2 + 1 / (n2 * sigma[n2]) ** 2)
    b2_err = 1 / math.sqrt(1 / (n1 * sigma[n1]) ** 2 + 1 / (n2 * sigma[n2]) ** 2)
    print(f"(a) Delta(1e4) / sigma = {delta[n1] / sigma[n1]:.2f}; (b) N1 Delta1 - N2 Delta2 = {law:.3f} +- "
          f"{law_sigma:.3f} (z = {law / law_sigma:.2f}); (c) Delta1 - Delta2 = {step:.3e} +- {step_sigma:.1e} "
          f"(z = {step / step_sigma:.2f}); B2 = {b2:.3f} +- {b2_err:.3f} (weighted mean of N Delta)")
    assert delta[n1] < -3 * sigma[n1]
    assert abs(law) <= 3 * law_sigma
    assert abs(step) >= 3 * step_sigma
