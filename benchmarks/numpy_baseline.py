"""A plain vectorised-numpy DSMC of the homogeneous cooling state: a SPEED BASELINE ONLY.

This is how a typical user writes DSMC in numpy: each step shuffles the
particles into N/2 disjoint pairs, draws one random unit vector e per pair,
and accepts each pair with probability |g.e| / (2 max|v|) (the same strict
majorant as the reference backend), all vectorised; the temperature is
renormalised after about every collision per particle.  The disjoint-pair
scheme is biased - within a step a particle collides at most once, so the
pair choice is not proportional to |g.e| over all pairs - so its results are
not used anywhere; ``sonine bench`` only times it against the compiled engine.
"""

from __future__ import annotations

import time

import numpy as np

__all__ = ["numpy_dsmc", "time_numpy_baseline"]


def numpy_dsmc(v: np.ndarray, eps: float, collisions: int, rng: np.random.Generator) -> tuple[int, int]:
    """Advance ``v`` (N, d) in place by at least ``collisions`` accepted collisions.

    Returns (accepted, proposed).  Momentum removed and T set to 1 after every
    N/2 accepted collisions (about one per particle).
    """
    n, d = v.shape
    half = n // 2
    accepted = 0
    proposed = 0
    since_renorm = 0
    gmax = 2.0 * np.sqrt(np.max(np.sum(v * v, axis=1)))
    while accepted < collisions:
        perm = rng.permutation(n)
        i, j = perm[:half], perm[half:2 * half]
        g = v[i] - v[j]
        e = rng.standard_normal((half, d))
        e /= np.linalg.norm(e, axis=1, keepdims=True)
        ge = np.einsum("ij,ij->i", g, e)
        hit = rng.random(half) * gmax < np.abs(ge)
        dv = 0.5 * (1.0 + eps) * ge[hit, None] * e[hit]
        v[i[hit]] -= dv
        v[j[hit]] += dv
        n_hit = int(hit.sum())
        accepted += n_hit
        since_renorm += n_hit
        proposed += half
        gmax = max(gmax, 2.0 * np.sqrt(np.max(np.sum(v[i[hit]] ** 2, axis=1), initial=0.0)),
                   2.0 * np.sqrt(np.max(np.sum(v[j[hit]] ** 2, axis=1), initial=0.0)))
        if since_renorm >= half:
            v -= v.mean(axis=0)
            v *= np.sqrt(d * n / np.sum(v * v))
            gmax = 2.0 * np.sqrt(np.max(np.sum(v * v, axis=1)))
            since_renorm = 0
    return accepted, proposed


def time_numpy_baseline(dim: int, particles: int, eps: float, seconds: float = 1.0, seed: int = 0) -> dict:
    """Accepted collisions per second of :func:`numpy_dsmc` over about ``seconds`` of work.

    Rates per wall-clock second and per CPU second of this process.
    """
    rng = np.random.default_rng(seed)
    v = rng.standard_normal((particles, dim))
    numpy_dsmc(v, eps, particles, rng)  # warm-up: about 2 cpp
    accepted = proposed = 0
    t0 = time.perf_counter()
    c0 = time.process_time()
    chunk = max(particles // 2, 1)
    while time.perf_counter() - t0 < seconds:
        a, p = numpy_dsmc(v, eps, chunk, rng)
        accepted += a
        proposed += p
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    return {
        "collisions_per_second": accepted / wall,
        "collisions_per_cpu_second": accepted / cpu,
        "acceptance_fraction": accepted / proposed,
        "accepted_collisions": accepted,
        "wall_seconds": wall,
        "cpu_seconds": cpu,
    }
