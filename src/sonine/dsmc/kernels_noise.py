r"""Compiled DSMC kernels of the driven states: exact noise on a physical clock.

All kernels are pure ``@njit`` functions over arrays and scalars, in place, no globals.

The process
-----------
Between its own collisions a particle of a homogeneous gas with the drive
dv = -gamma v dt + xi dW (per component; white noise: gamma = 0) is a Brownian /
Ornstein-Uhlenbeck process with an exact Gaussian transition law.  Each particle is
advanced by that law from the time ``tp[k]`` it was last touched whenever it is touched:
when it is proposed, and at every sync.  There is no time step.  Candidate pairs come at
the times of a Poisson process on the physical clock (exponential gaps); the pair
(i, j) collides at rate beta_d |g| / N (n sigma^(d-1) = 1) and is scattered with the
exact |g.e| law of the cooling state's fast backend.

Majorant
--------
Candidates come at rate LAMBDA = beta_d g_max (N - 1)/2, g_max = 2 max|v| (1 + 1e-12) over
the realised velocities, raised after every noise update and every collision, so it follows
the noise; a candidate is accepted with probability |g| / g_max.  A realised |g| above
g_max (it needs both particles pushed by the noise above the fastest one seen, in
opposite directions) is counted as an exceedance (expected and observed 0).  The cooling
state's two speed classes do not carry over: a class bound needs a margin against the
noise a particle picks up between two touches, and those increments (about 0.3 sqrt(T)
per touch in d = 3 at eps = 0.5, with an exponential tail since the time between
touches is exponential) would need a margin that flags most particles.  Each candidate
advances both particles (2 d normals): about 70 % of the run time.

Speed devices (the law is unchanged by each)
--------------------------------------------
* Candidates (i, j, u from one word, an Exp(1) gap from another) are drawn LOOKAHEAD
  candidates before use into a ring and their rows prefetched (N >= PREFETCH_MIN); the
  logarithm of the gap is then off the loop's dependency chain.  The words are i.i.d. and
  nothing depends on a candidate before it is used; the ring's unused candidates are
  discarded at the end of a call.
* Standard normals by the exact ziggurat (about 1.03 words each), ZBUF at a time into a
  buffer (:func:`fill_normals`: a branch-free first pass, the 1.2 % of slots that need the
  wedge or the tail completed in a second); unused normals are discarded at the end of a call.
* The collision frequency's <|g|> from neighbouring rows (:func:`mean_adjacent_speed`),
  read in memory order.
"""

from __future__ import annotations

import math

import numpy as np

from sonine._jit import njit
from sonine.dsmc.kernels import (
    LOOKAHEAD,
    PREFETCH_MIN,
    SAFETY,
    AUX_INV_DC,
    AUX_VMAX2,
    _histogram,
    _pair_word,
    _prefetch_row,
    normalise_power_sums,
    tally,
)
from sonine.dsmc.rules import smooth_scatter as scatter
from sonine.dsmc.rng import next_u64, save_state, to_unit

__all__ = [
    "CLOCK_BETA",
    "CLOCK_GAMMA",
    "CLOCK_T",
    "CLOCK_XI2",
    "N_CLOCK",
    "close_noise_interval",
    "collide_noise",
    "fill_normals",
    "mean_adjacent_speed",
    "run_noise_intervals",
    "shift_and_sample",
    "sync_noise",
    "ziggurat_tables",
]

#: Slots of the float state ``clock``: physical time, noise parameters, beta_d.
CLOCK_T = 0
CLOCK_GAMMA = 1
CLOCK_XI2 = 2
CLOCK_BETA = 3
N_CLOCK = 4

_LMASK = LOOKAHEAD - 1

#: Layers of the normal ziggurat (Doornik's ZIGNOR form of Marsaglia & Tsang 2000).
ZIG_LAYERS = 128
_ZIG_R = 3.442619855899
_ZIG_V = 9.91256303526217e-3
_ZIG_MASK = np.uint64(ZIG_LAYERS - 1)


def ziggurat_tables() -> np.ndarray:
    """The ziggurat's layer edges x_0..x_128 and ratios x_{i+1}/x_i, shape (2, 129) (exact normal law)."""
    c = ZIG_LAYERS
    x = np.zeros(c + 1)
    f = math.exp(-0.5 * _ZIG_R * _ZIG_R)
    x[0] = _ZIG_V / f
    x[1] = _ZIG_R
    for i in range(2, c):
        x[i] = math.sqrt(-2.0 * math.log(_ZIG_V / x[i - 1] + f))
        f = math.exp(-0.5 * x[i] * x[i])
    ratio = np.zeros(c + 1)
    ratio[:c] = x[1:] / x[:c]
    return np.stack([x, ratio])


@njit
def _ziggurat(w, zig, s0, s1, s2, s3):
    """One standard normal by the ziggurat, starting from the word ``w``; returns it and the rng.

    The word gives the layer (its low 7 bits) and the abscissa (its top 53 bits); the
    rectangle, the wedges and the tail (Marsaglia 1964) are sampled exactly; a rejected
    wedge point starts again with a fresh word (about 1.03 words per normal in all).
    """
    while True:
        i = np.int64(w & _ZIG_MASK)
        u = 2.0 * to_unit(w) - 1.0
        if abs(u) < zig[1, i]:
            return u * zig[0, i], s0, s1, s2, s3
        if i == 0:
            while True:  # the tail beyond R
                w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
                w2, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
                x = -math.log(1.0 - to_unit(w)) / _ZIG_R
                y = -math.log(1.0 - to_unit(w2))
                if y + y >= x * x:
                    break
            return (_ZIG_R + x) if u >= 0.0 else -(_ZIG_R + x), s0, s1, s2, s3
        x = u * zig[0, i]
        f0 = math.exp(-0.5 * (zig[0, i] * zig[0, i] - x * x))
        f1 = math.exp(-0.5 * (zig[0, i + 1] * zig[0, i + 1] - x * x))
        w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
        if f1 + to_unit(w) * (f0 - f1) < 1.0:
            return x, s0, s1, s2, s3
        w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)


@njit(inline="always")
def _noise_law(dt, gamma, xi2):
    """(decay, sigma) of the exact transition over dt: v -> decay v + sigma N(0, 1) per component.

    White noise (gamma = 0): decay 1, sigma^2 = xi2 dt; Ornstein-Uhlenbeck: decay exp(-gamma dt),
    sigma^2 = xi2 (1 - exp(-2 gamma dt)) / (2 gamma) = -xi2 m (2 + m) / (2 gamma) with
    m = expm1(-gamma dt) (one transcendental, no cancellation at small gamma dt).
    """
    if gamma == 0.0:
        return 1.0, math.sqrt(xi2 * dt)
    m = math.expm1(-gamma * dt)
    return 1.0 + m, math.sqrt(-xi2 * m * (2.0 + m) / (2.0 * gamma))


#: Standard normals drawn per refill of the normal buffer.
ZBUF = 2048


@njit
def fill_normals(zbuf, zig, slow_k, slow_w, s0, s1, s2, s3):
    """Fill ``zbuf`` with independent standard normals by the exact ziggurat; returns the rng.

    Every slot takes one word and the rectangle test of its layer in a first, branch-free pass
    (about 98.8 % pass); the slots that fail (listed in the scratch ``slow_k``, their words in
    ``slow_w``, both of the length of ``zbuf``) complete the ziggurat with the same word in a
    second pass (:func:`_ziggurat`).  Each slot is one ziggurat draw from its own words, so
    the slots are i.i.d. N(0, 1).
    """
    m = zbuf.shape[0]
    nb = 0
    for k in range(m):
        w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
        i = np.int64(w & _ZIG_MASK)
        u = 2.0 * to_unit(w) - 1.0
        zbuf[k] = u * zig[0, i]
        slow_k[nb] = k
        slow_w[nb] = w
        nb += np.int64(abs(u) >= zig[1, i])
    for b in range(nb):
        z, s0, s1, s2, s3 = _ziggurat(slow_w[b], zig, s0, s1, s2, s3)
        zbuf[slow_k[b]] = z
    return s0, s1, s2, s3


@njit
def _advance_particle(w, k, t, gamma, xi2, three, zbuf, pos):
    """Advance particle k (row k of ``w``: v, last time) to t >= w[k, 3] by the exact noise law,
    with the normals zbuf[pos:pos + d].  Returns |v_k|^2."""
    decay, sigma = _noise_law(t - w[k, 3], gamma, xi2)
    w[k, 3] = t
    x = decay * w[k, 0] + sigma * zbuf[pos]
    y = decay * w[k, 1] + sigma * zbuf[pos + 1]
    w[k, 0] = x
    w[k, 1] = y
    if three:
        z = decay * w[k, 2] + sigma * zbuf[pos + 2]
        w[k, 2] = z
        return x * x + y * y + z * z
    return x * x + y * y


@njit(inline="always")
def _candidate(s0, s1, s2, s3, nu, nm1):
    """A stream-1 candidate: (i, j, u) from one word (:func:`sonine.dsmc.kernels._pair_word`) and an
    Exp(1) gap from a second word; returns (i, j, u, e, rng)."""
    x, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
    i, j, u = _pair_word(x, nu, nm1)
    x, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
    return i, j, u, -math.log(1.0 - to_unit(x)), s0, s1, s2, s3


@njit
def collide_noise(w, d, t_end, params, clock, rng_state, aux, counts, zig):
    """Candidate pairs on the physical clock up to ``t_end``, with exact noise (in place).

    ``w`` (N, 4): row k holds v_k (columns 0..d-1) and, in column 3, the time particle k was
    last advanced (one cache line per particle); ``clock``: [t, gamma, xi2, beta_d];
    ``aux[AUX_VMAX2]``: max |v|^2 over the realised velocities (updated); ``params``: the collision
    model's parameters for its rule ``scatter`` (:mod:`sonine.dsmc.rules`); ``zig``:
    :func:`ziggurat_tables`.  The candidate that would fall beyond ``t_end`` is dropped
    (memorylessness: the next call redraws it).  See the module notes.
    """
    n = w.shape[0]
    three = d == 3
    s0, s1, s2, s3 = rng_state[0], rng_state[1], rng_state[2], rng_state[3]
    t = clock[CLOCK_T]
    gamma = clock[CLOCK_GAMMA]
    xi2 = clock[CLOCK_XI2]
    rate = clock[CLOCK_BETA] * 0.5 * (n - 1.0)  # LAMBDA / g_max
    vmax2 = aux[AUX_VMAX2]
    gmax = 2.0 * math.sqrt(vmax2) * SAFETY
    inv_lam = 1.0 / (rate * gmax)
    nu = np.uint64(n)
    nm1 = np.uint64(n - 1)
    prefetch = n >= PREFETCH_MIN
    ri = np.empty(LOOKAHEAD, np.int64)
    rj = np.empty(LOOKAHEAD, np.int64)
    ru = np.empty(LOOKAHEAD, np.float64)
    re = np.empty(LOOKAHEAD, np.float64)
    for k in range(LOOKAHEAD if prefetch else 0):
        ri[k], rj[k], ru[k], re[k], s0, s1, s2, s3 = _candidate(s0, s1, s2, s3, nu, nm1)
        _prefetch_row(w, ri[k])
        _prefetch_row(w, rj[k])
    zbuf = np.empty(ZBUF)
    slow_k = np.empty(ZBUF, np.int64)
    slow_w = np.empty(ZBUF, np.uint64)
    pos = ZBUF  # empty: filled before the first use; unused normals are discarded at the end
    head = 0
    acc = 0
    rej = 0
    exc = 0
    while True:
        if prefetch:
            # the oldest candidate of the look-ahead ring; a fresh one replaces it
            i = ri[head]
            j = rj[head]
            u = ru[head]
            e = re[head]
            ri[head], rj[head], ru[head], re[head], s0, s1, s2, s3 = _candidate(s0, s1, s2, s3, nu, nm1)
            _prefetch_row(w, ri[head])
            _prefetch_row(w, rj[head])
            head = (head + 1) & _LMASK
        else:
            i, j, u, e, s0, s1, s2, s3 = _candidate(s0, s1, s2, s3, nu, nm1)
        t_next = t + e * inv_lam
        if t_next >= t_end:
            break
        t = t_next
        if pos + 6 > ZBUF:
            s0, s1, s2, s3 = fill_normals(zbuf, zig, slow_k, slow_w, s0, s1, s2, s3)
            pos = 0
        vi2 = _advance_particle(w, i, t, gamma, xi2, three, zbuf, pos)
        vj2 = _advance_particle(w, j, t, gamma, xi2, three, zbuf, pos + d)
        pos += 2 * d
        gx = w[i, 0] - w[j, 0]
        gy = w[i, 1] - w[j, 1]
        gz = w[i, 2] - w[j, 2] if three else 0.0
        g2 = gx * gx + gy * gy + gz * gz  # + 0 in d = 2: the same bits as the sum of two squares
        if u * u * gmax * gmax >= g2:
            rej += 1
        else:
            if g2 > gmax * gmax:
                exc += 1  # a realised |g| above the majorant: counted (expected 0)
            vi2, vj2, s0, s1, s2, s3 = scatter(w, i, j, g2, gx, gy, gz, params, three, s0, s1, s2, s3)
            acc += 1
        if vi2 > vmax2 or vj2 > vmax2:
            # the majorant follows every update, noise and collision
            vmax2 = max(vi2, vj2)
            gmax = 2.0 * math.sqrt(vmax2) * SAFETY
            inv_lam = 1.0 / (rate * gmax)
    clock[CLOCK_T] = t
    save_state(rng_state, s0, s1, s2, s3)
    aux[AUX_VMAX2] = vmax2
    tally(counts, acc, rej, exc)


@njit
def sync_noise(w, d, t, clock, rng_state, zig):
    """Advance every particle (rows of ``w``, see :func:`collide_noise`) to time ``t`` by the exact
    noise law; the clock is set to ``t``."""
    n = w.shape[0]
    three = d == 3
    s0, s1, s2, s3 = rng_state[0], rng_state[1], rng_state[2], rng_state[3]
    gamma = clock[CLOCK_GAMMA]
    xi2 = clock[CLOCK_XI2]
    zbuf = np.empty(ZBUF)
    slow_k = np.empty(ZBUF, np.int64)
    slow_w = np.empty(ZBUF, np.uint64)
    pos = ZBUF
    for k in range(n):
        if pos + 3 > ZBUF:
            s0, s1, s2, s3 = fill_normals(zbuf, zig, slow_k, slow_w, s0, s1, s2, s3)
            pos = 0
        _advance_particle(w, k, t, gamma, xi2, three, zbuf, pos)
        pos += d
    clock[CLOCK_T] = t
    save_state(rng_state, s0, s1, s2, s3)


@njit
def mean_adjacent_speed(w, d):
    """Mean |v_k - v_{k+1}| over the N - 1 pairs of neighbouring rows (velocity columns 0..d-1).

    The labels are exchangeable (i.i.d. initial velocities, a dynamics symmetric in the
    particles), so every pair k != l has the same law of |v_k - v_l| and this is an unbiased
    estimate of <|g|>, read in memory order.
    """
    n = w.shape[0]
    total = 0.0
    for k in range(n - 1):
        g2 = 0.0
        for a in range(d):
            g2 += (w[k, a] - w[k + 1, a]) ** 2
        total += math.sqrt(g2)
    return total / max(n - 1, 1)


@njit
def shift_and_sample(w, d, moments, hist, inv_dc, scratch):
    r"""Remove the total momentum (no rescaling) and, with ``moments`` of length 11, sample.

    Velocities are columns 0..d-1 of ``w``.  <c^{2k}>, k = 0..10, of the peculiar
    velocities, c^2 = v^2/(2T), T = sum v^2/(d N) of this state (eq:ckT), and the speed
    histogram as :func:`sonine.dsmc.kernels.renormalise_classify` does.  Returns (T, max |v|^2).
    Subtracting the mean velocity leaves the driven dynamics of the peculiar velocities
    unchanged (the noise is additive, the friction linear).
    """
    n = w.shape[0]
    mean = np.zeros(3)
    for k in range(n):
        for a in range(d):
            mean[a] += w[k, a]
    mean /= n
    best = 0.0
    total = 0.0
    for k in range(n):
        q = 0.0
        for a in range(d):
            x = w[k, a] - mean[a]
            w[k, a] = x
            q += x * x
        scratch[k] = q
        total += q
        best = max(best, q)
    t_now = total / (d * n)
    if moments.shape[0] == 11:
        if hist.shape[0] > 0:
            _histogram(scratch[:n], 0.5 / t_now, inv_dc, hist)
        normalise_power_sums(scratch[:n], d, moments)
    return t_now, best


@njit
def close_noise_interval(w, d, k, sample, moments_out, hist_out, hist_row, aux, scratch, temps):
    """The end of interval k of a driven run, every particle synced to its end time: the momentum
    removed, with ``sample`` snapshot k taken (:func:`shift_and_sample`), temps[k] = T, and the bound
    of max|v|^2 in ``aux`` made exact."""
    if sample:
        t_now, vmax2 = shift_and_sample(w, d, moments_out[k], hist_out[hist_row[k]], aux[AUX_INV_DC], scratch)
    else:
        t_now, vmax2 = shift_and_sample(w, d, np.zeros(0), np.zeros(0, np.int64), aux[AUX_INV_DC], scratch)
    temps[k] = t_now
    aux[AUX_VMAX2] = vmax2


@njit
def run_noise_intervals(w, d, t_ends, params, clock, rng_state, aux, counts, scratch, moments_out, hist_out,
                        hist_row, temps, sample, zig):
    """Advance to each time of ``t_ends`` in turn: candidates with exact noise, sync every particle,
    remove the momentum and (with ``sample``) take a snapshot; ``temps[k]`` gets T at time k.

    The driven counterpart of :func:`sonine.dsmc.kernels.fast_intervals`.
    """
    for k in range(t_ends.shape[0]):
        collide_noise(w, d, t_ends[k], params, clock, rng_state, aux, counts, zig)
        sync_noise(w, d, t_ends[k], clock, rng_state, zig)
        close_noise_interval(w, d, k, sample, moments_out, hist_out, hist_row, aux, scratch, temps)
