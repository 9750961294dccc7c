"""A plain vectorised-numpy DSMC of the homogeneous cooling state: a SPEED BASELINE ONLY.

This is how a typical user writes DSMC in numpy: each step shuffles the
particles into N/2 disjoint pairs, draws one random unit vector e per pair,
and accepts each pair with probability |g.e| / max_pairs |g.e| (the maximum
over the pairs of this step, not a true bound), all vectorised.  The scheme is
biased - a particle collides at most once per step and the majorant is the
in-step maximum - so its results are not used anywhere; ``sonine bench``
only times it against the compiled engine.
"""

from __future__ import annotations

import time

import numpy as np

__all__ = ["numpy_dsmc", "time_numpy_baseline"]


def numpy_dsmc(v: np.ndarray, eps: float, collisions: int, rng: np.random.Generator) -> tuple[int, int]:
    """Advance ``v`` (N, d) in place by at least ``collisions`` accepted collisions.

    Returns (accepted, proposed).  Temperature renormalised to 1 after every step.
    """
    n, d = v.shape
    half = n // 2
    accepted = 0
    proposed = 0
    while accepted < collisions:
        perm = rng.permutation(n)
        i, j = perm[:half], perm[half:2 * half]
        g = v[i] - v[j]
        e = rng.standard_normal((half, d))
        e /= np.linalg.norm(e, axis=1, keepdims=True)
        ge = np.einsum("ij,ij->i", g, e)
        gmax = np.abs(ge).max()
        hit = rng.random(half) * gmax < np.abs(ge)
        dv = 0.5 * (1.0 + eps) * ge[hit, None] * e[hit]
        v[i[hit]] -= dv
        v[j[hit]] += dv
        accepted += int(hit.sum())
        proposed += half
        v -= v.mean(axis=0)
        v *= np.sqrt(d * n / np.sum(v * v))
    return accepted, proposed


def time_numpy_baseline(dim: int, particles: int, eps: float, seconds: float = 1.0, seed: int = 0) -> dict:
    """Accepted collisions per second of :func:`numpy_dsmc` over about ``seconds`` of work."""
    rng = np.random.default_rng(seed)
    v = rng.standard_normal((particles, dim))
    numpy_dsmc(v, eps, particles, rng)  # warm-up: one cpp-ish
    accepted = proposed = 0
    t0 = time.perf_counter()
    chunk = max(particles // 2, 1)
    while time.perf_counter() - t0 < seconds:
        a, p = numpy_dsmc(v, eps, chunk, rng)
        accepted += a
        proposed += p
    wall = time.perf_counter() - t0
    return {
        "collisions_per_second": accepted / wall,
        "acceptance_fraction": accepted / proposed,
        "accepted_collisions": accepted,
        "wall_seconds": wall,
    }
