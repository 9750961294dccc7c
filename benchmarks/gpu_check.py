"""The cuda backend on a GPU: agreement with parallel after one batch, in ulps, and accepted collisions per second.

    .venv/bin/python benchmarks/gpu_check.py [--sizes 1e6,1e7] [--cpp 3] [--agree-n 1e6]
                                             [--batches default,65535,1048576] [--closes device,host]
                                             [--dim 3] [--no-cpu] [--json] [--json-out FILE]

On a real GPU (numba-cuda, ``pip install 'sonine[gpu]'``; on a lent machine whose image has numba-cuda,
``benchmarks/device_check.sh`` runs it with ``PYTHONPATH=src``).  In the CUDA simulator, slowly, at tiny N:

    NUMBA_ENABLE_CUDASIM=1 .venv/bin/python benchmarks/gpu_check.py --sizes 256 --cpp 1 --agree-n 256 --batches default --no-cpu

Free cooling at eps = 0.5 from the Maxwellian start.

* compile: the device kernels' first run (a run of 1000 particles for one cpp, compile included);
* agreement: from one state of ``--agree-n`` particles, the collisions that the first batch of B
  proposals holds (about B x acceptance / 2, a target inside the first batch) on the device and with
  the CPU kernel of ``parallel``; the largest difference of a velocity component in ulps (0 in the
  simulator; fused multiply-adds on a GPU give a few), the components that differ, those that differ
  by more than 2^20 ulps (a flipped acceptance: the chains part), and whether the counters agree;
* speed: at each N, B and close, after a warm-up of one cpp, ``--cpp`` intervals of N/2 accepted
  collisions as ``simulate`` runs them (one launch an interval, then the renormalisation on the
  device or on the host, no sampling): accepted collisions per wall-clock second; "device" times the
  collisions alone (one launch of :func:`collide_device` over all of them on the device state, no
  renormalisation or transfers); with the CPU baseline (on the first close's rows), ``parallel`` on
  all cores over the same collisions.  B = ``default`` is :func:`~sonine.dsmc.parallel.default_batch`
  (the chain of ``parallel``); another B is another chain with the same law.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numba
import numpy as np

from sonine.dsmc import kernels
from sonine.dsmc import kernels_parallel as kp
from sonine.dsmc.backends import kernels_for
from sonine.dsmc.cuda import Cuda, _device_kernels, _simulated, _simulator, require_gpu
from sonine.dsmc.parallel import SCHEDULERS, Parallel, default_batch, scheduler_for
from sonine.dsmc.state import maxwellian_state
from sonine.models import Smooth

MODEL = Smooth(0.5)
KERN = kernels_for(MODEL)
#: Differences above this many ulps are a different chain (an acceptance decided the other way), not rounding.
PARTED = 1 << 20


def _ordered(x: np.ndarray) -> np.ndarray:
    """float64 -> int64 with the order of the floats: ulp distances are differences."""
    i = np.ascontiguousarray(x).view(np.int64)
    return np.where(i < 0, np.int64(-(2**63)) - i, i)


def _start(n: int, d: int, seed: int = 1):
    return maxwellian_state(np.random.SeedSequence(seed), n, d)


def device_name() -> str:
    if _simulator():
        return "CUDA simulator"
    from numba import cuda

    dev = cuda.get_current_device()
    name = dev.name.decode() if isinstance(dev.name, bytes) else dev.name
    return f"{name} (compute capability {dev.compute_capability[0]}.{dev.compute_capability[1]})"


def compile_seconds(d: int) -> float:
    state = _start(1000, d)
    backend = Cuda()
    backend.prepare(state)
    t0 = time.perf_counter()
    backend.advance(KERN, state, MODEL.params(), np.array([500]))
    return time.perf_counter() - t0


def agreement(n: int, d: int) -> dict:
    """The first batch on the device and on the CPU from the same state (see the module notes)."""
    from sonine.dsmc.kernels_cuda import DeviceRun, collide_device

    batch = default_batch(n)
    target = max(1, int(0.17 * batch / 2))
    cpu = _start(n, d)
    Parallel().prepare(cpu)
    gpu = _start(n, d)
    Parallel().prepare(gpu)
    kp.collide_parallel(cpu.v, target, MODEL.params(), cpu.rng, cpu.istate, cpu.aux, cpu.counts, batch, kp.MARGIN)
    run = DeviceRun(gpu.v, gpu.rng, batch)
    with _simulated():
        collide_device(_device_kernels(KERN.along), run, target, MODEL.params(), gpu.istate, gpu.aux, gpu.counts,
                       batch, kp.MARGIN)
    run.v.copy_to_host(gpu.v)
    ulps = np.abs(_ordered(gpu.v) - _ordered(cpu.v))
    return dict(n=n, batch=batch, collisions=target, batches=int(gpu.istate[kp.BATCHES]),
                max_ulps=int(ulps.max()), components_differing=int(np.count_nonzero(ulps)),
                components_parted=int(np.count_nonzero(ulps > PARTED)), components=int(ulps.size),
                max_abs=float(np.abs(gpu.v - cpu.v).max()),
                counters_agree=bool(np.array_equal(gpu.counts, cpu.counts)
                                    and gpu.istate[kp.COUNTER] == cpu.istate[kp.COUNTER]))


def speed(n: int, d: int, cpp: float, batch, cpu: bool, close: str = "device") -> dict:
    """Accepted collisions per second at N (see the module notes)."""
    from numba import cuda

    from sonine.dsmc.kernels_cuda import DeviceRun, collide_device

    steps = np.full(max(1, round(cpp)), n // 2, dtype=np.int64)
    state = _start(n, d)
    backend = Cuda(batch=batch, close=close)
    backend.prepare(state)
    backend.advance(KERN, state, MODEL.params(), np.array([n // 2]))  # warm-up
    before = state.istate.copy()
    acc0 = int(state.counts[kernels.ACCEPTED])
    prop0 = acc0 + int(state.counts[kernels.REJECTED])
    t0 = time.perf_counter()
    backend.advance(KERN, state, MODEL.params(), steps)
    wall = time.perf_counter() - t0
    accepted = int(state.counts[kernels.ACCEPTED]) - acc0
    proposals = accepted + int(state.counts[kernels.REJECTED]) - prop0
    grown = state.istate - before
    b = batch if batch is not None else default_batch(n)
    run = DeviceRun(state.v, state.rng, b)
    with _simulated():
        t0 = time.perf_counter()
        collide_device(_device_kernels(KERN.along), run, int(steps.sum()), MODEL.params(), state.istate, state.aux,
                       state.counts, b, kp.MARGIN)
        cuda.synchronize()
        device = time.perf_counter() - t0
    out = dict(n=n, batch=b, close=close, accepted=accepted, seconds=wall, rate=accepted / wall,
               device_rate=int(steps.sum()) / device, acceptance=accepted / proposals,
               rounds_per_batch=float(grown[kp.ROUNDS] / max(1, grown[kp.BATCHES])),
               raises=int(grown[kp.RAISES]), undone=int(grown[kp.UNDONE]))
    if cpu:
        ref = _start(n, d)
        par = Parallel(batch=batch)
        par.prepare(ref)
        par.advance(KERN, ref, MODEL.params(), np.array([n // 2]))
        t0 = time.perf_counter()
        par.advance(KERN, ref, MODEL.params(), steps)
        out["cpu_rate"] = accepted / (time.perf_counter() - t0)
        out["cpu_threads"] = numba.config.NUMBA_NUM_THREADS
        out["cpu_scheduler"] = next(k for k, v in SCHEDULERS.items() if v == scheduler_for(out["cpu_threads"]))
    return out


def _sizes(text: str) -> list[int]:
    return [int(float(x)) for x in text.split(",") if x]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1e6,1e7", help="particle counts of the speed runs")
    ap.add_argument("--cpp", type=float, default=3.0, help="timed collisions per particle at each N")
    ap.add_argument("--agree-n", default="1e6", help="particles of the agreement check")
    ap.add_argument("--batches", default="default,65535,1048576", help="batch sizes B of the speed runs")
    ap.add_argument("--closes", default="device,host", help="where the renormalisation runs in the speed runs")
    ap.add_argument("--dim", type=int, default=3, choices=(2, 3))
    ap.add_argument("--no-cpu", action="store_true", help="no CPU baseline (parallel on all cores)")
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout")
    ap.add_argument("--json-out", help="also write the JSON object to this file")
    args = ap.parse_args(argv)
    require_gpu()
    report = dict(device=device_name(), dim=args.dim, compile_seconds=compile_seconds(args.dim))
    report["agreement"] = agreement(int(float(args.agree_n)), args.dim)
    batches = [None if b == "default" else int(b) for b in args.batches.split(",")]
    closes = args.closes.split(",")
    report["speed"] = [speed(n, args.dim, args.cpp, b, not args.no_cpu and c == closes[0], c)
                       for n in _sizes(args.sizes) for b in batches if b is None or b <= kp.MAX_BATCH for c in closes]
    if args.json_out:
        with open(args.json_out, "w") as f:
            json.dump(report, f, indent=1)
    if args.json:
        print(json.dumps(report, indent=1))
        return 0
    a = report["agreement"]
    print(f"# sonine gpu_check on {report['device']}, d = {args.dim}, eps = 0.5")
    print(f"compile (first run, 1000 particles): {report['compile_seconds']:.1f} s")
    print(f"agreement after one batch (N = {a['n']}, B = {a['batch']}, {a['collisions']} collisions, "
          f"{a['batches']} batch(es)): max {a['max_ulps']} ulps, {a['components_differing']} of {a['components']} "
          f"components differ, {a['components_parted']} parted (> 2^20 ulps), max |dv| {a['max_abs']:.3g}, "
          f"counters {'agree' if a['counters_agree'] else 'DIFFER'}")
    print(f"{'N':>10} {'B':>7} {'close':>6} {'accepted/s':>12} {'device/s':>12} {'cpu/s':>12} {'acceptance':>10} "
          f"{'rounds/batch':>12} {'raises':>6} {'undone':>6}")
    for s in report["speed"]:
        cpu = f"{s['cpu_rate']:12.3e}" if "cpu_rate" in s else f"{'-':>12}"
        print(f"{s['n']:>10} {s['batch']:>7} {s['close']:>6} {s['rate']:12.3e} {s['device_rate']:12.3e} {cpu} {s['acceptance']:10.4f} "
              f"{s['rounds_per_batch']:12.2f} {s['raises']:>6} {s['undone']:>6}")
    cpus = {(s["cpu_threads"], s["cpu_scheduler"]) for s in report["speed"] if "cpu_rate" in s}
    for threads, scheduler in sorted(cpus):
        print(f"# cpu/s: the parallel backend on {threads} threads of the host, scheduler {scheduler}")
    return 0 if a["counters_agree"] and math.isfinite(a["max_abs"]) else 1


if __name__ == "__main__":
    sys.exit(main())
