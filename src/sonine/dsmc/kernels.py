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
     accepted with probability ~ |g| and only |g| is tested:
     - d = 3: the elastic post-collision direction sigma = g'/|g| is then
       uniform on the sphere (isotropic hard-sphere scattering), so
       v_i' = v_i + (1+eps)/4 (|g| sigma - g); sigma by Marsaglia's method
       (no trigonometry, no division);
     - d = 2: hard-disk scattering is *not* isotropic; with
       e = cos(t) g^ + sin(t) g^perp and density ~ cos(t) on (-pi/2, pi/2),
       s = sin(t) is uniform on (-1, 1), so
       (g.e) e = (1-s^2) g + s sqrt(1-s^2) g^perp.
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

__all__ = [
    "run_intervals",
    "KAPPA",
    "SAFETY",
    "apply_collision",
    "classify",
    "collide_fast",
    "collide_reference",
    "max_speed2",
    "renormalise",
    "sample_moments",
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
def _mulhi(typingctx, a, b):
    """floor(a b / 2^64) for uint64 a, b (one 64x64 -> 128-bit multiply)."""
    sig = types.uint64(types.uint64, types.uint64)

    def codegen(context, builder, signature, args):
        i128 = ir.IntType(128)
        p = builder.mul(builder.zext(args[0], i128), builder.zext(args[1], i128))
        return builder.trunc(builder.lshr(p, ir.Constant(i128, 64)), ir.IntType(64))

    return sig, codegen


@njit(inline="always")
def _mul_index(w, n):
    """:func:`sonine.dsmc.rng.mul_index` (the same values) with a native 128-bit product."""
    return _mulhi(w, n), w * n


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
            # floor(c / dc) (c >= 0), capped at nbins before the conversion
            bins[k] = np.int32(min(math.sqrt(q[start + k] * inv2t) * inv_dc, fnb))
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
def renormalise_classify(v, temperature, v2_threshold, flags, flist, moments, hist, inv_dc, scratch):
    r"""Renormalise and, in the same pass, classify and sample.

    Removes the total momentum and rescales to T = sum v^2/(dN) = ``temperature``
    (two passes over the particles; the second writes the |v_k|^2 into
    ``scratch``, length N).  Then, over ``scratch`` (in cache): with non-empty
    ``flags`` it does :func:`classify` (threshold ``v2_threshold``), and
    with non-empty ``moments`` (length 11) it writes <c^{2k}>, k = 0..10,
    c^2 = v^2/(2T) of the renormalised state (eq:ckT), T measured on it, and
    adds the speeds to ``hist`` as :func:`sample_moments` does.  Returns
    (T before rescaling, max |v|^2 after, number flagged).
    """
    n, d = v.shape
    sx, sy, sz, s2 = _sums(v)
    mx = sx / n
    my = sy / n
    mz = sz / n
    t_old = (s2 - n * (mx * mx + my * my + mz * mz)) / (d * n)
    scale = math.sqrt(temperature / t_old)
    do_flags = flags.shape[0] == n
    do_moments = moments.shape[0] == 11
    nb = hist.shape[0] - 1
    inv2t = 0.5 / temperature
    # pass 2a: shift, scale, |v_k|^2 into scratch and the maximum (no branches, no stores but v, scratch)
    best0 = 0.0
    best1 = 0.0
    if d == 3:
        for k in range(n):
            x = (v[k, 0] - mx) * scale
            y = (v[k, 1] - my) * scale
            z = (v[k, 2] - mz) * scale
            v[k, 0] = x
            v[k, 1] = y
            v[k, 2] = z
            q = x * x + y * y + z * z
            scratch[k] = q
            if k % 2:
                best1 = max(best1, q)
            else:
                best0 = max(best0, q)
    else:
        for k in range(n):
            x = (v[k, 0] - mx) * scale
            y = (v[k, 1] - my) * scale
            v[k, 0] = x
            v[k, 1] = y
            q = x * x + y * y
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
        _power_sums(scratch[:n], 1.0, moments)
        # c^2 = v^2 / (2T) with T = sum v^2 / (d N) of this state: <c^2> = d/2 exactly
        inv2t = d * n / (2.0 * moments[1])
        f = 1.0 / n
        for m in range(1, 11):
            f *= inv2t
            moments[m] *= f
        moments[0] = 1.0
    return t_old, max(best0, best1), nf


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
def _scatter(v, i, j, g2, gx, gy, gz, alpha, beta, three, s0, s1, s2, s3):
    """Collide i and j with e from its exact conditional law; returns (|v_i'|^2, |v_j'|^2, rng)."""
    if three:
        # sigma uniform on the unit sphere (Marsaglia 1972): v_i' = v_i + (1+eps)/4 (|g| sigma - g)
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
        return ax * ax + ay * ay + az * az, bx * bx + by * by + bz * bz, s0, s1, s2, s3
    # d = 2: s = sin(angle(e, g^)) uniform on (-1, 1); (g.e) e = (1-s^2) g + s sqrt(1-s^2) g_perp
    w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
    s = 2.0 * to_unit(w) - 1.0
    c2 = 1.0 - s * s
    cs = s * math.sqrt(c2)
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
    return ax * ax + ay * ay, bx * bx + by * by, s0, s1, s2, s3


@njit(inline="always")
def _stream2_log_q(g1, gx_cap, fcap, n):
    """log(1 - p2), p2 = L2 / (L1 + L2): L1 = g1 N(N-1)/2, L2 = gx_cap fcap (N-1)."""
    lam1 = g1 * 0.5 * n * (n - 1.0)
    lam2 = gx_cap * fcap * (n - 1.0)
    if lam2 <= 0.0:
        return 0.0
    return math.log1p(-lam2 / (lam1 + lam2))


@njit
def collide_fast(v, n_target, eps, rng_state, aux, counts, flags, flist, table, istate):
    """Perform ``n_target`` accepted collisions with the fast backend (in place).

    ``aux[0]`` = a valid bound of max |v|^2 (updated), ``aux[2]`` = V^2, the
    slow-class threshold that :func:`classify` used for ``flags``/``flist``
    (``istate[NF]`` flagged particles); ``table`` is scratch of
    :data:`TABLE_SIZE` int32.  See the module notes for the algorithm.
    """
    n, d = v.shape
    three = d == 3
    nu = np.uint64(n)
    nm1 = np.uint64(n - 1)
    s0, s1, s2, s3 = rng_state[0], rng_state[1], rng_state[2], rng_state[3]
    vmax2 = aux[0]
    v2_slow = aux[2]
    g1 = 2.0 * math.sqrt(v2_slow) * SAFETY
    g1sq = g1 * g1
    alpha = 0.25 * (1.0 + eps)
    beta = 0.5 * (1.0 + eps)
    nf = istate[NF]
    # stream 2 runs at the capped rate gx_cap * fcap * (N - 1), constant until a cap is exceeded
    fcap = nf + max(16, nf // 4)
    vcap = math.sqrt(vmax2) * 1.05
    gx_cap = max(2.0 * vcap * SAFETY - g1, 0.0)
    log_q = _stream2_log_q(g1, gx_cap, fcap, n)
    w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
    countdown = _geometric(w, log_q)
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
            a2, b2, s0, s1, s2, s3 = _scatter(v, i, j, g2, gx, gy, gz, alpha, beta, three, s0, s1, s2, s3)
            acc += 1
            if a2 > v2_slow or b2 > v2_slow:
                nf = _flag_fast(flags, flist, nf, i, a2, v2_slow)
                nf = _flag_fast(flags, flist, nf, j, b2, v2_slow)
                if a2 > vmax2 or b2 > vmax2:
                    vmax2 = max(a2, b2)
                if nf > fcap or vmax2 > vcap * vcap:
                    redraw = True
            if acc == n_target or redraw:
                used = bp[k] + 1
                break
        proposed += used
        if redraw:
            # a cap was exceeded: new stream-2 rate; proposals after this one are dropped unexamined-equivalent
            redraws += 1
            fcap = nf + max(16, nf // 4)
            if vmax2 > vcap * vcap:
                vcap = math.sqrt(vmax2) * 1.05
            gx_cap = max(2.0 * vcap * SAFETY - g1, 0.0)
            log_q = _stream2_log_q(g1, gx_cap, fcap, n)
            w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
            countdown = _geometric(w, log_q)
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
        a2, b2, s0, s1, s2, s3 = _scatter(v, i, j, g2, gx, gy, gz, alpha, beta, three, s0, s1, s2, s3)
        acc += 1
        nf = _flag_fast(flags, flist, nf, i, a2, v2_slow)
        nf = _flag_fast(flags, flist, nf, j, b2, v2_slow)
        if a2 > vmax2 or b2 > vmax2:
            vmax2 = max(a2, b2)
        if nf > fcap or vmax2 > vcap * vcap:
            redraws += 1
            fcap = nf + max(16, nf // 4)
            if vmax2 > vcap * vcap:
                vcap = math.sqrt(vmax2) * 1.05
            gx_cap = max(2.0 * vcap * SAFETY - g1, 0.0)
            log_q = _stream2_log_q(g1, gx_cap, fcap, n)
            w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
            countdown = _geometric(w, log_q)
    save_state(rng_state, s0, s1, s2, s3)
    aux[0] = vmax2
    istate[NF] = nf
    istate[STREAM2] += n2
    istate[APPENDS] += nf - nf_start  # the fast list only grows within a call
    istate[REDRAWS] += redraws
    tally(counts, acc, proposed - acc, exc)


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
    save_state(rng_state, s0, s1, s2, s3)
    aux[0] = vmax2
    tally(counts, acc, rej, exc)


# --------------------------------------------------------------------------------------
# sampling
# --------------------------------------------------------------------------------------


@njit
def sample_moments(v, kmax, moments, hist, inv_dc):
    r"""Write <c^{2k}>, k = 0..10, into ``moments`` and add the speeds to ``hist``.

    c^2 = v^2 / (2T), T = sum v^2 / (d N) measured on this snapshot (eq:ckT).
    ``kmax`` must be 10.  ``hist`` has nbins + 1 int64 slots: bin b counts
    b <= c / dc < b + 1 (``inv_dc`` = 1/dc), the last slot counts
    c >= nbins dc (overflow).  ``hist`` of length 0 skips the histogram.
    """
    n, d = v.shape
    _, _, _, s2 = _sums(v)
    inv2t = d * n / (2.0 * s2)
    nb = hist.shape[0] - 1
    p1 = p2 = p3 = p4 = p5 = p6 = p7 = p8 = p9 = p10 = 0.0
    for k in range(n):
        x = _speed2(v, k, d) * inv2t
        x2 = x * x
        x3 = x2 * x
        x4 = x2 * x2
        x5 = x4 * x
        x6 = x3 * x3
        x7 = x6 * x
        x8 = x4 * x4
        x9 = x8 * x
        x10 = x5 * x5
        p1 += x
        p2 += x2
        p3 += x3
        p4 += x4
        p5 += x5
        p6 += x6
        p7 += x7
        p8 += x8
        p9 += x9
        p10 += x10
        if nb >= 0:
            b = int(math.sqrt(x) * inv_dc)
            b = min(b, nb)
            hist[b] += 1
    moments[0] = 1.0
    moments[1] = p1 / n
    moments[2] = p2 / n
    moments[3] = p3 / n
    moments[4] = p4 / n
    moments[5] = p5 / n
    moments[6] = p6 / n
    moments[7] = p7 / n
    moments[8] = p8 / n
    moments[9] = p9 / n
    moments[10] = p10 / n


@njit
def run_intervals(backend, v, per_interval, eps, temperature, rng_state, aux, counts, flags, flist, table, istate,
                  scratch, moments_out, hist_out, hist_row, sample):
    """Advance ``len(per_interval)`` intervals; after each, renormalise (and sample).

    After renormalisation (T = 1) the fast backend's slow threshold is
    V^2 = KAPPA^2 T and the classes are rebuilt in the same pass.  It lives in this
    module on purpose (it was how staleness was avoided before sonine._jit keyed every
    kernel's disk cache on the sources its module imports, rng.py included).
    """
    v2_slow = KAPPA * KAPPA * temperature
    no_flags = np.zeros(0, np.uint8)
    no_list = np.zeros(0, np.int64)
    no_moments = np.zeros(0)
    for k in range(per_interval.shape[0]):
        if backend == 0:
            aux[2] = v2_slow
            collide_fast(v, per_interval[k], eps, rng_state, aux, counts, flags, flist, table, istate)
            fl = flags
            li = flist
        else:
            collide_reference(v, per_interval[k], eps, rng_state, aux, counts)
            fl = no_flags
            li = no_list
        if sample:
            _, vmax2, nf = renormalise_classify(v, temperature, v2_slow, fl, li, moments_out[k],
                                                        hist_out[hist_row[k]], aux[1], scratch)
        else:
            _, vmax2, nf = renormalise_classify(v, temperature, v2_slow, fl, li, no_moments,
                                                        hist_out[0], aux[1], scratch)
        aux[0] = vmax2
        if backend == 0:
            istate[NF] = nf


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
