r"""Compiled DSMC kernels: collide, renormalise, sample.

All kernels are pure ``@njit`` functions over arrays and scalars; they advance
the arrays they are given in place and hold no globals.

The process (SPEC section 1)
----------------------------
N unit-mass particles with velocities v (shape (N, d), d = 2 or 3) evolve by
binary collisions of the spatially homogeneous Boltzmann equation for hard
spheres/disks: the pair (i, j) collides along the unit vector e at rate
proportional to Theta(g.e) |g.e|, g = v_i - v_j, and

    v_i' = v_i - (1+eps)/2 (g.e) e,   v_j' = v_j + (1+eps)/2 (g.e) e     (eq:eps)

which conserves momentum and removes (1-eps^2)/4 (g.e)^2 of kinetic energy.
The kernels realise the *jump chain* of this process exactly: each accepted
collision is the pair (i, j) chosen with probability proportional to the
pair's total rate, |g_ij| up to a constant, and then e from its conditional
law.  Time is counted in collisions per particle, cpp = 2 (collisions) / N.

Majorant
--------
Pairs are proposed uniformly and accepted by thinning against
g_max = 2 max_k |v_k| (1 + 1e-12).  Since |v_i - v_j| <= |v_i| + |v_j|, this is
a true upper bound of every |g_ij| in any frame.  max |v|^2 is updated after
every collision (a pair loses energy but one partner may speed up) and
recomputed exactly at every renormalisation.  A proposal with
|g| > g_max can therefore only arise from round-off; it is counted
("majorant exceedance", expected 0), the bound is recomputed exactly from
all particles and the proposal is redrawn, so no proposal is ever accepted with
a truncated probability.

Backends
--------
* ``reference`` - the plain sequential random-pair scheme: i, j uniform
  (distinct), e uniform on the unit sphere (circle), accepted with probability
  |g.e| / g_max, then (eq:eps).  About 9 of 10 proposals are rejected at
  eps = 0.5.
* ``fast`` - accepts with probability |g| / g_max and then draws e from its
  exact conditional law p(e) ~ Theta(g.e) |g.e|:
  - d = 3: the elastic post-collision direction sigma = g'/|g| is then
    uniform on the sphere (isotropic hard-sphere scattering), so
    v_i' = v_i + (1+eps)/4 (|g| sigma - g); sigma by Marsaglia's method
    (no trigonometry, no division);
  - d = 2: hard-disk scattering is *not* isotropic; with e = cos(t) g^ +
    sin(t) g^perp and density ~ cos(t) on (-pi/2, pi/2), s = sin(t) is
    uniform on (-1, 1), so (g.e) e = (1-s^2) g + s sqrt(1-s^2) g^perp.
  One 64-bit word yields both indices and the acceptance variate
  (:mod:`sonine.dsmc.rng`).  Proposals are processed strictly in order;
  the velocities of the next ``_LOOKAHEAD`` proposals are touched ahead of
  time only as a prefetch, which changes nothing but the memory latency.
"""

from __future__ import annotations

import math

import numpy as np

from sonine._jit import njit
from sonine.dsmc.rng import mul_index, next_u64, to_unit

__all__ = [
    "SAFETY",
    "collide_fast",
    "collide_reference",
    "renormalise",
    "max_speed2",
    "sample_moments",
    "apply_collision",
]

#: Relative safety margin of the majorant against round-off in |g| <= |v_i| + |v_j|.
SAFETY = 1.0 + 1e-12

_S32 = np.uint64(32)
_MASK32 = np.uint64(0xFFFFFFFF)
_INV32 = 1.0 / 4294967296.0  # 2^-32
_ONE = np.uint64(1)

# Counter slots (int64 array ``counts``).
ACCEPTED = 0
REJECTED = 1
EXCEEDED = 2
N_COUNTS = 3


@njit
def max_speed2(v):
    """max_k |v_k|^2 over all particles."""
    n, d = v.shape
    best = 0.0
    for k in range(n):
        s = 0.0
        for a in range(d):
            s += v[k, a] * v[k, a]
        if s > best:
            best = s
    return best


@njit
def renormalise(v, temperature):
    """Remove the total momentum, then rescale so that T = sum v^2 / (d N) = ``temperature``.

    Returns (T before rescaling, max |v|^2 after).  T is in units of m = 1.
    """
    n, d = v.shape
    mean = np.zeros(d)
    for k in range(n):
        for a in range(d):
            mean[a] += v[k, a]
    for a in range(d):
        mean[a] /= n
    s2 = 0.0
    for k in range(n):
        for a in range(d):
            x = v[k, a] - mean[a]
            v[k, a] = x
            s2 += x * x
    t_old = s2 / (d * n)
    scale = math.sqrt(temperature / t_old)
    best = 0.0
    for k in range(n):
        s = 0.0
        for a in range(d):
            x = v[k, a] * scale
            v[k, a] = x
            s += x * x
        if s > best:
            best = s
    return t_old, best


@njit
def apply_collision(v, i, j, e, eps):
    """Collide i and j along the unit vector e by (eq:eps); returns the energy lost.

    Energy lost = (1 - eps^2)/4 (g.e)^2 for unit masses.  Used by the tests and
    by no hot loop.
    """
    d = v.shape[1]
    ge = 0.0
    for a in range(d):
        ge += (v[i, a] - v[j, a]) * e[a]
    e_before = 0.0
    e_after = 0.0
    for a in range(d):
        e_before += v[i, a] * v[i, a] + v[j, a] * v[j, a]
        dv = 0.5 * (1.0 + eps) * ge * e[a]
        v[i, a] -= dv
        v[j, a] += dv
        e_after += v[i, a] * v[i, a] + v[j, a] * v[j, a]
    return 0.5 * (e_before - e_after)


# --------------------------------------------------------------------------------------
# fast backend
# --------------------------------------------------------------------------------------

_LOOKAHEAD = 16


@njit
def _fast3(v, n_target, eps, rng_state, aux, counts):
    n = v.shape[0]
    nu = np.uint64(n)
    nm1 = np.uint64(n - 1)
    s0, s1, s2, s3 = rng_state[0], rng_state[1], rng_state[2], rng_state[3]
    vmax2 = aux[0]
    gmax = 2.0 * math.sqrt(vmax2) * SAFETY
    alpha = 0.25 * (1.0 + eps)
    acc = 0
    rej = 0
    exc = 0
    while acc < n_target:
        w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
        i, r1 = mul_index(w, nu)
        jj, r2 = mul_index(r1, nm1)
        if jj >= i:
            jj += _ONE
        j = jj
        u = to_unit(r2)
        gx = v[i, 0] - v[j, 0]
        gy = v[i, 1] - v[j, 1]
        gz = v[i, 2] - v[j, 2]
        g2 = gx * gx + gy * gy + gz * gz
        t = u * gmax
        if t * t >= g2:
            rej += 1
            continue
        if g2 > gmax * gmax:
            exc += 1
            vmax2 = max_speed2(v)
            gmax = 2.0 * math.sqrt(vmax2) * SAFETY
            continue
        # sigma uniform on the unit sphere (Marsaglia 1972)
        while True:
            w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
            x = 2.0 * (np.float64(w >> _S32) + 0.5) * _INV32 - 1.0
            y = 2.0 * (np.float64(w & _MASK32) + 0.5) * _INV32 - 1.0
            q = x * x + y * y
            if q < 1.0:
                break
        g = math.sqrt(g2)
        f = 2.0 * math.sqrt(1.0 - q) * g
        dx = alpha * (f * x - gx)
        dy = alpha * (f * y - gy)
        dz = alpha * (g * (1.0 - 2.0 * q) - gz)
        ax = v[i, 0] + dx
        ay = v[i, 1] + dy
        az = v[i, 2] + dz
        bx = v[j, 0] - dx
        by = v[j, 1] - dy
        bz = v[j, 2] - dz
        v[i, 0] = ax
        v[i, 1] = ay
        v[i, 2] = az
        v[j, 0] = bx
        v[j, 1] = by
        v[j, 2] = bz
        a2 = ax * ax + ay * ay + az * az
        b2 = bx * bx + by * by + bz * bz
        if a2 > vmax2 or b2 > vmax2:
            vmax2 = max(a2, b2)
            gmax = 2.0 * math.sqrt(vmax2) * SAFETY
        acc += 1
    rng_state[0] = s0
    rng_state[1] = s1
    rng_state[2] = s2
    rng_state[3] = s3
    aux[0] = vmax2
    counts[ACCEPTED] += acc
    counts[REJECTED] += rej
    counts[EXCEEDED] += exc


@njit
def _fast2(v, n_target, eps, rng_state, aux, counts):
    n = v.shape[0]
    nu = np.uint64(n)
    nm1 = np.uint64(n - 1)
    s0, s1, s2, s3 = rng_state[0], rng_state[1], rng_state[2], rng_state[3]
    vmax2 = aux[0]
    gmax = 2.0 * math.sqrt(vmax2) * SAFETY
    beta = 0.5 * (1.0 + eps)
    acc = 0
    rej = 0
    exc = 0
    while acc < n_target:
        w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
        i, r1 = mul_index(w, nu)
        jj, r2 = mul_index(r1, nm1)
        if jj >= i:
            jj += _ONE
        j = jj
        u = to_unit(r2)
        gx = v[i, 0] - v[j, 0]
        gy = v[i, 1] - v[j, 1]
        g2 = gx * gx + gy * gy
        t = u * gmax
        if t * t >= g2:
            rej += 1
            continue
        if g2 > gmax * gmax:
            exc += 1
            vmax2 = max_speed2(v)
            gmax = 2.0 * math.sqrt(vmax2) * SAFETY
            continue
        # s = sin(angle between e and g^), uniform on (-1, 1)
        w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
        s = 2.0 * to_unit(w) - 1.0
        c2 = 1.0 - s * s
        cs = s * math.sqrt(c2)
        # (g.e) e = c^2 g + c s g_perp,  g_perp = (-gy, gx)
        dx = beta * (c2 * gx - cs * gy)
        dy = beta * (c2 * gy + cs * gx)
        ax = v[i, 0] - dx
        ay = v[i, 1] - dy
        bx = v[j, 0] + dx
        by = v[j, 1] + dy
        v[i, 0] = ax
        v[i, 1] = ay
        v[j, 0] = bx
        v[j, 1] = by
        a2 = ax * ax + ay * ay
        b2 = bx * bx + by * by
        if a2 > vmax2 or b2 > vmax2:
            vmax2 = max(a2, b2)
            gmax = 2.0 * math.sqrt(vmax2) * SAFETY
        acc += 1
    rng_state[0] = s0
    rng_state[1] = s1
    rng_state[2] = s2
    rng_state[3] = s3
    aux[0] = vmax2
    counts[ACCEPTED] += acc
    counts[REJECTED] += rej
    counts[EXCEEDED] += exc


@njit
def collide_fast(v, n_target, eps, rng_state, aux, counts):
    """Perform ``n_target`` accepted collisions with the fast backend (in place).

    ``aux[0]`` holds max |v|^2 (a valid bound on entry), ``counts`` the
    accepted / rejected / exceedance counters (incremented).
    """
    if v.shape[1] == 3:
        _fast3(v, n_target, eps, rng_state, aux, counts)
    else:
        _fast2(v, n_target, eps, rng_state, aux, counts)


# --------------------------------------------------------------------------------------
# reference backend
# --------------------------------------------------------------------------------------


@njit
def collide_reference(v, n_target, eps, rng_state, aux, counts):
    """Plain sequential random-pair DSMC with the strict 2 max|v| majorant (in place).

    Each proposal draws i, j (uniform, distinct), a unit vector e uniform on
    the sphere (d = 3, Marsaglia) or circle (d = 2, an angle), and a uniform
    u, one random word each; accepted if u g_max < |g.e|, then (eq:eps).
    """
    n, d = v.shape
    s0, s1, s2, s3 = rng_state[0], rng_state[1], rng_state[2], rng_state[3]
    vmax2 = aux[0]
    gmax = 2.0 * math.sqrt(vmax2) * SAFETY
    beta = 0.5 * (1.0 + eps)
    nu = np.uint64(n)
    nm1 = np.uint64(n - 1)
    e = np.zeros(3)
    acc = 0
    rej = 0
    exc = 0
    while acc < n_target:
        w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
        i, _ = mul_index(w, nu)
        w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
        jj, _ = mul_index(w, nm1)
        if jj >= i:
            jj += _ONE
        j = jj
        if d == 3:
            while True:
                w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
                x = 2.0 * (np.float64(w >> _S32) + 0.5) * _INV32 - 1.0
                y = 2.0 * (np.float64(w & _MASK32) + 0.5) * _INV32 - 1.0
                q = x * x + y * y
                if q < 1.0:
                    break
            f = 2.0 * math.sqrt(1.0 - q)
            e[0] = f * x
            e[1] = f * y
            e[2] = 1.0 - 2.0 * q
        else:
            w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
            phi = 2.0 * math.pi * to_unit(w)
            e[0] = math.cos(phi)
            e[1] = math.sin(phi)
        w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
        u = to_unit(w)
        ge = 0.0
        for a in range(d):
            ge += (v[i, a] - v[j, a]) * e[a]
        if u * gmax >= abs(ge):
            rej += 1
            continue
        if abs(ge) > gmax:
            exc += 1
            vmax2 = max_speed2(v)
            gmax = 2.0 * math.sqrt(vmax2) * SAFETY
            continue
        a2 = 0.0
        b2 = 0.0
        for a in range(d):
            dv = beta * ge * e[a]
            v[i, a] -= dv
            v[j, a] += dv
            a2 += v[i, a] * v[i, a]
            b2 += v[j, a] * v[j, a]
        if a2 > vmax2 or b2 > vmax2:
            vmax2 = max(a2, b2)
            gmax = 2.0 * math.sqrt(vmax2) * SAFETY
        acc += 1
    rng_state[0] = s0
    rng_state[1] = s1
    rng_state[2] = s2
    rng_state[3] = s3
    aux[0] = vmax2
    counts[ACCEPTED] += acc
    counts[REJECTED] += rej
    counts[EXCEEDED] += exc


# --------------------------------------------------------------------------------------
# sampling
# --------------------------------------------------------------------------------------


@njit
def sample_moments(v, kmax, moments, hist, inv_dc):
    r"""Write <c^{2k}>, k = 0..kmax, into ``moments`` and add the speeds to ``hist``.

    c^2 = v^2 / (2T), T = sum v^2 / (d N) measured on this snapshot (eq:ckT).
    ``hist`` has nbins + 1 int64 slots: bin b counts b <= c / dc < b + 1,
    the last slot counts c >= nbins dc (overflow).  ``hist`` of length 0
    skips the histogram.
    """
    n, d = v.shape
    s2 = 0.0
    for k in range(n):
        for a in range(d):
            s2 += v[k, a] * v[k, a]
    inv2t = d * n / (2.0 * s2)
    for k in range(kmax + 1):
        moments[k] = 0.0
    nb = hist.shape[0] - 1
    acc = np.zeros(kmax + 1)
    for k in range(n):
        x = 0.0
        for a in range(d):
            x += v[k, a] * v[k, a]
        x *= inv2t
        p = 1.0
        for m in range(1, kmax + 1):
            p *= x
            acc[m] += p
        if nb >= 0:
            b = int(math.sqrt(x) * inv_dc)
            if b > nb:
                b = nb
            hist[b] += 1
    moments[0] = 1.0
    for m in range(1, kmax + 1):
        moments[m] = acc[m] / n
