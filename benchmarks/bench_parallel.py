"""The parallel backend against fast: accepted collisions per wall second, the 2-core ceiling, peak memory.

    .venv/bin/python benchmarks/bench_parallel.py [--quick | --big] [--sizes N ...] [--batch B] [--json]
    .venv/bin/python benchmarks/bench_parallel.py --memory-only [--memory-particles N]
    .venv/bin/python benchmarks/bench_parallel.py --time-run [--run-particles N] [--run-collisions CPP]
    .venv/bin/python benchmarks/bench_parallel.py --units
    .venv/bin/python benchmarks/bench_parallel.py --shared-lines [--sizes N ...]
    .venv/bin/python benchmarks/bench_parallel.py --work [--sizes N ...]
    .venv/bin/python benchmarks/bench_parallel.py --driven [--sizes N ...]
    .venv/bin/python benchmarks/bench_parallel.py --schedulers [--sizes N ...] [--threads T] [--parts P ...]

Throughput.  Free cooling at d = 3, eps = 0.5, renormalised every cpp (N/2 collisions), no
sampling, from the Maxwellian start after a warm-up (2 cpp; 1 cpp from N = 1e7).  At each N
(1e5, 1e6; --quick: 1e5; --big: also 1e7 and 2e7) the backends ``fast``, ``parallel`` on 1 thread
and ``parallel`` on 2 threads run in turn, three rounds interleaved (A B C A B C A B C), each over
the same number of collisions; a rate is the best of the three, in accepted collisions per
wall-clock second; the ratios are parallel x1 / fast and parallel x2 / parallel x1.

The 2-core ceiling, measured in the same run at each N: two single-threaded ``fast`` processes
(at least 1e7 collisions each) timed at once (both start their timed part on one signal) against
one alone; the ratio of their aggregate rate to the single one (best of the rounds) is what two
cores give to two independent jobs of this size (2.0 with two free cores and no shared-cache or memory-bandwidth limit), the
number that parallel x2 / x1 is to be read against.  The threads' ceiling, in the same run: two
Numba threads of this process, each running the one-by-one chain on a state of its own (nothing
shared), against one (:func:`thread_ceiling`).  A control at the start and the end: how much
faster a CPU-bound prange loop runs on 2 threads than on 1 (other jobs on the cores bring it down).
Also the counters of the parallel runs: acceptance, rounds per batch, raises, proposals undone.

Memory (--big, or --memory-only): each run in a child process of a child, the peak resident set
of the run's process from ``resource.getrusage(RUSAGE_CHILDREN).ru_maxrss`` in the middle one:
``sonine.simulate`` (histogram on) of N = 2e7 (``--memory-particles``) for 2 cpp after 1 cpp of
warm-up, with ``parallel`` on 2 threads and with ``fast``, and the same at N = 1000 (the
interpreter, Numba and the kernels) for the part that grows with N.

``--units``: the unit costs of the chain on one thread (:func:`units`).

``--work``: at each N (1e5, 1e6), the two parts' scheduler run on one thread (its two loop
iterations one after the other) against the one-by-one chain on one thread, interleaved rounds,
medians: W, the work the two parts do for the chain's, and 2 / W, what two threads could give at
most over one with the parts balanced and two cores that give 2.0 (:func:`work`); and per proposal
on one thread, the one-by-one chain's loop (which draws each proposal in it), the parts' loop over
whole batches and the draw of their pairs before it (:func:`loop_costs`).

``--driven``: the white-noise state (d = 3, eps = 0.5) at each N (1e5, 1e6), ``sonine.simulate`` with
the fast noise kernel, ``parallel`` on 1 thread and on 2, three rounds interleaved, each 1 cpp of
warm-up and the timed cpp of :func:`cpp_at` sampled every cpp (the sync of every particle and the
snapshot included); a rate is the best of the three, accepted collisions over the run's
``wall_seconds`` (:func:`driven`); then the parallel driven kernels alone, ns per candidate
(:func:`_candidate_ns`).

``--schedulers``: the schedulers for more than two threads, at each N (1e5, 1e6): the one-by-one
chain on one thread, the rounds and the parts (``--parts``: 4, 16 and 64 parts a batch) on ``--threads``
threads (default 1: their whole work on one core), medians of interleaved rounds; W = one-by-one /
scheduler on one thread; their serial work (the rounds' level pass, timed alone; the parts'
dependents, their share of the proposals times the one-by-one cost; for both, the sums of the
renormalisation after each interval, timed alone: they run on one thread); and the speed-up over the
one-by-one chain that T threads would give if the rest spread evenly over them (over P of them at
most for P parts), T = 4, 8, 16, 64 (:func:`schedulers`; an extrapolation, not a measurement, unless
``--threads`` is T).

``--shared-lines``: the threads' ceiling at each N (1e5, 1e6), with the two states on two arrays
and on the even and odd rows of one (:func:`thread_ceiling`): what two threads lose to rows of
both sharing cache lines, as the two threads of ``parallel`` do.

``--time-run``: the wall time of ``sonine run --eps 0.5 --particles 2e7 --collisions 2000
--backend parallel --threads 2 --json`` (``--run-particles``, ``--run-collisions``,
``--run-backend``, ``--run-threads``) in a child process, its own ``wall_seconds`` and rate and its
peak RSS.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np

from sonine._jit import specialise
from sonine.dsmc import kernels
from sonine.dsmc import kernels_halves as kh
from sonine.dsmc import kernels_parallel as kp
from sonine.dsmc.backends import Fast, kernels_for
from sonine.dsmc.drive import intervals
from sonine.dsmc.kernels import _pair_word as kernels_pair_word
from sonine.dsmc.kernels import max_speed2
from sonine.dsmc.models import Smooth
from sonine.dsmc.parallel import Parallel, default_batch
from sonine.dsmc.state import maxwellian_state

EPS = 0.5
D = 3
MODEL = Smooth(EPS)
KERN = kernels_for(MODEL)
HERE = Path(__file__).resolve().parent

NAMES = ("fast", "parallel-x1", "parallel-x2")
SIZES = (100_000, 1_000_000)
BIG_SIZES = (10_000_000, 20_000_000)
#: N of the memory measurement (--memory-particles).
MEMORY_PARTICLES = 20_000_000


def cpp_at(n: int) -> float:
    """Timed cpp per run at N: about 1e6 collisions at 1e5, 2e6 at 1e6, N/2 from 1e7."""
    return 20.0 if n <= 100_000 else 4.0 if n < 10_000_000 else 1.0


def ceiling_cpp(n: int) -> float:
    """Timed cpp of a ceiling process: as :func:`cpp_at`, and at least 1e7 collisions (about a second)."""
    return max(cpp_at(n), 2e7 / n)


def warm_at(n: int) -> float:
    """Warm-up cpp at N before the timed part."""
    return 2.0 if n < 10_000_000 else 1.0


@numba.njit(parallel=True, cache=True)
def _busy(out):
    for i in numba.prange(out.shape[0]):
        s = 0.0
        for k in range(20_000):
            s += (i * k) % 7
        out[i] = s


def control() -> float:
    """How much faster a CPU-bound prange loop runs on 2 threads than on 1 now: the second core's share."""
    out = np.zeros(4000)
    times = []
    previous = numba.get_num_threads()
    for threads in (1, 2):
        numba.set_num_threads(threads)
        _busy(out)
        t0 = time.perf_counter()
        for _ in range(3):
            _busy(out)
        times.append(time.perf_counter() - t0)
    numba.set_num_threads(previous)
    return times[0] / times[1]


def _backend(name: str, batch, scheduler=None):
    if name == "fast":
        return Fast()
    return Parallel(threads=int(name[-1]), batch=batch, scheduler=scheduler)


def prepared(name: str, n: int, batch=None, seed: int = 1, scheduler=None):
    """(backend, state): the Maxwellian start of ``n`` particles after the warm-up of :func:`warm_at`
    (``scheduler``: the parallel backend's, default its choice for the thread count)."""
    state = maxwellian_state(np.random.SeedSequence(seed), n, D)
    backend = _backend(name, batch, scheduler)
    backend.prepare(state)
    backend.advance(KERN, state, MODEL.params(), intervals(round(warm_at(n) * n / 2), n // 2))
    return backend, state


def timed_advance(backend, state, cpp: float) -> float:
    """Accepted collisions per wall second of ``cpp`` cpp (renormalised every cpp, no sampling)."""
    n = state.particles
    steps = intervals(round(cpp * n / 2), n // 2)
    before = state.accepted
    t0 = time.perf_counter()
    backend.advance(KERN, state, MODEL.params(), steps)
    return (state.accepted - before) / (time.perf_counter() - t0)


def _timed(name: str, n: int, cpp: float, batch=None, seed: int = 1):
    """(rate, state) of ``cpp`` cpp after the warm-up."""
    backend, state = prepared(name, n, batch, seed)
    return timed_advance(backend, state, cpp), state


def _counters(state) -> dict:
    ist, counts = state.istate, state.counts
    return {"acceptance": counts[0] / (counts[0] + counts[1]), "rounds_per_batch": ist[kp.ROUNDS] / ist[kp.BATCHES],
            "raises": int(ist[kp.RAISES]), "undone_per_collision": ist[kp.UNDONE] / counts[0]}


_CEILING_CHILD = """
import sys
sys.path.insert(0, sys.argv[1])
import bench_parallel as b
n = int(sys.argv[2])
b._timed("fast", 1000, 2.0)  # load the kernels
backend, state = b.prepared("fast", n)
print("ready", flush=True)
sys.stdin.readline()
print(b.timed_advance(backend, state, b.ceiling_cpp(n)), flush=True)
"""


def _together(n: int, jobs: int) -> list[float]:
    """Rates of ``jobs`` single-threaded fast processes of N particles whose timed parts start together."""
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    procs = [subprocess.Popen([sys.executable, "-c", _CEILING_CHILD, str(HERE), str(n)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True, env=env) for _ in range(jobs)]
    try:
        for p in procs:
            if p.stdout.readline().strip() != "ready":
                raise RuntimeError("a ceiling child did not start")
        for p in procs:
            p.stdin.write("go\n")
            p.stdin.flush()
        rates = [float(p.stdout.readline()) for p in procs]
    finally:
        for p in procs:
            p.stdin.close()
            p.wait()
    return rates


@numba.njit(cache=True)
def _one_by_one(v, intervals, per, params, rng, istate, aux, counts, scratch, batch):
    """``intervals`` intervals of ``per`` accepted collisions of the one-by-one chain, renormalised after each."""
    for _ in range(intervals):
        kp.collide_sequential(v, per, params, rng, istate, aux, counts, batch, kp.MARGIN)
        kp._close_interval(v, 1.0, aux, scratch, np.zeros(0), np.zeros(0, np.int64), False)


@numba.njit(parallel=True, cache=True)
def _twin(a, b, intervals, per, params, batch):
    for t in numba.prange(2):
        s = a if t == 0 else b
        _one_by_one(s[0], intervals, per, params, s[1], s[2], s[3], s[4], s[5], batch)


def thread_ceiling(n: int, rounds: int = 2, shared_lines: bool = False) -> float:
    """The threads' ceiling at N: two Numba threads of this process, each running the one-by-one chain
    (:func:`~sonine.dsmc.kernels_parallel.collide_sequential`) on a state of its own, against one
    thread on one state: (aggregate rate of two) / (rate of one), best of ``rounds``.  Nothing is
    shared between the two, so this is what two threads can give to this work here.  With
    ``shared_lines`` the two states are the even and the odd rows of one array, so that each cache
    line holds rows of both (as the rows of one state do for the two threads of ``parallel``)."""
    per = n // 2
    cycles = max(1, round(ceiling_cpp(n)))
    batch = default_batch(n)
    params = MODEL.params()
    previous = numba.get_num_threads()
    numba.set_num_threads(2)
    one, two = [], []
    try:
        for _ in range(rounds):
            runs = []
            for seed in (1, 2):
                s = maxwellian_state(np.random.SeedSequence(seed), n, D)
                runs.append((s.v, s.rng, np.zeros(kp.N_PSTATE, np.int64), s.aux, s.counts, s.scratch))
            if shared_lines:
                rows = np.empty((2 * n, D))
                rows[0::2], rows[1::2] = runs[0][0], runs[1][0]
                runs = [(rows[t::2], *runs[t][1:]) for t in (0, 1)]
            a, b = runs
            _twin(a, b, 1, per, params, batch)  # compile or load, and the warm-up
            t0 = time.perf_counter()
            _one_by_one(a[0], cycles, per, params, a[1], a[2], a[3], a[4], a[5], batch)
            one.append(cycles * per / (time.perf_counter() - t0))
            t0 = time.perf_counter()
            _twin(a, b, cycles, per, params, batch)
            two.append(2 * cycles * per / (time.perf_counter() - t0))
    finally:
        numba.set_num_threads(previous)
    return max(two) / max(one)


def ceiling(n: int, rounds: int = 2) -> dict:
    """The 2-core ceiling at N (see the module notes): best single rate, best aggregate of two, their ratio."""
    one, two = [], []
    for _ in range(rounds):
        one.append(_together(n, 1)[0])
        two.append(sum(_together(n, 2)))
    return {"one": max(one), "two": max(two), "ratio": max(two) / max(one)}


def throughput(sizes=SIZES, batch=None, rounds: int = 3, with_ceiling: bool = True, progress=None) -> dict:
    """Rates of :data:`NAMES` at each N, their ratios, the parallel counters and the 2-core ceiling."""
    if numba.config.NUMBA_NUM_THREADS < 2:
        raise RuntimeError("the parallel x2 column needs NUMBA_NUM_THREADS >= 2")
    out = {"load_start": os.getloadavg(), "control_start": control(), "rows": []}
    _timed("parallel-x1", 1000, 2.0, batch)  # compile or load outside the timings
    _timed("fast", 1000, 2.0, batch)
    for n in sizes:
        rates = {k: [] for k in NAMES}
        counters = {}
        for _ in range(rounds):
            for name in NAMES:
                rate, state = _timed(name, n, cpp_at(n), batch)
                rates[name].append(rate)
                if name != "fast":
                    counters[name] = _counters(state)
        best = {k: max(v) for k, v in rates.items()}
        row = {"particles": n, "cpp": cpp_at(n), "rates": best, "all": rates, "counters": counters,
               "x1_over_fast": best["parallel-x1"] / best["fast"],
               "x2_over_x1": best["parallel-x2"] / best["parallel-x1"],
               "ceiling": ceiling(n) if with_ceiling else None,
               "thread_ceiling": thread_ceiling(n) if with_ceiling else None}
        out["rows"].append(row)
        if progress is not None:
            progress(row)
    out["load_end"] = os.getloadavg()
    out["control_end"] = control()
    return out


#: A control below this (2.0 on an idle 2-core machine) says the second core was busy with other work.
FREE_CONTROL = 1.8


def format_throughput(out: dict) -> str:
    """The table of :func:`throughput` (rates in 1e6 accepted collisions per wall second), with a warning line
    when the control says that the second core was not free at the start or the end."""
    lines = ["# parallel backend against fast, d = 3, eps = 0.5, free cooling renormalised every cpp, no sampling: "
             "accepted collisions per wall-clock second (1e6/s), best of 3 interleaved rounds; 2 jobs/1: aggregate "
             "rate of two single-threaded fast processes at once over one (the machine's ceiling for x2/x1); "
             "2 thr/1: two threads of one process, each on a state of its own, over one (the threads' ceiling)",
             f"# load average {out['load_start'][0]:.2f} at the start, {out['load_end'][0]:.2f} at the end; "
             f"a CPU-bound prange loop on 2 threads / 1: {out['control_start']:.2f} at the start, "
             f"{out['control_end']:.2f} at the end",
             f"{'N':>9} {'fast':>7} {'par_x1':>7} {'par_x2':>7} {'x1/fast':>8} {'x2/x1':>6} {'2 jobs/1':>8} "
             f"{'2 thr/1':>7} "
             f"{'acc_par':>8} {'rounds/batch':>12} {'raises':>6} {'undone/coll':>11}"]
    low = min(out["control_start"], out["control_end"])
    if low < FREE_CONTROL:
        lines.insert(2, f"# WARNING: the control fell to {low:.2f} (below {FREE_CONTROL}): the second core was not "
                        "free for part of the run, so the two-thread columns and the ceilings measure the host as much "
                        "as the backend; run again on an idle machine")
    for r in out["rows"]:
        c = r["counters"]["parallel-x2"]
        ceil = f"{r['ceiling']['ratio']:8.2f}" if r["ceiling"] else f"{'-':>8}"
        ceil += f" {r['thread_ceiling']:7.2f}" if r.get("thread_ceiling") else f" {'-':>7}"
        lines.append(f"{r['particles']:9d} {r['rates']['fast'] / 1e6:7.2f} {r['rates']['parallel-x1'] / 1e6:7.2f} "
                     f"{r['rates']['parallel-x2'] / 1e6:7.2f} {r['x1_over_fast']:8.3f} {r['x2_over_x1']:6.2f} {ceil} "
                     f"{c['acceptance']:8.4f} {c['rounds_per_batch']:12.2f} {c['raises']:6d} "
                     f"{c['undone_per_collision']:11.4f}")
    return "\n".join(lines)


# The middle process of a measurement: runs the command, then reports the peak RSS of its child (KiB on Linux).
_PEAK = ("import resource, subprocess, sys, time; t0 = time.perf_counter(); "
         "p = subprocess.run(sys.argv[1:], capture_output=True, text=True); "
         "sys.stderr.write(p.stderr); "
         "print(p.returncode, time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss); "
         "print(p.stdout, end='')")


def peak_rss(command: list[str]) -> dict:
    """Run ``command`` as the only child of a fresh middle process: its peak RSS (MiB), wall seconds, stdout."""
    out = subprocess.run([sys.executable, "-c", _PEAK, *command], capture_output=True, text=True, check=True)
    first, _, rest = out.stdout.partition("\n")
    code, wall, kib = first.split()
    if int(code) != 0:
        raise RuntimeError(f"{command[:3]} failed (exit {code}): {out.stderr[-2000:]}")
    return {"peak_mib": int(kib) / 1024, "process_seconds": float(wall), "stdout": rest}


def _simulate_command(backend: str, n: int) -> list[str]:
    threads = ", threads=2" if backend == "parallel" else ""
    return [sys.executable, "-c", f"import sonine; sonine.simulate({EPS}, {D}, {n}, 2, seed=1, warmup_cpp=1, "
                                  f"backend={backend!r}{threads})"]


def memory(n: int = MEMORY_PARTICLES) -> dict:
    """Peak RSS of a run of N particles, parallel on 2 threads and fast, and of N = 1000 (see the module notes)."""
    out = {"particles": n}
    for backend in ("parallel", "fast"):
        small = peak_rss(_simulate_command(backend, 1000))["peak_mib"]
        big = peak_rss(_simulate_command(backend, n))["peak_mib"]
        out[backend] = {"peak_mib": big, "base_mib": small,
                        "bytes_per_particle": (big - small) * 2**20 / n}
    return out


def format_memory(m: dict) -> str:
    lines = [f"# peak RSS (getrusage RUSAGE_CHILDREN of a middle process) of sonine.simulate, d = 3, eps = 0.5, "
             f"N = {m['particles']:.3g}, 1 cpp warm-up + 2 cpp, histogram on; base = the same at N = 1000"]
    for backend in ("parallel", "fast"):
        r = m[backend]
        label = "parallel x2" if backend == "parallel" else backend
        lines.append(f"{label:>12}: peak {r['peak_mib']:9.1f} MiB, base {r['base_mib']:6.1f} MiB, "
                     f"{r['bytes_per_particle']:5.1f} B per particle above the base")
    return "\n".join(lines)


def time_run(particles: str, collisions: str, backend: str = "parallel", threads: int = 2) -> dict:
    """Wall time, the run's own wall_seconds and rate, and the peak RSS of one ``sonine run`` (--json)."""
    script = Path(sys.executable).with_name("sonine")  # the console script of this environment
    entry = [str(script)] if script.is_file() else [sys.executable, "-c", "import sys; from sonine.cli import main; "
                                                                         "sys.exit(main())"]
    args = ["run", "--eps", str(EPS), "--particles", particles, "--collisions", collisions, "--backend", backend,
            "--json", "--quiet"] + (["--threads", str(threads)] if backend == "parallel" else [])
    got = peak_rss(entry + args)
    summary = json.loads(got["stdout"])
    return {"command": " ".join(["sonine", *args]), "process_seconds": got["process_seconds"],
            "peak_mib": got["peak_mib"], "wall_seconds": summary["wall_seconds"],
            "collisions_per_second": summary["collisions_per_second"], "a2": summary.get("a2"),
            "a2_err": summary.get("a2_err")}


@numba.njit(cache=True)
def _philox_blocks(rng, blocks):
    x = np.uint64(0)
    for q in range(blocks):
        w = kp._block(rng, q, 0)
        x ^= w[0] ^ w[1] ^ w[2] ^ w[3]
    return x


@numba.njit(cache=True)
def _sphere_points(rng, points):
    s = 0.0
    for k in range(points):
        x, y, q = kp.sphere_words(rng, k)
        s += x + y + q
    return s


@numba.njit(cache=True)
def _proposals(v, rng, count, gmax):
    """``count`` proposals drawn as the chain draws them (one Philox block for four) and tested (|g|
    against u G), none collided: the accepted ones."""
    nu = np.uint64(v.shape[0])
    nm1 = np.uint64(v.shape[0] - 1)
    got = 0
    for q in range(count // 4):
        words = kp._block(rng, q, 0)
        for w in words:
            i, j, u = kernels_pair_word(w, nu, nm1)
            t = u * gmax
            got += t * t < kp._gap2(v, i, j)
    return got


@numba.njit(cache=True)
def _speeds_kept(v, i, j, e, ge, params):
    """A rule that changes nothing (returns |v_i|^2, |v_j|^2): the chain's cost without its rule."""
    return v[i, 0] ** 2 + v[i, 1] ** 2 + v[i, 2] ** 2, v[j, 0] ** 2 + v[j, 1] ** 2 + v[j, 2] ** 2


@numba.njit(cache=True)
def _no_direction(v, i, j, g2, rng, k, e):
    """No direction drawn (g.e = 0): with :func:`_speeds_kept`, the chain's cost without its collisions."""
    return 0.0


#: The one-by-one chain with the rule left out, and with the direction left out too (the state never
#: changes: the proposals and their acceptance as at the start).
_WITHOUT_RULE = specialise(kp.collide_sequential, along=_speeds_kept)
_PROPOSALS_ONLY = specialise(kp.collide_sequential, along=_speeds_kept, _direction=_no_direction)


def _chain_ns(kernel, n: int, cpp: float, rounds: int) -> tuple[float, float]:
    """(ns per accepted collision, proposals per accepted collision) of ``kernel`` (collide_sequential's
    signature) at N = ``n`` over ``cpp`` cpp (renormalised every cpp), best of ``rounds``."""
    state = maxwellian_state(np.random.SeedSequence(1), n, D)
    Parallel(threads=1).prepare(state)
    per = n // 2
    params = MODEL.params()

    def run(count):
        for _ in range(count):
            kernel(state.v, per, params, state.rng, state.istate, state.aux, state.counts, default_batch(n), kp.MARGIN)
            kp._close_interval(state.v, 1.0, state.aux, state.scratch, np.zeros(0), np.zeros(0, np.int64), False)

    run(2)
    best = min(_seconds(run, int(cpp)) for _ in range(rounds))
    return 1e9 * best / (int(cpp) * per), float(state.counts[0] + state.counts[1]) / state.counts[0]


def _marking_ns(n: int, rounds: int) -> float:
    """ns per proposal of the two-part scheduler's marking (the first part's particles marked, the second
    part's dependents found: ``kernels_halves._stamp`` and ``_dependents``) on random pairs at N = ``n``,
    the batch of :func:`default_batch`, the split of ``FIRST_SHARE``."""
    batch = default_batch(n)
    lo1 = int(batch * kh.FIRST_SHARE)
    pairs = np.random.default_rng(1).integers(0, n, size=(2, batch))
    touched = np.zeros((min(n, kp._TMASK + 1) + 63) // 64, np.uint64)
    dep = np.zeros(batch, np.bool_)
    dlist = np.empty(batch, np.int64)

    def run(count):
        for _ in range(count):
            kh._stamp(0, lo1, pairs[0], pairs[1], touched)
            kh._dependents(lo1, batch, pairs[0], pairs[1], touched, dep, dlist)

    run(2)
    return 1e9 * min(_seconds(run, 200) for _ in range(rounds)) / (200 * batch)


def units(rounds: int = 5) -> dict:
    """Unit costs of the parallel chain on one thread, in ns (best of ``rounds``): a Philox4x64-10 block
    (four words, a throughput loop), a direction's point of the unit disk (``sphere_words``), a
    proposal drawn (a quarter of a block) and tested at N = 3000 (in cache); a whole accepted collision
    of the one-by-one chain at N = 3000 (all its proposals included), and the same chain per accepted
    collision without its rule, and without its rule and direction (the proposals alone; both on the
    Maxwellian start, which they leave as it is), each with its proposals per accepted collision; and
    the two-part scheduler's marking per proposal at N = 1e5 and 1e6."""
    rng = np.array([1, 2, 3, 4], dtype=np.uint64) * np.uint64(0x9E3779B97F4A7C15)
    state = maxwellian_state(np.random.SeedSequence(1), 3000, D)
    gmax = kp.majorant(max_speed2(state.v), kp.MARGIN)
    out = {}
    for name, call, count in (("philox_block", lambda m: _philox_blocks(rng, m), 2_000_000),
                              ("sphere_point", lambda m: _sphere_points(rng, m), 2_000_000),
                              ("proposal_in_cache", lambda m: _proposals(state.v, rng, m, gmax), 4_000_000)):
        call(16)
        best = min(_seconds(call, count) for _ in range(rounds))
        out[name] = 1e9 * best / count
    backend, st = prepared("par_x1", 3000)
    out["collision_in_cache"] = 1e9 / max(timed_advance(backend, st, 400.0) for _ in range(rounds))
    out["proposals_per_collision"] = float(st.counts[0] + st.counts[1]) / st.counts[0]
    # left out, the rule leaves the Maxwellian start as it is: its acceptance, not the cooled state's
    out["collision_without_rule"], out["proposals_without_rule"] = _chain_ns(_WITHOUT_RULE, 3000, 400.0, rounds)
    out["proposals_alone"], out["proposals_alone_per_collision"] = _chain_ns(_PROPOSALS_ONLY, 3000, 400.0, rounds)
    out["marking_1e5"] = _marking_ns(100_000, rounds)
    out["marking_1e6"] = _marking_ns(1_000_000, rounds)
    return out


def loop_costs(n: int, batches: int = 100, rounds: int = 3) -> dict:
    """ns per proposal on one thread at N = ``n``, the best of ``rounds``: the one-by-one chain
    (:func:`~sonine.dsmc.kernels_parallel.collide_sequential`, which draws each proposal in its loop),
    the two parts' loop over whole batches (:func:`~sonine.dsmc.kernels_halves._part` on pairs drawn
    before, no dependents) and that draw (:func:`~sonine.dsmc.kernels_parallel._draw`), each over
    ``batches`` batches of :func:`default_batch` on one evolving state (the Maxwellian start)."""
    batch = default_batch(n)
    state = maxwellian_state(np.random.SeedSequence(1), n, D)
    Parallel(threads=1).prepare(state)
    params = MODEL.params()
    pi, pj, pu = np.empty(batch, np.int64), np.empty(batch, np.int64), np.empty(batch)
    dep, post, over = np.zeros(batch, np.bool_), np.empty(batch), np.zeros(batch, np.bool_)
    saved, summary, peaks, sync = np.empty((batch, 2, D)), np.zeros(5, np.int64), np.zeros(3), np.zeros(4, np.int64)

    def parts(count):
        drawing = looping = 0.0
        proposals = 0
        for _ in range(count):
            k0 = state.istate[kp.COUNTER]
            gmax = kp.majorant(state.aux[kp.AUX_VMAX2], kp.MARGIN)
            t0 = time.perf_counter()
            kp._draw(n, batch, k0, state.rng, pi, pj, pu)
            t1 = time.perf_counter()
            kh._part(state.v, k0, 0, batch, 1 << 40, params, state.rng, gmax, pi, pj, pu, dep, post, over, saved,
                     summary, peaks, 0, sync, False, False)
            looping += time.perf_counter() - t1
            drawing += t1 - t0
            state.istate[kp.COUNTER] = k0 + summary[0] + 1  # stopped after a raise: the next batch there
            proposals += summary[0] + 1
        return 1e9 * drawing / proposals, 1e9 * looping / proposals

    def one_by_one(count):
        before = state.counts[0] + state.counts[1]
        t0 = time.perf_counter()
        # about ``count`` batches of proposals (acceptance about 0.17); the cost is per proposal consumed
        kp.collide_sequential(state.v, int(count * batch * 0.17), params, state.rng, state.istate, state.aux,
                              state.counts, batch, kp.MARGIN)
        return 1e9 * (time.perf_counter() - t0) / (state.counts[0] + state.counts[1] - before)

    previous = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        parts(2), one_by_one(2)
        runs = [(one_by_one(batches), *parts(batches)) for _ in range(rounds)]
    finally:
        numba.set_num_threads(previous)
    return {"one_by_one_ns": min(r[0] for r in runs), "draw_ns": min(r[1] for r in runs),
            "parts_loop_ns": min(r[2] for r in runs)}


def work(n: int, rounds: int = 5) -> dict:
    """The rates (1e6/s, medians of ``rounds`` interleaved) of the one-by-one chain on one thread, of
    the two parts' scheduler on one thread and on two, and W = one-by-one / two parts on one thread;
    and :func:`loop_costs`."""
    cpp = 20.0 if n <= 100_000 else 4.0
    cases = {"one_by_one": ("parallel-x1", "one-by-one"), "halves_x1": ("parallel-x1", "halves"),
             "halves_x2": ("parallel-x2", "halves")}
    rates = {name: [] for name in cases}
    for _ in range(rounds):
        for name, (backend_name, scheduler) in cases.items():
            rates[name].append(timed_advance(*prepared(backend_name, n, scheduler=scheduler), cpp) / 1e6)
    out = {name: float(np.median(r)) for name, r in rates.items()}
    out["n"] = n
    out["work"] = out["one_by_one"] / out["halves_x1"]
    out.update(loop_costs(n))
    return out


def _parts_rate(n: int, threads: int, parts: int, cpp: float) -> tuple:
    """(1e6 accepted collisions per second, dependents per proposal) of the parts' kernel with ``parts``
    parts a batch on ``threads`` threads, after the warm-up."""
    from sonine.dsmc import kernels_parts as kparts
    from sonine.dsmc.state import TEMPERATURE

    _, state = prepared("parallel-x1", n, scheduler="one-by-one")
    steps = intervals(round(cpp * n / 2), n // 2)
    previous = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        before = state.accepted
        t0 = time.perf_counter()
        kparts.parts_intervals(state.v, steps, MODEL.params(), TEMPERATURE, state.rng, state.istate, state.aux,
                               state.counts, state.scratch, np.zeros((1, 11)), np.zeros((1, 0), np.int64),
                               np.zeros(1, np.int64), False, default_batch(n), kp.MARGIN, parts)
        rate = (state.accepted - before) / (time.perf_counter() - t0) / 1e6
    finally:
        numba.set_num_threads(previous)
    return rate, _dependent_share(state, parts)


def _dependent_share(state, parts: int) -> float:
    """The share of a batch's proposals that the parts leave to the serial pass (a batch drawn and classified
    on the given state, as the parts' kernel does)."""
    from sonine.dsmc import kernels_parts as kparts

    n = state.particles
    batch = default_batch(n)
    bounds = np.array([(batch * t) // parts for t in range(parts + 1)], np.int64)
    owner = kparts.owner_table(n)
    pi, pj, pu = np.empty(batch, np.int64), np.empty(batch, np.int64), np.empty(batch)
    base = kparts._EPOCH_TOP << kparts._PART_BITS
    kparts._draw_and_stamp(n, int(state.istate[kp.COUNTER]), bounds, state.rng, pi, pj, pu, owner, base)
    summaries = np.zeros((parts, 5), np.int64)
    v = state.v.copy()
    kparts._all_parts(v, int(state.istate[kp.COUNTER]), bounds, 1 << 40, MODEL.params(), state.rng, 1e300, pi, pj,
                      pu, owner, base, np.zeros((parts, (owner.shape[0] + 63) >> 6), np.uint64),
                      np.zeros(batch, np.bool_), np.empty(batch, np.int64), np.empty(batch), np.zeros(batch, np.bool_),
                      np.empty((batch, 2, D)), summaries, np.zeros(parts))
    return float(summaries[:, kparts._DEFERRED].sum() / batch)


def _level_pass_ns(state, rounds: int = 20) -> float:
    """ns per proposal of the rounds' serial level pass (kernels_parallel._levels) on batches drawn and
    screened on the given state (best of ``rounds``)."""
    n = state.particles
    batch = default_batch(n)
    pi, pj, pu = np.empty(batch, np.int64), np.empty(batch, np.int64), np.empty(batch)
    hit, post = np.empty(batch, np.uint8), np.empty(batch)
    touched = np.zeros((kp._TMASK + 1) >> 6, np.uint64)
    table = np.zeros(kp._TMASK + 1, np.int32)
    level, sched = np.empty(batch, np.int32), np.empty(batch, np.int32)
    offsets = np.empty(batch + 2, np.int64)
    gmax = kp.majorant(state.aux[0], kp.MARGIN)
    best = float("inf")
    for r in range(rounds + 1):
        kp._draw(n, batch, r * batch, state.rng, pi, pj, pu)
        kp._screen(state.v, batch, gmax, pi, pj, pu, hit, post)
        t0 = time.perf_counter()
        kp._levels(batch, pi, pj, hit, touched, table, level, sched, offsets)
        if r:
            best = min(best, time.perf_counter() - t0)
    return best / batch * 1e9


def _renormalise_sums_ns(state, rounds: int = 5) -> float:
    """ns per accepted collision of the serial part of the renormalisation after each interval (one every N/2
    collisions): its sums in index order (kernels._sums; the rescale after them runs on the threads), best
    of ``rounds``."""
    best = float("inf")
    for _ in range(rounds + 1):
        t0 = time.perf_counter()
        kernels._sums(state.v)
        best = min(best, time.perf_counter() - t0)
    return best / (state.particles / 2) * 1e9


def schedulers(n: int, threads: int = 1, parts=(4, 16, 64), rounds: int = 3) -> dict:
    """The one-by-one chain on one thread, the rounds and the parts on ``threads`` threads (1e6/s, medians of
    ``rounds`` interleaved, after one more round that compiles or loads); the serial work of each, and the
    speed-up over one-by-one that T threads would give with the rest spread evenly over min(T, P) of them for P
    parts (see the module notes)."""
    cpp = 10.0 if n <= 100_000 else 2.0
    rates = {"one_by_one": [], "rounds": [], **{f"parts_{p}": [] for p in parts}}
    shares = {}
    for r in range(rounds + 1):
        backend, state = prepared("parallel-x1", n, scheduler="one-by-one")
        x = timed_advance(backend, state, cpp) / 1e6
        rates["one_by_one"].append(x)
        per_collision = (state.counts[0] + state.counts[1]) / state.counts[0]
        backend, state = prepared("parallel-x1", n, scheduler="rounds")
        backend.threads = threads  # the warm-up on one thread, the timed part on these
        rates["rounds"].append(timed_advance(backend, state, cpp) / 1e6)
        for p in parts:
            x, shares[p] = _parts_rate(n, threads, p, cpp)
            rates[f"parts_{p}"].append(x)
        if r == 0:
            rates = {k: [] for k in rates}
    out = {"n": n, "threads": threads, **{k: float(np.median(v)) for k, v in rates.items()}}
    _, state = prepared("parallel-x1", n, scheduler="one-by-one")
    obo = 1e3 / out["one_by_one"]  # ns per accepted collision
    sums = _renormalise_sums_ns(state)
    serial = {"rounds": _level_pass_ns(state) * per_collision + sums,
              **{f"parts_{p}": shares[p] * obo + sums for p in parts}}
    out["renormalise_sums_ns_per_collision"] = sums
    out["serial_ns_per_collision"] = serial
    out["dependent_share"] = {str(p): shares[p] for p in parts}
    out["work"] = {k: out["one_by_one"] / out[k] for k in serial} if threads == 1 else {}
    if threads == 1:  # P parts keep at most P threads busy
        busy = {"rounds": 1 << 30, **{f"parts_{p}": p for p in parts}}
        out["speedup"] = {k: {str(t): obo / (serial[k] + (1e3 / out[k] - serial[k]) / min(t, busy[k]))
                              for t in (4, 8, 16, 64)} for k in serial}
    return out


def _driven_run(name: str, n: int, seed: int):
    import sonine

    backend = "fast" if name == "fast" else "parallel"
    threads = None if name == "fast" else int(name[-1])
    return sonine.simulate(EPS, D, n, cpp_at(n), seed=seed, warmup_cpp=1.0, state="white-noise", backend=backend,
                           threads=threads, histogram=False)


def _candidate_ns(n: int, rounds: int = 3) -> dict:
    """Nanoseconds per candidate of the driven chain's kernels alone (white noise, d = 3, eps = 0.5, one
    cpp from the Maxwellian start, no sync): one by one, and the two rounds on 1 and on 2 threads,
    interleaved, medians."""
    from sonine.dsmc import kernels_noise_parallel as knp
    from sonine.dsmc.drive import noise_parameters
    from sonine.dsmc.kernels_noise import CLOCK_BETA, CLOCK_GAMMA, CLOCK_XI2, N_CLOCK
    from sonine.dsmc.result import collision_rate_factor

    noise = noise_parameters(EPS, D, "white-noise")
    clock0 = np.zeros(N_CLOCK)
    clock0[CLOCK_GAMMA], clock0[CLOCK_XI2], clock0[CLOCK_BETA] = noise["gamma"], noise["xi2"], collision_rate_factor(D)
    start = maxwellian_state(np.random.SeedSequence(1), n, D).with_rows()
    batch = default_batch(n)
    kinds = {"one_by_one": (knp.noise_sequential, 1), "two_rounds_x1": (knp.noise_rounds, 1),
             "two_rounds_x2": (knp.noise_rounds, 2)}
    times = {k: [] for k in kinds}
    previous = numba.get_num_threads()
    for r in range(rounds + 1):  # the first round compiles or loads
        for name, (kernel, threads) in kinds.items():
            numba.set_num_threads(threads)
            w = start.rows.copy()
            clock = clock0.copy()
            aux = start.aux.copy()
            counts = np.zeros_like(start.counts)
            v = w[:, :D]
            rows = (w, v, w[:, 3], v) if kernel is knp.noise_rounds else (v, w[:, 3], v)
            t0 = time.perf_counter()
            kernel(*rows, 1.0 / noise["collision_rate"], MODEL.params(), clock, start.rng,
                   np.zeros(knp.N_NSTATE, np.int64), aux, counts, batch, kp.MARGIN)
            if r:
                times[name].append((time.perf_counter() - t0) / (counts[0] + counts[1]) * 1e9)
    numba.set_num_threads(previous)
    return {name: float(np.median(v)) for name, v in times.items()}


def driven(sizes=SIZES, rounds: int = 3) -> list[dict]:
    """The white-noise state at each N: fast's noise kernel, parallel on 1 and on 2 threads, ``rounds``
    interleaved rounds; the best rate of each (accepted collisions per wall second of the run)."""
    out = []
    for n in sizes:
        for name in NAMES:  # compile or load first
            _driven_run(name, 1000, 1)
        rates = {name: [] for name in NAMES}
        acceptance = {}
        for r in range(rounds):
            for name in NAMES:
                res = _driven_run(name, n, 1 + r)
                rates[name].append(res.accepted_collisions / res.wall_seconds)
                acceptance[name] = res.acceptance_fraction
        best = {name: max(v) for name, v in rates.items()}
        out.append({"n": n, **best, "acceptance_fast": acceptance["fast"],
                    "acceptance_parallel": acceptance["parallel-x2"], "ns": _candidate_ns(n)})
    return out


def _seconds(call, count) -> float:
    t0 = time.perf_counter()
    call(count)
    return time.perf_counter() - t0


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 1e5 only")
    parser.add_argument("--big", action="store_true", help="also N = 1e7, 2e7, and the peak RSS at N = 2e7")
    parser.add_argument("--sizes", type=float, nargs="+", default=None, help="these N instead (e.g. 1e4 1e5)")
    parser.add_argument("--no-ceiling", action="store_true", help="skip the two-process ceiling")
    parser.add_argument("--batch", type=int, default=None, help="proposals per batch (default: the backend's)")
    parser.add_argument("--memory-only", action="store_true", help="only the peak-RSS measurement")
    parser.add_argument("--memory-particles", type=float, default=MEMORY_PARTICLES,
                        help="N of the peak-RSS measurement (default 2e7)")
    parser.add_argument("--time-run", action="store_true", help="only time one `sonine run` (the --run-* options)")
    parser.add_argument("--run-particles", default="2e7")
    parser.add_argument("--run-collisions", default="2000")
    parser.add_argument("--run-backend", default="parallel", choices=("parallel", "fast"))
    parser.add_argument("--run-threads", type=int, default=2)
    parser.add_argument("--units", action="store_true", help="only the unit costs on one thread (units())")
    parser.add_argument("--shared-lines", action="store_true",
                        help="only the threads' ceiling at each N, on two arrays and on one array's even and odd rows")
    parser.add_argument("--work", action="store_true",
                        help="only the two parts' work on one thread against the one-by-one chain (work())")
    parser.add_argument("--driven", action="store_true",
                        help="only the white-noise state: fast's noise kernel against parallel x1, x2 (driven())")
    parser.add_argument("--schedulers", action="store_true",
                        help="only the rounds and the parts against the one-by-one chain (schedulers())")
    parser.add_argument("--threads", type=int, default=1, help="--schedulers: threads of the rounds and parts")
    parser.add_argument("--parts", type=int, nargs="+", default=[4, 16, 64], help="--schedulers: parts a batch")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    out = {}
    if args.units:
        numba.set_num_threads(1)
        out["units"] = units()
    elif args.shared_lines:
        sizes = [int(n) for n in args.sizes] if args.sizes else SIZES
        out["shared_lines"] = [{"n": n, "separate": thread_ceiling(n, 3), "shared_lines": thread_ceiling(n, 3, True)}
                               for n in sizes]
    elif args.work:
        out["work"] = [work(int(n)) for n in (args.sizes or SIZES)]
    elif args.schedulers:
        out["schedulers"] = [schedulers(int(n), args.threads, tuple(args.parts)) for n in (args.sizes or SIZES)]
    elif args.driven:
        out["driven_control"] = [control()]
        out["driven"] = driven([int(n) for n in (args.sizes or SIZES)])
        out["driven_control"].append(control())
    elif args.time_run:
        out["run"] = time_run(args.run_particles, args.run_collisions, args.run_backend, args.run_threads)
    elif not args.memory_only:
        sizes = ([int(n) for n in args.sizes] if args.sizes else SIZES[:1] if args.quick else
                 SIZES + BIG_SIZES if args.big else SIZES)
        out["throughput"] = throughput(sizes, args.batch, with_ceiling=not args.no_ceiling)
    if args.memory_only or (args.big and not args.time_run and not args.units):
        out["memory"] = memory(int(args.memory_particles))
    if args.json:
        print(json.dumps(out, indent=1, default=float))
        return
    if "throughput" in out:
        print(format_throughput(out["throughput"]))
    if "memory" in out:
        print(format_memory(out["memory"]))
    if "units" in out:
        u = out["units"]
        print(f"# unit costs on one thread (ns, best of 5): Philox4x64-10 block {u['philox_block']:.1f}, "
              f"a direction's disk point {u['sphere_point']:.1f}, a proposal drawn and tested at N = 3000 "
              f"{u['proposal_in_cache']:.1f}, an accepted collision of the one-by-one chain at N = 3000 "
              f"{u['collision_in_cache']:.1f} at {u['proposals_per_collision']:.2f} proposals per collision (on the "
              f"Maxwellian start: without its rule {u['collision_without_rule']:.1f} at "
              f"{u['proposals_without_rule']:.2f}, its proposals alone {u['proposals_alone']:.1f} at "
              f"{u['proposals_alone_per_collision']:.2f}); the two-part marking per proposal at N = 1e5 "
              f"{u['marking_1e5']:.1f}, at N = 1e6 {u['marking_1e6']:.1f}")
    if "shared_lines" in out:
        print("# the threads' ceiling (two threads, each its own one-by-one chain, over one; best of 3): on two "
              "arrays, and on the even and odd rows of one array (cache lines shared)")
        for row in out["shared_lines"]:
            print(f"  N = {row['n']:>9}: separate {row['separate']:.2f}, shared lines {row['shared_lines']:.2f}")
    if "work" in out:
        print("# one thread: the one-by-one chain, and the two parts' scheduler (its iterations in turn); two threads: "
              "the two parts (1e6 collisions/s, medians of 5 interleaved rounds); W = one-by-one / two parts on one "
              "thread, 2 / W the most two threads can give over one")
        for row in out["work"]:
            print(f"  N = {row['n']:>9}: one-by-one {row['one_by_one']:.2f}, two parts on 1 thread "
                  f"{row['halves_x1']:.2f}, on 2 threads {row['halves_x2']:.2f}; W = {row['work']:.2f}, "
                  f"2 / W = {2 / row['work']:.2f}, two threads / one-by-one {row['halves_x2'] / row['one_by_one']:.2f}; "
                  f"ns per proposal on one thread: one-by-one {row['one_by_one_ns']:.1f}, the parts' loop "
                  f"{row['parts_loop_ns']:.1f} and the draw before it {row['draw_ns']:.1f}")
    if "schedulers" in out:
        print("# 1e6 accepted collisions/s (medians of 3 interleaved): the one-by-one chain on 1 thread, the rounds "
              "and the parts on the given threads; W = one-by-one / scheduler on 1 thread; serial ns per collision "
              "(the rounds' level pass; the parts' dependents; both, the renormalisation's sums after each interval); "
              "speed-up over one-by-one on T threads with the rest spread evenly (an extrapolation)")
        for row in out["schedulers"]:
            names = [k for k in row["serial_ns_per_collision"]]
            print(f"  N = {row['n']:>9}, {row['threads']} thread(s): one-by-one {row['one_by_one']:.2f}, "
                  + ", ".join(f"{k} {row[k]:.2f}" for k in names)
                  + "; dependents " + ", ".join(f"{p} parts {x:.3f}" for p, x in row["dependent_share"].items())
                  + f"; renormalisation's sums {row['renormalise_sums_ns_per_collision']:.1f} ns/collision")
            for k in names:
                line = f"    {k:>9}: serial {row['serial_ns_per_collision'][k]:6.1f} ns/collision"
                if row["work"]:
                    line += f", W = {row['work'][k]:.2f}, speed-up " + ", ".join(
                        f"T={t} {x:.2f}" for t, x in row["speedup"][k].items())
                print(line)
    if "driven" in out:
        c0, c1 = out["driven_control"]
        print("# white noise, d = 3, eps = 0.5: 1e6 accepted collisions per wall second of the run (best of 3 "
              f"interleaved), sampled every cpp; control (a prange loop, 2 threads / 1) {c0:.2f} at the start, "
              f"{c1:.2f} at the end")
        print(f"{'N':>9} {'fast':>7} {'par_x1':>7} {'par_x2':>7} {'x1/fast':>8} {'x2/x1':>6} {'x2/fast':>8} "
              f"{'acc_fast':>8} {'acc_par':>8}")
        for row in out["driven"]:
            f, x1, x2 = row["fast"], row["parallel-x1"], row["parallel-x2"]
            print(f"{row['n']:>9} {f / 1e6:7.2f} {x1 / 1e6:7.2f} {x2 / 1e6:7.2f} {x1 / f:8.3f} {x2 / x1:6.2f} "
                  f"{x2 / f:8.3f} {row['acceptance_fast']:8.4f} {row['acceptance_parallel']:8.4f}")
        print("# ns per candidate of the parallel driven kernels alone (1 cpp, no sync; medians of 3 interleaved):")
        for row in out["driven"]:
            ns = row["ns"]
            print(f"  N = {row['n']:>9}: one by one {ns['one_by_one']:.1f}, two rounds on 1 thread "
                  f"{ns['two_rounds_x1']:.1f}, on 2 threads {ns['two_rounds_x2']:.1f}")
    if "run" in out:
        r = out["run"]
        print(f"# {r['command']}: {r['process_seconds']:.1f} s in all (start and compile or load included), "
              f"the run's wall_seconds {r['wall_seconds']:.1f} s, {r['collisions_per_second'] / 1e6:.2f}e6 "
              f"accepted collisions per wall second, peak RSS {r['peak_mib']:.1f} MiB; a2 = {r['a2']} +- {r['a2_err']}")


if __name__ == "__main__":
    main()
