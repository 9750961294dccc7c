"""The limit, on paper: what one accepted collision must cost on this CPU at best.

    /work/main/.venv/bin/python benchmarks/bench_limit.py [--quick] [--json]

One run measures, on this machine and in one process:

* the unit costs: ns per xoshiro256++ word (``sonine.dsmc.rng.next_u64``), per stream-1
  draw (a word and the two 128-bit products that give i, j, u), per geometric count-down
  (a word and a log); per random row of a float64 (N, 3) array (independent loads, the
  same with the engine's software prefetch 32 rows ahead, a read-modify-write, and a
  pointer chase for the latency); per row of a streaming pass (read, read + write); the
  arithmetic of one proposal screen (|g|^2 and the compare) and of one scattering
  (``rules.smooth_scatter``: Marsaglia, two sqrt, the updates), rows in L1; the IEEE power
  sums and the histogram of the per-cpp pass per particle, data in L2;
* the engine itself: ``kernels.fast_intervals`` (``collide_fast`` for N/2 accepted
  collisions, then ``renormalise_classify`` with sampling, every cpp, as
  ``sonine.simulate`` runs it) and the pass alone, at d = 3, eps = 0.5;

and combines the unit costs with the counts of one accepted collision (proposals, words,
rows: taken from the engine's own counters in the same run) into a lower bound per
collision, printed beside the measured engine.  Times are CPU seconds
(``time.process_time``) of this process, the best of 3.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time

import numpy as np
from numba import njit

from sonine.dsmc import kernels as K
from sonine.dsmc.kernels import _geometric, _pair_word, _prefetch_row
from sonine.dsmc.models import Smooth
from sonine.dsmc.rules import marsaglia_pair, smooth_scatter
from sonine.dsmc.rng import next_u64, save_state, seed_words, xoshiro_state

EPS = 0.5
D = 3
SIZES = (10_000, 100_000, 1_000_000)
#: Rows (1e3 x 24 B = 24 kB) that stay in the 32 kB L1 data cache.
N_L1 = 1_000
#: Elements (16384 x 8 B = 128 kB, in L2) for the compute floors of the power sums and histogram.
N_PASS_FLOOR = 16_384
#: Rows ahead that a row is prefetched (the engine: 16 proposals = 32 rows), and a longer distance.
AHEAD = 32
AHEAD_FAR = 128
#: Row indices per sweep of the random-row kernels (an int32 table of 4 kB, in L1).
SWEEP = 1024
#: The speed histogram of sonine.simulate: 600 bins of dc = 0.02 and the overflow slot.
NBINS = 600
INV_DC = 50.0

# ---- clock and random words -------------------------------------------------------------------


@njit(cache=False)
def k_fadd_chain(n, y):
    """n dependent float adds (no fastmath: no reassociation): n x the FADD latency."""
    x = 0.0
    for _ in range(n):
        x += y
    return x


@njit(cache=False)
def k_words(n, state):
    """n xoshiro256++ words, summed (so that none is optimised away)."""
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    acc = np.uint64(0)
    for _ in range(n):
        w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
        acc += w
    save_state(state, s0, s1, s2, s3)
    return acc


@njit(cache=False)
def k_pair_words(n, size, state):
    """n stream-1 draws: one word, then (i, j, u) by ``kernels._pair_word``."""
    nu = np.uint64(size)
    nm1 = np.uint64(size - 1)
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    acc = 0
    for _ in range(n):
        w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
        i, j, u = _pair_word(w, nu, nm1)
        acc += (i ^ j) + (u < 0.5)
    save_state(state, s0, s1, s2, s3)
    return acc


@njit(cache=False)
def k_geometric(n, log_q, state):
    """n geometric count-downs (a word and a log each), ``kernels._geometric``."""
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    acc = 0
    for _ in range(n):
        w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
        acc += _geometric(w, log_q)
    save_state(state, s0, s1, s2, s3)
    return acc


@njit(cache=False)
def k_marsaglia(n, state):
    """n points (x, y, q) of Marsaglia's method (4/pi words each).

    The loop is ``rules.marsaglia_pair``, the one inside ``rules.smooth_scatter``, timed alone."""
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    acc = 0
    for _ in range(n):
        x, y, q, s0, s1, s2, s3 = marsaglia_pair(s0, s1, s2, s3)
        acc += (x > 0.0) + (y > 0.0) + (q > 0.5)
    save_state(state, s0, s1, s2, s3)
    return acc


# ---- random rows ------------------------------------------------------------------------------
# The row indices come from a short int32 table (in L1) shifted by a new offset every sweep: the
# index of every load is known ahead, costs one load and an add, and follows no stride.


@njit(inline="always")
def _row_index(idx, k, off, n):
    """(idx[k] + off) mod n for 0 <= idx[k], off < n."""
    i = idx[k] + off
    return i - n if i >= n else i


@njit(cache=False)
def k_rows(vi, idx, sweeps, ahead, step):
    """sweeps x len(idx) random row loads of an int64 (N, 3) view; with ``ahead`` > 0 each row is
    prefetched (``kernels._prefetch_row``) ``ahead`` rows before its load."""
    n = vi.shape[0]
    m = idx.shape[0]
    mask = m - 1
    acc = 0
    off = 0
    for _ in range(sweeps):
        off_next = (off + step) % n
        for k in range(m):
            if ahead > 0:
                ka = k + ahead
                _prefetch_row(vi, _row_index(idx, ka & mask, off if ka < m else off_next, n))
            i = _row_index(idx, k, off, n)
            acc += vi[i, 0] ^ vi[i, 1] ^ vi[i, 2]
        off = off_next
    return acc


@njit(cache=False)
def k_rows_rmw(v, idx, sweeps, ahead, step, c):
    """As :func:`k_rows` (prefetched), each row read, changed and written back."""
    n = v.shape[0]
    m = idx.shape[0]
    mask = m - 1
    off = 0
    for _ in range(sweeps):
        off_next = (off + step) % n
        for k in range(m):
            ka = k + ahead
            _prefetch_row(v, _row_index(idx, ka & mask, off if ka < m else off_next, n))
            i = _row_index(idx, k, off, n)
            v[i, 0] += c
            v[i, 1] += c
            v[i, 2] += c
        off = off_next


@njit(cache=False)
def k_chase(nxt, n):
    """n dependent row loads: row k names the next row (one random cycle through all N)."""
    k = 0
    acc = 0
    for _ in range(n):
        acc += nxt[k, 1] ^ nxt[k, 2]
        k = nxt[k, 0]
    return acc + k


# ---- streaming passes -------------------------------------------------------------------------


@njit(cache=False)
def k_stream_read(vi, reps):
    """reps passes reading every row (integer xor: no float add chain)."""
    acc = 0
    for _ in range(reps):
        for k in range(vi.shape[0]):
            acc ^= vi[k, 0] ^ vi[k, 1] ^ vi[k, 2]
    return acc


@njit(cache=False)
def k_stream_rw(v, reps, m, s):
    """reps passes reading and writing every row: v <- (v - m) s (the renormalisation's pass 2a)."""
    for _ in range(reps):
        for k in range(v.shape[0]):
            v[k, 0] = (v[k, 0] - m) * s
            v[k, 1] = (v[k, 1] - m) * s
            v[k, 2] = (v[k, 2] - m) * s


# ---- arithmetic with the data in L1 -----------------------------------------------------------


@njit(inline="always")
def _relative(v, i, j):
    """g = v_i - v_j and |g|^2 (d = 3)."""
    gx = v[i, 0] - v[j, 0]
    gy = v[i, 1] - v[j, 1]
    gz = v[i, 2] - v[j, 2]
    return gx, gy, gz, gx * gx + gy * gy + gz * gz


@njit(cache=False)
def k_screen(v, pi, pj, pu, g1, reps):
    """reps x len(pi) proposal screens: g = v_i - v_j, |g|^2, accept if (u G1)^2 < |g|^2."""
    acc = 0
    for _ in range(reps):
        for k in range(pi.shape[0]):
            i = pi[k]
            j = pj[k]
            gx, gy, gz, g2 = _relative(v, i, j)
            t = pu[k] * g1
            acc += t * t < g2
    return acc


@njit(cache=False)
def k_scatter(v, pi, pj, reps, v2_slow, state):
    """reps x len(pi) scatterings by ``rules.smooth_scatter`` (its Marsaglia words included).

    eps = 1 (alpha = 1/2) so that the energy stays put over many passes: the same
    instructions as eps = 0.5, only another constant."""
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    acc = 0
    for _ in range(reps):
        for k in range(pi.shape[0]):
            i = pi[k]
            j = pj[k]
            gx, gy, gz, g2 = _relative(v, i, j)
            a2, b2, s0, s1, s2, s3 = smooth_scatter(v, i, j, g2, gx, gy, gz, (0.5, 1.0), True, s0, s1, s2, s3)
            acc += (a2 > v2_slow) + (b2 > v2_slow)
    save_state(state, s0, s1, s2, s3)
    return acc


@njit(cache=False)
def k_power_sums(q, reps, out):
    """reps x ``kernels._power_sums`` (the IEEE sums of the per-cpp snapshot)."""
    for _ in range(reps):
        K._power_sums(q, 1.0, out)


@njit(cache=False)
def k_histogram(q, reps, hist):
    """reps x ``kernels._histogram`` (the speed histogram of the per-cpp snapshot)."""
    for _ in range(reps):
        K._histogram(q, 0.5, INV_DC, hist)


@njit(cache=False)
def k_pass(v, reps, flags, flist, moments, hist, scratch):
    """reps x ``kernels.renormalise_classify`` with classes and sampling, as every cpp of the engine."""
    for _ in range(reps):
        K.renormalise_classify(v, 1.0, K.KAPPA * K.KAPPA, flags, flist, moments, hist, INV_DC, scratch)


# ---- timing -----------------------------------------------------------------------------------


def _cpu(fn, *args) -> float:
    t = time.process_time()
    fn(*args)
    return time.process_time() - t


def best_per_unit(run, units: int, target: float) -> float:
    """Seconds per unit of ``run(count)`` (exactly count units of work), the best of 3 runs of ~``target`` s."""
    run(max(units // 1000, 1))  # compile and warm
    count = units
    t = _cpu(run, count)
    while t < target / 4:  # grow to about ``target`` s per run
        count = int(count * min(max(target / max(t, 1e-6), 2.0), 100.0))
        t = _cpu(run, count)
    count = max(int(count * target / max(t, 1e-6)), 1)
    return min(_cpu(run, count) for _ in range(3)) / count


def _state(seed: int) -> np.ndarray:
    return xoshiro_state(seed_words(np.random.SeedSequence(seed), 4))


def unit_costs(sizes, target: float) -> dict:
    """All unit costs in ns (rows: per N)."""
    st = _state(1)
    ns = 1e9
    out = {}
    out["fadd_latency"] = best_per_unit(lambda n: k_fadd_chain(n, 1e-300), 1_000_000, target) * ns
    out["word"] = best_per_unit(lambda n: k_words(n, st), 1_000_000, target) * ns
    out["pair_word"] = best_per_unit(lambda n: k_pair_words(n, 100_000, st), 1_000_000, target) * ns
    out["geometric"] = best_per_unit(lambda n: k_geometric(n, math.log1p(-0.0135), st), 1_000_000, target) * ns
    rng = np.random.default_rng(2)
    rows = {}
    for n_rows in (N_L1, *sizes):
        v = rng.normal(size=(n_rows, D))
        vi = v.view(np.int64)
        idx = rng.integers(0, n_rows, SWEEP).astype(np.int32)
        step = int(0.6180339887 * n_rows) | 1
        nxt = np.zeros((n_rows, D), np.int64)
        order = rng.permutation(n_rows)
        nxt[order, 0] = np.roll(order, -1)
        nxt[:, 1:] = rng.integers(0, 1 << 40, size=(n_rows, 2))
        r = {
            "indep": best_per_unit(lambda sw: k_rows(vi, idx, sw, 0, step), 100, target) / SWEEP * ns,
            "prefetch": best_per_unit(lambda sw: k_rows(vi, idx, sw, AHEAD, step), 100, target) / SWEEP * ns,
            "prefetch_far": best_per_unit(lambda sw: k_rows(vi, idx, sw, AHEAD_FAR, step), 100,
                                          target) / SWEEP * ns,
            "rmw": best_per_unit(lambda sw: k_rows_rmw(v, idx, sw, AHEAD, step, 0.0), 100, target) / SWEEP * ns,
            "chase": best_per_unit(lambda n: k_chase(nxt, n), 1_000_000, target) * ns,
            "stream_read": best_per_unit(lambda reps: k_stream_read(vi, reps), 10, target) / n_rows * ns,
            "stream_rw": best_per_unit(lambda reps: k_stream_rw(v, reps, 0.0, 1.0), 10, target) / n_rows * ns,
        }
        r["row"] = min(r["prefetch"], r["prefetch_far"], r["indep"])
        rows[n_rows] = r
        del v, vi, nxt
    out["rows"] = rows
    # arithmetic, rows in L1 (pairs: distinct particles, the same 512 pairs over and over)
    v = rng.normal(size=(256, D))
    pi = rng.integers(0, 256, 512)
    pj = (pi + rng.integers(1, 256, 512)) % 256
    pu = rng.random(512)
    g1 = 2.0 * K.KAPPA
    out["screen"] = best_per_unit(lambda reps: k_screen(v, pi, pj, pu, g1, reps), 1000, target) / 512 * ns
    out["marsaglia"] = best_per_unit(lambda n: k_marsaglia(n, st), 1_000_000, target) * ns
    out["scatter"] = best_per_unit(lambda reps: k_scatter(v, pi, pj, reps, K.KAPPA ** 2, st), 1000,
                                   target) / 512 * ns
    q = rng.chisquare(D, N_PASS_FLOOR) / 2.0
    mom = np.zeros(11)
    hist = np.zeros(NBINS + 1, np.int64)
    out["power_sums"] = best_per_unit(lambda reps: k_power_sums(q, reps, mom), 100, target) / q.size * ns
    out["histogram"] = best_per_unit(lambda reps: k_histogram(q, reps, hist), 100, target) / q.size * ns
    return out


# ---- the engine -------------------------------------------------------------------------------


def engine(n: int, target: float, seed: int = 3) -> dict:
    """The engine at N: fast_intervals (collide_fast + renormalise_classify with sampling) per cpp, and the pass."""
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, D))
    v -= v.mean(axis=0)
    v *= math.sqrt(D * n / np.sum(v * v))
    st = _state(seed)
    v2_slow = K.KAPPA * K.KAPPA
    aux = np.array([K.max_speed2(v), INV_DC, v2_slow, 0.0])  # slots K.AUX_VMAX2, AUX_INV_DC, AUX_V2_SLOW
    counts = np.zeros(K.N_COUNTS, np.int64)
    flags = np.zeros(n, np.uint8)
    flist = np.zeros(n, np.int64)
    table = np.zeros(K.TABLE_SIZE, np.int32)
    istate = np.zeros(K.N_ISTATE, np.int64)
    scratch = np.zeros(n)
    istate[K.NF] = K.classify(v, v2_slow, flags, flist)
    hist = np.zeros((1, NBINS + 1), np.int64)

    def run(cpp: int) -> None:
        K.fast_intervals(v, np.full(cpp, n // 2, np.int64), Smooth(EPS).params(), 1.0, st, aux, counts, flags, flist,
                         table, istate, scratch, np.zeros((cpp, 11)), hist, np.zeros(cpp, np.int64), True)

    run(max(10, 4_000_000 // n))  # warm-up (and compile): out of the Maxwellian start
    cpp = max(int(2 * target * 1.5e7 / n), 2)
    counts[:] = 0
    istate[1:] = 0
    times = [_cpu(run, cpp) for _ in range(3)]
    coll = 3 * cpp * (n // 2)
    acc, rej, exc = (int(x) for x in counts)
    assert acc == coll
    moments = np.zeros(11)
    k_pass(v, 1, flags, flist, moments, hist[0], scratch)
    reps = max(int(target / max(_cpu(k_pass, v, 3, flags, flist, moments, hist[0], scratch) / 3, 1e-7)), 3)
    t_pass = min(_cpu(k_pass, v, reps, flags, flist, moments, hist[0], scratch) for _ in range(3)) / reps
    total = min(times) / (cpp * (n // 2)) * 1e9
    per_pass = t_pass / (n // 2) * 1e9
    return {
        "n": n, "total_ns": total, "pass_ns": per_pass, "collide_ns": total - per_pass,
        "acceptance": acc / (acc + rej), "proposals": (acc + rej) / acc,
        "stream2": istate[K.STREAM2] / acc, "redraws": istate[K.REDRAWS] / acc, "exceedances": exc,
        "fast_fraction": istate[K.NF] / n, "cpp_per_run": cpp,
    }


def words_per_collision(e: dict) -> dict:
    """Random words per accepted collision from the engine's counters, by source.

    stream 1: one word per stream-1 proposal (a conflict re-screens a drawn proposal: no
    word); stream 2: one word per proposal and one for the next count-down; scattering:
    Marsaglia's pair costs 4/pi words on average.  Not counted (at most, per call):
    the 16 look-ahead words and the rest of the last batch (< 64), and per redraw one
    count-down word and the batch rest (redraws per collision are printed)."""
    s1 = e["proposals"] - e["stream2"]
    return {"stream1": s1, "stream2": 2 * e["stream2"], "scatter": 4 / math.pi,
            "total": s1 + 2 * e["stream2"] + 4 / math.pi}


def bound(u: dict, e: dict) -> dict:
    """The lower bound per accepted collision at N (ns), from unit costs and the engine's counts."""
    r = u["rows"][e["n"]]
    r1 = u["rows"][N_L1]
    w = words_per_collision(e)
    p, p2 = e["proposals"], e["stream2"]
    p1 = p - p2
    rng_chain = w["total"] * u["word"]
    core = p1 * u["pair_word"] + p * u["screen"] + u["scatter"] + p2 * (u["pair_word"] + u["geometric"])
    # rows: 2 per proposal; the accepted pair's 2 are read, changed and written back
    mem = (2 * p - 2) * r["row"] + 2 * max(r["rmw"], r["row"])
    mem_l1 = (2 * p - 2) * r1["row"] + 2 * max(r1["rmw"], r1["row"])
    # per-cpp pass (N rows per N/2 collisions): one read pass, one read+write pass of v, and the
    # power sums and histogram at their compute floor
    pass_b = 2 * (r["stream_read"] + r["stream_rw"] + u["power_sums"] + u["histogram"])
    parts = {"rng": rng_chain, "core": core, "memory": mem}
    binding = max(parts, key=parts.get)
    b = parts[binding] + pass_b
    mem_extra = max(mem - mem_l1, 0.0)
    serial = core + mem_extra + pass_b
    # engine - bound = (pass - pass_b) + (collide - core - mem_extra) + (core + mem_extra - max(parts))
    gap = {"gap": e["total_ns"] - b, "gap_pass": e["pass_ns"] - pass_b,
           "gap_beyond_serial": e["collide_ns"] - core - mem_extra,
           "gap_no_overlap": core + mem_extra - parts[binding],
           # a stream-2 proposal's rows are not prefetched: about one load latency each
           "stream2_latency": p2 * r["chase"]}
    return {**parts, "pass": pass_b, "bound": b, "binding": binding, "serial": serial, "mem_beyond_l1": mem_extra,
            "ratio": e["total_ns"] / b, "ratio_serial": e["total_ns"] / serial, **gap}


# ---- report -----------------------------------------------------------------------------------


def _cache_sizes() -> str:
    base = "/sys/devices/system/cpu/cpu0/cache"
    out = []
    try:
        for idx in sorted(os.listdir(base)):
            if not idx.startswith("index"):
                continue

            def rd(name, idx=idx):
                with open(os.path.join(base, idx, name)) as fh:
                    return fh.read().strip()

            if rd("type") != "Instruction":
                out.append(f"L{rd('level')} {rd('size')}")
    except OSError:
        return "unknown"
    return ", ".join(out)


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def report(u: dict, engines: list, bounds: list, load: tuple) -> None:
    print(f"# CPU: {_cpu_model()}; caches (cpu0): {_cache_sizes()}; "
          f"load average at start {load[0]}, at end {load[1]}")
    clock = 3.0 / u["fadd_latency"]
    print(f"# dependent float add {u['fadd_latency']:.3f} ns (3 cycles on Zen 3: clock ~ {clock:.2f} GHz)")
    print(f"# xoshiro256++ word {u['word']:.2f} ns; stream-1 draw (word + i, j, u) {u['pair_word']:.2f} ns; "
          f"geometric count-down (word + log) {u['geometric']:.2f} ns")
    print(f"# rows in L1: screen {u['screen']:.2f} ns per proposal; scattering {u['scatter']:.2f} ns "
          f"(its Marsaglia point alone, 4/pi words: {u['marsaglia']:.2f} ns)")
    print(f"# per-cpp pass floors (data in L2): IEEE power sums {u['power_sums']:.2f} ns, "
          f"histogram {u['histogram']:.2f} ns per particle")
    print()
    print("random row (24 B) and streaming costs, ns per row")
    print(f"{'N':>9} {'MB':>6} {'indep':>7} {'pf32':>7} {'pf128':>7} {'rmw':>7} {'chase':>7} {'str_rd':>7}"
          f" {'str_rw':>7} {'rw GB/s':>7}")
    for n, r in u["rows"].items():
        print(f"{n:>9} {n * 24 / 1e6:>6.2f} {r['indep']:>7.2f} {r['prefetch']:>7.2f} {r['prefetch_far']:>7.2f}"
              f" {r['rmw']:>7.2f}"
              f" {r['chase']:>7.2f} {r['stream_read']:>7.3f} {r['stream_rw']:>7.3f} {48 / r['stream_rw']:>7.1f}")
    print()
    print("counts per accepted collision (engine counters, this run)")
    print(f"{'N':>9} {'accept':>7} {'props':>6} {'stream2':>8} {'redraws':>8} {'fast%':>6} {'w_s1':>6} "
          f"{'w_s2':>6} {'w_sc':>5} {'words':>6} {'rows':>5} {'exc':>4}")
    for e in engines:
        w = words_per_collision(e)
        print(f"{e['n']:>9} {e['acceptance']:>7.4f} {e['proposals']:>6.3f} {e['stream2']:>8.4f}"
              f" {e['redraws']:>8.1e} {100 * e['fast_fraction']:>6.2f} {w['stream1']:>6.3f} {w['stream2']:>6.3f}"
              f" {w['scatter']:>5.3f} {w['total']:>6.3f} {2 * e['proposals']:>5.2f} {e['exceedances']:>4}")
    print()
    print("ns per accepted collision: the bound's parts, the bound, the engine (d = 3, eps = 0.5)")
    print(f"{'N':>9} {'rng':>6} {'core':>6} {'memory':>6} {'pass_b':>6} {'bound':>6} {'binds':>7} "
          f"{'serial':>6} | {'engine':>6} {'collide':>7} {'pass':>6} | {'eng/bnd':>7} {'eng/ser':>7} {'M/s':>6}")
    for e, b in zip(engines, bounds):
        if b is None:
            print(f"{e['n']:>9} {'':>6} {'':>6} {'':>6} {'':>6} {'':>6} {'':>7} {'':>6} | {e['total_ns']:>6.1f}"
                  f" {e['collide_ns']:>7.1f} {e['pass_ns']:>6.1f} | {'':>7} {'':>7} {1e3 / e['total_ns']:>6.2f}")
            continue
        print(f"{e['n']:>9} {b['rng']:>6.1f} {b['core']:>6.1f} {b['memory']:>6.1f} {b['pass']:>6.1f}"
              f" {b['bound']:>6.1f} {b['binding']:>7} {b['serial']:>6.1f} | {e['total_ns']:>6.1f}"
              f" {e['collide_ns']:>7.1f} {e['pass_ns']:>6.1f} | {b['ratio']:>7.2f} {b['ratio_serial']:>7.2f}"
              f" {1e3 / e['total_ns']:>6.2f}")
    print("# bound = max(rng, core, memory) + pass_b (perfect overlap); serial = core + (memory beyond L1) + pass_b")
    print("# goal 3.5e7/s = 28.6 ns per collision")
    print()
    print("where engine - bound goes, ns per collision: = pass + beyond_serial + no_overlap")
    print(f"{'N':>9} {'gap':>6} {'pass':>6} {'beyond_serial':>13} {'no_overlap':>10} | {'s2_latency':>10}")
    for e, b in zip(engines[1:], bounds[1:]):
        print(f"{e['n']:>9} {b['gap']:>6.1f} {b['gap_pass']:>6.1f} {b['gap_beyond_serial']:>13.1f}"
              f" {b['gap_no_overlap']:>10.1f} | {b['stream2_latency']:>10.1f}")
    print("# pass: engine's pass - pass_b; beyond_serial: engine's collide - core - memory beyond L1;")
    print("# no_overlap: serial - bound; s2_latency: stream-2 proposals x chase latency (their rows are not"
          " prefetched), an estimate inside beyond_serial")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="shorter timings (about a quarter of the time)")
    parser.add_argument("--json", action="store_true", help="print the raw numbers as JSON")
    args = parser.parse_args(argv)
    target = 0.05 if args.quick else 0.2
    load0 = os.getloadavg()
    u = unit_costs(SIZES, target)
    engines = [engine(n, 2 * target) for n in (N_L1, *SIZES)]
    bounds = [None] + [bound(u, e) for e in engines[1:]]
    load1 = os.getloadavg()
    loads = (" ".join(f"{x:.2f}" for x in load0), " ".join(f"{x:.2f}" for x in load1))
    if args.json:
        print(json.dumps({"units": {**u, "rows": {str(k): r for k, r in u["rows"].items()}},
                          "engine": engines, "bound": bounds, "load": loads}, indent=1, default=float))
        return
    report(u, engines, bounds, loads)


if __name__ == "__main__":
    main()
