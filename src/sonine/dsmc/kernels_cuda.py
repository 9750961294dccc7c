r"""Device kernels of the ``cuda`` backend: the chain of the ``parallel`` backend on an NVIDIA GPU.

The chain is that of :mod:`sonine.dsmc.kernels_parallel`, defined one proposal after the
other: proposal k draws its pair, acceptance variate and direction from Philox4x64-10 of the
run's key and the counter k; batches of B consecutive proposals share the majorant
G = 2 sqrt(vmax2) SAFETY (1 + MARGIN) of the batch start; a batch ends after B proposals,
after the first accepted proposal that raises the bound of max|v| above G/(2 SAFETY), or
when the interval's count is reached; the proposals after the cut are undone.  The device
runs the same proposals through the same functions of the engine
(:func:`~sonine.dsmc.kernels_parallel._process`, the model's rule ``along``, Philox and the
pair word), so that a proposal's result is the same floating-point operations on the same
numbers as on the CPU.

Scheduling a batch: deterministic reservations
----------------------------------------------
Proposal b of a batch depends on the earlier proposals that share a particle with it, and
on nothing else: given the velocities of its two rows, its numbers (pair, u, e) are a pure
function of (key, k0 + b).  Any order of processing in which each proposal comes after
every earlier proposal sharing a particle (a topological order of that dependency graph)
gives each proposal the rows that the one-by-one order gives it, hence the same bits.  The
device makes such an order in rounds (Blelloch, Fineman, Gibbons & Shun, "Internally
deterministic parallel algorithms can be fast", PPoPP 2012):

1. reserve: every pending proposal b writes key(r, b) into the slot of each of its two
   particles (an int64 per particle) with ``cuda.atomic.min``;
2. commit: a pending proposal that holds both slots (it is the earliest pending proposal on
   both its particles) is processed: tested against u G on the rows it sees, and when
   accepted its rows are saved and the rule applied; it is then done.  The others are
   appended to the next round's queue (in the order of the atomic additions, which changes
   nothing: a proposal's fate in a round depends on the keys alone).

The draw of the batch's pairs does the first round's reservations.  A proposal is processed
only when every earlier proposal on its particles is done (an earlier pending one would hold
the slot), and no later proposal on its particles has been processed (this one, pending,
holds them off): it sees exactly the rows of the one-by-one order.  Two proposals committed
in one round share no particle, so their writes do not race.  The earliest pending proposal
always commits, so the rounds end; their number is the length of the longest chain of the
batch's conflict graph, rejected proposals included (a few at N = 1e6, B = 16384, where a
proposal meets an earlier one of its batch with probability of order 4 B / N = 0.07; 6-7 at
N = 128, B = 64, measured in the simulator).
key(r, b) = (2^38 - r) 2^24 + b with r the round's number in the run: a later round's keys
are below every earlier key, so the slots need no reset between rounds (a stale key matches
no pending proposal).

The cut and the undo, on the device
-----------------------------------
After the rounds, ``post[b]`` holds the larger new |v|^2 of each accepted proposal (-1 for a
rejection).  The cut is that of :func:`~sonine.dsmc.kernels_parallel.close_batch`, in index
order: after the first accepted proposal that raises the majorant or that is the need-th
accepted.  The commits count the accepted proposals per chunk of :data:`CHUNK` and take the
first raise by an atomic minimum of its index; block 0 sums the chunks per range (a thread a
range), and one thread walks the ranges, then the chunks, then the proposals of one chunk,
skipping what lies before both.  The largest new |v|^2 and the exceedances kept are reduced
in each block (shared memory), then an atomic maximum and sum a block (exact in any order;
one a proposal on one word would queue at the memory).  The accepted proposals after the cut
are undone: each particle takes back the saved row of the earliest undone proposal that
touched it (a reservation again, on the undone proposals), which is the row before any of
them, i.e. the state after the cut.

One launch an interval
----------------------
The whole interval, batch after batch, is one cooperative launch of :func:`_interval` (at
most as many blocks as the device holds at once; every loop over a batch is grid-strided);
``grid.sync()`` separates the steps: the draw, each commit and each reservation of a round
(a commit also counts its accepted proposals per chunk and takes the first raise, for the
cut), the cut's scan, the tallies and marks, the undo.  That is 2 R + 3 grid
synchronisations a batch of R rounds, and no transfer: the counter, the round number and the
bound of max|v|^2 go in and out once a launch.  In the simulator the grid is one block (its
grid synchronisation is the block's).

Per interval, the renormalisation (zero momentum, T = 1) and the sampled moments run either
on the device (:func:`close_device`, a GPU's default: the formulas of the CPU kernel, the sums
over the particles in a tree of :data:`LEAF` a leaf, so other last bits; only the sums cross
the bus) or on the host, with the CPU kernel of the ``parallel`` backend
(:func:`~sonine.dsmc.kernels_parallel._close_interval`), whose sums in index order give the
bits of ``parallel``.  On the host the velocities cross the bus twice an interval (2 x 24 N
bytes in d = 3: ~40 ms at N = 1e7) and the host pass takes ~3 ns per particle: about 7 ns a
particle for N/2 collisions, so about 7e7 collisions/s at most whatever the device does (a
calculation: ``benchmarks/gpu_check.py`` measures it).

Floating point on a real GPU
----------------------------
The kernels are compiled without fastmath (IEEE division and square root, no flush to
zero), but NVVM contracts a * b + c into a fused multiply-add by default (``-fma=1``), which
numba-cuda does not let a kernel switch off.  A fused operation rounds once instead of
twice, so a collision's new velocities can differ from the CPU's in the last bits, and
after enough collisions an acceptance decision can flip and the chains part: the same law,
other samples.  In the CUDA simulator (``NUMBA_ENABLE_CUDASIM=1``) the kernels run as
Python, one IEEE operation at a time, and give the bits of ``parallel``
(``benchmarks/gpu_check.py`` measures the difference on a GPU after one batch, in ulps).
"""

from __future__ import annotations

import contextlib
import math
import sys
import threading
import types
import warnings

import numpy as np
from numba import cuda
from numba.core.dispatcher import Dispatcher
from numba.core.extending import _Intrinsic

from sonine.dsmc import kernels
from sonine.dsmc import kernels_parallel as kp

__all__ = ["CHUNK", "DeviceKernels", "DeviceRun", "SIM_THREADS", "THREADS", "collide_device", "device_function",
           "device_intervals", "device_kernels", "quiet_small_grids", "reservation_base"]

#: Threads per block of every kernel on a GPU.
THREADS = 128
#: Threads per block in the simulator, which runs each as a Python thread: few idle ones at a small B.
SIM_THREADS = 2
#: key(r, b) = (_KEY_TOP - r) * 2^_KEY_SHIFT + b, b < 2^_KEY_SHIFT: a run has fewer than 2^38 rounds.
_KEY_SHIFT = 24
_KEY_TOP = 1 << 38


def reservation_base(r):
    """The base of the reservation keys of round r: a later round's keys are below every earlier key."""
    return (_KEY_TOP - r) << _KEY_SHIFT


def _mulhilo_device(a, b):
    """(floor(a b / 2^64), a b mod 2^64) of uint64 a, b on the GPU."""
    return np.uint64(cuda.libdevice.umul64hi(np.int64(a), np.int64(b))), a * b


def _mulhilo_python(a, b):
    """(floor(a b / 2^64), a b mod 2^64) of uint64 a, b in Python integers (the simulator)."""
    p = int(a) * int(b)
    return np.uint64(p >> 64), np.uint64(p & 0xFFFFFFFFFFFFFFFF)


def device_function(func, wrap, leaves, memo=None, **bindings):
    """The engine's jitted ``func`` retargeted: a copy of its Python function whose globals that are
    jitted functions are retargeted in turn (``memo`` shares them), the intrinsics replaced by
    ``leaves`` (id of the intrinsic -> its device version) and the names ``bindings`` bound as given;
    ``wrap`` makes the copy a device function (``cuda.jit(device=True)``; the simulator runs it as it is).

    The copy runs the source of the engine's function, so a collision rule is the model's own (as
    numba-cuda compiles any ``@jit`` function a kernel calls), not a second implementation."""
    memo = {} if memo is None else memo
    if not bindings and id(func) in memo:
        return memo[id(func)]
    py = getattr(func, "py_func", func)
    unused = sorted(set(bindings) - set(py.__code__.co_names))
    if unused:  # a rule bound where it is no longer called would be dropped without a word
        raise ValueError(f"{py.__qualname__} refers to no global named {', '.join(unused)}")
    scope = dict(py.__globals__)
    for name in py.__code__.co_names:
        obj = scope.get(name)
        if id(obj) in leaves:
            scope[name] = leaves[id(obj)]
        elif isinstance(obj, _Intrinsic):
            raise TypeError(f"{py.__qualname__} calls the intrinsic {name}, which has no device version")
        elif isinstance(obj, Dispatcher):
            scope[name] = device_function(obj, wrap, leaves, memo)
    for name, obj in bindings.items():
        scope[name] = device_function(obj, wrap, leaves, memo) if isinstance(obj, Dispatcher) else obj
    copy = types.FunctionType(py.__code__, scope, py.__name__, py.__defaults__, py.__closure__)
    copy.__qualname__ = py.__qualname__
    out = wrap(copy)
    if not bindings:
        memo[id(func)] = out
    return out


# The kernel's int64 tallies (``DeviceRun.tally``) and float64 ones (``DeviceRun.real``).
_LEFT = 0  # 0, 1: the lengths of the two queues of proposals left pending (rounds alternate)
_RAISE = 2  # the batch's first accepted proposal that raises the majorant (B: none)
_CUT = 3  # the batch's cut
_GOT = 4  # accepted proposals up to the cut
_EXC = 5  # exceedances up to the cut
_AFTER = 6  # accepted proposals after the cut (undone)
_ROUND = 7  # the reservation rounds numbered so far (the keys; in and out)
N_TALLY = 8
_VMAX2 = 0  # the bound of max|v|^2 (in and out)
_TOP = 1  # the largest new |v|^2 kept in the batch
N_REAL = 2

#: Proposals per chunk of the count of accepted proposals that the scan for the cut skips over.
CHUNK = 256


# The kernel body: ``proposal_pair`` and ``process`` are bound to the retargeted engine functions
# (:func:`device_kernels`); ``cuda`` is numba-cuda's module (the simulator's while a kernel runs there).

def _chunk_range(count, p, parts):
    """Range p (lo, hi) of ``parts`` contiguous ranges of ``count`` chunks."""
    size = (count + parts - 1) // parts
    lo = min(p * size, count)
    return lo, min(lo + size, count)


def _partial(chunks, p, parts):
    """The accepted proposals in range p of ``parts`` contiguous ranges of the chunks."""
    lo, hi = _chunk_range(chunks.shape[0], p, parts)
    s = 0
    for c in range(lo, hi):
        s += chunks[c]
    return s


def _find_cut(post, chunks, partials, parts, first_raise, need, tally):
    """On one thread of block 0, after the block's ``partials`` (accepted proposals per range of chunks): the
    cut in index order, after the first accepted proposal that is ``first_raise`` (the first raise) or the
    ``need``-th accepted, else the batch's last proposal; tally[_CUT], tally[_GOT] = it, the accepted
    up to it.  The scan skips whole ranges, then whole chunks, before which neither is reached."""
    batch = post.shape[0]
    got = 0
    for p in range(parts):
        lo, hi = _chunk_range(chunks.shape[0], p, parts)
        s = partials[p]
        if got + s < need and min(hi * CHUNK, batch) <= first_raise:
            got += s
            continue
        for c in range(lo, hi):
            if got + chunks[c] < need and min((c + 1) * CHUNK, batch) <= first_raise:
                got += chunks[c]
                continue
            for b in range(c * CHUNK, min((c + 1) * CHUNK, batch)):
                if post[b] >= 0.0:
                    got += 1
                    if got == need or b == first_raise:
                        tally[_CUT] = b
                        tally[_GOT] = got
                        return
    tally[_CUT] = batch - 1
    tally[_GOT] = got


def _block_reduce(peaks, first, second):
    """Over the block (its threads a power of two), in shared memory: peaks[0] = the maximum of ``peaks``,
    first[0] and second[0] the sums of ``first`` and ``second``."""
    tid = cuda.threadIdx.x
    cuda.syncthreads()
    step = cuda.blockDim.x // 2
    while step > 0:
        if tid < step:
            peaks[tid] = max(peaks[tid], peaks[tid + step])
            first[tid] += first[tid + step]
            second[tid] += second[tid + step]
        cuda.syncthreads()
        step //= 2


def _interval(v, n_target, margin, params, rng, istate, counts, tally, real, pi, pj, pu, post, over, saved, ebuf, res, q0, q1,
              chunks):
    """``n_target`` accepted collisions of the chain on ``v``, batch after batch of B = len(pi) proposals, in
    one cooperative launch (the grid synchronised between the steps; see the module notes), with the
    counters of the chain (``istate``, ``counts``: device copies of the state's, updated as
    :func:`~sonine.dsmc.kernels_parallel.close_batch` updates them).  In and out: tally[_ROUND],
    real[_VMAX2]."""
    grid = cuda.cg.this_grid()
    t = cuda.grid(1)
    stride = cuda.gridsize(1)
    batch = pi.shape[0]
    nu = np.uint64(v.shape[0])
    nm1 = np.uint64(v.shape[0] - 1)
    partials = cuda.shared.array(THREADS, np.int64)
    peaks = cuda.shared.array(THREADS, np.float64)
    exc_sums = cuda.shared.array(THREADS, np.int64)
    after_sums = cuda.shared.array(THREADS, np.int64)
    k0 = istate[COUNTER]  # noqa: F821
    rnd = tally[_ROUND]
    vmax2 = real[_VMAX2]
    acc = 0
    while acc < n_target:
        need = n_target - acc
        gmax = majorant(vmax2, margin)  # noqa: F821
        rnd += 1
        base = reservation_base(rnd)
        # 1. the batch's pairs and variates, the first round's reservations; the batch's tallies cleared
        if t == 0:
            tally[_LEFT + 1] = 0
            tally[_RAISE] = batch
            tally[_EXC] = 0
            tally[_AFTER] = 0
            real[_TOP] = -1.0
        for c in range(t, chunks.shape[0], stride):
            chunks[c] = 0
        for b in range(t, batch, stride):
            i, j, u = proposal_pair(rng, k0 + b, nu, nm1)  # noqa: F821
            pi[b] = i
            pj[b] = j
            pu[b] = u
            cuda.atomic.min(res, i, base + b)
            cuda.atomic.min(res, j, base + b)
        grid.sync()
        # 2. rounds: commit the proposals that hold both their slots, reserve again for the others
        size = batch
        rounds = 1
        while True:
            slot = rounds % 2
            left = q1 if slot == 1 else q0
            queue = q0 if slot == 1 else q1
            for q in range(t, size, stride):
                b = q if rounds == 1 else queue[q]
                key = base + b
                if res[pi[b]] == key and res[pj[b]] == key:
                    process(v, b, k0, pi, pj, pu, gmax, params, rng, post, over, saved, ebuf[b])  # noqa: F821
                    if post[b] >= 0.0:  # for the cut: the accepted proposals per chunk, the first raise
                        cuda.atomic.add(chunks, b // CHUNK, 1)
                        if raises(post[b], gmax):  # noqa: F821
                            cuda.atomic.min(tally, _RAISE, b)
                else:
                    left[cuda.atomic.add(tally, _LEFT + slot, 1)] = b
            grid.sync()
            size = tally[_LEFT + slot]
            if size == 0:
                break
            rounds += 1
            rnd += 1
            base = reservation_base(rnd)
            if t == 0:
                tally[_LEFT + rounds % 2] = 0
            for q in range(t, size, stride):
                b = left[q]
                cuda.atomic.min(res, pi[b], base + b)
                cuda.atomic.min(res, pj[b], base + b)
            grid.sync()
        # 3. the cut (the commits counted the accepted proposals per chunk and took the first raise): the scan
        if cuda.blockIdx.x == 0:
            parts = cuda.blockDim.x
            partials[cuda.threadIdx.x] = _partial(chunks, cuda.threadIdx.x, parts)
            cuda.syncthreads()
            if cuda.threadIdx.x == 0:
                _find_cut(post, chunks, partials, parts, tally[_RAISE], need, tally)
        grid.sync()
        # 4. the largest new speed and the exceedances kept; the proposals after the cut marked for the undo
        cut = tally[_CUT]
        got = tally[_GOT]
        raised = cut == tally[_RAISE]
        rnd += 1
        base = reservation_base(rnd)
        top = -1.0
        exc = 0
        after = 0
        for b in range(t, batch, stride):
            if post[b] >= 0.0:
                if b <= cut:
                    top = max(top, post[b])
                    exc += 1 if over[b] else 0
                else:
                    after += 1
                    cuda.atomic.min(res, pi[b], base + b)
                    cuda.atomic.min(res, pj[b], base + b)
        # the block's maximum and sums in shared memory, then one atomic a block (not one a proposal on one word)
        tid = cuda.threadIdx.x
        peaks[tid] = top
        exc_sums[tid] = exc
        after_sums[tid] = after
        _block_reduce(peaks, exc_sums, after_sums)
        if tid == 0:
            cuda.atomic.max(real, _TOP, peaks[0])
            cuda.atomic.add(tally, _EXC, exc_sums[0])
            cuda.atomic.add(tally, _AFTER, after_sums[0])
        grid.sync()
        # 5. each particle after the cut takes back the row saved by the earliest undone proposal on it
        top = real[_TOP]
        exc = tally[_EXC]
        after = tally[_AFTER]
        for b in range(cut + 1 + t, batch, stride):
            if post[b] >= 0.0:
                key = base + b
                i = pi[b]
                j = pj[b]
                if res[i] == key:
                    for a in range(v.shape[1]):
                        v[i, a] = saved[b, 0, a]
                if res[j] == key:
                    for a in range(v.shape[1]):
                        v[j, a] = saved[b, 1, a]
        if t == 0:
            count_batch(istate, counts, k0, cut, got, raised, rounds, after, exc)  # noqa: F821
        vmax2 = max(vmax2, top)
        acc += got
        k0 += cut + 1
        grid.sync()
    if t == 0:
        tally[_ROUND] = rnd
        real[_VMAX2] = vmax2


#: Particles per thread of the first level of the close's sums (few enough that N = 1e6 gives 31250
#: threads: with 256 a thread it gave 3907, 31 blocks for an H100's 132 multiprocessors).
LEAF = 32
#: Partial sums per thread of each further level: with LEAF, a tree fixed by N alone.
FOLD = 256
#: Most histogram slots of a snapshot on the device (a block counts them in shared memory; the default
#: edges, :func:`sonine.stats.estimators.speed_edges`, have 601).
HIST_SHARED = 1024
#: Most blocks of the renormalisation's grid-strided pass (each adds one atomic maximum).
RESCALE_BLOCKS = 1024


def _row_sums(v, out):
    """Level 1 of the close's sums: out[c] = the sums of the velocity components and of |v|^2 over
    particles c LEAF .. (c+1) LEAF - 1 (:func:`~sonine.dsmc.kernels._sums` on them)."""
    c = cuda.grid(1)
    if c < out.shape[0]:
        lo = c * LEAF
        sx, sy, sz, s2 = sums(v[lo:min(lo + LEAF, v.shape[0])])  # noqa: F821
        out[c, 0] = sx
        out[c, 1] = sy
        out[c, 2] = sz
        out[c, 3] = s2


def _power_rows(q, inv2t, inv_dc, out, hist):
    """Level 1 of a snapshot's sums: out[c, m] = sum q_k^m, m = 1..10, over particles c LEAF ..
    (:func:`~sonine.dsmc.kernels._power_sums` on them), and their speeds counted into ``hist`` (the bins of
    :func:`~sonine.dsmc.kernels._histogram`, at most :data:`HIST_SHARED`, counted per block in shared
    memory; nothing if it has no slot)."""
    c = cuda.grid(1)
    tid = cuda.threadIdx.x
    nb1 = hist.shape[0]
    local = cuda.shared.array(HIST_SHARED, np.int64)  # the block's counts, added to hist at the end
    for b in range(tid, nb1, cuda.blockDim.x):
        local[b] = 0
    cuda.syncthreads()
    if c < out.shape[0]:
        lo = c * LEAF
        hi = min(lo + LEAF, q.shape[0])
        power_sums(q[lo:hi], 1.0, out[c])  # noqa: F821
        out[c, 0] = hi - lo
        fnb = np.float64(nb1 - 1)
        if nb1 > 0:
            for k in range(lo, hi):
                cuda.atomic.add(local, speed_bin(q[k], inv2t, inv_dc, fnb), 1)  # noqa: F821
    cuda.syncthreads()
    for b in range(tid, nb1, cuda.blockDim.x):
        if local[b]:
            cuda.atomic.add(hist, b, local[b])


def _fold(rows, out):
    """A further level: out[c, w] = sum of rows[r, w] over r = c FOLD .. (c+1) FOLD - 1, in order."""
    c = cuda.grid(1)
    if c < out.shape[0]:
        for w in range(out.shape[1]):
            s = 0.0
            for r in range(c * FOLD, min((c + 1) * FOLD, rows.shape[0])):
                s += rows[r, w]
            out[c, w] = s


def _rescale(v, mean, scale, q, peak):
    """The renormalisation's pass (grid-strided): v_k = (v_k - mean) scale, q_k = |v_k|^2
    (:func:`~sonine.dsmc.kernels.shift_row`; ``mean`` of length 3, its last 0 for d = 2), peak[0] = max q_k
    (each block's maximum in shared memory, then one atomic maximum a block)."""
    top = 0.0
    for k in range(cuda.grid(1), v.shape[0], cuda.gridsize(1)):
        s = shift_row(v, k, v.shape[1], mean[0], mean[1], mean[2], scale)  # noqa: F821
        q[k] = s
        top = max(top, s)
    peaks = cuda.shared.array(THREADS, np.float64)
    unused = cuda.shared.array(THREADS, np.int64)  # no sums here (the same array twice: no meaning)
    tid = cuda.threadIdx.x
    peaks[tid] = top
    unused[tid] = 0
    _block_reduce(peaks, unused, unused)
    if tid == 0:
        cuda.atomic.max(peak, 0, peaks[0])


class DeviceKernels(types.SimpleNamespace):
    """The compiled kernels of one collision rule: ``interval`` (a cooperative launch) and those of the close
    (``row_sums``, ``power_rows``, ``fold``, ``rescale``), and their threads per block ``threads``."""


#: One lock for the simulator's shared-array lookups (its threads are Python threads: little to contend for).
_SHARED_LOCK = threading.Lock()


def _simulator_shared_once() -> None:
    """Make the simulator's static shared arrays allocated once a launch (once a process).

    numba-cuda's ``FakeCUDAShared.array`` keys a launch's shared arrays by the caller's file and line, looks
    the key up and, on a miss, stores a new array, without a lock: two threads of a block that miss at once
    keep an array each, and a block reduction then reads an element that the other thread wrote into its
    own copy (seen: a garbage exceedance count about once in 10^4 launches).  Here the lookup and the store
    are one step under a lock; dynamic shared memory (shape 0) and the other cases go to numba-cuda's own."""
    from numba.cuda.simulator import kernelapi

    shared = kernelapi.FakeCUDAShared
    if getattr(shared, "_sonine_once", False):
        return
    own = shared.array

    def array(self, shape, dtype, alignment=None):
        if shape == 0 or alignment is not None:
            return own(self, shape, dtype, alignment)
        caller = sys._getframe(1)
        site = (caller.f_code.co_filename, caller.f_lineno)  # numba-cuda's key: the call site
        with _SHARED_LOCK:
            found = self._allocations.get(site)
            if found is None:
                # a Numba type as the simulator takes it (its own modules)
                if isinstance(dtype, kernelapi.types.Type):
                    dtype = kernelapi.numpy_support.as_dtype(dtype)
                found = np.empty(shape, dtype)
                self._allocations[site] = found
        return found

    shared.array = array
    shared._sonine_once = True


def device_kernels(along, simulator: bool) -> DeviceKernels:
    """The kernel of the rule ``along``: the engine's proposal and processing functions retargeted to the
    device (:func:`device_function`), compiled without fastmath."""
    if simulator:
        _simulator_shared_once()

        def wrap(f):
            return f
        leaves = {id(kernels._mulhilo): _mulhilo_python}
    else:
        wrap = cuda.jit(device=True, forceinline=True)
        leaves = {id(kernels._mulhilo): wrap(_mulhilo_device)}
    memo: dict = {}
    accepted = device_function(kp._collide, wrap, leaves, memo, along=along)
    bound = {"proposal_pair": device_function(kp.proposal_pair, wrap, leaves, memo),
             "process": device_function(kp._process, wrap, leaves, memo, _collide=accepted),
             "majorant": device_function(kp.majorant, wrap, leaves, memo),
             "raises": device_function(kp.raises, wrap, leaves, memo),
             "count_batch": device_function(kp.count_batch, wrap, leaves, memo), "COUNTER": kp.COUNTER}
    helpers = {"_chunk_range": wrap(_chunk_range), "reservation_base": wrap(reservation_base),
               # it synchronises the block: a device function in the simulator too, where calling one hands it
               # the simulated cuda module
               "_block_reduce": cuda.jit(device=True)(_block_reduce)}
    helpers["_partial"] = wrap(types.FunctionType(_partial.__code__, {**_partial.__globals__, **helpers},
                                                  _partial.__name__))
    helpers["_find_cut"] = wrap(types.FunctionType(_find_cut.__code__, {**_find_cut.__globals__, **helpers},
                                                   _find_cut.__name__))
    bound["sums"] = device_function(kernels._sums, wrap, leaves, memo)
    bound["power_sums"] = device_function(kernels._power_sums, wrap, leaves, memo)
    bound["speed_bin"] = device_function(kernels.speed_bin, wrap, leaves, memo)
    bound["shift_row"] = device_function(kernels.shift_row, wrap, leaves, memo)
    scope = {**_interval.__globals__, **bound, **helpers}

    def kernel(body):
        return cuda.jit(fastmath=False)(types.FunctionType(body.__code__, scope, body.__name__))

    return DeviceKernels(interval=kernel(_interval), row_sums=kernel(_row_sums), power_rows=kernel(_power_rows),
                         fold=kernel(_fold), rescale=kernel(_rescale), threads=SIM_THREADS if simulator else THREADS)


class DeviceRun:
    """The device arrays of one call: the velocities (``v``), the seed words, a batch's proposals (pairs,
    variates, results, saved rows, directions), the two queues of pending proposals, the particles'
    reservation slots, the counts of accepted proposals per chunk, and the kernel's tallies; ``blocks``,
    the cooperative grid (at most as many blocks as the device holds at once)."""

    def __init__(self, v, rng, batch: int):
        n, dc = v.shape
        self.v = cuda.to_device(v)
        self.rng = cuda.to_device(rng)
        self.pi = cuda.device_array(batch, np.int64)
        self.pj = cuda.device_array(batch, np.int64)
        self.pu = cuda.device_array(batch, np.float64)
        self.post = cuda.device_array(batch, np.float64)
        self.over = cuda.to_device(np.zeros(batch, np.bool_))
        self.saved = cuda.device_array((batch, 2, dc), np.float64)
        self.ebuf = cuda.to_device(np.zeros((batch, dc)))
        self.queues = (cuda.device_array(batch, np.int64), cuda.device_array(batch, np.int64))
        self.res = cuda.to_device(np.full(n, np.iinfo(np.int64).max, np.int64))
        self.chunks = cuda.to_device(np.zeros(-(-batch // CHUNK), np.int64))
        self.tally = np.zeros(N_TALLY, np.int64)
        self.real = np.zeros(N_REAL)
        self.tally_dev = cuda.to_device(self.tally)
        self.real_dev = cuda.to_device(self.real)
        self.round = 0
        self.blocks = None
        self._q = None
        self._params = None

    def params(self, params):
        """The model's parameters on the device: copied at the first launch of this call and again only if
        their bytes change, not at every launch (a host array in a launch is copied each time, with
        numba-cuda's warning)."""
        host = np.ascontiguousarray(params, dtype=np.float64)
        if self._params is None or self._params[0] != host.tobytes():
            self._params = (host.tobytes(), cuda.to_device(host))
        return self._params[1]

    @property
    def q(self):
        """|v_k|^2 after a renormalisation on the device (allocated at first use)."""
        if self._q is None:
            self._q = cuda.device_array(self.v.shape[0], np.float64)
        return self._q

    def args(self, n_target, margin, params, istate, counts) -> tuple:
        """The arguments of :func:`_interval` for ``n_target`` accepted collisions (``istate``, ``counts``:
        device arrays)."""
        return (self.v, np.int64(n_target), np.float64(margin), params, self.rng, istate, counts,
                self.tally_dev, self.real_dev,
                self.pi, self.pj, self.pu, self.post, self.over, self.saved, self.ebuf, self.res, *self.queues,
                self.chunks)


@contextlib.contextmanager
def quiet_small_grids():
    """numba-cuda's warning for a launch of fewer than 128 blocks (``NumbaPerformanceWarning``, "Grid size ...")
    silenced: a small batch (N < 2^18) and the last levels of the close's tree are such launches by design, and the
    warning would reach the user's stderr at every interval (an error under ``-W error``).  Its other performance
    warnings (a host array copied at a launch) still show.  Matched by its message: numba-cuda raises a
    ``NumbaPerformanceWarning`` class of its own (``numba.cuda.core.errors``), not numba's."""
    with warnings.catch_warnings():
        # .*: Numba's messages may open with a terminal highlight
        warnings.filterwarnings("ignore", message=".*Grid size .* will likely result in GPU under-utilization")
        yield


def _grid(kern: DeviceKernels, run: DeviceRun, args) -> int:
    """Blocks of the cooperative launch: enough for the batch, at most what the device holds at once."""
    if run.blocks is None:
        want = max(1, -(-run.pi.shape[0] // kern.threads))
        if kern.threads == SIM_THREADS:  # the simulator: one block (its grid sync is the block's)
            run.blocks = 1
        else:
            sig = tuple(kern.interval.typeof_pyval(a) for a in args)
            run.blocks = max(1, min(want, kern.interval.compile(sig).max_cooperative_grid_blocks(kern.threads)))
    return run.blocks


def collide_device(kern: DeviceKernels, run: DeviceRun, n_target, params, istate, aux, counts, batch, margin):
    """``n_target`` accepted collisions of the chain on the device velocities ``run.v``: the chain of
    :func:`~sonine.dsmc.kernels_parallel.collide_parallel` with its counters (``istate``, ``aux``,
    ``counts``, host arrays, updated as it updates them; ``istate[ROUNDS]`` counts reservation rounds), in
    one launch of the resident kernel."""
    if n_target <= 0:
        return
    assert batch == run.pi.shape[0]
    run.tally[:] = 0
    run.tally[_ROUND] = run.round
    run.real[:] = 0.0
    run.real[_VMAX2] = aux[kernels.AUX_VMAX2]
    run.tally_dev.copy_to_device(run.tally)
    run.real_dev.copy_to_device(run.real)
    dev = (cuda.to_device(istate), cuda.to_device(counts))
    args = run.args(n_target, margin, run.params(params), *dev)
    with quiet_small_grids():
        kern.interval[_grid(kern, run, args), kern.threads](*args)
    for host, d in ((run.tally, run.tally_dev), (run.real, run.real_dev), (istate, dev[0]), (counts, dev[1])):
        d.copy_to_host(host)
    run.round = int(run.tally[_ROUND])
    aux[kernels.AUX_VMAX2] = run.real[_VMAX2]


def _launch(kern: DeviceKernels, size: int) -> tuple:
    return max(1, -(-size // kern.threads)), kern.threads


def _folded(kern: DeviceKernels, rows) -> np.ndarray:
    """The column sums of the device array ``rows`` by the close's tree (:data:`FOLD` rows a thread, level
    after level): one host row."""
    while rows.shape[0] > 1:
        out = cuda.device_array((-(-rows.shape[0] // FOLD), rows.shape[1]), np.float64)
        kern.fold[_launch(kern, out.shape[0])](rows, out)
        rows = out
    return rows.copy_to_host()[0]


def close_device(kern: DeviceKernels, run: DeviceRun, temperature, aux, moments, hist_row) -> None:
    """The end of an interval on the device: :func:`~sonine.dsmc.kernels_parallel._close_interval`'s
    renormalisation (zero momentum, T = ``temperature``), bound of max|v|^2 and ln(T_before / T), and with
    ``moments`` of length 11 its snapshot (``hist_row``: the speeds added).  The same formulas
    (:func:`~sonine.dsmc.kernels.shift_and_scale`, :func:`~sonine.dsmc.kernels.normalise_sums`), the sums
    over the particles added by a tree of :data:`LEAF` and :data:`FOLD` fixed by N (the bits of one device
    for every run, not those of the host's sums in index order); only the sums cross the bus."""
    with quiet_small_grids():  # the tree's last levels are launches of a few blocks
        n, d = run.v.shape
        rows = cuda.device_array((-(-n // LEAF), 4), np.float64)
        kern.row_sums[_launch(kern, rows.shape[0])](run.v, rows)
        sx, sy, sz, s2 = _folded(kern, rows)
        mx, my, mz, t_old, scale = kernels.shift_and_scale(sx, sy, sz, s2, n, d, temperature)
        peak = cuda.to_device(np.zeros(1))
        blocks = min(_launch(kern, n)[0], RESCALE_BLOCKS)
        kern.rescale[blocks, kern.threads](run.v, cuda.to_device(np.array([mx, my, mz])), scale, run.q, peak)
        if moments.shape[0] == 11:
            if hist_row.shape[0] > HIST_SHARED:
                raise ValueError(f"the device's snapshot takes at most {HIST_SHARED} histogram slots, "
                                 f"got {hist_row.shape[0]}")
            rows = cuda.device_array((-(-n // LEAF), 11), np.float64)
            hist = cuda.to_device(np.zeros(hist_row.shape[0], np.int64))
            kern.power_rows[_launch(kern, rows.shape[0])](run.q, 0.5 / temperature, aux[kernels.AUX_INV_DC], rows, hist)
            moments[:] = _folded(kern, rows)
            kernels.normalise_sums(moments, n, d)
            hist_row += hist.copy_to_host()
        aux[kernels.AUX_VMAX2] = peak.copy_to_host()[0]
        aux[kernels.AUX_LOG_T] += math.log(t_old / temperature)


def device_intervals(kern: DeviceKernels, v, per_interval, params, temperature, rng, istate, aux, counts, scratch,
                     moments_out, hist_out, hist_row, sample, batch, margin, on_device):
    """The ``cuda`` backend over ``len(per_interval)`` intervals, as
    :func:`~sonine.dsmc.kernels_halves.parallel_intervals`: the collisions on the device (one launch an
    interval), then the renormalisation and, with ``sample``, snapshot k into ``moments_out[k]`` and
    ``hist_out[hist_row[k]]``: with ``on_device`` by :func:`close_device`, else on the host with the CPU
    kernel of ``parallel`` (its bits; the velocities cross the bus twice an interval).  ``v`` and the
    counters are host arrays, current at the return."""
    run = DeviceRun(v, rng, batch)
    none = np.zeros(0)
    for k in range(per_interval.shape[0]):
        collide_device(kern, run, per_interval[k], params, istate, aux, counts, batch, margin)
        moments = moments_out[k] if sample else none
        hist = hist_out[hist_row[k]] if sample else hist_out[0]
        if on_device:
            close_device(kern, run, temperature, aux, moments, hist)
            continue
        run.v.copy_to_host(v)
        kp._close_interval(v, temperature, aux, scratch, moments, hist, False)
        if k + 1 < per_interval.shape[0]:
            run.v.copy_to_device(v)
    if on_device:
        run.v.copy_to_host(v)
