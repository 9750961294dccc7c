r"""Compiled kernels of the ``parallel`` backend's driven states: exact noise on a physical clock,
counter-based, the same bits for every thread count.

The process is that of :mod:`sonine.dsmc.kernels_noise` (the drive dv = -gamma v dt + xi dW per
component between collisions, its exact Gaussian transition applied to a particle whenever it is
touched; candidate pairs at the times of a Poisson process of rate beta_d G (N - 1) / 2, the pair
(i, j) accepted with probability |g| / G, so that it collides at rate beta_d |g| / N); the
candidates are the proposals of :mod:`sonine.dsmc.kernels_parallel`, in its batches, with its
majorant, its cut at a raise and its rounds.  Time unit and noise parameters: :mod:`sonine.dsmc.drive`.

Counter-based candidates
------------------------
Candidate k (k = 0, 1, ... over the run) takes its numbers from Philox4x64-10 under the run's key,
as a proposal of the cooling chain does (:mod:`sonine.dsmc.kernels_parallel`):

* the pair and the acceptance variate u: word k mod 4 of the block of counter (floor(k/4), 0);
* its Exp(1) waiting time: word k mod 4 of the block (floor(k/4), EXP_STREAM);
* the noise of its two particles, 2 d standard normals (the first d for i): ziggurat draws
  (:func:`sonine.dsmc.kernels_noise.ziggurat_tables`), one from each word of the blocks
  (k, NORMAL_STREAM), (k, NORMAL_STREAM + 1); the 1.2 % of draws that need the wedge or the tail
  go on with xoshiro256++ words seeded by the block (k, NORMAL_STREAM + 2 + r), r the draw's place;
* the collision direction: the blocks (k, 1), (k, 2), ... as in the cooling chain.

The sync at the end of interval s (s = 0, 1, ... over the run, ``istate[SYNCS]``) advances
particle p with the normals of block (p, SYNC_STREAM + 2 s), its slow draws seeded by
(4 p + r, SYNC_STREAM + 2 s + 1).  Every number is thus a pure function of (key, k) or (key, s, p).

The chain
---------
A batch starts at time t0 with G = 2 sqrt(vmax2) SAFETY (1 + MARGIN) (vmax2 the largest realised
|v|^2) and holds up to B candidates, candidate b at time t_b = t_(b-1) + E_b / (beta_d G (N - 1)/2)
(the sum taken in index order).  The first candidate at or past the interval's end time is consumed
and not processed (memorylessness: the next interval's first waiting time is a fresh one), and ends
the interval.  A processed candidate advances both its particles from their last times to t_b by
the noise law (every candidate changes the state, accepted or not), then is accepted if
(u G)^2 < |g|^2 and collides by the model's rule ``along``; the larger of its particles' new |v|^2
(after the noise, and after the collision when there is one) raises vmax2.  The batch is cut after
the first candidate whose new |v|^2 has 2 |v| SAFETY > G (a raise, ``istate[RAISES]``): the next
batch starts at that candidate's time with the raised G.  G is therefore a function of the
candidates before each one, and bounds 2 max|v| over the velocities realised before it; a
realised |g| above G (both particles pushed by the candidate's own noise past the bound, in
opposite directions) is counted as an exceedance (``counts[EXCEEDED]``, expected 0), as in the
``fast`` noise kernel.

With the drive off (xi2 = gamma = 0: rough particles cooling freely on the clock, or a piece of a
drive schedule) nothing is drawn for the noise and a rejected candidate changes nothing; the
particles' times then stay where they were until the sync sets them all to its time (so that a drive
switched on after it adds its noise from there).  The rows are those of the noise kernels,
(N, 4) [v, t] or, with spins, (N, 8) [v, t, spin]: the rule ``along`` then gets the whole rows (the
rough rule reads and writes the spins), and the undo saves them whole.

One thread processes this chain by its definition (:func:`noise_sequential`).  More threads process
each batch in two rounds (:func:`noise_rounds`): first, in parallel, its free candidates, those
whose particles no earlier candidate of the batch touched (they see the state at the batch start,
and share no particle); then the others, one by one in index order, each after every earlier
candidate on its particles (a free one, done, or an earlier one of these).  With noise every
candidate is scheduled, accepted or not: its noise changes the state; without it the candidates
are first tested on the state at the batch start, and a free one that fails is final (it changes
nothing), not scheduled.  Each scheduled one saves its particles' rows and times first, and those
processed after the cut are undone, latest first, which restores the state after the cut bit for
bit.  (With noise every candidate is scheduled, so the cooling chain's level
pass, :func:`~sonine.dsmc.kernels_parallel._levels`, would order them all; a batch of B = 16384 at
N = 1e6 has about 97 % of its candidates free, and two rounds cost less than its three or four.)  The sync
and the momentum removal after each interval run in parallel over the particles (each particle
its own numbers) and in index order (the sums): the same bits for every thread count.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from sonine._jit import njit
from sonine.dsmc.kernels import AUX_VMAX2, _pair_word, tally
from sonine.dsmc.kernels_noise import (
    CLOCK_BETA,
    CLOCK_GAMMA,
    CLOCK_T,
    CLOCK_XI2,
    _ZIG_MASK,
    _noise_law,
    _ziggurat,
    close_noise_interval,
    ziggurat_tables,
)
from sonine.dsmc.kernels_parallel import (
    BATCHES,
    COUNTER,
    N_PSTATE,
    PREFETCH,
    RAISES,
    ROUNDS,
    SERIAL_ROUND,
    UNDONE,
    _TMASK,
    _draw_block,
    _mark,
    _marked,
    _gap2,
    _prefetch_pair,
    _prefetch_row,
    majorant,
    raises,
)
from sonine.dsmc.philox import block, direction, philox4x64
from sonine.dsmc.rng import to_unit
from sonine.dsmc.rules import smooth_along as along

__all__ = ["EXP_STREAM", "NORMAL_STREAM", "N_NSTATE", "SYNCS", "SYNC_STREAM", "noise_parallel_intervals",
           "noise_rounds", "noise_sequential", "sync_particles"]

#: The second counter word of the candidates' waiting times, their normals, and the syncs' normals.
EXP_STREAM = np.uint64(1 << 62)
NORMAL_STREAM = np.uint64(3 << 61)
SYNC_STREAM = np.uint64(1 << 63)
#: Slot of ``istate`` counting the syncs done (the driven chain's istate has N_NSTATE slots).
SYNCS = N_PSTATE
N_NSTATE = N_PSTATE + 1
# The normal ziggurat's tables, a constant of the compiled kernels.
_ZIG = ziggurat_tables()
# A parallel round runs in this many contiguous chunks.
_CHUNKS = 64
_ONE = np.uint64(1)
_TWO = np.uint64(2)
# the second counter words of a candidate's second block of normals and of its slow draws' seeds (uint64:
# numba would add an int64 to a uint64 in float64)
_NORMAL_1 = NORMAL_STREAM + _ONE
_SLOW = (NORMAL_STREAM + np.uint64(2), NORMAL_STREAM + np.uint64(3), NORMAL_STREAM + np.uint64(4),
         NORMAL_STREAM + np.uint64(5), NORMAL_STREAM + np.uint64(6), NORMAL_STREAM + np.uint64(7))


@njit
def _normal_slow(w, key0, key1, key2, key3, c0, c1):
    """The ziggurat draw (:func:`~sonine.dsmc.kernels_noise._ziggurat`) that starts with the word ``w``
    and fails its rectangle test: the wedge or the tail, going on with xoshiro256++ words seeded by the
    Philox block (c0, c1) of the run's words (key0, .., key3)."""
    s0, s1, s2, s3 = philox4x64(c0, c1, key2, key3, key0, key1)
    z, _, _, _, _ = _ziggurat(w, _ZIG, s0, s1, s2, s3)
    return z


@njit(inline="always")
def _rectangle(w):
    """The ziggurat's first step from the word ``w`` (its tables a constant of the kernels): (the normal
    if its rectangle test passes, whether it passes; 98 % do)."""
    i = np.int64(w & _ZIG_MASK)
    u = 2.0 * to_unit(w) - 1.0
    return u * _ZIG[0, i], abs(u) < _ZIG[1, i]


@njit(inline="always")
def _advance(v, tp, p, t, gamma, xi2, z0, z1, z2):
    """Particle p advanced from its time tp[p] to t by the exact noise law (normals z0, z1 and, in d = 3,
    z2); returns its new |v|^2."""
    decay, sigma = _noise_law(t - tp[p], gamma, xi2)
    tp[p] = t
    x = decay * v[p, 0] + sigma * z0
    y = decay * v[p, 1] + sigma * z1
    v[p, 0] = x
    v[p, 1] = y
    if v.shape[1] == 3:
        z = decay * v[p, 2] + sigma * z2
        v[p, 2] = z
        return x * x + y * y + z * z
    return x * x + y * y


@njit(inline="always")
def _normal(w, key0, key1, key2, key3, c0, c1):
    """A standard normal, the ziggurat draw that starts with the word ``w``: :func:`_rectangle`, else
    :func:`_normal_slow` seeded by the block (c0, c1) of the run's words (key0, .., key3).  Scalars in
    and out (an inlined function of arrays that calls another compiled function brings the arrays'
    reference counts into the loop: a candidate's noise took twice as long with the words' array
    passed in)."""
    z, ok = _rectangle(w)
    return z if ok else _normal_slow(w, key0, key1, key2, key3, c0, c1)


@njit(inline="always")
def _candidate_normals(key0, key1, key2, key3, k, dc):
    """Candidate k's normals: (i's d, then j's d), each padded to three (d = 2: the third of each 0), from
    the run's words (key0, .., key3)."""
    kk = np.uint64(k)
    a0, a1, a2, a3 = philox4x64(kk, NORMAL_STREAM, key2, key3, key0, key1)
    z0 = _normal(a0, key0, key1, key2, key3, kk, _SLOW[0])
    z1 = _normal(a1, key0, key1, key2, key3, kk, _SLOW[1])
    z2 = _normal(a2, key0, key1, key2, key3, kk, _SLOW[2])
    z3 = _normal(a3, key0, key1, key2, key3, kk, _SLOW[3])
    if dc == 2:
        return z0, z1, 0.0, z2, z3, 0.0
    b0, b1, _, _ = philox4x64(kk, _NORMAL_1, key2, key3, key0, key1)
    return (z0, z1, z2, z3, _normal(b0, key0, key1, key2, key3, kk, _SLOW[4]),
            _normal(b1, key0, key1, key2, key3, kk, _SLOW[5]))


@njit(inline="always")
def _sync_normals(key0, key1, key2, key3, p, s, dc):
    """Particle p's d standard normals at sync s (d = 2: the third 0)."""
    pu = np.uint64(p)
    fast_c1 = SYNC_STREAM + _TWO * np.uint64(s)
    slow_c1 = fast_c1 + _ONE
    four = np.uint64(4) * pu
    w0, w1, w2, _ = philox4x64(pu, fast_c1, key2, key3, key0, key1)
    z0 = _normal(w0, key0, key1, key2, key3, four, slow_c1)
    z1 = _normal(w1, key0, key1, key2, key3, four + _ONE, slow_c1)
    return z0, z1, (0.0 if dc == 2 else _normal(w2, key0, key1, key2, key3, four + _TWO, slow_c1))


@njit(inline="always")
def _waiting(w):
    """An Exp(1) waiting time from one word."""
    return -math.log(1.0 - to_unit(w))


@njit
def noise_sequential(v, tp, rule, t_end, params, clock, rng, istate, aux, counts, batch, margin):
    """The driven chain up to time ``t_end`` (see the module notes), one candidate after the other on the
    calling thread, by its definition.  ``v`` (N, d) and ``tp`` (N): the velocities and each particle's
    last time (in place); ``clock``: [t, gamma, xi2, beta_d] (its t advanced to the last candidate
    processed); ``rng``: the run's four seed words; ``istate``: the counters of
    :mod:`~sonine.dsmc.kernels_parallel`; ``aux[AUX_VMAX2]``: the largest realised |v|^2.  The pairs are
    drawn PREFETCH candidates ahead into a ring and their rows prefetched."""
    n, dc = v.shape
    nu = np.uint64(n)
    nm1 = np.uint64(n - 1)
    gamma = clock[CLOCK_GAMMA]
    xi2 = clock[CLOCK_XI2]
    noisy = xi2 != 0.0 or gamma != 0.0  # free cooling on the clock (rough particles): no noise to draw
    rate = clock[CLOCK_BETA] * 0.5 * (n - 1.0)
    e = np.zeros(dc)
    ri = np.empty(PREFETCH, np.int64)
    rj = np.empty(PREFETCH, np.int64)
    ru = np.empty(PREFETCH)
    re = np.empty(PREFETCH)
    k = istate[COUNTER]
    for q in range(k, k + PREFETCH):
        s = q % PREFETCH
        ri[s], rj[s], ru[s] = _pair_word(block(rng, q >> 2, 0)[q & 3], nu, nm1)
        re[s] = _waiting(block(rng, q >> 2, EXP_STREAM)[q & 3])
        _prefetch_row(v, ri[s])
        _prefetch_row(v, rj[s])
    ahead = k + PREFETCH  # the next candidate to draw into the ring
    words = block(rng, ahead >> 2, 0)
    ewords = block(rng, ahead >> 2, EXP_STREAM)
    t = clock[CLOCK_T]
    vmax2 = aux[AUX_VMAX2]
    acc = 0
    rej = 0
    exc = 0
    done = False
    while not done:
        gmax = majorant(vmax2, margin)
        inv_lam = 1.0 / (rate * gmax)
        raised = False
        for _ in range(batch):
            slot = k % PREFETCH
            i = ri[slot]
            j = rj[slot]
            u = ru[slot]
            t_next = t + re[slot] * inv_lam
            if ahead & 3 == 0:
                words = block(rng, ahead >> 2, 0)
                ewords = block(rng, ahead >> 2, EXP_STREAM)
            ri[slot], rj[slot], ru[slot] = _pair_word(words[ahead & 3], nu, nm1)
            re[slot] = _waiting(ewords[ahead & 3])
            _prefetch_row(v, ri[slot])
            _prefetch_row(v, rj[slot])
            ahead += 1
            k += 1
            if t_next >= t_end:
                done = True  # consumed, not processed: the interval is over
                break
            t = t_next
            # the candidate, written out here and in _round_serial: as an inlined function of the arrays it
            # took three times as long (their reference counts)
            vi2 = 0.0  # without noise a rejected candidate raises nothing
            vj2 = 0.0
            if noisy:
                z = _candidate_normals(rng[0], rng[1], rng[2], rng[3], k - 1, dc)
                vi2 = _advance(v, tp, i, t, gamma, xi2, z[0], z[1], z[2])
                vj2 = _advance(v, tp, j, t, gamma, xi2, z[3], z[4], z[5])
            g2 = _gap2(v, i, j)
            s = u * gmax
            if s * s < g2:
                acc += 1
                exc += 1 if g2 > gmax * gmax else 0
                ge = direction(v, i, j, g2, rng, k - 1, e)
                vi2, vj2 = along(rule, i, j, e, ge, params)
            else:
                rej += 1
            top = max(vi2, vj2)
            vmax2 = max(vmax2, top)
            if raises(top, gmax):
                raised = True
                break
        istate[RAISES] += 1 if raised else 0
        istate[BATCHES] += 1
    istate[COUNTER] = k
    clock[CLOCK_T] = t
    aux[AUX_VMAX2] = vmax2
    tally(counts, acc, rej, exc)


@njit(parallel=True)
def _draw_candidates(n, m, k0, rng, pi, pj, pu, pe):
    """The pairs, variates and Exp(1) waiting times of candidates k0 .. k0+m-1 (index b = k - k0)."""
    first = k0 >> 2
    for q in prange(((k0 + m - 1) >> 2) - first + 1):
        c = first + q
        _draw_block(np.uint64(n), np.uint64(n - 1), 0, m, k0, rng, pi, pj, pu, c)
        words = block(rng, c, EXP_STREAM)
        for r in range(4):
            b = 4 * c + r - k0
            if 0 <= b < m:
                pe[b] = _waiting(words[r])


@njit
def _round_serial(w, v, tp, rule, order, lo, hi, k0, pi, pj, pu, pt, gmax, gamma, xi2, noisy, params, rng, hit, over,
                  post, saved, e):
    """The candidates order[lo:hi] on the calling thread, each saving its particles' rows and times first,
    then processed as :func:`noise_sequential` does (hit: accepted, over: |g| > G, post: the larger new
    |v|^2)."""
    dc = v.shape[1]
    for p in range(lo, hi):
        _prefetch_pair(v, pi, pj, order[min(p + PREFETCH, hi - 1)])
        b = order[p]
        i = pi[b]
        j = pj[b]
        for a in range(w.shape[1]):  # the whole rows: velocity, time and any spin
            saved[b, 0, a] = w[i, a]
            saved[b, 1, a] = w[j, a]
        t = pt[b]
        vi2 = 0.0
        vj2 = 0.0
        if noisy:
            z = _candidate_normals(rng[0], rng[1], rng[2], rng[3], k0 + b, dc)
            vi2 = _advance(v, tp, i, t, gamma, xi2, z[0], z[1], z[2])
            vj2 = _advance(v, tp, j, t, gamma, xi2, z[3], z[4], z[5])
        g2 = _gap2(v, i, j)
        s = pu[b] * gmax
        ok = s * s < g2
        hit[b] = ok
        over[b] = ok and g2 > gmax * gmax
        if ok:
            ge = direction(v, i, j, g2, rng, k0 + b, e)
            vi2, vj2 = along(rule, i, j, e, ge, params)
        post[b] = max(vi2, vj2)


@njit(parallel=True)
def _round_parallel(w, v, tp, rule, order, lo, hi, k0, pi, pj, pu, pt, gmax, gamma, xi2, noisy, params, rng, hit,
                    over, post, saved, ebuf):
    """One round, the candidates order[lo:hi] (no two share a particle), in parallel chunks."""
    chunks = ebuf.shape[0]
    size = (hi - lo + chunks - 1) // chunks
    for c in prange(chunks):
        _round_serial(w, v, tp, rule, order, lo + c * size, min(hi, lo + (c + 1) * size), k0, pi, pj, pu, pt, gmax,
                      gamma, xi2, noisy, params, rng, hit, over, post, saved, ebuf[c])


@njit(parallel=True)
def _screen_still(v, m, gmax, pi, pj, pu, live, hit, over, post):
    """Without noise: each candidate's test on the velocities at the batch start (``live``: it passes),
    final for a free one; hit, over and post cleared (a final rejection changes nothing)."""
    for b in prange(m):
        _prefetch_pair(v, pi, pj, min(b + PREFETCH, m - 1))
        s = pu[b] * gmax
        live[b] = s * s < _gap2(v, pi[b], pj[b])
        hit[b] = False
        over[b] = False
        post[b] = 0.0


@njit
def _free_first(m, pi, pj, live, touched, free, dep, sched):
    """Candidates 0 .. m-1 split in index order: the free ones (no earlier scheduled candidate of the batch
    touched a particle's slot of theirs, p & _TMASK: a shared slot only makes a few more dependent) into
    ``free``, the others into ``dep``; a free one that is not ``live`` (without noise: rejected on the
    state at the batch start, which it sees) is final, not scheduled.  Every scheduled candidate marks its
    slots in the bitmap ``touched`` (cleared first); sched[b]: candidate b is scheduled.  Returns (free,
    dependent) counts."""
    touched[:] = 0
    nf = 0
    nd = 0
    for b in range(m):
        si = pi[b] & _TMASK
        sj = pj[b] & _TMASK
        if (_marked(touched, si) | _marked(touched, sj)) == 0:
            sched[b] = live[b]
            if not live[b]:
                continue
            free[nf] = b
            nf += 1
        else:
            sched[b] = True
            dep[nd] = b
            nd += 1
        _mark(touched, si)
        _mark(touched, sj)
    return nf, nd


@njit
def noise_rounds(w, v, tp, rule, t_end, params, clock, rng, istate, aux, counts, batch, margin):
    """:func:`noise_sequential`'s chain, each batch in two rounds: its free candidates in parallel, then
    the others one by one in index order (:func:`_free_first`), with the cut and the undo of the
    module notes: the same bits.  Without noise the candidates are first tested on the state at the
    batch start (:func:`_screen_still`), and the free ones that fail are final."""
    n, dc = v.shape
    gamma = clock[CLOCK_GAMMA]
    xi2 = clock[CLOCK_XI2]
    noisy = xi2 != 0.0 or gamma != 0.0  # free cooling on the clock (rough particles): no noise to draw
    rate = clock[CLOCK_BETA] * 0.5 * (n - 1.0)
    pi = np.empty(batch, np.int64)
    pj = np.empty(batch, np.int64)
    pu = np.empty(batch)
    pe = np.empty(batch)
    pt = np.empty(batch)
    hit = np.zeros(batch, np.bool_)
    over = np.zeros(batch, np.bool_)
    post = np.empty(batch)
    free = np.empty(batch, np.int64)
    dep = np.empty(batch, np.int64)
    live = np.ones(batch, np.bool_)  # with noise every candidate is scheduled
    sched = np.zeros(batch, np.bool_)
    saved = np.empty((batch, 2, w.shape[1]))
    ebuf = np.zeros((_CHUNKS, dc))
    touched = np.zeros((min(n, _TMASK + 1) + 63) // 64, np.uint64)
    t = clock[CLOCK_T]
    vmax2 = aux[AUX_VMAX2]
    done = False
    while not done:
        k0 = istate[COUNTER]
        gmax = majorant(vmax2, margin)
        inv_lam = 1.0 / (rate * gmax)
        _draw_candidates(n, batch, k0, rng, pi, pj, pu, pe)
        m = batch
        tb = t
        for b in range(batch):
            tb = tb + pe[b] * inv_lam
            if tb >= t_end:
                m = b
                done = True
                break
            pt[b] = tb
        if not noisy:
            _screen_still(v, m, gmax, pi, pj, pu, live, hit, over, post)
        nf, nd = _free_first(m, pi, pj, live, touched, free, dep, sched)
        if nf >= SERIAL_ROUND:
            _round_parallel(w, v, tp, rule, free, 0, nf, k0, pi, pj, pu, pt, gmax, gamma, xi2, noisy, params, rng, hit,
                            over, post, saved, ebuf)
        else:
            _round_serial(w, v, tp, rule, free, 0, nf, k0, pi, pj, pu, pt, gmax, gamma, xi2, noisy, params, rng, hit,
                          over, post, saved, ebuf[0])
        _round_serial(w, v, tp, rule, dep, 0, nd, k0, pi, pj, pu, pt, gmax, gamma, xi2, noisy, params, rng, hit, over,
                      post, saved,
                      ebuf[0])
        top = (1 if nf else 0) + (1 if nd else 0)
        # the cut, in index order: after the first candidate that raises the majorant
        cut = m - 1
        raised = False
        got = 0
        exc = 0
        for b in range(m):
            if hit[b]:
                got += 1
                exc += 1 if over[b] else 0
            vmax2 = max(vmax2, post[b])
            if raises(post[b], gmax):
                raised = True
                cut = b
                break
        undone = 0
        for b in range(m - 1, cut, -1):  # undo, latest first
            if not sched[b]:
                continue  # a final rejection changed nothing
            undone += 1
            i = pi[b]
            j = pj[b]
            for a in range(w.shape[1]):
                w[i, a] = saved[b, 0, a]
                w[j, a] = saved[b, 1, a]
        if raised:
            done = False  # the candidate past t_end, if any, was after the cut: drawn again
            istate[COUNTER] = k0 + cut + 1
        else:
            istate[COUNTER] = k0 + (m + 1 if done else batch)
        if cut >= 0:
            t = pt[cut]
        istate[RAISES] += 1 if raised else 0
        istate[BATCHES] += 1
        istate[ROUNDS] += top
        istate[UNDONE] += undone
        tally(counts, got, cut + 1 - got, exc)
    clock[CLOCK_T] = t
    aux[AUX_VMAX2] = vmax2


@njit(parallel=True)
def sync_particles(v, tp, t, clock, rng, s):
    """Every particle advanced to time ``t`` by the exact noise law with the normals of sync ``s`` (see
    the module notes; without noise only its time set to ``t``), in parallel; the clock set to ``t``."""
    gamma = clock[CLOCK_GAMMA]
    xi2 = clock[CLOCK_XI2]
    if xi2 != 0.0 or gamma != 0.0:
        for p in prange(v.shape[0]):
            z0, z1, z2 = _sync_normals(rng[0], rng[1], rng[2], rng[3], p, s, v.shape[1])
            _advance(v, tp, p, t, gamma, xi2, z0, z1, z2)
    else:  # without noise every particle is where it was; its time moves on (a drive switched on next adds
        # only its own noise)
        for p in prange(v.shape[0]):
            tp[p] = t
    clock[CLOCK_T] = t


@njit
def noise_parallel_intervals(w, d, t_ends, params, clock, rng, istate, aux, counts, scratch, moments_out, hist_out,
                             hist_row, temps, sample, batch, margin, rounds):
    """The driven chain to each time of ``t_ends`` in turn (:func:`noise_rounds` with ``rounds``, else
    :func:`noise_sequential`: the same bits), then every particle synced to it, the momentum removed and
    (with ``sample``) a snapshot, as :func:`sonine.dsmc.kernels_noise.run_noise_intervals` does.  ``w``
    (N, 4): the driven rows [v_k, t_k] (velocities in columns 0..d-1, the last time in column 3), or
    (N, 8) with the spins in columns 4.. (rough particles)."""
    v = w[:, :d]
    tp = w[:, 3]
    # the collision rule's rows: the velocities, or with spins (columns 4 on) the whole rows
    rule = w[:, : w.shape[1]] if w.shape[1] > 4 else w[:, :d]
    for k in range(t_ends.shape[0]):
        if rounds:
            noise_rounds(w, v, tp, rule, t_ends[k], params, clock, rng, istate, aux, counts, batch, margin)
        else:
            noise_sequential(v, tp, rule, t_ends[k], params, clock, rng, istate, aux, counts, batch, margin)
        sync_particles(v, tp, t_ends[k], clock, rng, istate[SYNCS])
        istate[SYNCS] += 1
        close_noise_interval(w, d, k, sample, moments_out, hist_out, hist_row, aux, scratch, temps)
