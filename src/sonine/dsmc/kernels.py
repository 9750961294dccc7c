r"""Compiled DSMC kernels: collide, renormalise, sample.

All kernels are pure ``@njit`` functions over arrays and scalars; they advance
the arrays they are given in place and hold no globals.

The process
-----------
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

Majorants
---------
Every acceptance test is against a true upper bound.  Since
|v_i - v_j| <= |v_i| + |v_j| in any frame, g_max = 2 max_k |v_k| (1 + 1e-12)
bounds every |g_ij|; max |v|^2 is updated after every collision (a pair
loses energy but one partner may speed up) and recomputed exactly at every
renormalisation.  A test that finds a rate above its bound can only be
round-off; it is counted ("majorant exceedance", expected and observed 0).

Backends
--------
* ``reference`` - the plain sequential random-pair scheme: i, j uniform
  (distinct), e uniform on the unit sphere (circle), accepted with probability
  |g.e| / g_max, then (eq:eps).  About 9 of 10 proposals are rejected at
  eps = 0.5.
* ``fast`` - the same jump chain, sampled with three exact devices:

  1. e from its exact conditional law p(e) ~ Theta(g.e) |g.e|, so a pair is
     accepted with probability ~ |g| and only |g| is tested; the collision
     model's rule draws e and applies it (``scatter`` of :mod:`sonine.dsmc.rules`).
  2. Two speed classes.  At every renormalisation the particles with
     |v| > V = KAPPA sqrt(T) are flagged "fast" and listed; a particle that
     leaves a collision faster than V is flagged and appended (flags are never
     removed before the next renormalisation, so every unflagged particle has
     |v| <= V at all times).  The pair rate |g| is split into two streams of
     proposals:
     - stream 1: uniform pairs at total rate L1 = G1 N(N-1)/2, G1 = 2V,
       accepted with probability min(|g|, G1)/G1; an unflagged pair has
       |g| <= G1, so for it this is exact thinning;
     - stream 2: a slot a uniform in [0, F_cap) of the fast list (empty
       slot: rejected) and a partner j uniform among the others, at total rate
       L2 = G_x F_cap (N-1), accepted with probability
       (|g| - G1)_+ / (G_x (1 + [j flagged])), G_x = 2 v_cap - G1 >= |g| - G1.
     Together each pair collides at rate min(|g|, G1) + (|g| - G1)_+ = |g|.
     Each proposal is from stream 2 with probability L2/(L1+L2), realised
     as a geometric count-down of stream-1 proposals.  The caps
     F_cap >= (number flagged) and v_cap >= max|v| keep L2 constant; when a
     cap is exceeded the count-down is redrawn (memorylessness) and any
     proposals already drawn after that point are discarded unused.
     At eps = 0.5 this raises the acceptance from 0.18 to 0.30.
  3. Batched screening.  Stream-1 proposals are screened in batches of up to
     BATCH, stopping at the first proposal that shares a particle (or, in a
     hashed table, a table slot) with an earlier one of the batch; that one
     opens the next batch.  The particles of a batch are distinct, so each
     proposal's |g| computed at the start of the batch is still current when
     it comes up, and the acceptance decisions - against the constant G1 -
     are taken without branches.  The accepted ones are then applied in
     order.  This is the sequential process, reordered only where it cannot
     matter; it removes the branch mispredictions that dominate a plain loop.

  4. Look-ahead prefetch (N >= PREFETCH_MIN, where the state outgrows the
     core's caches).  Stream-1 proposals (i, j, u) are drawn LOOKAHEAD
     proposals before they are screened, into a ring, and the rows v[i], v[j]
     are prefetched when drawn.  The words are i.i.d. and nothing depends on
     a proposal before it is screened, so drawing it earlier (interleaved
     differently with the scattering draws) leaves the law unchanged; the
     ring's unused proposals at the end of a call are discarded unexamined.

  One 64-bit word yields both indices and the acceptance variate
  (:mod:`sonine.dsmc.rng`).
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from sonine._jit import njit
from sonine.dsmc.rng import mul_index, next_u64, save_state, to_unit
from sonine.dsmc.rules import marsaglia_pair
from sonine.dsmc.rules import smooth_along as along
from sonine.dsmc.rules import smooth_scatter as scatter

__all__ = [
    "KAPPA",
    "SAFETY",
    "classify",
    "collide_fast",
    "collide_reference",
    "fast_intervals",
    "max_speed2",
    "normalise_power_sums",
    "normalise_sums",
    "reference_intervals",
    "renormalise",
    "shift_and_scale",
]

#: Relative safety margin of the majorant against round-off in |g| <= |v_i| + |v_j|.
SAFETY = 1.0 + 1e-12

_ONE = np.uint64(1)

# Slots of the float array ``aux`` of a run: a bound of max |v|^2, 1/dc of the speed histogram,
# the fast backend's slow threshold V^2, and ln(T_free / T_0): the log of the temperature the gas
# would have without the renormalisations (their factors t_old / T multiplied up), so that the
# cooling of the unscaled gas is not lost.
AUX_VMAX2 = 0
AUX_INV_DC = 1
AUX_V2_SLOW = 2
AUX_LOG_T = 3
N_AUX = 4

# Counter slots (int64 array ``counts``).
ACCEPTED = 0
REJECTED = 1
EXCEEDED = 2
N_COUNTS = 3


@intrinsic
def _prefetch_row(typingctx, arr, idx):
    """Software prefetch (llvm.prefetch, read, high locality) of row ``idx`` of a 2-D C array.

    A hint only: it changes no value, just when the row's cache line is loaded.
    """
    sig = types.void(arr, idx)

    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        shape = cgutils.unpack_tuple(builder, ary.shape)
        strides = cgutils.unpack_tuple(builder, ary.strides)
        i8p = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0")
        last = builder.sub(shape[1], context.get_constant(types.intp, 1))
        # first and last element: a row may straddle two cache lines
        for col in (context.get_constant(types.intp, 0), last):
            ptr = cgutils.get_item_pointer2(context, builder, data=ary.data, shape=shape, strides=strides,
                                            layout=aryty.layout, inds=[args[1], col])
            builder.call(fn, [builder.bitcast(ptr, i8p), ir.Constant(i32, 0), ir.Constant(i32, 3),
                              ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _prefetch_slot(typingctx, arr, idx):
    """Software prefetch for a write (llvm.prefetch, write, high locality) of element ``idx`` of a 1-D
    array: a hint only, so that an atomic update of it later finds its cache line at hand."""
    if not (isinstance(arr, types.Array) and arr.ndim == 1):
        return None
    sig = types.void(arr, idx)

    def codegen(context, builder, signature, args):
        i8p = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0")
        ptr = _element_pointer(context, builder, signature.args[0], args[0], args[1])
        builder.call(fn, [builder.bitcast(ptr, i8p), ir.Constant(i32, 1), ir.Constant(i32, 3), ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return sig, codegen


def _int64_vector(arr) -> bool:
    return isinstance(arr, types.Array) and arr.ndim == 1 and arr.dtype == types.int64


def _element_pointer(context, builder, aryty, ary_value, idx):
    ary = context.make_array(aryty)(context, builder, ary_value)
    return cgutils.get_item_pointer2(context, builder, data=ary.data, shape=cgutils.unpack_tuple(builder, ary.shape),
                                     strides=cgutils.unpack_tuple(builder, ary.strides), layout=aryty.layout,
                                     inds=[idx])


@intrinsic
def _load_acquire(typingctx, arr, idx):
    """arr[idx] of a 1-D int64 array, read with acquire order: the writes that another thread made
    before it stored this value with :func:`_store_release` are seen after it (and the load is not
    hoisted out of a loop that polls it)."""
    if not _int64_vector(arr):
        return None  # a typing error where it is called
    sig = types.int64(arr, idx)

    def codegen(context, builder, signature, args):
        ptr = _element_pointer(context, builder, signature.args[0], args[0], args[1])
        return builder.load_atomic(ptr, "acquire", 8)

    return sig, codegen


@intrinsic
def _store_release(typingctx, arr, idx, value):
    """arr[idx] = value (int64) with release order: every earlier write of this thread is seen by a
    thread that reads the value with :func:`_load_acquire`."""
    if not _int64_vector(arr):
        return None
    sig = types.void(arr, idx, types.int64)

    def codegen(context, builder, signature, args):
        ptr = _element_pointer(context, builder, signature.args[0], args[0], args[1])
        builder.store_atomic(args[2], ptr, "release", 8)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _fetch_add(typingctx, arr, idx, value):
    """arr[idx] += value (int64) as one atomic step (sequentially consistent); returns the value before:
    threads that share a counter so each take a different value."""
    if not _int64_vector(arr):
        return None
    sig = types.int64(arr, idx, types.int64)

    def codegen(context, builder, signature, args):
        ptr = _element_pointer(context, builder, signature.args[0], args[0], args[1])
        return builder.atomic_rmw("add", ptr, args[2], "seq_cst")

    return sig, codegen


@intrinsic
def _fetch_min(typingctx, arr, idx, value):
    """arr[idx] = min(arr[idx], value) (signed int64) as one atomic step, relaxed order (a parallel
    loop's end orders it for the loops after); returns the value before.  Threads that write one
    slot leave the least value there, whatever their order."""
    if not _int64_vector(arr):
        return None
    sig = types.int64(arr, idx, types.int64)

    def codegen(context, builder, signature, args):
        ptr = _element_pointer(context, builder, signature.args[0], args[0], args[1])
        return builder.atomic_rmw("min", ptr, args[2], "monotonic")

    return sig, codegen


@intrinsic
def _mulhilo(typingctx, a, b):
    """(floor(a b / 2^64), a b mod 2^64) for uint64 a, b: both halves of one 64x64 -> 128-bit multiply
    (the high half and ``a * b`` apart compile to two, and LLVM vectorises the low one badly)."""
    sig = types.UniTuple(types.uint64, 2)(types.uint64, types.uint64)

    def codegen(context, builder, signature, args):
        i128 = ir.IntType(128)
        p = builder.mul(builder.zext(args[0], i128), builder.zext(args[1], i128))
        hi = builder.trunc(builder.lshr(p, ir.Constant(i128, 64)), ir.IntType(64))
        return context.make_tuple(builder, signature.return_type, [hi, builder.trunc(p, ir.IntType(64))])

    return sig, codegen


@njit(inline="always")
def _mul_index(w, n):
    """:func:`sonine.dsmc.rng.mul_index` (the same values) with a native 128-bit product."""
    return _mulhilo(w, n)


@njit(inline="always")
def _pair_word(w, nu, nm1):
    """A uniform ordered pair i != j of N = ``nu`` particles and a uniform u in [0, 1) from one word
    (:mod:`sonine.dsmc.rng`); ``nm1`` = N - 1.  Returns (i, j, u)."""
    iu, r1 = _mul_index(w, nu)
    ju, r2 = _mul_index(r1, nm1)
    if ju >= iu:
        ju += _ONE
    return np.int64(iu), np.int64(ju), to_unit(r2)


@njit
def max_speed2(v):
    """max_k |v_k|^2 over all particles."""
    n, d = v.shape
    best = 0.0
    for k in range(n):
        s = 0.0
        for a in range(d):
            s += v[k, a] * v[k, a]
        best = max(best, s)
    return best


@njit
def _speed2(v, k, d):
    """|v_k|^2 for d = 2 or 3."""
    if d == 3:
        return v[k, 0] * v[k, 0] + v[k, 1] * v[k, 1] + v[k, 2] * v[k, 2]
    return v[k, 0] * v[k, 0] + v[k, 1] * v[k, 1]


@njit
def _sums(v):
    """(sum_k v_k (3 components, the third 0 for d = 2), sum_k |v_k|^2), two accumulators each."""
    n, d = v.shape
    ax0 = ax1 = ay0 = ay1 = az0 = az1 = q0 = q1 = 0.0
    half = n // 2
    for h in range(half):
        k = 2 * h
        ax0 += v[k, 0]
        ax1 += v[k + 1, 0]
        ay0 += v[k, 1]
        ay1 += v[k + 1, 1]
        if d == 3:
            az0 += v[k, 2]
            az1 += v[k + 1, 2]
        q0 += _speed2(v, k, d)
        q1 += _speed2(v, k + 1, d)
    if n % 2:
        k = n - 1
        ax0 += v[k, 0]
        ay0 += v[k, 1]
        if d == 3:
            az0 += v[k, 2]
        q0 += _speed2(v, k, d)
    return ax0 + ax1, ay0 + ay1, az0 + az1, q0 + q1


@njit
def renormalise(v, temperature):
    """Remove the total momentum, then rescale so that T = sum v^2 / (d N) = ``temperature``.

    Returns (T before rescaling, max |v|^2 after).  T is in units of m = 1.
    Two passes: the sums of v and v^2, then shift, scale and the maximum.
    """
    t_old, best, _ = renormalise_classify(v, temperature, 0.0, np.zeros(0, np.uint8), np.zeros(0, np.int64),
                                          np.zeros(0), np.zeros(0, np.int64), 0.0, np.empty(v.shape[0]))
    return t_old, best


@njit
def _power_sums(q, scale, out):
    """out[m] = sum_k (scale q_k)^m, m = 1..10, summed in index order in IEEE arithmetic.

    Not ``fastmath``: reassociated sums take the order of the CPU's SIMD width (AVX2 and
    AVX-512 machines gave different last bits of every moment), and a store filled on two
    machines, or a resume on another one, must be bit-identical.  Ten independent sums per
    element keep the loop throughput-bound (about 3 ns per particle and snapshot)."""
    p1 = p2 = p3 = p4 = p5 = p6 = p7 = p8 = p9 = p10 = 0.0
    for k in range(q.shape[0]):
        c1 = q[k] * scale
        c2 = c1 * c1
        c3 = c2 * c1
        c4 = c2 * c2
        c5 = c4 * c1
        p1 += c1
        p2 += c2
        p3 += c3
        p4 += c4
        p5 += c5
        p6 += c3 * c3
        p7 += c4 * c3
        p8 += c4 * c4
        p9 += c5 * c4
        p10 += c5 * c5
    out[1] = p1
    out[2] = p2
    out[3] = p3
    out[4] = p4
    out[5] = p5
    out[6] = p6
    out[7] = p7
    out[8] = p8
    out[9] = p9
    out[10] = p10


#: Interleaved copies of the speed histogram (breaks the store-to-load chains of equal bins).
_HCOPIES = 4
#: Particles whose bins are computed per block of :func:`_histogram`.
_HBLOCK = 256


@njit(inline="always")
def speed_bin(q, inv2t, inv_dc, fnb):
    """The histogram's bin of a particle with |v|^2 = ``q``: floor(c / dc), c = sqrt(q inv2t) >= 0, capped at
    ``fnb`` = nbins (the last slot) before the conversion."""
    return np.int32(min(math.sqrt(q * inv2t) * inv_dc, fnb))


@njit
def _histogram(q, inv2t, inv_dc, hist):
    """hist[min(floor(sqrt(q_k inv2t) inv_dc), nbins)] += 1 for every k (len(hist) = nbins + 1).

    The bins of a block are computed first (a vectorisable loop), then counted
    into interleaved copies of the histogram.
    """
    nb1 = hist.shape[0]
    nb = nb1 - 1
    part = np.zeros(_HCOPIES * nb1, np.int64)
    bins = np.empty(_HBLOCK, np.int32)
    fnb = np.float64(nb)
    n = q.shape[0]
    for start in range(0, n, _HBLOCK):
        m = min(_HBLOCK, n - start)
        for k in range(m):
            bins[k] = speed_bin(q[start + k], inv2t, inv_dc, fnb)
        k = 0
        while k + _HCOPIES <= m:  # _HCOPIES = 4 copies, unrolled
            part[bins[k]] += 1
            part[nb1 + bins[k + 1]] += 1
            part[2 * nb1 + bins[k + 2]] += 1
            part[3 * nb1 + bins[k + 3]] += 1
            k += _HCOPIES
        while k < m:
            part[bins[k]] += 1
            k += 1
    for b in range(nb1):
        t = 0
        for c in range(_HCOPIES):
            t += part[c * nb1 + b]
        hist[b] += t


@njit
def normalise_power_sums(q, d, moments):
    """moments[m] = <c^(2m)>, m = 0..10, from q_k = |v_k|^2, with c^2 = v^2 / (2T) and
    T = sum q / (d N) measured on these velocities (eq:ckT), so that <c^2> = d/2 exactly."""
    _power_sums(q, 1.0, moments)
    normalise_sums(moments, q.shape[0], d)


@njit
def normalise_sums(moments, n, d):
    """moments[m] = <c^(2m)>, m = 0..10, in place, from moments[m] = sum_k q_k^m (m = 1..10) of N = ``n``
    particles: c^2 = v^2 / (2T), T = sum q / (d N) (eq:ckT)."""
    inv2t = d * n / (2.0 * moments[1])
    f = 1.0 / n
    for m in range(1, 11):
        f *= inv2t
        moments[m] *= f
    moments[0] = 1.0


@njit
def shift_and_scale(sx, sy, sz, s2, n, d, temperature):
    """From the sums of the velocity components (``sz`` = 0 for d = 2) and of |v|^2 of N = ``n`` particles:
    the mean velocity (mx, my, mz), T = (sum v^2 - N |mean|^2) / (d N) before the renormalisation, and the
    factor sqrt(``temperature`` / T) that takes it to ``temperature``."""
    mx = sx / n
    my = sy / n
    mz = sz / n
    t_old = (s2 - n * (mx * mx + my * my + mz * mz)) / (d * n)
    return mx, my, mz, t_old, math.sqrt(temperature / t_old)


@njit(inline="always")
def shift_row(v, k, d, mx, my, mz, scale):
    """Row k of ``v`` (d = 2 or 3 columns) less the mean (mx, my, mz), times ``scale``, in place; returns its
    new |v_k|^2."""
    x = (v[k, 0] - mx) * scale
    y = (v[k, 1] - my) * scale
    v[k, 0] = x
    v[k, 1] = y
    if d == 3:
        z = (v[k, 2] - mz) * scale
        v[k, 2] = z
        return x * x + y * y + z * z
    return x * x + y * y


@njit
def renormalise_classify(v, temperature, v2_threshold, flags, flist, moments, hist, inv_dc, scratch):
    r"""Renormalise and, in the same pass, classify and sample.

    Removes the total momentum and rescales to T = sum v^2/(dN) = ``temperature``
    (two passes over the particles; the second writes the |v_k|^2 into
    ``scratch``, length N).  Then, over ``scratch`` (in cache): with non-empty
    ``flags`` it does :func:`classify` (threshold ``v2_threshold``), and
    with non-empty ``moments`` (length 11) it writes <c^{2k}>, k = 0..10,
    c^2 = v^2/(2T) of the renormalised state (eq:ckT), T measured on it, and
    adds the speeds to ``hist`` (bin b counts b <= c/dc < b+1, the last slot c >= nbins dc).  Returns
    (T before rescaling, max |v|^2 after, number flagged).
    """
    n, d = v.shape
    sx, sy, sz, s2 = _sums(v)
    mx, my, mz, t_old, scale = shift_and_scale(sx, sy, sz, s2, n, d, temperature)
    do_flags = flags.shape[0] == n
    do_moments = moments.shape[0] == 11
    nb = hist.shape[0] - 1
    inv2t = 0.5 / temperature
    # pass 2a: shift, scale, |v_k|^2 into scratch and the maximum (no branches, no stores but v, scratch)
    best0 = 0.0
    best1 = 0.0
    if d == 3:  # a loop for each d, the rows' length a constant in it
        for k in range(n):
            q = shift_row(v, k, 3, mx, my, mz, scale)
            scratch[k] = q
            if k % 2:
                best1 = max(best1, q)
            else:
                best0 = max(best0, q)
    else:
        for k in range(n):
            q = shift_row(v, k, 2, mx, my, mz, scale)
            scratch[k] = q
            if k % 2:
                best1 = max(best1, q)
            else:
                best0 = max(best0, q)
    # pass 2b over the |v_k|^2 (in cache): classes and histogram
    nf = 0
    if do_flags:
        for k in range(n):
            flags[k] = scratch[k] > v2_threshold
        for k in range(n):
            if flags[k]:
                flist[nf] = k
                nf += 1
    if do_moments and nb >= 0:
        _histogram(scratch[:n], inv2t, inv_dc, hist)
    if do_moments:
        normalise_power_sums(scratch[:n], d, moments)
    return t_old, max(best0, best1), nf


# --------------------------------------------------------------------------------------
# fast backend
# --------------------------------------------------------------------------------------

#: Slow-class threshold in units of the thermal speed: V = KAPPA sqrt(T) (see the module notes).
KAPPA = 3.5
#: Largest number of stream-1 proposals screened per batch.
BATCH = 64
#: Stream-1 proposals drawn ahead of use (a power of 2), their velocity rows prefetched.
LOOKAHEAD = 16
_LMASK = LOOKAHEAD - 1
#: Smallest N for which the rows are prefetched (below it the state stays in the L1/L2 cache).
PREFETCH_MIN = 16384
_TBITS = 14
_TMASK = np.int64((1 << _TBITS) - 1)
#: Size of the hashed conflict table of the batched screening.
TABLE_SIZE = 1 << _TBITS
# istate slots
NF = 0
STREAM2 = 1
APPENDS = 2
REDRAWS = 3
N_ISTATE = 4


@njit
def classify(v, v2_threshold, flags, flist):
    """flags[k] = (|v_k|^2 > v2_threshold); flist[:nf] lists the flagged particles; returns nf."""
    n, d = v.shape
    nf = 0
    for k in range(n):
        f = _speed2(v, k, d) > v2_threshold
        flags[k] = f
        flist[nf] = k
        nf += f
    return nf


@njit(inline="always")
def tally(counts, accepted, rejected, exceeded):
    """Add one kernel call's accepted and rejected proposals and majorant exceedances to ``counts``."""
    counts[ACCEPTED] += accepted
    counts[REJECTED] += rejected
    counts[EXCEEDED] += exceeded


@njit(inline="always")
def _geometric(w, log_q):
    """Number of failures before the first success, success probability 1 - exp(log_q)."""
    if log_q == 0.0:
        return np.int64(1) << 62
    return np.int64(math.log(1.0 - to_unit(w)) / log_q)


@njit(inline="always")
def _flag_fast(flags, flist, nf, k, speed2, v2_slow):
    """Append particle k to the fast list if it became fast (|v|^2 > V^2) and is not yet listed."""
    if speed2 > v2_slow and flags[k] == 0:
        flags[k] = 1
        flist[nf] = k
        return nf + 1
    return nf


@njit(inline="always")
def _stream2_log_q(g1, gx_cap, fcap, n):
    """log(1 - p2), p2 = L2 / (L1 + L2): L1 = g1 N(N-1)/2, L2 = gx_cap fcap (N-1)."""
    lam1 = g1 * 0.5 * n * (n - 1.0)
    lam2 = gx_cap * fcap * (n - 1.0)
    if lam2 <= 0.0:
        return 0.0
    return math.log1p(-lam2 / (lam1 + lam2))


@njit(inline="always")
def _stream2_caps(nf, vmax2, vcap, g1, n, s0, s1, s2, s3):
    """New caps of stream 2 and a fresh count-down: (fcap, vcap, gx_cap, log_q, countdown, rng).

    F_cap = nf + max(16, nf/4); v_cap is raised to 1.05 max|v| when max|v| passed it (a
    ``vcap`` of 0 sets it); the count-down is redrawn, which memorylessness allows at any time.
    """
    fcap = nf + max(16, nf // 4)
    if vmax2 > vcap * vcap:
        vcap = math.sqrt(vmax2) * 1.05
    gx_cap = max(2.0 * vcap * SAFETY - g1, 0.0)
    log_q = _stream2_log_q(g1, gx_cap, fcap, n)
    w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
    return fcap, vcap, gx_cap, log_q, _geometric(w, log_q), s0, s1, s2, s3


@njit
def collide_fast(v, n_target, params, rng_state, aux, counts, flags, flist, table, istate):
    """Perform ``n_target`` accepted collisions with the fast backend (in place).

    ``params``: the collision model's parameters, passed to its rule ``scatter``
    (:mod:`sonine.dsmc.rules`).

    ``aux[AUX_VMAX2]`` = a valid bound of max |v|^2 (updated), ``aux[AUX_V2_SLOW]`` = V^2, the
    slow-class threshold that :func:`classify` used for ``flags``/``flist``
    (``istate[NF]`` flagged particles); ``table`` is scratch of
    :data:`TABLE_SIZE` int32.  See the module notes for the algorithm.
    """
    n, d = v.shape
    three = d == 3
    nu = np.uint64(n)
    nm1 = np.uint64(n - 1)
    s0, s1, s2, s3 = rng_state[0], rng_state[1], rng_state[2], rng_state[3]
    vmax2 = aux[AUX_VMAX2]
    v2_slow = aux[AUX_V2_SLOW]
    g1 = 2.0 * math.sqrt(v2_slow) * SAFETY
    g1sq = g1 * g1
    nf = istate[NF]
    # stream 2 runs at the capped rate gx_cap * fcap * (N - 1), constant until a cap is exceeded
    fcap, vcap, gx_cap, log_q, countdown, s0, s1, s2, s3 = _stream2_caps(nf, vmax2, 0.0, g1, n, s0, s1, s2, s3)
    # look-ahead ring of stream-1 proposals (i, j, u): drawn LOOKAHEAD proposals before they are
    # screened, so that v[i], v[j] can be prefetched; until then nothing depends on them
    prefetch = n >= PREFETCH_MIN
    ri = np.empty(LOOKAHEAD, np.int64)
    rj = np.empty(LOOKAHEAD, np.int64)
    ru = np.empty(LOOKAHEAD, np.float64)
    for k in range(LOOKAHEAD if prefetch else 0):
        w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
        ri[k], rj[k], ru[k] = _pair_word(w, nu, nm1)
        _prefetch_row(v, ri[k])
        _prefetch_row(v, rj[k])
    head = 0
    table[:] = 0
    bid = np.int32(0)
    bi = np.empty(BATCH, np.int64)
    bj = np.empty(BATCH, np.int64)
    bg = np.empty(BATCH, np.float64)
    bp = np.empty(BATCH, np.int64)
    acc = 0
    proposed = 0
    exc = 0
    n2 = 0
    nf_start = nf
    redraws = 0
    pending = False
    pi = np.int64(0)
    pj = np.int64(0)
    pu = 0.0
    while acc < n_target:
        # ---- stage A: screen stream-1 proposals on distinct particles, branch-free acceptance
        bid += np.int32(1)
        na = 0
        m = 0
        stream2 = False
        while m < BATCH:
            if pending:
                i = pi
                j = pj
                u = pu
                pending = False
            else:
                if countdown == 0:
                    stream2 = True
                    break
                countdown -= 1
                w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
                if prefetch:
                    # the oldest proposal of the look-ahead ring; the fresh one replaces it
                    i = ri[head]
                    j = rj[head]
                    u = ru[head]
                    ri[head], rj[head], ru[head] = _pair_word(w, nu, nm1)
                    _prefetch_row(v, ri[head])
                    _prefetch_row(v, rj[head])
                    head = (head + 1) & _LMASK
                else:
                    i, j, u = _pair_word(w, nu, nm1)
            hi = i & _TMASK
            hj = j & _TMASK
            if table[hi] == bid or table[hj] == bid:
                pending = True
                pi = i
                pj = j
                pu = u
                break
            table[hi] = bid
            table[hj] = bid
            gx = v[i, 0] - v[j, 0]
            gy = v[i, 1] - v[j, 1]
            g2 = gx * gx + gy * gy
            if three:
                gz = v[i, 2] - v[j, 2]
                g2 += gz * gz
            t = u * g1
            bi[na] = i
            bj[na] = j
            bg[na] = g2
            bp[na] = m
            na += np.int64(t * t < g2)
            m += 1
        used = m
        redraw = False
        # ---- stage B: the accepted proposals, in order (their particles are all distinct)
        for k in range(na):
            i = bi[k]
            j = bj[k]
            g2 = bg[k]
            if g2 > g1sq and flags[i] == 0 and flags[j] == 0:
                exc += 1  # a slow pair above 2V: impossible by construction
            gx = v[i, 0] - v[j, 0]
            gy = v[i, 1] - v[j, 1]
            gz = v[i, 2] - v[j, 2] if three else 0.0
            vi2, vj2, s0, s1, s2, s3 = scatter(v, i, j, g2, gx, gy, gz, params, three, s0, s1, s2, s3)
            acc += 1
            if vi2 > v2_slow or vj2 > v2_slow:
                nf = _flag_fast(flags, flist, nf, i, vi2, v2_slow)
                nf = _flag_fast(flags, flist, nf, j, vj2, v2_slow)
                if vi2 > vmax2 or vj2 > vmax2:
                    vmax2 = max(vi2, vj2)
                if nf > fcap or vmax2 > vcap * vcap:
                    redraw = True
            if acc == n_target or redraw:
                used = bp[k] + 1
                break
        proposed += used
        if redraw:
            # a cap was exceeded: new stream-2 rate; proposals after this one are dropped unexamined-equivalent
            redraws += 1
            fcap, vcap, gx_cap, log_q, countdown, s0, s1, s2, s3 = _stream2_caps(nf, vmax2, vcap, g1, n,
                                                                                  s0, s1, s2, s3)
            pending = False
            continue
        if not stream2 or acc >= n_target:
            continue
        # ---- one stream-2 proposal: slot a of the fast list (capacity fcap), partner j
        n2 += 1
        proposed += 1
        w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
        a, r1 = _mul_index(w, np.uint64(fcap))
        w2, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
        countdown = _geometric(w2, log_q)
        if np.int64(a) >= nf:
            continue
        i = flist[np.int64(a)]
        ju, r2 = _mul_index(r1, nm1)
        j = np.int64(ju)
        if j >= i:
            j += 1
        u = to_unit(r2)
        gx = v[i, 0] - v[j, 0]
        gy = v[i, 1] - v[j, 1]
        g2 = gx * gx + gy * gy
        gz = 0.0
        if three:
            gz = v[i, 2] - v[j, 2]
            g2 += gz * gz
        excess = math.sqrt(g2) - g1
        mult = 1.0 + flags[j]
        if u * gx_cap * mult >= excess:
            continue
        if excess > gx_cap * mult:
            exc += 1  # impossible: |g| <= 2 vmax <= 2 vcap
        vi2, vj2, s0, s1, s2, s3 = scatter(v, i, j, g2, gx, gy, gz, params, three, s0, s1, s2, s3)
        acc += 1
        nf = _flag_fast(flags, flist, nf, i, vi2, v2_slow)
        nf = _flag_fast(flags, flist, nf, j, vj2, v2_slow)
        if vi2 > vmax2 or vj2 > vmax2:
            vmax2 = max(vi2, vj2)
        if nf > fcap or vmax2 > vcap * vcap:
            redraws += 1
            fcap, vcap, gx_cap, log_q, countdown, s0, s1, s2, s3 = _stream2_caps(nf, vmax2, vcap, g1, n,
                                                                                  s0, s1, s2, s3)
    save_state(rng_state, s0, s1, s2, s3)
    aux[AUX_VMAX2] = vmax2
    istate[NF] = nf
    istate[STREAM2] += n2
    istate[APPENDS] += nf - nf_start  # the fast list only grows within a call
    istate[REDRAWS] += redraws
    tally(counts, acc, proposed - acc, exc)


# --------------------------------------------------------------------------------------
# reference backend
# --------------------------------------------------------------------------------------


@njit
def collide_reference(v, n_target, params, rng_state, aux, counts):
    """Plain sequential random-pair DSMC with the strict 2 max|v| majorant (in place).

    Each proposal draws i, j (uniform, distinct), a unit vector e uniform on
    the sphere (d = 3, Marsaglia) or circle (d = 2, an angle), and a uniform
    u, one random word each; accepted if u g_max < |g.e|, then the collision
    model's rule ``along`` (:mod:`sonine.dsmc.rules`) with ``params``.
    """
    n, d = v.shape
    s0, s1, s2, s3 = rng_state[0], rng_state[1], rng_state[2], rng_state[3]
    vmax2 = aux[AUX_VMAX2]
    gmax = 2.0 * math.sqrt(vmax2) * SAFETY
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
            x, y, q, s0, s1, s2, s3 = marsaglia_pair(s0, s1, s2, s3)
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
        vi2, vj2 = along(v, i, j, e, ge, params)
        if vi2 > vmax2 or vj2 > vmax2:
            vmax2 = max(vi2, vj2)
            gmax = 2.0 * math.sqrt(vmax2) * SAFETY
        acc += 1
    save_state(rng_state, s0, s1, s2, s3)
    aux[AUX_VMAX2] = vmax2
    tally(counts, acc, rej, exc)


# --------------------------------------------------------------------------------------
# sampling
# --------------------------------------------------------------------------------------


@njit
def fast_intervals(v, per_interval, params, temperature, rng_state, aux, counts, flags, flist, table, istate,
                   scratch, moments_out, hist_out, hist_row, sample):
    """The fast backend over ``len(per_interval)`` intervals of accepted collisions; after each,
    renormalise to ``temperature``, rebuild the speed classes and, with ``sample``, take snapshot k
    into ``moments_out[k]`` and ``hist_out[hist_row[k]]``.

    After renormalisation the slow threshold is V^2 = KAPPA^2 T; ``aux[AUX_LOG_T]`` accumulates
    ln(T before / T) of every renormalisation.  ``aux``: see :data:`AUX_VMAX2`.
    """
    v2_slow = KAPPA * KAPPA * temperature
    no_moments = np.zeros(0)
    for k in range(per_interval.shape[0]):
        aux[AUX_V2_SLOW] = v2_slow
        collide_fast(v, per_interval[k], params, rng_state, aux, counts, flags, flist, table, istate)
        moments = moments_out[k] if sample else no_moments
        row = hist_out[hist_row[k]] if sample else hist_out[0]
        t_old, vmax2, nf = renormalise_classify(v, temperature, v2_slow, flags, flist, moments, row,
                                                aux[AUX_INV_DC], scratch)
        aux[AUX_VMAX2] = vmax2
        aux[AUX_LOG_T] += math.log(t_old / temperature)
        istate[NF] = nf


@njit
def reference_intervals(v, per_interval, params, temperature, rng_state, aux, counts, scratch, moments_out,
                        hist_out, hist_row, sample):
    """The reference backend over ``len(per_interval)`` intervals, renormalising (and sampling) after each
    as :func:`fast_intervals` does."""
    no_flags = np.zeros(0, np.uint8)
    no_list = np.zeros(0, np.int64)
    no_moments = np.zeros(0)
    for k in range(per_interval.shape[0]):
        collide_reference(v, per_interval[k], params, rng_state, aux, counts)
        moments = moments_out[k] if sample else no_moments
        row = hist_out[hist_row[k]] if sample else hist_out[0]
        t_old, vmax2, _ = renormalise_classify(v, temperature, 0.0, no_flags, no_list, moments, row,
                                               aux[AUX_INV_DC], scratch)
        aux[AUX_VMAX2] = vmax2
        aux[AUX_LOG_T] += math.log(t_old / temperature)


# --------------------------------------------------------------------------------------
# collision frequency (both states; the driven kernels are in sonine.dsmc.kernels_noise)
# --------------------------------------------------------------------------------------


@njit
def mean_relative_speed(v, d, pairs, rng_state):
    """Mean |v_i - v_j| over ``pairs`` uniform random pairs i != j (velocity columns 0..d-1; own stream)."""
    n = v.shape[0]
    s0, s1, s2, s3 = rng_state[0], rng_state[1], rng_state[2], rng_state[3]
    nu = np.uint64(n)
    nm1 = np.uint64(n - 1)
    total = 0.0
    for _ in range(pairs):
        w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
        i, j, _ = _pair_word(w, nu, nm1)
        g2 = 0.0
        for a in range(d):
            g2 += (v[i, a] - v[j, a]) ** 2
        total += math.sqrt(g2)
    save_state(rng_state, s0, s1, s2, s3)
    return total / max(pairs, 1)
