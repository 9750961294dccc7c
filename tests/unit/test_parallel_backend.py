"""The parallel backend: Philox against numpy's, the same bits for every thread count and as a one-by-one
loop over the same proposals, any split of the run over calls, exact majorant raises, and the statistics
against the Maxwellian and the fast backend."""

import hashlib
import math
import os
import subprocess
import sys
from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np
import pytest

from sonine._jit import specialise
from sonine.dsmc import kernels
from sonine.dsmc import kernels_halves as kh
from sonine.dsmc import kernels_parallel as kp
from sonine.dsmc import kernels_parts as kparts
from sonine.dsmc.backends import BACKENDS, kernels_for
from sonine.dsmc.models import Cooling, Smooth
from sonine.dsmc.parallel import Parallel, default_batch
from sonine.dsmc.protocols import stationary
from sonine.dsmc.rules import smooth_along
from sonine.dsmc.state import maxwellian_state
from sonine.models import CollisionModel

MODEL = Smooth(0.5)
KERN = kernels_for(MODEL)


@numba.njit(cache=True)
def _philox(counter, key):
    return kp.philox4x64(counter[0], counter[1], counter[2], counter[3], key[0], key[1])


@numba.njit(cache=True)
def _one_by_one(v, steps, params, rng, batch, aux, margin):
    """The chain by its definition (kernels_parallel's notes), one proposal after the other:
    (proposals consumed, raises, the bound of max|v|^2 at the end)."""
    n, d = v.shape
    nu = np.uint64(n)
    nm1 = np.uint64(n - 1)
    e = np.zeros(d)
    vmax2 = aux[kernels.AUX_VMAX2]
    counter = 0
    raises = 0
    for target in steps:
        acc = 0
        while acc < target:
            gmax = 2.0 * math.sqrt(vmax2) * kernels.SAFETY * (1.0 + margin)
            for _ in range(batch):
                k = counter
                counter += 1
                i, j, u = kp.proposal_pair(rng, k, nu, nm1)
                g2 = 0.0
                for a in range(d):
                    g2 += (v[i, a] - v[j, a]) ** 2
                if (u * gmax) ** 2 >= g2:
                    continue
                ge = kp._direction(v, i, j, g2, rng, k, e)
                vi2, vj2 = smooth_along(v, i, j, e, ge, params)
                acc += 1
                vmax2 = max(vmax2, vi2, vj2)
                if 2.0 * math.sqrt(max(vi2, vj2)) * kernels.SAFETY > gmax:
                    raises += 1
                    break
                if acc == target:
                    break
        _, vmax2 = kernels.renormalise(v, 1.0)
    return counter, raises, vmax2


def _start(n, seed=3, d=3):
    return maxwellian_state(np.random.SeedSequence(seed), n, d)


def _run(state, steps, threads=None, batch=None, calls=1, margin=kp.MARGIN, scheduler=None):
    backend = Parallel(threads=threads, batch=batch, margin=margin, scheduler=scheduler)
    backend.prepare(state)
    for part in np.array_split(np.asarray(steps, dtype=np.int64), calls):
        backend.advance(KERN, state, MODEL.params(), part)
    return state


def _digest(v):
    return hashlib.sha256(np.ascontiguousarray(v).tobytes()).hexdigest()


@pytest.mark.parametrize("counter", [[0, 0, 0, 0], [5, 7, 11, 13], [2**64 - 1, 3, 2**63, 1],
                                     [2**64 - 1, 2**64 - 1, 9, 2**64 - 1]])
@pytest.mark.parametrize("key", [[0, 0], [123456789, 987654321987], [2**64 - 1, 2**63 + 5]])
def test_philox_is_numpys_word_for_word(counter, key):
    # numpy's Philox steps its 256-bit counter (v[0] the low word) before each block of 4 raw words
    key = np.array(key, dtype=np.uint64)
    raw = np.random.Philox(key=key, counter=np.array(counter, dtype=np.uint64)).random_raw(12)
    value = sum(int(c) << (64 * m) for m, c in enumerate(counter))
    for block in range(3):
        value = (value + 1) % 2**256
        ctr = np.array([(value >> (64 * m)) & (2**64 - 1) for m in range(4)], dtype=np.uint64)
        np.testing.assert_array_equal(np.array(_philox(ctr, key), dtype=np.uint64), raw[4 * block: 4 * block + 4])


@numba.njit(cache=True)
def _halves(a, b):
    return kernels._mulhilo(a, b)


def test_both_halves_of_the_128_bit_product_are_pythons():
    words = np.random.default_rng(5).integers(0, 2**64, size=(200, 2), dtype=np.uint64, endpoint=False)
    for a, b in [*words, (np.uint64(2**64 - 1), np.uint64(2**64 - 1)), (np.uint64(0), np.uint64(7))]:
        p = int(a) * int(b)
        assert tuple(int(x) for x in _halves(a, b)) == (p >> 64, p % 2**64)


@numba.njit(parallel=True, cache=True)
def _take_all(counter, taken):
    """Two threads each take values of ``counter`` with the atomic fetch-and-add until they reach len(taken)."""
    for _ in numba.prange(2):
        while True:
            k = kernels._fetch_add(counter, 0, 1)
            if k >= taken.shape[0]:
                break
            taken[k] += 1


def test_the_atomic_fetch_and_add_gives_each_value_once_across_threads():
    counter = np.zeros(1, dtype=np.int64)
    taken = np.zeros(200_000, dtype=np.int64)
    previous = numba.get_num_threads()
    numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
    try:
        _take_all(counter, taken)
    finally:
        numba.set_num_threads(previous)
    assert np.all(taken == 1)  # a plain read-add-write would hand some values out twice
    assert counter[0] == taken.shape[0] + 2  # each thread's last try is past the end


def test_the_same_bits_for_1_and_2_threads_and_as_one_by_one():
    n = 4000
    steps = [n // 2] * 4
    two_threads = min(2, numba.config.NUMBA_NUM_THREADS)
    one = _run(_start(n), steps, threads=1)
    two = _run(_start(n), steps, threads=two_threads)
    rounds = _run(_start(n), steps, threads=two_threads, scheduler="rounds")
    parts = _run(_start(n), steps, threads=two_threads, scheduler="parts")
    # the two parts on one thread run one after the other (part 1 first): nothing waits for a thread that is not there
    halves_alone = _run(_start(n), steps, threads=1, scheduler="halves")
    ref = _start(n)
    consumed, raises, vmax2 = _one_by_one(ref.v, np.array(steps), MODEL.params(), ref.rng, default_batch(n), ref.aux,
                                         kp.MARGIN)
    for state in (one, two, rounds, parts, halves_alone):
        np.testing.assert_array_equal(state.v, ref.v)
        # the chain's counters (proposals consumed, raises, batches); rounds and undone proposals are the
        # scheduler's (one thread processes the chain one by one: no rounds, nothing undone)
        np.testing.assert_array_equal(state.istate[: kp.ROUNDS], one.istate[: kp.ROUNDS])
        assert state.aux[kernels.AUX_VMAX2] == vmax2
    assert one.istate[kp.COUNTER] == consumed == one.counts[kernels.ACCEPTED] + one.counts[kernels.REJECTED]
    assert one.istate[kp.RAISES] == raises
    assert one.accepted == sum(steps) and one.counts[kernels.EXCEEDED] == 0
    assert one.istate[kp.ROUNDS] == one.istate[kp.UNDONE] == 0 < rounds.istate[kp.ROUNDS]
    # two threads process each batch in two parts; the proposals of the second part on a particle of the
    # first were deferred (a second phase) in some batches
    assert two.istate[kp.BATCHES] < two.istate[kp.ROUNDS] <= 2 * two.istate[kp.BATCHES]


def test_a_batch_of_more_than_65535_rounds_gives_the_same_bits():
    # two particles: every proposal of a batch is on both, so the rounds' levels count its scheduled proposals, over
    # 2^16 here (the level table was 16 bits wide once, and the batch at most 65535); elastic, so the acceptance
    # stays near 1 (G is 2 max|v| SAFETY (1 + margin), and |g| = 2 |v|)
    elastic = Smooth(1.0)
    steps = np.array([70000])
    batch = 80000
    two_threads = min(2, numba.config.NUMBA_NUM_THREADS)
    runs = {}
    for name, threads in (("one-by-one", 1), ("halves", two_threads), ("rounds", two_threads), ("parts", two_threads)):
        state = _start(2)
        backend = Parallel(threads=threads, batch=batch, scheduler=name)
        backend.prepare(state)
        backend.advance(kernels_for(elastic), state, elastic.params(), steps)
        runs[name] = state
    ref = _start(2)
    consumed, raises, vmax2 = _one_by_one(ref.v, steps, elastic.params(), ref.rng, batch, ref.aux, kp.MARGIN)
    for state in runs.values():
        np.testing.assert_array_equal(state.v, ref.v)
        assert state.istate[kp.COUNTER] == consumed and state.istate[kp.RAISES] == raises
        assert state.aux[kernels.AUX_VMAX2] == vmax2
    assert runs["rounds"].istate[kp.BATCHES] == 1 and runs["rounds"].istate[kp.ROUNDS] > 65535
    with pytest.raises(ValueError, match="batch must be an integer"):
        Parallel(batch=kp.MAX_BATCH + 1)


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("n", [2, 63, 1000, 100_003])
def test_the_renormalisation_on_the_threads_gives_the_bits_of_the_serial_one(d, n):
    # _close_interval: the sums in index order, the rescale and the histogram a chunk per thread; against
    # renormalise_classify (the fast backend's, serial) on the same state, with and without a snapshot
    rng = np.random.default_rng(n + d)
    v0 = rng.normal(size=(n, d)) * 1.7 + 0.3
    for sample in (False, True):
        moments = [np.zeros(11 if sample else 0) for _ in range(2)]
        hists = [np.full(41 if sample else 0, 5, np.int64) for _ in range(2)]
        aux = [np.array([0.0, 6.5, 0.0, 0.25]) for _ in range(2)]
        v = [v0.copy(), v0.copy()]
        t_old, vmax2, _ = kernels.renormalise_classify(v[0], 1.0, 0.0, np.zeros(0, np.uint8), np.zeros(0, np.int64),
                                                       moments[0], hists[0], aux[0][kernels.AUX_INV_DC], np.zeros(n))
        kp._close_interval(v[1], 1.0, aux[1], np.zeros(n), moments[1], hists[1], True)
        np.testing.assert_array_equal(v[1], v[0])
        np.testing.assert_array_equal(moments[1], moments[0])
        np.testing.assert_array_equal(hists[1], hists[0])
        assert aux[1][kernels.AUX_VMAX2] == vmax2
        assert aux[1][kernels.AUX_LOG_T] == 0.25 + math.log(t_old)
        assert not sample or hists[1].sum() == 41 * 5 + n


def test_four_and_twelve_threads_give_the_same_bits():
    # Numba's thread count is fixed at start-up (NUMBA_NUM_THREADS): more threads need a process of their own;
    # four run the rounds, twelve a part per thread (scheduler_for)
    n = 3000
    script = ("import numpy as np, numba, hashlib; from sonine.dsmc.parallel import Parallel, scheduler_for; "
              "from sonine.dsmc.backends import kernels_for; from sonine.dsmc.state import maxwellian_state; "
              "from sonine.models import Smooth; m = Smooth(0.5)\n"
              "for t in (4, 12):\n"
              f"    s = maxwellian_state(np.random.SeedSequence(5), {n}, 3); b = Parallel(threads=t); b.prepare(s)\n"
              f"    b.advance(kernels_for(m), s, m.params(), np.array([{n // 2}] * 3))\n"
              "    print(t, scheduler_for(t), hashlib.sha256(s.v.tobytes()).hexdigest())")
    env = {**os.environ, "NUMBA_NUM_THREADS": "12"}
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
    here = _digest(_run(_start(n, seed=5), [n // 2] * 3, threads=1).v)
    assert out.stdout.split() == ["4", str(kh.ROUNDS_SCHEDULER), here, "12", str(kh.PARTS), here]


# (parts, particles, fast ones, all at one speed, batch): parts on one thread and on two (prange hands each
# thread several), from a plain Maxwellian and from a few fast particles that raise the majorant
@pytest.mark.parametrize("parts, n, fast, equal, batch", [(3, 4000, 0, False, None), (7, 4000, 0, False, 64),
                                                          (16, 1000, 200, True, 512), (5, 16, 2, False, 64)])
def test_any_number_of_parts_gives_the_same_bits(parts, n, fast, equal, batch):
    batch = default_batch(n) if batch is None else batch
    steps = np.array([n // 2] * 4 if n > 16 else [8] * 40, dtype=np.int64)
    ref = _fast_few(n, fast, 11, equal) if fast else _start(n)
    consumed, raises, vmax2 = _one_by_one(ref.v, steps, MODEL.params(), ref.rng, batch, ref.aux.copy(), kp.MARGIN)
    previous = numba.get_num_threads()
    try:
        for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            state = _fast_few(n, fast, 11, equal) if fast else _start(n)
            Parallel().prepare(state)
            numba.set_num_threads(threads)
            kparts.parts_intervals(state.v, steps, MODEL.params(), 1.0, state.rng, state.istate, state.aux,
                                   state.counts, state.scratch, np.zeros((1, 11)), np.zeros((1, 0), dtype=np.int64),
                                   np.zeros(1, dtype=np.int64), False, batch, kp.MARGIN, parts)
            np.testing.assert_array_equal(state.v, ref.v)
            assert state.istate[kp.COUNTER] == consumed and state.istate[kp.RAISES] == raises
            assert state.aux[kernels.AUX_VMAX2] == vmax2 and state.counts[kernels.EXCEEDED] == 0
            # more phases than batches: some batches had dependents, left to the serial pass
            assert state.istate[kp.BATCHES] < state.istate[kp.ROUNDS] <= 2 * state.istate[kp.BATCHES]
            if fast:
                assert raises > 0 and state.istate[kp.UNDONE] > 0
    finally:
        numba.set_num_threads(previous)


@numba.njit(parallel=True, cache=True)
def _least_of_all(slots, values):
    """Every value written into slots[v % len(slots)] with the atomic minimum, by all threads at once."""
    for k in numba.prange(values.shape[0]):
        kernels._fetch_min(slots, values[k] % slots.shape[0], values[k])


def test_the_atomic_minimum_leaves_the_least_value_across_threads():
    values = np.random.default_rng(8).permutation(400_000).astype(np.int64)
    slots = np.full(7, np.iinfo(np.int64).max, dtype=np.int64)
    previous = numba.get_num_threads()
    numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
    try:
        _least_of_all(slots, values)
    finally:
        numba.set_num_threads(previous)
    np.testing.assert_array_equal(slots, np.arange(7))


def test_splitting_the_run_over_calls_or_sampling_changes_nothing():
    n = 2000
    steps = [n // 2] * 6
    whole = _run(_start(n), steps)
    for calls in (2, 3, 6):
        part = _run(_start(n), steps, calls=calls)
        np.testing.assert_array_equal(part.v, whole.v)
        np.testing.assert_array_equal(part.istate, whole.istate)
    sampled = _start(n)
    backend = Parallel()
    backend.prepare(sampled)
    moments = np.zeros((len(steps), 11))
    hist = np.zeros((1, 5), dtype=np.int64)
    backend.advance(KERN, sampled, MODEL.params(), np.array(steps), moments, hist, np.zeros(len(steps), np.int64))
    np.testing.assert_array_equal(sampled.v, whole.v)
    assert np.all(moments[:, 0] == 1.0) and np.allclose(moments[:, 1], 1.5)
    assert hist.sum() == n * len(steps)


def _fast_few(n, fast, seed, equal):
    """A Maxwellian of n particles whose first ``fast`` move ten times faster (with ``equal``: all at the
    same speed, ten times the thermal one), renormalised."""
    state = _start(n, seed=seed)
    if equal:
        state.v[:fast] *= 10.0 * math.sqrt(3.0) / np.linalg.norm(state.v[:fast], axis=1)[:, None]
    else:
        state.v[:fast] *= 10.0
    _, state.aux[kernels.AUX_VMAX2] = kernels.renormalise(state.v, 1.0)
    return state


# (particles, fast ones, all at one speed, intervals): raises need a new record speed, which a few fast
# particles make when they meet (at small N) or when many share the top speed
@pytest.mark.parametrize("n, fast, equal, steps", [(16, 2, False, [8] * 40), (1000, 200, True, [500] * 2)])
def test_a_few_fast_particles_raise_the_majorant_and_the_chain_stays_exact(n, fast, equal, steps):
    state = _fast_few(n, fast, 11, equal)
    start = state.v.copy()
    aux0 = state.aux.copy()
    two = min(2, numba.config.NUMBA_NUM_THREADS)
    undone = {}
    for batch, margin in ((64, 0.0), (512, 0.0), (512, kp.MARGIN)):
        ref = start.copy()
        consumed, raises, _ = _one_by_one(ref, np.array(steps), MODEL.params(), state.rng, batch, aux0, margin)
        for threads, scheduler in ((1, None), (two, "halves"), (two, "rounds"), (two, "parts")):
            state.v[:] = start
            state.aux[:] = aux0
            state.istate = None
            state.counts[:] = 0
            _run(state, steps, threads=threads, batch=batch, margin=margin, scheduler=scheduler)
            np.testing.assert_array_equal(state.v, ref)
            assert state.istate[kp.RAISES] == raises > 0
            assert state.istate[kp.COUNTER] == consumed and state.counts[kernels.EXCEEDED] == 0
            undone[scheduler] = undone.get(scheduler, 0) + state.istate[kp.UNDONE]
    # the parallel schedulers had processed proposals past a cut, and undid them
    assert undone[None] == 0 and undone["halves"] > 0 and undone["rounds"] > 0 and undone["parts"] > 0


def _stationary(eps, backend, n, cpp, seed):
    ss = np.random.SeedSequence(seed)
    return stationary(Smooth(eps), Cooling(), backend, n, 3, cpp, 20.0, 1.0, None, False, ss, seed, ())


def test_elastic_gas_stays_maxwellian():
    r = _stationary(1.0, "parallel", 5000, 300, 21)
    assert r.backend == "parallel" and r.majorant_exceedances == 0
    assert abs(r.coefficients[2]) < 3 * r.coefficient_errors[2]


def test_agrees_with_fast_at_eps_half():
    par = _stationary(0.5, "parallel", 10_000, 300, 31)
    fast = _stationary(0.5, "fast", 10_000, 300, 32)
    for k in (2, 3):
        sigma = math.hypot(par.coefficient_errors[k], fast.coefficient_errors[k])
        assert abs(par.coefficients[k] - fast.coefficients[k]) < 3 * sigma, (k, par.coefficients, fast.coefficients)
    assert par.coefficients[2] > 5 * par.coefficient_errors[2]  # a2 > 0 is resolved: the comparison has teeth


@numba.njit(inline="always")
def _renamed_along(v, i, j, e, ge, params):
    return smooth_along(v, i, j, e, ge, params)


@dataclass(frozen=True)
class _Renamed(CollisionModel):
    """The smooth rule under another name: the parallel kernels compiled against it (specialised copies)."""

    eps: float = 0.5
    name: ClassVar[str] = "renamed-smooth"
    scatter: ClassVar = Smooth.scatter
    along: ClassVar = _renamed_along

    @property
    def restitution(self):
        return self.eps

    def params(self):
        return Smooth(self.eps).params()

    def key(self):
        return {"model": self.name, "restitution": self.eps}


def test_a_model_with_its_own_rule_gets_the_same_bits():
    n = 2000
    own = _start(n)
    backend = Parallel()
    backend.prepare(own)
    backend.advance(kernels_for(_Renamed()), own, _Renamed().params(), np.array([n // 2] * 3))
    np.testing.assert_array_equal(own.v, _run(_start(n), [n // 2] * 3).v)


def test_registered_and_checked():
    with pytest.raises(ValueError, match="scheduler must be one of one-by-one, halves, rounds, parts"):
        Parallel(scheduler="spiral")
    assert isinstance(BACKENDS["parallel"], Parallel) and BACKENDS["parallel"].threads is None
    with pytest.raises(ValueError):
        Parallel(threads=numba.config.NUMBA_NUM_THREADS + 1)
    with pytest.raises(ValueError):
        Parallel(batch=0)


def test_simulate_with_the_parallel_backend_gives_the_same_bits_for_1_and_2_threads():
    import sonine

    runs = [sonine.simulate(0.5, 3, 2000, 20, seed=9, backend="parallel", threads=t, warmup_cpp=5) for t in (1, 2)]
    assert runs[0].backend == "parallel"
    assert np.array_equal(runs[0].batch_moments, runs[1].batch_moments)
    with pytest.raises(sonine.ParameterError, match="threads goes with backend 'parallel'"):
        sonine.simulate(0.5, 3, 100, 1, threads=2)


def test_two_threads_above_a_million_particles_share_mark_slots_and_give_the_same_bits():
    # above N = 2^20 two particles may share a mark bit of the two-part scheduler (a few more deferred)
    n = (1 << 20) + 4096
    steps = [20000, 20000]
    one = _run(_start(n, seed=9), steps, threads=1, batch=8192)
    two = _run(_start(n, seed=9), steps, threads=min(2, numba.config.NUMBA_NUM_THREADS), batch=8192)
    np.testing.assert_array_equal(one.v, two.v)
    np.testing.assert_array_equal(one.istate[: kp.ROUNDS], two.istate[: kp.ROUNDS])


def test_dependents_left_to_the_serial_pass_give_the_same_bits():
    # thread 0 processes the dependents behind thread 1 as far as it has got; with no polls at all
    # (SPIN_LIMIT = 0) most are left to the serial pass after the two parts: the same bits
    behind = specialise(kh._deferred_behind, SPIN_LIMIT=0)
    halves = specialise(kh.collide_halves, _both_parts=specialise(kh._both_parts, _deferred_behind=behind),
                        _deferred_behind=behind)
    run = specialise(kh.parallel_intervals, collide_halves=halves)
    n = 4000
    steps = np.array([n // 2] * 4, dtype=np.int64)
    state = _start(n)
    Parallel().prepare(state)
    previous = numba.get_num_threads()
    numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
    try:
        run(state.v, steps, MODEL.params(), 1.0, state.rng, state.istate, state.aux, state.counts, state.scratch,
            np.zeros((1, 11)), np.zeros((1, 0), dtype=np.int64), np.zeros(1, dtype=np.int64), False, default_batch(n),
            kp.MARGIN, kh.HALVES)
    finally:
        numba.set_num_threads(previous)
    one = _run(_start(n), steps, threads=1)
    np.testing.assert_array_equal(state.v, one.v)
    np.testing.assert_array_equal(state.istate[: kp.ROUNDS], one.istate[: kp.ROUNDS])
    np.testing.assert_array_equal(state.counts, one.counts)
