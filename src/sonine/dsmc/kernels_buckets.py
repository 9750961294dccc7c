r"""The ``buckets`` backend: the exact jump chain with the tighter majorant |v_i| + |v_j|.

Same process and jump chain as :mod:`sonine.dsmc.kernels` (SPEC section 1): each accepted
collision is the pair (i, j) with probability proportional to |g_ij|, then e from its exact
conditional law (the ``fast`` backend's scattering, :func:`sonine.dsmc.kernels._scatter`).

Majorant
--------
Speeds are sorted into K = :data:`N_BUCKETS` buckets of width h = :data:`BUCKET_WIDTH` sqrt(T)
(T = 1 after each renormalisation): particle k is in bucket b(k) = min(floor(|v_k| / h), K - 1),
so |v_k| < U_b = m_b h with the integer weight m_b = b + 1 below the top bucket; the top one
(|v| >= (K - 1) h) has m_top >= max|v| / h, raised whenever a particle outruns it.  Since
|g_ij| <= |v_i| + |v_j| in any frame, B_ij = U_b(i) + U_b(j) (times 1 + 1e-12 against round-off)
bounds every pair rate.

Proposals (composition-rejection over the buckets)
--------------------------------------------------
Bucket b has cap_b >= n_b slots (its n_b members in slots 0..n_b-1, the rest empty).  A proposal
is the ordered pair

    (b, s): bucket b with probability cap_b m_b / W, W = sum_b cap_b m_b, slot s uniform in
            [0, cap_b); an empty slot is rejected, else i = the particle in it;
    j uniform in 0..N-1 (j = i gives g = 0: rejected),

so particle i is proposed with probability m_b(i) / W, the unordered pair {i, j} with
probability (m_b(i) + m_b(j)) / (W N), and it is accepted with probability |g_ij| / B_ij:
every pair collides at a rate proportional to |g_ij| (exact thinning).  The capacities keep
the law of (b, s) fixed while the particles move between buckets: one 64-bit word w gives
r = floor(w W / 2^64), the bucket is the first b with r < C_b = sum_{c <= b} cap_c m_c (exact
integers; a guide table indexed by the top bits of w starts the search), and the slot comes
from the low word (:mod:`sonine.dsmc.rng`).  A second word gives j and the acceptance variate.

Every collision moves its two particles to their new buckets (swap-remove from the old
list, append to the new one), so b(k) always holds for the current speeds.  A bucket that
fills up gets more slots and a particle above the top bound raises it; either gives a new
proposal law from the next proposal on (rare: about 15 per renormalisation interval at
N = 1e5).  After every renormalisation the buckets are rebuilt from the |v_k|^2 that pass
writes.  For N >= PREFETCH_MIN the proposal words are drawn LOOKAHEAD proposals ahead and the
rows of j and of the particle in i's slot are prefetched (hints only).

At eps = 0.5, d = 3 the acceptance is 0.60-0.63 against 0.30 for ``fast``, but each proposal
and each collision costs more (the bucket search, two random words, the list updates of
about 1.6 bucket changes per collision, and a data-dependent branch per proposal where the
fast backend screens in branch-free batches): on the shared 2-core test machine it ran at
0.55-0.66, 0.46-0.52 and 0.30 times the fast backend's rate at N = 1e4, 1e5, 1e6
(``benchmarks/bench_dsmc.py --engine``, docs/reference/speed.md).  It is kept as an exact,
tested alternative, not as the default.
"""

from __future__ import annotations

import math

import numpy as np

from sonine._jit import njit
from sonine.dsmc.kernels import (
    LOOKAHEAD,
    PREFETCH_MIN,
    SAFETY,
    _LMASK,
    _mul_index,
    _mulhi,
    _prefetch_row,
    _scatter,
    renormalise_classify,
    tally,
)
from sonine.dsmc.rng import next_u64, save_state, to_unit

__all__ = ["BUCKET_WIDTH", "GUIDE", "N_BSTATE", "N_BUCKETS", "build_buckets", "collide_buckets",
           "run_intervals_buckets"]

#: Number of speed buckets (the last one open above).
N_BUCKETS = 24
#: Bucket width in units of the thermal speed sqrt(T) at the last renormalisation.
BUCKET_WIDTH = 0.25
#: Entries of the guide table that starts the bucket search (a power of 2).
GUIDE = 1024
_GSHIFT = np.uint64(64 - 10)
# bstate slots (int64)
M_TOP = 0  # integer weight of the top bucket: U_top = M_TOP h
MOVES = 1  # bucket changes (statistics)
TABLES = 2  # proposal tables built (statistics: one per renormalisation plus one per overflow)
EMPTY = 3  # proposals of an empty slot (statistics)
N_BSTATE = 4

_K = N_BUCKETS


@njit(inline="always")
def _bucket(q, inv_h):
    """Bucket of a particle with |v|^2 = q: min(floor(|v| / h), K - 1)."""
    return min(np.int64(math.sqrt(q) * inv_h), _K - 1)


@njit
def _tables(h, cnt, cap, cum, bound, guide, bstate):
    """Capacities and the fixed proposal law: cap_b = n_b + slack, C_b = sum_{c <= b} cap_c m_c, guide table.

    guide[t] = the bucket of r = floor(t W / GUIDE): a word w with top bits t gives
    r = floor(w W / 2^64) >= that, so the search only steps up from there.
    """
    total = 0
    for b in range(_K):
        c = cnt[b] + max(16, cnt[b] >> 5)
        cap[b] = c
        m = b + 1 if b < _K - 1 else bstate[M_TOP]
        total += c * m
        cum[b] = total
        bound[b] = m * h * SAFETY
    b = 0
    for t in range(GUIDE):
        r = (total * t) // GUIDE
        while cum[b] <= r:
            b += 1
        guide[t] = b
    bstate[TABLES] += 1


@njit
def build_buckets(q, h, bkt, pos, lists, cnt, cap, cum, bound, guide, bstate):
    """Sort the particles into buckets from their |v_k|^2 ``q`` (width ``h``) and build the proposal law.

    ``bkt`` (N, 1) uint8, ``pos`` (N,) and ``lists`` (K, N) int32; ``cnt``, ``cap``, ``cum``
    (K,) int64; ``bound`` (K,) the bucket bounds U_b; ``guide`` (GUIDE,) int64; ``bstate`` int64.
    """
    n = q.shape[0]
    inv_h = 1.0 / h
    cnt[:] = 0
    qmax = 0.0
    for k in range(n):
        b = _bucket(q[k], inv_h)
        bkt[k, 0] = b
        pos[k] = cnt[b]
        lists[b, cnt[b]] = k
        cnt[b] += 1
        qmax = max(qmax, q[k])
    bstate[M_TOP] = max(_K, np.int64(math.sqrt(qmax) * inv_h * 1.05) + 1)
    _tables(h, cnt, cap, cum, bound, guide, bstate)


@njit
def collide_buckets(v, n_target, eps, rng_state, aux, counts, h, bkt, pos, lists, cnt, cap, cum, bound, guide,
                    bstate):
    """Perform ``n_target`` accepted collisions with the buckets backend (in place).

    The bucket arrays (see :func:`build_buckets`, width ``h``) must hold the current speeds;
    they are kept exact.  ``aux[0]`` = a bound of max |v|^2 (updated).  See the module notes.
    """
    n, d = v.shape
    three = d == 3
    nu = np.uint64(n)
    inv_h = 1.0 / h
    s0, s1, s2, s3 = rng_state[0], rng_state[1], rng_state[2], rng_state[3]
    vmax2 = aux[0]
    alpha = 0.25 * (1.0 + eps)
    beta = 0.5 * (1.0 + eps)
    prefetch = n >= PREFETCH_MIN
    rw = np.empty(LOOKAHEAD, np.uint64)
    rj = np.empty(LOOKAHEAD, np.int64)
    ru = np.empty(LOOKAHEAD, np.float64)
    for k in range(LOOKAHEAD if prefetch else 0):
        w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
        rw[k] = w
        w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
        ju, r2 = _mul_index(w, nu)
        rj[k] = np.int64(ju)
        ru[k] = to_unit(r2)
        _prefetch_row(v, np.int64(ju))
        _prefetch_row(bkt, np.int64(ju))
    head = 0
    acc = 0
    proposed = 0
    exc = 0
    empty = 0
    moves = 0
    top2 = (bstate[M_TOP] * h) * (bstate[M_TOP] * h)
    while acc < n_target:
        proposed += 1
        w1, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
        w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
        ju, r2 = _mul_index(w, nu)
        if prefetch:
            # the oldest proposal of the ring is used, the fresh one replaces it (i.i.d. words)
            w0 = rw[head]
            j = rj[head]
            u = ru[head]
            rw[head] = w1
            rj[head] = np.int64(ju)
            ru[head] = to_unit(r2)
            _prefetch_row(v, np.int64(ju))
            _prefetch_row(bkt, np.int64(ju))
            # and the row of the particle its slot holds now (a hint: the slot is read again at its turn)
            rf, rf1 = _mul_index(w1, np.uint64(cum[_K - 1]))
            bf = guide[np.int64(w1 >> _GSHIFT)]
            sf = np.int64(_mulhi(rf1, np.uint64(cap[bf])))
            if sf < cnt[bf]:
                _prefetch_row(v, np.int64(lists[bf, sf]))
            head = (head + 1) & _LMASK
            w1 = w0
        else:
            j = np.int64(ju)
            u = to_unit(r2)
        # i: bucket b with probability cap_b m_b / W, slot uniform in [0, cap_b); an empty slot is rejected.
        # (Written out here: a helper taking the arrays costs reference counts on every call.)
        r, r1 = _mul_index(w1, np.uint64(cum[_K - 1]))
        ri = np.int64(r)
        b = guide[np.int64(w1 >> _GSHIFT)]
        while cum[b] <= ri:
            b += 1
        s = np.int64(_mulhi(r1, np.uint64(cap[b])))
        if s >= cnt[b]:
            empty += 1
            continue
        i = np.int64(lists[b, s])
        gx = v[i, 0] - v[j, 0]
        gy = v[i, 1] - v[j, 1]
        g2 = gx * gx + gy * gy
        gz = 0.0
        if three:
            gz = v[i, 2] - v[j, 2]
            g2 += gz * gz
        bij = bound[b] + bound[np.int64(bkt[j, 0])]
        t = u * bij
        if t * t >= g2:  # j = i: g = 0, rejected
            continue
        if g2 > bij * bij:
            exc += 1  # impossible: |g| <= |v_i| + |v_j| < U_b(i) + U_b(j)
        a2, b2, s0, s1, s2, s3 = _scatter(v, i, j, g2, gx, gy, gz, alpha, beta, three, s0, s1, s2, s3)
        acc += 1
        if a2 > vmax2 or b2 > vmax2:
            vmax2 = max(a2, b2)
        # both particles to their new buckets (swap-remove, append); a full bucket or a particle
        # above the top bucket's bound gives a new proposal law (rare)
        rebuild = False
        for side in range(2):
            k = i if side == 0 else j
            q = a2 if side == 0 else b2
            if q >= top2:
                bstate[M_TOP] = np.int64(math.sqrt(q) * inv_h * 1.05) + 1
                top2 = (bstate[M_TOP] * h) * (bstate[M_TOP] * h)
                rebuild = True
            a = np.int64(bkt[k, 0])
            nb = min(np.int64(math.sqrt(q) * inv_h), _K - 1)
            if a != nb:
                p = pos[k]
                last = lists[a, cnt[a] - 1]
                lists[a, p] = last
                pos[last] = p
                cnt[a] -= 1
                c = cnt[nb]
                rebuild |= c == cap[nb]
                lists[nb, c] = k
                pos[k] = c
                cnt[nb] = c + 1
                bkt[k, 0] = nb
                moves += 1
        if rebuild:
            _tables(h, cnt, cap, cum, bound, guide, bstate)
    save_state(rng_state, s0, s1, s2, s3)
    aux[0] = vmax2
    bstate[EMPTY] += empty
    bstate[MOVES] += moves
    tally(counts, acc, proposed - acc, exc)




@njit
def run_intervals_buckets(v, per_interval, eps, temperature, rng_state, aux, counts, hvec, bkt, pos, lists, cnt, cap,
                          cum, bound, guide, bstate, scratch, moments_out, hist_out, hist_row, sample):
    """:func:`sonine.dsmc.kernels.run_intervals` for the buckets backend.

    After each interval: renormalise (T = ``temperature``) and sample exactly as the other
    backends do, then rebuild the buckets (width ``hvec[0]`` = BUCKET_WIDTH sqrt(T)) from
    the |v_k|^2 that pass left in ``scratch``.
    """
    no_flags = np.zeros(0, np.uint8)
    no_list = np.zeros(0, np.int64)
    no_moments = np.zeros(0)
    for k in range(per_interval.shape[0]):
        collide_buckets(v, per_interval[k], eps, rng_state, aux, counts, hvec[0], bkt, pos, lists, cnt, cap, cum,
                        bound, guide, bstate)
        if sample:
            _, vmax2, _ = renormalise_classify(v, temperature, 0.0, no_flags, no_list, moments_out[k],
                                               hist_out[hist_row[k]], aux[1], scratch)
        else:
            _, vmax2, _ = renormalise_classify(v, temperature, 0.0, no_flags, no_list, no_moments,
                                               hist_out[0], aux[1], scratch)
        aux[0] = vmax2
        hvec[0] = BUCKET_WIDTH * math.sqrt(temperature)
        build_buckets(scratch, hvec[0], bkt, pos, lists, cnt, cap, cum, bound, guide, bstate)
