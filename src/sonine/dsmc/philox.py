r"""Counter-based random numbers of the ``parallel`` and ``cuda`` backends: Philox4x64-10, and the
numbers of proposal k of the chain as a pure function of the run's key and k.

The words and the counters they come from are listed in :mod:`sonine.dsmc.kernels_parallel`
("Counter-based proposals").  Every function here is a pure function of its
arguments (no state, no I/O), jitted for the CPU and retargeted to the GPU by
:func:`sonine.dsmc.kernels_cuda.device_function`.
"""

from __future__ import annotations

import math

import numpy as np

from sonine._jit import njit
from sonine.dsmc.kernels import _mulhilo, _pair_word
from sonine.dsmc.rng import to_unit

__all__ = ["block", "direction", "philox4x64", "proposal_pair", "sphere_words"]

# Philox4x64: the round multipliers and the Weyl increments of the key (Salmon et al. 2011)
_M0, _M1 = np.uint64(0xD2E7470EE14C6C93), np.uint64(0xCA5A826395121157)
_W0, _W1 = np.uint64(0x9E3779B97F4A7C15), np.uint64(0xBB67AE8584CAA73B)
# the 32-bit halves of a word as coordinates of a Marsaglia try
_S32, _MASK32, _INV32 = np.uint64(32), np.uint64(0xFFFFFFFF), 1.0 / 4294967296.0
@njit(inline="always")
def philox4x64(c0, c1, c2, c3, k0, k1):
    """Philox4x64-10 (Salmon et al., SC'11): the four output words of counter (c0, c1, c2, c3) under
    key (k0, k1), all uint64.  Round: (hi0, lo0) = M0 c0, (hi1, lo1) = M1 c2 (128-bit products),
    c <- (hi1 ^ c1 ^ k0, lo1, hi0 ^ c3 ^ k1, lo0); the key is bumped by the Weyl constants
    (W0, W1) between rounds."""
    for _ in range(10):
        hi0, lo0 = _mulhilo(_M0, c0)
        hi1, lo1 = _mulhilo(_M1, c2)
        c0, c1, c2, c3 = hi1 ^ c1 ^ k0, lo1, hi0 ^ c3 ^ k1, lo0
        k0 += _W0
        k1 += _W1
    return c0, c1, c2, c3


@njit(inline="always")
def block(rng, c0, c1):
    """The four words of counter (c0, c1, rng[2], rng[3]) under the key (rng[0], rng[1])."""
    return philox4x64(np.uint64(c0), np.uint64(c1), rng[2], rng[3], rng[0], rng[1])


@njit(inline="always")
def proposal_pair(rng, k, nu, nm1):
    """(i, j, u) of proposal k: a uniform ordered pair i != j of N = ``nu`` particles, u in [0, 1)."""
    words = block(rng, k >> 2, 0)
    return _pair_word(words[k & 3], nu, nm1)


@njit(inline="always")
def _disk_try(w):
    """A Marsaglia try from the two 32-bit halves of w: (x, y, x^2 + y^2), x, y uniform on (-1, 1)."""
    x = 2.0 * (np.float64(w >> _S32) + 0.5) * _INV32 - 1.0
    y = 2.0 * (np.float64(w & _MASK32) + 0.5) * _INV32 - 1.0
    return x, y, x * x + y * y


@njit(inline="always")
def sphere_words(rng, k):
    """(x, y, q): proposal k's point of the unit disk (Marsaglia 1972; its sphere point is
    (2 sqrt(1-q) x, 2 sqrt(1-q) y, 1 - 2q)): the first try inside, over the words of the blocks
    (k, 1), (k, 2), ...  The four tries of a block are written out: a loop over the block's
    tuple compiled to twice the time."""
    t = 1
    while True:
        w0, w1, w2, w3 = block(rng, k, t)
        x, y, q = _disk_try(w0)
        if q < 1.0:
            return x, y, q
        x, y, q = _disk_try(w1)
        if q < 1.0:
            return x, y, q
        x, y, q = _disk_try(w2)
        if q < 1.0:
            return x, y, q
        x, y, q = _disk_try(w3)
        if q < 1.0:
            return x, y, q
        t += 1


@njit(inline="always")
def direction(v, i, j, g2, rng, k, e):
    """Proposal k's collision direction from the exact law p(e) ~ Theta(g.e) |g.e|, written into e;
    returns g.e (> 0; 0 for a grazing point, weight 0).

    d = 3: sigma uniform on the sphere, h = |g| sigma - g = -2 (g.e) e, so e = -h/|h|, g.e = |h|/2;
    d = 2: e = cos(t) g^ + sin(t) g^perp with s = sin(t) uniform on (-1, 1), g.e = cos(t) |g|."""
    g = math.sqrt(g2)
    gx = v[i, 0] - v[j, 0]
    gy = v[i, 1] - v[j, 1]
    if v.shape[1] == 3:
        x, y, q = sphere_words(rng, k)
        f = 2.0 * math.sqrt(1.0 - q) * g
        hx = f * x - gx
        hy = f * y - gy
        hz = g * (1.0 - 2.0 * q) - (v[i, 2] - v[j, 2])
        hn = math.sqrt(hx * hx + hy * hy + hz * hz)
        if hn == 0.0:
            e[0] = 1.0
            e[1] = 0.0
            e[2] = 0.0
            return 0.0
        inv = -1.0 / hn
        e[0] = hx * inv
        e[1] = hy * inv
        e[2] = hz * inv
        return 0.5 * hn
    w, _, _, _ = block(rng, k, 1)
    s = 2.0 * to_unit(w) - 1.0
    c = math.sqrt(1.0 - s * s)
    inv = 1.0 / g
    e[0] = (c * gx - s * gy) * inv
    e[1] = (c * gy + s * gx) * inv
    return c * g
