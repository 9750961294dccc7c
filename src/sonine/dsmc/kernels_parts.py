r"""The chain of the ``parallel`` backend on any number of threads, in P contiguous parts of each batch.

The chain, its batches, majorants and cuts are those of :mod:`sonine.dsmc.kernels_parallel`; this
module is one more way of processing them (the ``parts`` scheduler), with the same bits.  It
generalises the two halves of :mod:`sonine.dsmc.kernels_halves` to P parts, one per thread, and
leaves out the serial pass over every proposal that the rounds need (their level pass).

P parts
-------
The batch [0, B) is split into P contiguous parts [lo_t, hi_t), t = 0 .. P-1 (equal shares; P is
the scheduler's choice, the thread count, not the chain's: the bits do not depend on it).

1. **Draw and stamp** (in parallel, a part per thread): part t draws its proposals' pairs and
   variates (Philox, as everywhere) and writes its key base + t into the owner slot of both
   particles of each with an atomic minimum (:func:`~sonine.dsmc.kernels._fetch_min`).  After the
   loop, owner[s] is the key of the first part that touches slot s (p mod 2^20 for particle p, as in
   the halves: two particles sharing a slot are treated as one, which only defers a few more).
   Keys of the e-th batch of a call are (2^54 - e) 2^8 + t: a later batch's keys are below every
   earlier one, so the table is never cleared and a slot holding an older key reads as untouched.
2. **The parts** (in parallel, a part per thread): part t processes its proposals one by one, in
   index order, as the chain's definition does, except its *dependents*: a proposal with a
   particle that an earlier part touches (owner key below base + t) or that an earlier dependent of
   part t touches (a bit per slot in the part's own bitmap, set by each dependent) is not even
   read: it is listed and left for the serial pass.  Part t stops after its first accepted proposal
   that raises the majorant or after its own ``need``-th accepted (the count, when it falls
   there); parts t >= 1 save the rows of their accepted proposals for an undo.
3. **The dependents** (serially, on the calling thread): every part's dependents in index order
   (part 0 has none), up to the stop of the first part that stopped early, each processed on the
   rows it then sees; it stops after a raise.

Why this is the chain.  Two proposals processed in step 2 by different threads share no slot: a
proposal processed by part t has owner == base + t on both slots, and a proposal of a later part on
such a slot reads a key below its own and is a dependent.  A proposal processed by part t sees the
rows of the one-by-one order: no earlier part touches its slots, and every earlier proposal of part t
that does was processed before it (a dependent would have made it a dependent).  A dependent d
comes after every earlier proposal on its slots (the parts are done, earlier dependents precede it
in the serial pass), and no later proposal on its slots was processed in step 2 (a later one of its
part met d's bit, one of a later part a key at most d's part's).  So every proposal sees the rows
of the one-by-one order: a topological order of the batch's dependency graph.

The cut.  The first part that stopped early (in part order) bounds the cut: its stop is a raise or
the count reached within the proposals before it; every proposal before that stop is processed
(in step 2 or 3), except the dependents after a dependent that raises the majorant, which lie after
that raise and so after the cut.  When no part stopped, no dependent raised and the count was not reached, the
whole batch stands and the parts' tallies are the counters.  Otherwise
:func:`~sonine.dsmc.kernels_parallel.close_batch` finds the cut in index order and undoes, latest
first, the proposals processed after it (part 0 saves no rows: a cut in it stops it there, and it
has no dependents, so nothing of it is undone).

Cost (``benchmarks/bench_parallel.py --schedulers``, one thread, d = 3, eps = 0.5).  Per proposal,
in parallel: the one-by-one loop's work, the draw in a pass of its own, two atomic minima (about
13 ns together even with the state in cache: a locked step waits for the ones before it) and the
classification's two reads of the owner table (8 bytes a slot, 8 MiB above N = 2^20); in all 2.5-4.1
times the one-by-one chain's work on one thread.  Serially, per batch, only the dependents (a
proposal of part t is one with probability about 4 t B / (P N): 9-11 % of the batch at N = 1e5,
B = N/16, 2.5-3.3 % at N = 1e6, B = 16384) and two parallel launches.  The rounds of
:func:`~sonine.dsmc.kernels_parallel.collide_parallel` do 1.7-2.0 times the chain's work, but their
level pass over every proposal is serial (26-36 ns per collision), which caps them at four to six
times the one-by-one chain on any number of threads; the parts' serial share is 4-14 ns per
collision, and both add the renormalisation's sums after each interval (about 2 ns per collision;
its rescale runs on the threads).  Spread over T threads, the parts draw level with the rounds at about T = 12, hence
:data:`~sonine.dsmc.parallel.PARTS_FROM` (an extrapolation from one thread).
"""

from __future__ import annotations

import numpy as np
from numba import prange

from sonine._jit import njit
from sonine.dsmc.kernels import AUX_VMAX2, _fetch_min, _prefetch_slot
from sonine.dsmc.kernels_halves import _DEFERRED, _EXC, _GOT, _RAISED, _STOP, _part
from sonine.dsmc.kernels_parallel import (
    COUNTER,
    PREFETCH,
    _TMASK,
    _close_interval,
    _draw_range,
    _mark,
    _marked,
    _prefetch_pair,
    _process,
    close_batch,
    count_batch,
    majorant,
    raises,
)

__all__ = ["MAX_PARTS", "collide_parts", "owner_table", "parts_intervals"]

#: Most parts of a batch: a part's number is the low 8 bits of its key.
MAX_PARTS = 256
_PART_BITS = 8
# batch e of a call has the keys (_EPOCH_TOP - e) * 2^8 + t (a call has fewer than 2^54 batches)
_EPOCH_TOP = np.int64(1 << 54)


@njit
def owner_table(n):
    """The owner slots of N particles (p mod 2^20 for particle p), holding no key yet."""
    return np.full(min(n, _TMASK + 1), np.iinfo(np.int64).max, np.int64)


@njit(parallel=True)
def _draw_and_stamp(n, k0, bounds, rng, pi, pj, pu, owner, base):
    """Step 1, a part per iteration: part t's pairs and variates (counters k0 + lo_t ..) drawn, and its
    key base + t put into the owner slot of both particles of each with an atomic minimum."""
    for t in prange(bounds.shape[0] - 1):
        lo = bounds[t]
        hi = bounds[t + 1]
        _draw_range(n, lo, hi, k0, rng, pi, pj, pu)
        key = base + t
        for b in range(lo, min(hi, lo + PREFETCH)):
            _prefetch_slot(owner, pi[b] & _TMASK)
            _prefetch_slot(owner, pj[b] & _TMASK)
        for b in range(lo, hi):
            if b + PREFETCH < hi:  # a locked step waits for its line: fetch the lines ahead (W 3.4-3.6 against
                # 4.3-5.9 without, N = 1e6, bench_parallel.py --schedulers --sizes 1e6 --parts 16)
                _prefetch_slot(owner, pi[b + PREFETCH] & _TMASK)
                _prefetch_slot(owner, pj[b + PREFETCH] & _TMASK)
            _fetch_min(owner, pi[b] & _TMASK, key)
            _fetch_min(owner, pj[b] & _TMASK, key)


@njit
def _own_part(v, k0, lo, hi, need, params, rng, gmax, pi, pj, pu, owner, key, mark, dep, dlist, post, over, saved,
              summary, peaks, t):
    """Step 2 for part t (proposals lo .. hi-1, key ``key``): its dependents found first (dep[b], listed in
    dlist[lo:]; ``mark`` the part's bitmap, left cleared), then the others one by one in index order by
    the halves' loop (:func:`~sonine.dsmc.kernels_halves._part`), parts t >= 1 saving their accepted
    rows; stops after the first raise or the ``need``-th accepted.  Fills ``summary`` and peaks[t]."""
    nd = 0
    for b in range(lo, hi):  # a loop of its own: its reads of the owner slots overlap
        si = pi[b] & _TMASK
        sj = pj[b] & _TMASK
        d = owner[si] < key or owner[sj] < key or (nd > 0 and (_marked(mark, si) | _marked(mark, sj)) != 0)
        if d:
            _mark(mark, si)
            _mark(mark, sj)
            dlist[lo + nd] = b
            nd += 1
        dep[b] = d
    for q in range(nd):  # only the dependents set bits: their words back to zero
        d = dlist[lo + q]
        mark[(pi[d] & _TMASK) >> 6] = np.uint64(0)
        mark[(pj[d] & _TMASK) >> 6] = np.uint64(0)
    _part(v, k0, lo, hi, need, params, rng, gmax, pi, pj, pu, dep, post, over, saved, summary, peaks, t,
          np.zeros(1, np.int64), t > 0, False)
    summary[_DEFERRED] = nd


@njit(parallel=True)
def _all_parts(v, k0, bounds, need, params, rng, gmax, pi, pj, pu, owner, base, marks, dep, dlist, post, over,
               saved, summaries, peaks):
    """Step 2: the parts at once, a part per iteration (in any order, the same result)."""
    for t in prange(bounds.shape[0] - 1):
        _own_part(v, k0, bounds[t], bounds[t + 1], need, params, rng, gmax, pi, pj, pu, owner, base + t, marks[t],
                  dep, dlist, post, over, saved, summaries[t], peaks, t)


@njit
def _dependents(v, k0, bounds, stop, dlist, summaries, gmax, params, rng, pi, pj, pu, post, over, saved, e):
    """Step 3: the parts' dependents in index order up to proposal ``stop``, on the calling thread (rows
    prefetched ahead within a part); stops after a raise.  Returns (accepted, exceedances, the largest
    new |v|^2, a raise)."""
    got = 0
    exc = 0
    peak = 0.0
    for t in range(1, bounds.shape[0] - 1):
        lo = bounds[t]
        if lo > stop:
            break
        nd = summaries[t, _DEFERRED]
        for q in range(min(nd, PREFETCH)):
            _prefetch_pair(v, pi, pj, dlist[lo + q])
        for q in range(nd):
            b = dlist[lo + q]
            if b > stop:
                break
            if q + PREFETCH < nd:
                _prefetch_pair(v, pi, pj, dlist[lo + q + PREFETCH])
            _process(v, b, k0, pi, pj, pu, gmax, params, rng, post, over, saved, e)
            if post[b] >= 0.0:
                got += 1
                exc += 1 if over[b] else 0
                peak = max(peak, post[b])
                if raises(post[b], gmax):
                    return got, exc, peak, True
    return got, exc, peak, False


@njit
def collide_parts(v, n_target, params, rng, istate, aux, counts, batch, margin, parts, owner, epoch):
    """:func:`~sonine.dsmc.kernels_parallel.collide_parallel`'s chain, each batch in ``parts`` parts
    (see the module notes; at most :data:`MAX_PARTS` and B): the same bits.  ``owner``: the owner slots
    (:func:`owner_table`), ``epoch[0]``: the batches that used them (advanced).  ``istate[ROUNDS]``
    counts the phases (the parts, and one more when any part listed dependents, processed or not)."""
    n, dc = v.shape
    parts = max(1, min(parts, batch, MAX_PARTS))
    bounds = np.empty(parts + 1, np.int64)
    for t in range(parts + 1):
        bounds[t] = (batch * t) // parts
    pi = np.empty(batch, np.int64)
    pj = np.empty(batch, np.int64)
    pu = np.empty(batch)
    post = np.empty(batch)
    over = np.zeros(batch, np.bool_)
    saved = np.empty((batch, 2, dc))
    dlist = np.empty(batch, np.int64)
    dep = np.zeros(batch, np.bool_)
    marks = np.zeros((parts, (owner.shape[0] + 63) >> 6), np.uint64)
    summaries = np.zeros((parts, 5), np.int64)
    peaks = np.zeros(parts)
    e = np.zeros(dc)
    vmax2 = aux[AUX_VMAX2]
    acc = 0
    while acc < n_target:
        k0 = istate[COUNTER]
        gmax = majorant(vmax2, margin)
        need = n_target - acc
        base = (_EPOCH_TOP - epoch[0]) << _PART_BITS
        epoch[0] += 1
        _draw_and_stamp(n, k0, bounds, rng, pi, pj, pu, owner, base)
        _all_parts(v, k0, bounds, need, params, rng, gmax, pi, pj, pu, owner, base, marks, dep, dlist, post, over,
                   saved, summaries, peaks)
        stop = batch - 1
        for t in range(parts):
            if summaries[t, _RAISED] == 1 or summaries[t, _GOT] == need:
                stop = summaries[t, _STOP]
                break
        dgot, dexc, dpeak, draised = _dependents(v, k0, bounds, stop, dlist, summaries, gmax, params, rng, pi, pj,
                                                 pu, post, over, saved, e)
        got = summaries[:, _GOT].sum() + dgot
        phases = 1 if summaries[:, _DEFERRED].sum() == 0 else 2
        if summaries[:, _RAISED].sum() == 0 and not draised and got < need:
            # no cut: every proposal of the batch stands, and close_batch's scan would find these counters
            vmax2 = max(vmax2, peaks.max(), dpeak)
            count_batch(istate, counts, k0, batch - 1, got, False, phases, 0, summaries[:, _EXC].sum() + dexc)
        else:
            got, vmax2 = close_batch(v, k0, batch, need, gmax, vmax2, pi, pj, post, over, saved, phases, istate,
                                     counts)
        acc += got
    aux[AUX_VMAX2] = vmax2


@njit
def parts_intervals(v, per_interval, params, temperature, rng, istate, aux, counts, scratch, moments_out, hist_out,
                    hist_row, sample, batch, margin, parts):
    """:func:`~sonine.dsmc.kernels_halves.parallel_intervals` with each batch in ``parts`` parts
    (:func:`collide_parts`): the same intervals, renormalisations, snapshots and bits.  A kernel of its
    own, compiled only where it runs (from :data:`~sonine.dsmc.parallel.PARTS_FROM` threads on)."""
    owner = owner_table(v.shape[0])
    epoch = np.zeros(1, np.int64)
    for k in range(per_interval.shape[0]):
        collide_parts(v, per_interval[k], params, rng, istate, aux, counts, batch, margin, parts, owner, epoch)
        if sample:
            _close_interval(v, temperature, aux, scratch, moments_out[k], hist_out[hist_row[k]], True)
        else:
            _close_interval(v, temperature, aux, scratch, np.zeros(0), hist_out[0], True)
