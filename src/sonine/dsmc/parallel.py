r"""The ``parallel`` backend: the exact free-cooling jump chain on several threads, the same bits
for every thread count.

Proposals are counter-based (Philox4x64-10 of the run's seed words and the proposal's index)
and processed in batches; the accepted collisions have the law of the ``fast`` and
``reference`` backends (pairs with probability ~ |g|, e from Theta(g.e) |g.e|, the model's
rule ``along``).  The chain and the argument that it is exact are in
:mod:`sonine.dsmc.kernels_parallel`.

The result depends on the batch size B (part of the chain's definition: other bits, the same
law) and not on ``threads``.  Four schedulers process the same chain, with the same bits: on one
thread one proposal after the other (:func:`~sonine.dsmc.kernels_parallel.collide_sequential`),
on two in two parts of each batch (:func:`~sonine.dsmc.kernels_halves.collide_halves`), from
three in rounds of proposals that share no particle
(:func:`~sonine.dsmc.kernels_parallel.collide_parallel`), from :data:`PARTS_FROM` in a part of
each batch per thread (:func:`~sonine.dsmc.kernels_parts.collide_parts`).  It is not the chain of ``fast`` or
``reference``: same law, other random numbers.

The driven states (white noise, the Fokker-Planck bath) run the same kind of chain on the physical
clock, with exact noise (:mod:`sonine.dsmc.kernels_noise_parallel`): one by one on one thread, in
rounds on more (the two-part scheduler is the cooling chain's), the same bits for every thread count.
Rough particles cool freely on that chain with the drive off.
"""

from __future__ import annotations

import functools

import numba
import numpy as np

from sonine._jit import specialise
from sonine._validate import ParameterError
from sonine.dsmc import kernels_halves as kh
from sonine.dsmc import kernels_noise_parallel as knp
from sonine.dsmc import kernels_parallel as kp
from sonine.dsmc import kernels_parts as kparts
from sonine.dsmc import rules
from sonine.dsmc.state import TEMPERATURE, RunState

__all__ = ["DEFAULT_BATCH", "PARTS_FROM", "SCHEDULERS", "Parallel", "default_batch", "noise_kernel", "parallel_kernel",
           "parts_kernel", "scheduler_for"]

#: Proposals per batch (see :func:`default_batch`).
DEFAULT_BATCH = 16384


def default_batch(n: int) -> int:
    """The batch size B for N particles: :data:`DEFAULT_BATCH`, and at most N/16 (so that few
    proposals of a batch touch a particle that an earlier one touched: about 2 B / N of them), at
    least 64."""
    return int(max(64, min(DEFAULT_BATCH, n // 16)))


@functools.lru_cache(maxsize=None)
def parallel_kernel(along):
    """The interval kernel of the parallel backend for the rule ``along``: the module's for the
    built-in smooth rule, else copies bound to ``along`` (:func:`sonine._jit.specialise`)."""
    if along is rules.smooth_along:
        return kh.parallel_intervals
    accepted = specialise(kp._collide, along=along)
    process = specialise(kp._process, _collide=accepted)
    serial = specialise(kp._round_serial, _process=process)
    collide = specialise(kp.collide_parallel, _round_parallel=specialise(kp._round_parallel, _round_serial=serial),
                         _round_serial=serial)
    part = specialise(kh._part, _collide=accepted)
    behind = specialise(kh._deferred_behind, _process=process)
    halves = specialise(kh.collide_halves, _both_parts=specialise(kh._both_parts, _part=part, _deferred_behind=behind),
                        _deferred_behind=behind)
    return specialise(kh.parallel_intervals, collide_parallel=collide, collide_halves=halves,
                      collide_sequential=specialise(kp.collide_sequential, along=along))


@functools.lru_cache(maxsize=None)
def parts_kernel(along):
    """The interval kernel of the ``parts`` scheduler for the rule ``along`` (as :func:`parallel_kernel`)."""
    if along is rules.smooth_along:
        return kparts.parts_intervals
    accepted = specialise(kp._collide, along=along)
    process = specialise(kp._process, _collide=accepted)
    own = specialise(kparts._own_part, _part=specialise(kh._part, _collide=accepted))
    parts = specialise(kparts.collide_parts, _all_parts=specialise(kparts._all_parts, _own_part=own),
                       _dependents=specialise(kparts._dependents, _process=process))
    return specialise(kparts.parts_intervals, collide_parts=parts)


@functools.lru_cache(maxsize=None)
def noise_kernel(along):
    """The driven states' interval kernel of the parallel backend for the rule ``along`` (as
    :func:`parallel_kernel`)."""
    if along is rules.smooth_along:
        return knp.noise_parallel_intervals
    serial = specialise(knp._round_serial, along=along)
    rounds = specialise(knp.noise_rounds, _round_serial=serial,
                        _round_parallel=specialise(knp._round_parallel, _round_serial=serial))
    return specialise(knp.noise_parallel_intervals, noise_rounds=rounds,
                      noise_sequential=specialise(knp.noise_sequential, along=along))


#: The schedulers by name: ways of processing the same chain (the same bits).
SCHEDULERS = {"one-by-one": kh.ONE_BY_ONE, "halves": kh.HALVES, "rounds": kh.ROUNDS_SCHEDULER, "parts": kh.PARTS}


#: From this many threads on, the default scheduler is ``parts`` (below it, ``rounds``; see :func:`scheduler_for`).
PARTS_FROM = 12


def scheduler_for(threads: int) -> int:
    """How the chain is processed on ``threads`` threads by default: one by one on one, in two
    halves of each batch on two (:mod:`~sonine.dsmc.kernels_halves`), in rounds from three
    (:func:`~sonine.dsmc.kernels_parallel.collide_parallel`), in a part per thread from
    :data:`PARTS_FROM` on (:mod:`~sonine.dsmc.kernels_parts`).  On one thread the rounds do 1.7-2.0
    times the one-by-one chain's work, of it a serial level pass of 26-36 ns per collision; the
    parts do 2.5-4.1 times its work, of it serially only their dependents (4-14 ns per collision;
    both add the renormalisation's sums, about 2 ns):
    spread over T threads, the parts draw level with the rounds at about T = 12 (``benchmarks/bench_parallel.py
    --schedulers``: an extrapolation from one thread).  The same bits either way."""
    if threads >= PARTS_FROM:
        return kh.PARTS
    return {1: kh.ONE_BY_ONE, 2: kh.HALVES}.get(threads, kh.ROUNDS_SCHEDULER)


_NO_MOMENTS = np.zeros((1, 11))
_NO_HIST = np.zeros((1, 0), dtype=np.int64)
_NO_ROWS = np.zeros(1, dtype=np.int64)


class Parallel:
    """The ``parallel`` backend (see the module notes).

    ``threads``: the Numba threads it runs on (None: all that Numba was started with,
    ``numba.config.NUMBA_NUM_THREADS``); ``batch``: proposals per batch (None:
    :func:`default_batch` of N); ``margin``: the majorant's relative margin over 2 max|v|
    (:data:`~sonine.dsmc.kernels_parallel.MARGIN`); ``scheduler``: one of :data:`SCHEDULERS`
    (None: :func:`scheduler_for` the thread count).  The result depends on ``batch`` and
    ``margin``, never on ``threads`` or ``scheduler``.
    """

    name = "parallel"

    def __init__(self, threads: int | None = None, batch: int | None = None, margin: float = kp.MARGIN,
                 scheduler: str | None = None):
        limit = numba.config.NUMBA_NUM_THREADS
        if threads is not None and (isinstance(threads, bool) or not isinstance(threads, (int, np.integer))
                                    or not 1 <= threads <= limit):
            raise ParameterError(f"threads must be an integer in [1, {limit}] (NUMBA_NUM_THREADS), got {threads!r}")
        if batch is not None and not (isinstance(batch, (int, np.integer)) and 1 <= batch <= kp.MAX_BATCH):
            raise ParameterError(f"batch must be an integer in [1, {kp.MAX_BATCH}], got {batch!r}")
        if not (isinstance(margin, (int, float)) and 0.0 <= margin < 1.0):
            raise ParameterError(f"margin must be a number in [0, 1), got {margin!r}")
        if scheduler is not None and scheduler not in SCHEDULERS:
            raise ParameterError(f"scheduler must be one of {', '.join(SCHEDULERS)}, got {scheduler!r}")
        self.threads = None if threads is None else int(threads)
        self.scheduler = scheduler
        self.margin = float(margin)
        self.batch = None if batch is None else int(batch)

    def prepare(self, state: RunState) -> None:
        """Give the state the backend's counters (``istate``, slots of :mod:`~sonine.dsmc.kernels_parallel`)
        unless it has them (or the driven chain's, which begin with them): the proposal counter then goes on
        from where it stands."""
        if state.istate is None or state.istate.shape[0] not in (kp.N_PSTATE, knp.N_NSTATE):
            state.istate = np.zeros(kp.N_PSTATE, dtype=np.int64)
        if state.scratch is None:
            state.scratch = np.zeros(state.particles)

    def _on_threads(self, state: RunState, run) -> None:
        """``run(batch, scheduler code, threads)`` on this backend's threads (Numba's thread count restored
        after)."""
        batch = self.batch if self.batch is not None else default_batch(state.particles)
        threads = self.threads if self.threads is not None else numba.config.NUMBA_NUM_THREADS
        code = SCHEDULERS[self.scheduler] if self.scheduler is not None else scheduler_for(threads)
        previous = numba.get_num_threads()
        numba.set_num_threads(threads)
        try:
            run(batch, code, threads)
        finally:
            numba.set_num_threads(previous)

    def advance_noise(self, kern, state: RunState, params, times, moments, hist, rows, temps, sample: bool) -> None:
        """The driven chain to each physical time of ``times`` (:mod:`~sonine.dsmc.kernels_noise_parallel`;
        ``state.rows`` and ``state.clock`` as the noise kernels hold them), syncing every particle, removing
        the momentum and, with ``sample``, taking a snapshot after each; ``temps[k]`` gets T there."""
        if state.istate is None or state.istate.shape[0] not in (kp.N_PSTATE, knp.N_NSTATE):
            state.istate = np.zeros(knp.N_NSTATE, dtype=np.int64)
        elif state.istate.shape[0] == kp.N_PSTATE:  # the cooling chain's counters: its proposals stay consumed
            state.istate = np.concatenate([state.istate, np.zeros(knp.N_NSTATE - kp.N_PSTATE, dtype=np.int64)])
        if state.scratch is None:
            state.scratch = np.zeros(state.particles)
        self._on_threads(state, lambda batch, code, _: kern.noise_parallel_intervals(
            state.rows, state.dim, times, params, state.clock, state.rng, state.istate, state.aux, state.counts,
            state.scratch, moments, hist, rows, temps, sample, batch, self.margin, code != kh.ONE_BY_ONE))

    def advance(self, kern, state: RunState, params, steps, moments=None, hist=None, rows=None) -> None:
        """``len(steps)`` intervals of ``steps[k]`` accepted collisions, renormalising after each;
        with ``moments`` a snapshot after each (``hist[rows[k]]`` gets its speeds)."""
        sample = moments is not None

        def run(batch, code, threads):
            args = (state.v, np.asarray(steps, dtype=np.int64), params, TEMPERATURE, state.rng, state.istate,
                    state.aux, state.counts, state.scratch, moments if sample else _NO_MOMENTS,
                    hist if sample else _NO_HIST, rows if sample else _NO_ROWS, sample, batch, self.margin)
            if code == kh.PARTS:
                kern.parts_intervals(*args, threads)
            else:
                kern.parallel_intervals(*args, code)

        self._on_threads(state, run)
