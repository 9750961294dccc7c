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

The draw kernel does the first round's reservations; every later round runs over the queue
of the proposals still pending, whose length the host reads back.  A proposal is processed
only when every earlier proposal on its particles is done (an earlier pending one would hold
the slot), and no later proposal on its particles has been processed (this one, pending,
holds them off): it sees exactly the rows of the one-by-one order.  Two proposals committed
in one round share no particle, so their writes do not race.  The earliest pending proposal
always commits, so the rounds end; their number is the length of the longest chain of the
batch's conflict graph, rejected proposals included (a few at N = 1e6, B = 16384, where a
proposal meets an earlier one of its batch with probability of order 4 B / N = 0.07; 6-7 at
N = 128, B = 64, measured in the simulator).
key(r, b) = (2^46 - r) 2^16 + b with r the round's number in the call: a later round's keys
are below every earlier key, so the slots need no reset between rounds (a stale key matches
no pending proposal).

The cut and the undo
--------------------
After the rounds, ``post[b]`` holds the larger new |v|^2 of each accepted proposal (-1 for a
rejection).  The host reads ``post`` and ``over`` back and finds the cut in index order
(:func:`find_cut`, the scan of :func:`~sonine.dsmc.kernels_parallel.collide_parallel`,
vectorised); the accepted proposals after it are undone on the device: each particle
takes back the saved row of the earliest undone proposal that touched it (the reservation
kernels again, on the undone proposals), which is the row before any of them, i.e. the
state after the cut.

What the host does serially, and what it costs on a GPU
-------------------------------------------------------
* Per round: it reads the length of the queue of pending proposals, to launch the next
  round over it or end the batch: a device-to-host copy of 16 bytes, a synchronisation (~10
  us, with the round's two launches ~40 us from Python), a few times a batch at large N.
* Per batch: it reads ``post`` and ``over`` (9 B bytes, 144 KiB at B = 16384: ~15 us over
  PCIe) and scans them (numpy, ~30 us): the cut, the counts, the new bound of max|v|^2 and
  the next batch's G are host scalars.  With ~2800 accepted collisions per batch at the
  acceptance 0.17, these launches and copies bound the rate at a few 1e7 collisions/s (a
  calculation: ``benchmarks/gpu_check.py`` measures it).
* Per interval: the renormalisation (zero momentum, T = 1) and the sampled moments run on
  the host, with the CPU kernel of the ``parallel`` backend
  (:func:`~sonine.dsmc.kernels_parallel._close_interval`): its sums must be added in the
  same order to give the same bits, which a device reduction would not do.  The velocities
  cross the bus twice an interval (2 x 24 N bytes in d = 3: ~40 ms at N = 1e7) and the
  host pass takes ~1-5 ns per particle.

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

import math
import types

import numpy as np
from numba import cuda
from numba.core.dispatcher import Dispatcher
from numba.core.extending import _Intrinsic

from sonine.dsmc import kernels
from sonine.dsmc import kernels_parallel as kp

__all__ = ["DeviceKernels", "DeviceRun", "SIM_THREADS", "THREADS", "collide_device", "device_function",
           "device_intervals", "device_kernels", "find_cut", "reservation_base"]

#: Threads per block of every kernel on a GPU.
THREADS = 128
#: Threads per block in the simulator, which runs each as a Python thread: few idle ones at a small B.
SIM_THREADS = 2
#: key(r, b) = (_KEY_TOP - r) * 2^16 + b; a call has fewer than 2^46 rounds.
_KEY_TOP = 1 << 46


def reservation_base(r: int) -> int:
    """The base of the reservation keys of round r: a later round's keys are below every earlier key."""
    return (_KEY_TOP - r) << 16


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


# The kernel bodies: ``proposal_pair`` and ``process`` are bound to the retargeted engine functions
# (:func:`device_kernels`); ``cuda`` is numba-cuda's module (the simulator's while a kernel runs there).

def _draw(n, m, k0, rng, pi, pj, pu, res, base, count):
    """Proposals k0 .. k0+m-1 (one thread each): pair and acceptance variate, and the first round's
    reservations (as :func:`_reserve`); ``count[1]``, the length of the first round's queue of
    proposals left pending, is set to 0."""
    b = cuda.grid(1)
    if b == 0:
        count[1] = 0
    if b < m:
        i, j, u = proposal_pair(rng, k0 + b, np.uint64(n), np.uint64(n - 1))  # noqa: F821
        pi[b] = i
        pj[b] = j
        pu[b] = u
        cuda.atomic.min(res, i, base + b)
        cuda.atomic.min(res, j, base + b)


def _reserve(size, queue, pi, pj, res, base, count, slot):
    """Round step 1: each pending proposal b of ``queue[:size]`` puts its key base + b into the slots of
    its particles; ``count[slot]`` (the length of this round's queue of proposals left) is set to 0."""
    t = cuda.grid(1)
    if t == 0:
        count[slot] = 0
    if t < size:
        b = queue[t]
        cuda.atomic.min(res, pi[b], base + b)
        cuda.atomic.min(res, pj[b], base + b)


def _commit(v, size, queue, k0, pi, pj, pu, gmax, params, rng, post, over, saved, ebuf, res, base, left, count,
            slot):
    """Round step 2: a proposal of ``queue[:size]`` holding both its slots is processed (tested, and if
    accepted its rows saved and the rule applied); the others are appended to ``left`` (their order
    there is that of the atomic additions to ``count[slot]``, and changes nothing)."""
    t = cuda.grid(1)
    if t < size:
        b = queue[t]
        key = base + b
        if res[pi[b]] == key and res[pj[b]] == key:
            process(v, b, k0, pi, pj, pu, gmax, params, rng, post, over, saved, ebuf[b])  # noqa: F821
        else:
            left[cuda.atomic.add(count, slot, 1)] = b


def _undo_mark(size, cut, pi, pj, post, res, base):
    """Undo step 1: each accepted proposal b = cut+1 .. cut+size puts its key into the slots of its
    particles."""
    b = cut + 1 + cuda.grid(1)
    if b <= cut + size and post[b] >= 0.0:
        cuda.atomic.min(res, pi[b], base + b)
        cuda.atomic.min(res, pj[b], base + b)


def _undo_apply(v, size, cut, pi, pj, post, saved, res, base):
    """Undo step 2: a particle gets back the row saved by the earliest undone proposal on it."""
    b = cut + 1 + cuda.grid(1)
    if b <= cut + size and post[b] >= 0.0:
        key = base + b
        i = pi[b]
        j = pj[b]
        if res[i] == key:
            for a in range(v.shape[1]):
                v[i, a] = saved[b, 0, a]
        if res[j] == key:
            for a in range(v.shape[1]):
                v[j, a] = saved[b, 1, a]


class DeviceKernels(types.SimpleNamespace):
    """The compiled kernels of one collision rule: ``draw``, ``reserve``, ``commit``, ``undo_mark``,
    ``undo_apply``, launched as ``kernel[blocks, threads](...)`` (``threads`` per block)."""


def device_kernels(along, simulator: bool) -> DeviceKernels:
    """The kernels of the rule ``along``: the engine's proposal and processing functions retargeted to
    the device (:func:`device_function`), the kernels compiled without fastmath."""
    if simulator:
        def wrap(f):
            return f
        leaves = {id(kernels._mulhilo): _mulhilo_python}
    else:
        wrap = cuda.jit(device=True, forceinline=True)
        leaves = {id(kernels._mulhilo): wrap(_mulhilo_device)}
    memo: dict = {}
    accepted = device_function(kp._collide, wrap, leaves, memo, along=along)
    bound = {"proposal_pair": device_function(kp.proposal_pair, wrap, leaves, memo),
             "process": device_function(kp._process, wrap, leaves, memo, _collide=accepted)}

    def kernel(body):
        scope = {**body.__globals__, **bound}
        return cuda.jit(fastmath=False)(types.FunctionType(body.__code__, scope, body.__name__))

    return DeviceKernels(draw=kernel(_draw), reserve=kernel(_reserve), commit=kernel(_commit),
                         undo_mark=kernel(_undo_mark), undo_apply=kernel(_undo_apply),
                         threads=SIM_THREADS if simulator else THREADS)


def find_cut(post, over, need, gmax):
    """Where a processed batch ends, in index order, as :func:`~sonine.dsmc.kernels_parallel.collide_parallel`
    finds it: after the first accepted proposal (``post`` >= 0) that raises the majorant
    (2 sqrt(post) SAFETY > ``gmax``) or that is the ``need``-th accepted.  Returns (cut, accepted up to
    it, raised, the largest post of those (-1 if none), exceedances among them)."""
    acc = np.flatnonzero(post >= 0.0)
    raises = 2.0 * np.sqrt(post[acc]) * kernels.SAFETY > gmax
    stop = np.flatnonzero(raises[:need])
    last = int(stop[0]) if stop.size else (need - 1 if acc.size >= need else -1)
    if last < 0:
        got = acc.size
        cut = post.shape[0] - 1
        raised = False
    else:
        got = last + 1
        cut = int(acc[last])
        raised = bool(raises[last])
    kept = acc[:got]
    top = float(post[kept].max()) if got else -1.0
    return cut, got, raised, top, int(np.count_nonzero(over[kept]))




class DeviceRun:
    """The device arrays of one call: the velocities (``v``), the seed words, a batch's proposals
    (pairs, variates, results, saved rows, directions), the queues of pending proposals (``first``:
    all of them; ``queues``: two, rounds alternating) and their lengths, the particles' reservation
    slots and the round number."""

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
        self.first = cuda.to_device(np.arange(batch, dtype=np.int64))
        self.queues = (cuda.device_array(batch, np.int64), cuda.device_array(batch, np.int64))
        self.count = cuda.to_device(np.zeros(2, np.int64))
        self.res = cuda.to_device(np.full(n, np.iinfo(np.int64).max, np.int64))
        self.post_host = np.empty(batch)
        self.over_host = np.empty(batch, np.bool_)
        self.round = 0

    def next_base(self) -> int:
        """The reservation base of a new round."""
        self.round += 1
        return reservation_base(self.round)


def _launch(kern: DeviceKernels, size: int) -> tuple:
    return max(1, math.ceil(size / kern.threads)), kern.threads


def _rounds(kern: DeviceKernels, run: DeviceRun, batch, k0, gmax, params) -> int:
    """Draw and process the batch of proposals k0 .. k0+batch-1 in reservation rounds; returns the rounds."""
    base = run.next_base()
    kern.draw[_launch(kern, batch)](run.v.shape[0], batch, k0, run.rng, run.pi, run.pj, run.pu, run.res, base,
                                    run.count)
    queue, size, r = run.first, batch, 1
    while True:
        left = run.queues[r % 2]
        kern.commit[_launch(kern, size)](run.v, size, queue, k0, run.pi, run.pj, run.pu, gmax, params, run.rng,
                                         run.post, run.over, run.saved, run.ebuf, run.res, base, left, run.count,
                                         r % 2)
        size = int(run.count.copy_to_host()[r % 2])
        if size == 0:
            return r
        queue = left
        r += 1
        base = run.next_base()
        kern.reserve[_launch(kern, size)](size, queue, run.pi, run.pj, run.res, base, run.count, r % 2)


def collide_device(kern: DeviceKernels, run: DeviceRun, n_target, params, istate, aux, counts, batch, margin):
    """``n_target`` accepted collisions of the chain on the device velocities ``run.v``: the chain of
    :func:`~sonine.dsmc.kernels_parallel.collide_parallel` with its counters (``istate``, ``aux``,
    ``counts``, host arrays, updated as it updates them; ``istate[ROUNDS]`` counts reservation rounds)."""
    vmax2 = aux[kernels.AUX_VMAX2]
    acc = 0
    while acc < n_target:
        k0 = int(istate[kp.COUNTER])
        gmax = kp.majorant(vmax2, margin)
        rounds = _rounds(kern, run, batch, k0, gmax, params)
        run.post.copy_to_host(run.post_host)
        run.over.copy_to_host(run.over_host)
        cut, got, raised, top, exc = find_cut(run.post_host, run.over_host, int(n_target - acc), gmax)
        vmax2 = max(vmax2, top)
        undone = int(np.count_nonzero(run.post_host[cut + 1:] >= 0.0))
        if undone:
            base = run.next_base()
            size = batch - 1 - cut
            kern.undo_mark[_launch(kern, size)](size, cut, run.pi, run.pj, run.post, run.res, base)
            kern.undo_apply[_launch(kern, size)](run.v, size, cut, run.pi, run.pj, run.post, run.saved, run.res, base)
        acc += got
        istate[kp.COUNTER] = k0 + cut + 1
        istate[kp.RAISES] += 1 if raised else 0
        istate[kp.BATCHES] += 1
        istate[kp.ROUNDS] += rounds
        istate[kp.UNDONE] += undone
        counts[kernels.ACCEPTED] += got
        counts[kernels.REJECTED] += cut + 1 - got
        counts[kernels.EXCEEDED] += exc
    aux[kernels.AUX_VMAX2] = vmax2


def device_intervals(kern: DeviceKernels, v, per_interval, params, temperature, rng, istate, aux, counts, scratch,
                     moments_out, hist_out, hist_row, sample, batch, margin):
    """The ``cuda`` backend over ``len(per_interval)`` intervals, as
    :func:`~sonine.dsmc.kernels_halves.parallel_intervals`: the collisions on the device, then on the
    host (``v`` and the counters are host arrays) the renormalisation and, with ``sample``, snapshot k
    into ``moments_out[k]`` and ``hist_out[hist_row[k]]``."""
    run = DeviceRun(v, rng, batch)
    none = np.zeros(0)
    for k in range(per_interval.shape[0]):
        if k:
            run.v.copy_to_device(v)
        collide_device(kern, run, per_interval[k], params, istate, aux, counts, batch, margin)
        run.v.copy_to_host(v)
        if sample:
            kp._close_interval(v, temperature, aux, scratch, moments_out[k], hist_out[hist_row[k]])
        else:
            kp._close_interval(v, temperature, aux, scratch, none, hist_out[0])
