r"""Compiled kernels of the ``parallel`` backend: the free-cooling jump chain on several threads.

The chain is that of :mod:`sonine.dsmc.kernels` (N unit masses, (eq:eps), time counted in
accepted collisions, renormalised after every interval), sampled by thinning with the same
law as ``fast``: a uniform ordered pair (i, j), i != j, accepted with probability |g| / G,
g = v_i - v_j, then e from its exact conditional law p(e) ~ Theta(g.e) |g.e| and the
collision model's rule ``along`` (:mod:`sonine.dsmc.rules`) along e.  Its result is the same
bits for every thread count.

Counter-based proposals
-----------------------
Proposal k (k = 0, 1, ... over the whole run) takes its randomness from Philox4x64-10
(Salmon, Moraes, Dror & Shaw, "Parallel random numbers: as easy as 1, 2, 3", SC'11) with the
128-bit key (rng[0], rng[1]), rng the run's four seed words
(:class:`~sonine.dsmc.state.RunState`), and counters whose high words are (rng[2], rng[3]):

* the pair and the acceptance variate u: word k mod 4 of the block of counter
  (floor(k/4), 0), one word giving i, j and u (:mod:`sonine.dsmc.rng`);
* the direction: the blocks of counters (k, 1), (k, 2), ...: d = 3, Marsaglia tries on the
  32-bit halves of their words, in order, until one lands in the unit disk (four tries per
  block); d = 2, s = 2 w / 2^64 - 1 from the first word of (k, 1).

A proposal's numbers are thus a pure function of (key, k), whatever processed it and when.

Batches and rounds
------------------
Proposals are taken in batches of B consecutive counters.  Within a batch, proposal b
depends only on the earlier proposals that may have changed one of its particles.  The
batch is processed in rounds, the rounds being the levels of that dependency graph:

    level(b) = 1 + max(level of the last earlier scheduled proposal on slot(i_b), on slot(j_b)),

the slot of particle k being k mod 2^20 (a shared slot orders two proposals that need not
be ordered, which is harmless), computed in one serial pass in index order; round r
processes every proposal of level r in parallel (no two share a particle; a round of fewer
than SERIAL_ROUND proposals runs on the calling thread).  The acceptance of each proposal is first
tested, in parallel, on the velocities at the start of the batch; a proposal of level 1
(no earlier scheduled proposal on its slots) that fails that test is final: it changes
nothing, so it is not scheduled and orders nothing after it.  Every other proposal is
re-tested in its round on the velocities it sees then.  Each proposal therefore sees exactly
the velocities that processing the batch one by one in index order would give it, and the
batch ends in the same state, bit for bit: a topological order of the dependency graph does
the same floating-point operations on the same numbers.  The rounds are a function of the
proposals and the velocities at the batch start, the same for every thread count.

The majorant, and where a batch is cut
---------------------------------------
G = 2 sqrt(vmax2) SAFETY (1 + MARGIN) at the start of each batch, vmax2 a bound of max|v|^2
(exact after every renormalisation, raised by every collision's new speeds).  Thinning with
a majorant G_k at proposal k is exact when G_k >= |g_ij| for every pair of the state that
proposal k sees and G_k is a function of the proposals before k only (so independent of k's
own numbers): each proposal, given that it is accepted, then picks the pair (i, j) with
probability ~ |g_ij| whatever G_k is, and a rejection changes nothing, so the accepted
collisions have the law of the jump chain for any such sequence G_k (the free-cooling
protocol counts collisions, not time). Within a batch a collision can raise a speed above
G/(2 SAFETY), after which G no longer bounds every |g|. So, in index order, the batch is cut
after the first accepted proposal b* whose new speed has 2 |v| SAFETY > G (a "raise",
counted in istate[RAISES]) or that completes the interval's target count: the proposals
after b* are undone (their saved rows restored, latest first, which restores the state after
b* exactly), the counter continues at b* + 1, and the next batch starts there with G from
the raised bound. Every proposal kept was therefore tested against a G >= 2 max|v| SAFETY >=
every |g|, and G_k depends only on the proposals before k: the chain is exact.

Defined one by one, the chain is: a batch of B proposals starts with G from vmax2; each
accepted proposal raises vmax2; the batch ends after B proposals, after a raise, or when the
interval's count is reached (the next interval starts a new batch after renormalising).  The
counter continues from the last proposal consumed, so splitting the intervals over calls
leaves the chain unchanged; B and MARGIN are part of the chain's definition (another B gives
other bits with the same law).  On one thread :func:`collide_sequential` processes the chain so, by its
definition (the same bits, without the screen, the rounds and the undo); on two,
:func:`sonine.dsmc.kernels_halves.collide_halves` in two parts of each batch; on more,
:func:`collide_parallel` in rounds.

What else fits the scheme
-------------------------
* Transients of free cooling (from any initial state, any model without spin, on the axis s):
  they are this chain sampled after given numbers of accepted collisions, with the model's
  parameters re-read after every renormalisation (:func:`sonine.dsmc.transient.evolve` with
  ``backend="parallel"``).
* The physical clock, and the driven states' noise: written, in :mod:`sonine.dsmc.kernels_noise_parallel`.
  Candidate k adds an exponential waiting time of rate beta_d G (N - 1)/2 from its own counter, so
  the times of a batch are a prefix sum over it, and the first candidate past the interval's end
  closes it; each candidate advances its two particles by the noise law with normals from its own
  counters, so every candidate changes the state (none is final before its round) and the rounds
  save and undo every candidate after a cut; the sync at a snapshot draws each particle's normals
  from (particle, sync).  Rough particles cool freely on the same chain with the drive off, their
  spins in the rows and the rough rule along each collision's direction.
* Speed classes (the acceptance of ``fast``, 0.30 against 0.17-0.19 here at eps = 0.5): written,
  measured and not kept.  The proposals of a batch may depend on the state at the batch start (G
  already does), so two streams frozen at the batch start are exact: every pair at the rate
  g1 = 2 V (V = 4 sqrt(T)) accepted with min(|g|, g1)/g1, and a listed particle (those past
  2.8 sqrt(T), listed at each renormalisation and at each batch end) with any other at the rate
  G - g1, accepted with (|g| - g1)_+ / (G - g1); a batch is cut where a particle not listed gets
  past V (a crossing, as at a raise; 15 % of the batches at N = 1e6).  The acceptance rose from
  0.155 to 0.246 at N = 1e6, and the rate did not: 4.65 against 4.52 1e6/s on one thread at
  N = 1e5, 4.59 against 4.59 on two, 2.11 against 2.66 on one at N = 1e7 (interleaved, best of 5 and
  of 2).  The cost is per accepted collision, not per proposal: 170 ns per collision on one thread
  with the state in cache (N = 3000, 5.9e6/s), of which the direction's Philox block takes about
  30 ns (11 ns per block in a throughput loop); and the class flags are two more random reads per
  collision, which cost more than the saved proposals at N = 1e7.  (Measured before Philox's
  products took one multiply each; since, 153 ns per collision, ``benchmarks/bench_parallel.py
  --units``: the classes were not measured again.)
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from sonine._jit import njit
from sonine.dsmc.kernels import (
    ACCEPTED,
    AUX_INV_DC,
    AUX_LOG_T,
    AUX_VMAX2,
    EXCEEDED,
    REJECTED,
    SAFETY,
    _pair_word,
    _prefetch_row,
    _sums,
    normalise_power_sums,
    renormalise_classify,
    shift_and_scale,
    shift_row,
    speed_bin,
)
from sonine.dsmc.philox import block as _block
from sonine.dsmc.philox import direction as _direction
from sonine.dsmc.philox import philox4x64, proposal_pair, sphere_words
from sonine.dsmc.rules import smooth_along as along

__all__ = [
    "BATCHES",
    "COUNTER",
    "MARGIN",
    "MAX_BATCH",
    "N_PSTATE",
    "RAISES",
    "ROUNDS",
    "UNDONE",
    "collide_parallel",
    "collide_sequential",
    "majorant",
    "philox4x64",
    "proposal_pair",
    "raises",
    "sphere_words",
]

#: Default relative margin of the batch majorant over 2 max|v| SAFETY (fewer raises, a lower acceptance).
MARGIN = 0.02

# Slots of the backend's int64 array ``istate``: the next proposal's counter, the raises of the
# majorant, the batches, the rounds they took, and the processed proposals undone after a cut.
COUNTER = 0
RAISES = 1
BATCHES = 2
ROUNDS = 3
UNDONE = 4
N_PSTATE = 5

#: Particles are ordered by slot, k mod 2^20, in :func:`_levels` (two particles sharing a slot
#: order proposals that need not be ordered: harmless, and rare with this many slots).
_SLOT_BITS = 20
_TMASK = np.int64((1 << _SLOT_BITS) - 1)


@njit(inline="always")
def _marked(touched, s):
    """1 if bit ``s`` (a slot, p & _TMASK) of the uint64 bitmap ``touched`` is set, else 0 (uint64)."""
    return (touched[s >> 6] >> np.uint64(s & 63)) & np.uint64(1)


@njit(inline="always")
def _mark(touched, s):
    """Set bit ``s`` of the uint64 bitmap ``touched``."""
    touched[s >> 6] |= np.uint64(1) << np.uint64(s & 63)
#: Proposals ahead whose rows the screen and the rounds prefetch.
PREFETCH = 16
#: Largest batch (the cuda backend numbers a batch's proposals in 24 bits of its reservation keys).
MAX_BATCH = (1 << 24) - 1
#: Rounds with fewer proposals than this run on the calling thread (no parallel launch).
SERIAL_ROUND = 64
# A parallel round runs in this many contiguous chunks (Numba spreads them over its threads).
_CHUNKS = 64


@njit(inline="always")
def majorant(vmax2, margin):
    """The batch's G = 2 sqrt(vmax2) SAFETY (1 + margin), vmax2 a bound of max|v|^2."""
    return 2.0 * math.sqrt(vmax2) * SAFETY * (1.0 + margin)


@njit(inline="always")
def raises(speed2, gmax):
    """Whether a new |v|^2 of ``speed2`` takes the bound of max|v| past G / (2 SAFETY) (a cut)."""
    return 2.0 * math.sqrt(speed2) * SAFETY > gmax


@njit(inline="always")
def _gap2(v, i, j):
    """|v_i - v_j|^2 over the velocity columns."""
    s = 0.0
    for a in range(v.shape[1]):
        x = v[i, a] - v[j, a]
        s += x * x
    return s


@njit(inline="always")
def _collide(v, b, k, i, j, g2, gmax, params, rng, post, over, saved, e, save):
    """Proposal b (counter k, pair (i, j), |g|^2 = ``g2``), accepted: its rows saved (with ``save``: a
    proposal that no cut can undo need not be), e drawn and the rule ``along`` applied; returns post[b] =
    the larger new |v|^2.  ``e``: the calling thread's own buffer for the direction."""
    over[b] = g2 > gmax * gmax  # impossible while G bounds 2 max|v|: counted, never expected
    if save:
        for a in range(v.shape[1]):
            saved[b, 0, a] = v[i, a]
            saved[b, 1, a] = v[j, a]
    ge = _direction(v, i, j, g2, rng, k, e)
    vi2, vj2 = along(v, i, j, e, ge, params)
    top = max(vi2, vj2)
    post[b] = top
    return top


@njit(inline="always")
def _process(v, b, k0, pi, pj, pu, gmax, params, rng, post, over, saved, e):
    """Proposal b of the batch (counter k0 + b) on the velocities it sees: accepted if (u G)^2 < |g|^2,
    then :func:`_collide`; post[b] = the larger new |v|^2 (-1: rejected)."""
    i = pi[b]
    j = pj[b]
    g2 = _gap2(v, i, j)
    t = pu[b] * gmax
    if t * t < g2:
        _collide(v, b, k0 + b, i, j, g2, gmax, params, rng, post, over, saved, e, True)
    else:
        post[b] = -1.0


@njit(inline="always")
def _prefetch_pair(v, pi, pj, b):
    """Prefetch the rows of proposal b's pair."""
    _prefetch_row(v, pi[b])
    _prefetch_row(v, pj[b])


@njit(inline="always")
def _draw_block(nu, nm1, lo, hi, k0, rng, pi, pj, pu, q):
    """The pairs and variates of the proposals of Philox block q (counters 4q .. 4q+3) that are the batch's
    lo .. hi-1 (the batch's proposal b has the counter k0 + b)."""
    words = _block(rng, q, 0)
    for r in range(4):
        b = 4 * q + r - k0
        if lo <= b < hi:
            pi[b], pj[b], pu[b] = _pair_word(words[r], nu, nm1)


@njit(inline="always")
def _draw_range(n, lo, hi, k0, rng, pi, pj, pu):
    """The pairs and variates of the batch's proposals lo .. hi-1 (counters k0 + lo ..) on the calling thread."""
    for q in range((k0 + lo) >> 2, ((k0 + hi - 1) >> 2) + 1):
        _draw_block(np.uint64(n), np.uint64(n - 1), lo, hi, k0, rng, pi, pj, pu, q)


@njit(parallel=True)
def _draw(n, m, k0, rng, pi, pj, pu):
    """The pairs and variates of the batch's proposals k0 .. k0+m-1 (one Philox block per four)."""
    first = k0 >> 2
    for q in prange(((k0 + m - 1) >> 2) - first + 1):
        _draw_block(np.uint64(n), np.uint64(n - 1), 0, m, k0, rng, pi, pj, pu, first + q)


@njit(parallel=True)
def _screen(v, m, gmax, pi, pj, pu, hit, post):
    """The acceptance test of the batch's proposals on the velocities at its start (final for the
    proposals of level 1): hit[b] = 1 if proposal b passes it.  The rows PREFETCH proposals ahead
    are prefetched."""
    for b in prange(m):
        _prefetch_pair(v, pi, pj, min(b + PREFETCH, m - 1))
        t = pu[b] * gmax
        hit[b] = np.uint8(t * t < _gap2(v, pi[b], pj[b]))
        post[b] = -1.0


@njit(parallel=True)
def _round_parallel(v, order, lo, hi, k0, pi, pj, pu, gmax, params, rng, post, over, saved, ebuf):
    """One round: the proposals order[lo:hi] (no two share a particle), in parallel, in one contiguous
    chunk per row of ``ebuf`` (a thread's direction buffer)."""
    chunks = ebuf.shape[0]
    size = (hi - lo + chunks - 1) // chunks
    for c in prange(chunks):
        _round_serial(v, order, lo + c * size, min(hi, lo + (c + 1) * size), k0, pi, pj, pu, gmax, params, rng, post,
                      over, saved, ebuf[c])


@njit
def _round_serial(v, order, lo, hi, k0, pi, pj, pu, gmax, params, rng, post, over, saved, e):
    """The proposals order[lo:hi] on the calling thread (a round too small to be worth a parallel launch,
    or a thread's chunk of one), ``e`` its direction buffer."""
    for p in range(lo, hi):
        _prefetch_pair(v, pi, pj, order[min(p + PREFETCH, hi - 1)])
        _process(v, order[p], k0, pi, pj, pu, gmax, params, rng, post, over, saved, e)


@njit
def _levels(m, pi, pj, hit, touched, table, level, sched, offsets):
    """The rounds of a batch (see the module notes), in one serial pass in index order.

    ``touched`` (2^20 bits in uint64 words, cleared here) marks the slots of the proposals scheduled
    so far in the batch, ``table`` (2^20 int32) the level of the last one on each marked slot (levels
    <= B); an unmarked slot's entry is never read.  Fills
    level[:count] and sched[:count] (the scheduled proposals, then sorted by round, each round in
    index order) and offsets (round r, r = 0, 1, ..., is sched[offsets[r]:offsets[r+1]]); returns
    (count, rounds)."""
    touched[:] = 0
    top = 0
    count = 0
    for b in range(m):
        si = pi[b] & _TMASK
        sj = pj[b] & _TMASK
        wi = _marked(touched, si)
        wj = _marked(touched, sj)
        if (np.uint64(hit[b]) | wi | wj) == 0:
            continue  # a final rejection (level 1, failed at the batch start): not scheduled
        li = table[si] if wi else np.int32(0)
        lj = table[sj] if wj else np.int32(0)
        lvl = max(li, lj) + 1
        table[si] = lvl
        table[sj] = lvl
        _mark(touched, si)
        _mark(touched, sj)
        level[count] = lvl
        sched[count] = b
        top = max(top, lvl)
        count += 1
    offsets[: top + 1] = 0
    for c in range(count):
        offsets[level[c]] += 1
    for r in range(1, top + 1):
        offsets[r] += offsets[r - 1]
    fill = offsets[:top].copy()
    order = sched[:count].copy()
    for c in range(count):
        r = level[c] - 1
        sched[fill[r]] = order[c]
        fill[r] += 1
    return count, top


@njit(inline="always")
def count_batch(istate, counts, k0, cut, got, raised, phases, undone, exc):
    """The counters after a batch of counters k0 .. k0+cut kept (``got`` accepted, ``exc`` exceedances
    among them; ``raised``: cut at a raise; ``phases``: the scheduler's rounds; ``undone``: processed
    proposals after the cut, undone): the next counter, the raises, batches, rounds and undone proposals
    in ``istate``, the accepted and rejected proposals and the exceedances in ``counts``."""
    istate[COUNTER] = k0 + cut + 1
    istate[RAISES] += 1 if raised else 0
    istate[BATCHES] += 1
    istate[ROUNDS] += phases
    istate[UNDONE] += undone
    counts[ACCEPTED] += got
    counts[REJECTED] += cut + 1 - got
    counts[EXCEEDED] += exc


@njit
def close_batch(v, k0, batch, need, gmax, vmax2, pi, pj, post, over, saved, phases, istate, counts):
    """The end of a processed batch (counters k0 ..): in index order, the cut (after the first accepted
    proposal, ``post`` >= 0, that raises the majorant or that is the ``need``-th accepted), then the
    proposals processed after it undone from their saved rows, latest first; the counters advanced
    (``phases``: the scheduler's rounds).  Returns (accepted up to the cut, the raised bound of
    max|v|^2)."""
    cut = batch - 1
    raised = False
    exc = 0
    got = 0
    for b in range(batch):
        if post[b] < 0.0:
            continue
        got += 1
        exc += 1 if over[b] else 0
        vmax2 = max(vmax2, post[b])
        raised = raises(post[b], gmax)
        if raised or got == need:
            cut = b
            break
    undone = 0
    for b in range(batch - 1, cut, -1):
        if post[b] >= 0.0:
            for a in range(v.shape[1]):
                v[pi[b], a] = saved[b, 0, a]
                v[pj[b], a] = saved[b, 1, a]
            undone += 1
    count_batch(istate, counts, k0, cut, got, raised, phases, undone, exc)
    return got, vmax2


@njit
def collide_parallel(v, n_target, params, rng, istate, aux, counts, batch, margin):
    """Perform ``n_target`` accepted collisions of the jump chain (in place), ``batch`` proposals per
    batch processed in parallel rounds, the majorant 2 sqrt(vmax2) SAFETY (1 + ``margin``), margin >= 0
    (see the module notes).

    ``rng``: the run's four seed words (key and high counter words); ``istate[COUNTER]``: the
    next proposal's index (advanced); ``aux[AUX_VMAX2]``: a bound of max|v|^2 (raised);
    ``counts``: accepted and rejected proposals consumed, and majorant exceedances (0 expected).
    """
    n, dc = v.shape
    pi = np.empty(batch, np.int64)
    pj = np.empty(batch, np.int64)
    pu = np.empty(batch)
    hit = np.empty(batch, np.uint8)
    over = np.zeros(batch, np.bool_)
    post = np.empty(batch)
    level = np.empty(batch, np.int32)
    sched = np.empty(batch, np.int32)
    offsets = np.empty(batch + 2, np.int64)
    saved = np.empty((batch, 2, dc))
    ebuf = np.zeros((_CHUNKS, dc))
    touched = np.zeros((_TMASK + 1) >> 6, np.uint64)
    table = np.zeros(_TMASK + 1, np.int32)
    vmax2 = aux[AUX_VMAX2]
    acc = 0
    while acc < n_target:
        k0 = istate[COUNTER]
        gmax = majorant(vmax2, margin)
        _draw(n, batch, k0, rng, pi, pj, pu)
        _screen(v, batch, gmax, pi, pj, pu, hit, post)
        count, top = _levels(batch, pi, pj, hit, touched, table, level, sched, offsets)
        for r in range(top):
            lo = offsets[r]
            hi = offsets[r + 1]
            if hi - lo >= SERIAL_ROUND:
                _round_parallel(v, sched, lo, hi, k0, pi, pj, pu, gmax, params, rng, post, over, saved, ebuf)
            else:
                _round_serial(v, sched, lo, hi, k0, pi, pj, pu, gmax, params, rng, post, over, saved, ebuf[0])
        got, vmax2 = close_batch(v, k0, batch, n_target - acc, gmax, vmax2, pi, pj, post, over, saved, top, istate,
                                 counts)
        acc += got
    aux[AUX_VMAX2] = vmax2


@njit
def collide_sequential(v, n_target, params, rng, istate, aux, counts, batch, margin):
    """:func:`collide_parallel`'s chain processed by its definition, one proposal after the other in
    index order, on the calling thread: the same bits (the same proposals, batches, majorants and
    cuts), without the screen, the rounds and the undo.  The pairs are drawn PREFETCH proposals
    ahead into a ring and their rows prefetched: the proposals do not depend on the state."""
    n, dc = v.shape
    nu = np.uint64(n)
    nm1 = np.uint64(n - 1)
    e = np.zeros(dc)
    ri = np.empty(PREFETCH, np.int64)
    rj = np.empty(PREFETCH, np.int64)
    ru = np.empty(PREFETCH)
    k = istate[COUNTER]
    for q in range(PREFETCH):
        ri[(k + q) % PREFETCH], rj[(k + q) % PREFETCH], ru[(k + q) % PREFETCH] = proposal_pair(rng, k + q, nu, nm1)
        _prefetch_row(v, ri[(k + q) % PREFETCH])
        _prefetch_row(v, rj[(k + q) % PREFETCH])
    ahead = k + PREFETCH  # the next proposal to draw into the ring
    words = _block(rng, ahead >> 2, 0)
    vmax2 = aux[AUX_VMAX2]
    acc = 0
    rej = 0
    exc = 0
    while acc < n_target:
        gmax = majorant(vmax2, margin)
        raised = False
        for _ in range(batch):
            slot = k % PREFETCH
            i = ri[slot]
            j = rj[slot]
            t = ru[slot] * gmax
            if ahead & 3 == 0:
                words = _block(rng, ahead >> 2, 0)
            ri[slot], rj[slot], ru[slot] = _pair_word(words[ahead & 3], nu, nm1)
            _prefetch_row(v, ri[slot])
            _prefetch_row(v, rj[slot])
            ahead += 1
            g2 = _gap2(v, i, j)
            if t * t >= g2:
                rej += 1
                k += 1
                continue
            exc += 1 if g2 > gmax * gmax else 0
            ge = _direction(v, i, j, g2, rng, k, e)
            vi2, vj2 = along(v, i, j, e, ge, params)
            k += 1
            acc += 1
            post = max(vi2, vj2)
            vmax2 = max(vmax2, post)
            if raises(post, gmax):
                raised = True
                break
            if acc == n_target:
                break
        istate[RAISES] += 1 if raised else 0
        istate[BATCHES] += 1
    istate[COUNTER] = k
    counts[ACCEPTED] += acc
    counts[REJECTED] += rej
    counts[EXCEEDED] += exc
    aux[AUX_VMAX2] = vmax2


@njit(parallel=True)
def _rescaled(v, mx, my, mz, scale, scratch):
    """The renormalisation's pass over the particles, a chunk of them per thread: v_k = (v_k - mean) scale,
    scratch[k] = |v_k|^2 (:func:`~sonine.dsmc.kernels.shift_row`, as
    :func:`~sonine.dsmc.kernels.renormalise_classify` does: the same bits); returns max |v_k|^2 (exact in
    any order)."""
    n, d = v.shape
    size = -(-n // _CHUNKS)
    best = np.zeros(_CHUNKS)
    for c in prange(_CHUNKS):
        top = 0.0
        for k in range(c * size, min(n, (c + 1) * size)):
            q = shift_row(v, k, d, mx, my, mz, scale)
            scratch[k] = q
            top = max(top, q)
        best[c] = top
    return best.max()


@njit(parallel=True)
def _histogram_threads(q, inv2t, inv_dc, hist):
    """hist[bin of q_k] += 1 for every k (:func:`~sonine.dsmc.kernels.speed_bin`), a chunk of the particles
    per thread into a histogram of its own, then added: the counts of :func:`~sonine.dsmc.kernels._histogram`."""
    n = q.shape[0]
    nb1 = hist.shape[0]
    fnb = np.float64(nb1 - 1)
    size = -(-n // _CHUNKS)
    part = np.zeros((_CHUNKS, nb1), np.int64)
    for c in prange(_CHUNKS):
        for k in range(c * size, min(n, (c + 1) * size)):
            part[c, speed_bin(q[k], inv2t, inv_dc, fnb)] += 1
    for c in range(_CHUNKS):
        for b in range(nb1):
            hist[b] += part[c, b]


@njit
def _close_interval(v, temperature, aux, scratch, moments, hist_row, spread):
    """Renormalise after an interval (zero momentum, T = ``temperature``; with ``moments`` of length
    11 a snapshot into it and ``hist_row``), reset the bound of max|v|^2 and add ln(T_before / T).

    :func:`~sonine.dsmc.kernels.renormalise_classify`; with ``spread`` its operations, the same bits: its
    sums (momentum, energy, the snapshot's powers) in index order on the calling thread, its passes over
    single particles (the rescale, the histogram) on the threads (on one thread, a little slower)."""
    if not spread:
        t_old, vmax2, _ = renormalise_classify(v, temperature, 0.0, np.zeros(0, np.uint8), np.zeros(0, np.int64),
                                               moments, hist_row, aux[AUX_INV_DC], scratch)
        aux[AUX_VMAX2] = vmax2
        aux[AUX_LOG_T] += math.log(t_old / temperature)
        return
    n, d = v.shape
    sx, sy, sz, s2 = _sums(v)
    mx, my, mz, t_old, scale = shift_and_scale(sx, sy, sz, s2, n, d, temperature)
    vmax2 = _rescaled(v, mx, my, mz, scale, scratch)
    if moments.shape[0] == 11:
        if hist_row.shape[0] > 0:
            _histogram_threads(scratch[:n], 0.5 / temperature, aux[AUX_INV_DC], hist_row)
        normalise_power_sums(scratch[:n], d, moments)
    aux[AUX_VMAX2] = vmax2
    aux[AUX_LOG_T] += math.log(t_old / temperature)
