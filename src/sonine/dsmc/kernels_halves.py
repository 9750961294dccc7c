r"""The chain of the ``parallel`` backend on two threads, in two halves of each batch, and the
interval driver of the backend.

The chain, its batches, majorants and cuts are those of :mod:`sonine.dsmc.kernels_parallel`;
this module is one more way of processing them, for two threads, with the same bits.  The
rounds of :func:`~sonine.dsmc.kernels_parallel.collide_parallel` pay, per batch, a screen and a
serial level pass over every proposal before the first collision; here each thread runs the
one-by-one loop of :func:`~sonine.dsmc.kernels_parallel.collide_sequential` over its own part of
the batch, testing and colliding in one pass.

Two halves
----------
The batch's pairs and variates do not depend on the state, so they are drawn during the batch
before (below); the first batch of a call, and a batch after a cut, draws its own first, in
parallel.  The batch is then split at ``lo1``: the first part [0, lo1) and the second [lo1, B).  The split
is the scheduler's choice (:data:`FIRST_SHARE`), not the chain's: the bits do not depend on it.

* Thread 0 processes the first part one by one, in index order, exactly as the chain's
  definition does; it stops after the first accepted proposal that raises the majorant or
  that completes the interval's count (the cut, when it falls there).
* Thread 1 first marks both particles of every proposal of the first part (a bit per particle
  in ``touched``), then finds, in index order, the dependents of the second part: a proposal
  with a marked particle is one, and marks its own particles, so that every later proposal on
  them is one too (a bit is per slot, see below: a particle sharing a marked slot counts as
  marked).  It then processes the other proposals of the second
  part one by one, in index order, saving the rows of each accepted one, and stops after its
  first raise or its own ``need``-th accepted proposal (the count, when it falls there).

The threads touch disjoint particles (thread 1 processes only proposals none of whose particles
the first part touches), so they do not race, and every proposal that thread 1 processes sees
the rows of the one-by-one order: no proposal of the first part touches its particles, and every
earlier proposal of the second part that does is one that thread 1 processed before it (a
dependent would have made it a dependent).

When the first part ran to its end, thread 0 goes on with the dependents (thread 1 lists them as
it marks them), in index order, each once thread 1 has passed it, up to the second part's stop:
each comes after every earlier proposal on its particles (those of the first part are done;
those of the second part were processed by thread 1, which has passed them, or are earlier
dependents), and no later proposal of thread 1 touches its particles (they made it a dependent,
so they make every later proposal on them one too).  Thread 1 publishes its progress (the
proposals before index p are done) with a release store and thread 0 reads it with an acquire
load, so the rows that thread 1 wrote are the ones thread 0 reads.  Thread 0 never makes thread 1
wait; what it has not reached when thread 1 is done, or after :data:`SPIN_LIMIT` polls, it
processes after the two parts in the same way, so the loop of the two parts may also run one after
the other (the second part first: then nothing waits).  The cut is then found in index order (the
first raise, or where the count is reached) and the proposals processed after it are undone,
latest first, from their saved rows (:func:`~sonine.dsmc.kernels_parallel.close_batch`): the
state is the one after the cut, bit for bit.  When the cut falls in the first part, thread 0
stopped there and all that thread 1 did is undone (so the first part saves no rows).  When
nothing raised the majorant and the count was not reached, no proposal is cut and none undone:
the parts' own tallies (accepted, exceedances, the largest new |v|^2) are what that scan would
find, and stand in for it.

The next batch's draw
---------------------
Each thread, done with its share of the batch, draws the pairs and variates of the next batch
(counters k0 + B .., the next batch's when this one is not cut) into the second of two buffers, in
chunks of :data:`_AHEAD_CHUNK` proposals that the threads take in turn with an atomic
fetch-and-add (:func:`~sonine.dsmc.kernels._fetch_add`): the thread done first does most of
them, in the time it would have waited for the other.  A proposal's numbers are a pure function
of its counter, so who draws them changes nothing; after a cut the next batch starts elsewhere
and draws its own (at N = 1e5 over 10 intervals, 10 of 459 batches: the first of each call).  This
took the draw's parallel launch, and most of its time, off each batch (same-process A/B of the
two versions at N = 1e5 and 1e6, two threads: 1.10-1.16x).

Cost: a proposal of the second part is a dependent with probability about 4 lo1 / N (about
2.4 B / N); thread 1 also does the marking, so the first part is made the larger; the
dependents, processed behind thread 1, overlap with the rest of its part.  A mark is a bit,
in slot p mod 2^20 (a particle sharing its slot with one of the first part is then deferred too,
harmless: about 4 lo1 / 2^20 of the second part above N = 2^20), so the bits take at most 128 KiB
and stay in the L1 or L2 cache; they are cleared at each batch.  (A byte per slot, with a fresh
mark per batch and prefetched with the rows, took 1.9 times as long in an A/B of the
two versions' marking alone at N = 1e5 and 1e6; the bits take about 2 ns a proposal,
``benchmarks/bench_parallel.py --units``.)
"""

from __future__ import annotations


import numpy as np
from numba import prange

from sonine._jit import njit
from sonine.dsmc.kernels import (
    AUX_VMAX2,
    _fetch_add,
    _load_acquire,
    _store_release,
)
from sonine.dsmc.kernels_parallel import (
    COUNTER,
    PREFETCH,
    _TMASK,
    _close_interval,
    _collide,
    _draw,
    _draw_range,
    _gap2,
    _mark,
    _marked,
    _prefetch_pair,
    _process,
    close_batch,
    collide_parallel,
    collide_sequential,
    count_batch,
    majorant,
    raises,
)

__all__ = ["FIRST_SHARE", "collide_halves", "parallel_intervals"]

#: Share of a batch that thread 0 processes (thread 1 also marks that part's particles).
FIRST_SHARE = 0.6
# _part's summary slots: last proposal it looked at, proposals it deferred, accepted, a raise, exceedances
_STOP, _DEFERRED, _GOT, _RAISED, _EXC = 0, 1, 2, 3, 4
# slots of collide_halves' sync array: thread 1's progress, whether it is done, its dependents listed, the
# next chunk of the next batch to draw
_PROGRESS, _DONE, _LISTED, _AHEAD = 0, 1, 2, 3
# proposals in a chunk of the next batch's draw
_AHEAD_CHUNK = 256
# thread 1 publishes its progress every _PUBLISH + 1 proposals
_PUBLISH = 15
#: Polls of thread 1's progress before thread 0 leaves the rest of the dependents to the serial pass
#: (a bound for a thread 1 that does not run: the result is the same either way).
SPIN_LIMIT = 1 << 20
# scheduler codes of parallel_intervals
ONE_BY_ONE, HALVES, ROUNDS_SCHEDULER = 0, 1, 2
# the scheduler code of :func:`sonine.dsmc.kernels_parts.parts_intervals` (a kernel of its own)
PARTS = 3


@njit
def _stamp(lo, hi, pi, pj, touched):
    """The bits of both particles' slots of the proposals lo .. hi-1 set in ``touched`` (a bit per slot,
    p & _TMASK, as in the rounds' level pass: 128 KiB at most, in cache; above N = 2^20 two particles
    may share a bit, which only defers a few more proposals), cleared first."""
    touched[:] = 0
    for b in range(lo, hi):
        _mark(touched, pi[b] & _TMASK)
        _mark(touched, pj[b] & _TMASK)


@njit
def _dependents(lo, hi, pi, pj, touched, dep, dlist):
    """dep[b] = 1 for the proposals b of lo .. hi-1 on a slot whose bit is set in ``touched``, in index
    order, each setting its own slots' bits (so that every later one on them is a dependent too); their
    indices go to ``dlist`` in order; returns their number."""
    nd = 0
    for b in range(lo, hi):
        si = pi[b] & _TMASK
        sj = pj[b] & _TMASK
        d = (_marked(touched, si) | _marked(touched, sj)) != 0
        if d:
            _mark(touched, si)
            _mark(touched, sj)
            dlist[nd] = b
            nd += 1
        dep[b] = d
    return nd


@njit
def _part(v, k0, lo, hi, need, params, rng, gmax, pi, pj, pu, dep, post, over, saved, summary, peaks, t, sync,
          save, publish):
    """Proposals lo .. hi-1 of the batch at k0, one by one in index order on the calling thread (their
    rows prefetched PREFETCH ahead), each as :func:`~sonine.dsmc.kernels_parallel._process` does,
    skipping the dependents (``dep``); stops after the first raise or the ``need``-th accepted.
    ``summary``: the last proposal looked at, the accepted, a raise (0/1), the exceedances;
    ``peaks[t]``: the largest new |v|^2.  With ``save`` the rows of its accepted proposals are saved
    for an undo (the halves' part 1; part 0 need not: a cut there stops it, and nothing before a cut
    is undone); with ``publish`` its progress goes to ``sync`` (the halves' part 1,
    :func:`_deferred_behind`).  The parts of :mod:`~sonine.dsmc.kernels_parts` run it too."""
    e = np.zeros(v.shape[1])
    for b in range(lo, hi):
        post[b] = -1.0
    for b in range(lo, min(hi, lo + PREFETCH)):
        _prefetch_pair(v, pi, pj, b)
    got = 0
    exc = 0
    peak = 0.0
    raised = False
    b = lo
    while b < hi:
        if publish and b & _PUBLISH == 0:
            # every proposal before b is done (not at every b: while thread 0 polls, each store costs a
            # cache-line transfer)
            _store_release(sync, _PROGRESS, b)
        if b + PREFETCH < hi:
            _prefetch_pair(v, pi, pj, b + PREFETCH)
        if dep[b]:  # its rows may be another thread's just now: not even read
            b += 1
            continue
        i = pi[b]
        j = pj[b]
        g2 = _gap2(v, i, j)
        u = pu[b] * gmax
        if u * u < g2:  # _process's test, written out: _part needs the new |v|^2, and saves only on part 1
            got += 1
            top = _collide(v, b, k0 + b, i, j, g2, gmax, params, rng, post, over, saved, e, save)
            exc += 1 if over[b] else 0
            peak = max(peak, top)
            raised = raises(top, gmax)
            if raised or got == need:
                break
        b += 1
    stop = min(b, hi - 1)
    summary[_STOP] = stop
    summary[_GOT] = got
    summary[_RAISED] = 1 if raised else 0
    summary[_EXC] = exc
    peaks[t] = peak
    if publish:
        _store_release(sync, _PROGRESS, stop + 1)
        _store_release(sync, _DONE, 1)


@njit
def _deferred_behind(v, k0, q, dlist, gmax, params, rng, pi, pj, pu, post, over, saved, sync, wait, summary, peaks):
    """The dependents dlist[q], dlist[q+1], ... in index order on the calling thread (their rows
    prefetched ahead), each once thread 1 has passed it (``sync[_PROGRESS]``, read with acquire order);
    stops at the first that thread 1 has not passed when it is done (``sync[_DONE]``: that one and the
    rest are past its stop), after a raise, or, with ``wait`` (the overlap), after SPIN_LIMIT polls
    (the rest then wait for the serial pass).  Adds to ``summary`` (the accepted, a raise, the
    exceedances) and ``peaks[2]``; returns the next q."""
    nd = _load_acquire(sync, _LISTED)
    spins = 0
    while nd < 0 and wait and spins < SPIN_LIMIT:
        spins += 1
        nd = _load_acquire(sync, _LISTED)
    e = np.zeros(v.shape[1])
    for r in range(q, min(nd, q + PREFETCH)):
        _prefetch_pair(v, pi, pj, dlist[r])
    got = 0
    exc = 0
    peak = 0.0
    raised = False
    while q < nd:
        b = dlist[q]
        if b >= _load_acquire(sync, _PROGRESS):
            if not wait or spins >= SPIN_LIMIT:
                break
            # thread 1 stores its last progress before it says it is done: read again after that
            if _load_acquire(sync, _DONE) == 1 and b >= _load_acquire(sync, _PROGRESS):
                break
            spins += 1
            continue
        if q + PREFETCH < nd:
            _prefetch_pair(v, pi, pj, dlist[q + PREFETCH])
        _process(v, b, k0, pi, pj, pu, gmax, params, rng, post, over, saved, e)
        q += 1
        if post[b] >= 0.0:
            got += 1
            exc += 1 if over[b] else 0
            peak = max(peak, post[b])
            if raises(post[b], gmax):
                raised = True
                break
    # the tallies are written once (these small arrays may share a line with ``sync``)
    summary[_GOT] += got
    summary[_EXC] += exc
    if raised:
        summary[_RAISED] = 1
    peaks[2] = max(peaks[2], peak)
    return q


@njit
def _draw_ahead(n, k0, batch, rng, pi, pj, pu, sync):
    """The pairs and variates of the next batch if it starts at counter k0 (no cut in this one), in
    chunks of _AHEAD_CHUNK proposals, each taken by the one of the threads that asks first
    (``sync[_AHEAD]``, the next chunk): the thread done first does most of them."""
    while True:
        lo = _fetch_add(sync, _AHEAD, 1) * _AHEAD_CHUNK
        if lo >= batch:
            return
        _draw_range(n, lo, min(batch, lo + _AHEAD_CHUNK), k0, rng, pi, pj, pu)


@njit(parallel=True)
def _both_parts(v, k0, lo1, batch, need, params, rng, gmax, pi, pj, pu, touched, dep, dlist, post, over, saved,
                summaries, peaks, sync, npi, npj, npu):
    """The two parts at once, iteration 1 - t of the loop part t (Numba gives each of the two
    iterations a thread of its own), then, on thread 0 and unless its part was cut, the dependents
    behind thread 1; then each thread draws chunks of the next batch (npi, npj, npu: its proposals
    from counter k0 + batch on) until none is left.  Run one after the other in loop order, or in
    any order, they give the same result: part 1 first then never waits."""
    for it in prange(2):
        if it == 0:
            _stamp(0, lo1, pi, pj, touched)
            nd = _dependents(lo1, batch, pi, pj, touched, dep, dlist)
            summaries[1, _DEFERRED] = nd
            _store_release(sync, _LISTED, nd)
            _part(v, k0, lo1, batch, need, params, rng, gmax, pi, pj, pu, dep, post, over, saved, summaries[1], peaks,
                  1, sync, True, True)
            _draw_ahead(v.shape[0], k0 + batch, batch, rng, npi, npj, npu, sync)
        else:
            _part(v, k0, 0, lo1, need, params, rng, gmax, pi, pj, pu, dep, post, over, saved, summaries[0], peaks, 0,
                  sync, False, False)
            if summaries[0, _RAISED] == 0 and summaries[0, _GOT] < need:
                summaries[2, _STOP] = _deferred_behind(v, k0, 0, dlist, gmax, params, rng, pi, pj, pu, post, over,
                                                       saved, sync, True, summaries[2], peaks)
            _draw_ahead(v.shape[0], k0 + batch, batch, rng, npi, npj, npu, sync)


@njit
def collide_halves(v, n_target, params, rng, istate, aux, counts, batch, margin, touched):
    """:func:`~sonine.dsmc.kernels_parallel.collide_parallel`'s chain on two threads, each batch in two
    parts (see the module notes): the same bits.  ``touched``: ceil(min(N, 2^20) / 64) uint64 scratch, a bit
    per slot.  ``istate[ROUNDS]`` counts the phases (the two parts, and the
    dependents when there were any, wherever they were processed)."""
    n, dc = v.shape
    post = np.empty(batch)
    over = np.zeros(batch, np.bool_)
    saved = np.empty((batch, 2, dc))
    # the pairs and variates of this batch and of the next, drawn during this one (row 1 - cur)
    pairs_i = np.empty((2, batch), np.int64)
    pairs_j = np.empty((2, batch), np.int64)
    pairs_u = np.empty((2, batch))
    cur = 0
    ahead = np.int64(-1)  # the counter from which row 1 - cur holds a batch's proposals (-1: none)
    dep = np.zeros(batch, np.bool_)
    dlist = np.empty(batch, np.int64)
    summaries = np.zeros((3, 5), np.int64)
    peaks = np.zeros(3)
    # thread 1's progress (every proposal before it done), whether it is done, its dependents (-1: not yet
    # listed), the next chunk of the next batch's draw
    sync = np.zeros(4, np.int64)
    lo1 = max(1, min(batch - 1, int(batch * FIRST_SHARE)))
    vmax2 = aux[AUX_VMAX2]
    acc = 0
    while acc < n_target:
        k0 = istate[COUNTER]
        gmax = majorant(vmax2, margin)
        need = n_target - acc
        summaries[:, :] = 0
        peaks[:] = 0.0
        sync[_PROGRESS] = lo1
        sync[_DONE] = 0
        sync[_LISTED] = -1
        sync[_AHEAD] = 0
        if ahead == k0:  # the last batch was not cut: this one was drawn during it
            cur = 1 - cur
        pi = pairs_i[cur]
        pj = pairs_j[cur]
        pu = pairs_u[cur]
        if ahead != k0:
            _draw(n, batch, k0, rng, pi, pj, pu)
        _both_parts(v, k0, lo1, batch, need, params, rng, gmax, pi, pj, pu, touched, dep, dlist, post, over, saved,
                    summaries, peaks, sync, pairs_i[1 - cur], pairs_j[1 - cur], pairs_u[1 - cur])
        ahead = k0 + batch
        # a phase for the dependents when there are any (processed or not); when the first part was
        # not cut, those that thread 0 did not reach behind thread 1 come next
        phases = 1 if summaries[1, _DEFERRED] == 0 else 2
        q = summaries[2, _STOP]
        if (summaries[0, _RAISED] + summaries[2, _RAISED] == 0 and summaries[0, _GOT] < need
                and q < summaries[1, _DEFERRED]):
            _deferred_behind(v, k0, q, dlist, gmax, params, rng, pi, pj, pu, post, over, saved, sync, False,
                             summaries[2], peaks)
        got = summaries[0, _GOT] + summaries[1, _GOT] + summaries[2, _GOT]
        if summaries[0, _RAISED] + summaries[1, _RAISED] + summaries[2, _RAISED] == 0 and got < need:
            # no cut: every proposal of the batch stands, and close_batch's scan would find what the
            # parts counted (the same counters and bound)
            vmax2 = max(vmax2, peaks[0], peaks[1], peaks[2])
            count_batch(istate, counts, k0, batch - 1, got, False, phases, 0,
                        summaries[0, _EXC] + summaries[1, _EXC] + summaries[2, _EXC])
        else:
            got, vmax2 = close_batch(v, k0, batch, need, gmax, vmax2, pi, pj, post, over, saved, phases, istate,
                                     counts)
        acc += got
    aux[AUX_VMAX2] = vmax2


@njit
def parallel_intervals(v, per_interval, params, temperature, rng, istate, aux, counts, scratch, moments_out,
                       hist_out, hist_row, sample, batch, margin, scheduler=ROUNDS_SCHEDULER):
    """The parallel backend over ``len(per_interval)`` intervals of accepted collisions, renormalising
    (and with ``sample`` taking snapshot k into ``moments_out[k]``, ``hist_out[hist_row[k]]``) after
    each, as :func:`sonine.dsmc.kernels.reference_intervals` does.  ``scheduler``: ONE_BY_ONE (one
    thread), HALVES (two threads, :func:`collide_halves`) or ROUNDS_SCHEDULER (any number,
    :func:`~sonine.dsmc.kernels_parallel.collide_parallel`): the same bits."""
    touched = np.zeros((min(v.shape[0], _TMASK + 1) + 63) // 64 if scheduler == HALVES else 0, np.uint64)
    for k in range(per_interval.shape[0]):
        if scheduler == ONE_BY_ONE:
            collide_sequential(v, per_interval[k], params, rng, istate, aux, counts, batch, margin)
        elif scheduler == HALVES:
            collide_halves(v, per_interval[k], params, rng, istate, aux, counts, batch, margin, touched)
        else:
            collide_parallel(v, per_interval[k], params, rng, istate, aux, counts, batch, margin)
        spread = scheduler != ONE_BY_ONE
        if sample:
            _close_interval(v, temperature, aux, scratch, moments_out[k], hist_out[hist_row[k]], spread)
        else:
            _close_interval(v, temperature, aux, scratch, np.zeros(0), hist_out[0], spread)
