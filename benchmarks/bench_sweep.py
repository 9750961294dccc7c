"""Sweep scaling (issue 10 goal 2): the per-task overhead of a sweep, and 1 vs 2 local workers.

Part 1, overhead, in CPU seconds (``time.process_time`` / ``getrusage``), against
the baseline of one quick-scale task (N = 1e4, 1000 cpp, eps = 0.5, d = 3,
default warm-up) run in this process, in the same run:

* worker start: a fresh ``spawn`` worker of the sweep's pool, from process
  start until it can run a task (interpreter, ``sonine.sweep.runner``), plus
  ``sonine.cli``, the main module that a ``sonine sweep`` worker re-imports - once per worker;
* Numba cache load: the first tiny task in that worker minus the second - once per worker;
* store commit: :meth:`Store.add` of one quick task's outcome (one WAL
  transaction with ``synchronous=FULL``; its wall time is also given, the fsync
  waits without using CPU) - once per task;
* result transfer: pickling and unpickling one outcome (the pipe copy is
  not counted) - once per task.

The per-task overhead of a sweep is commit + transfer + (start + cache) / (tasks per worker),
given for the quick paper sweep (91 eps x 16 replicas on 2 workers) and for a 40-task sweep.

Part 2, scaling: ``run_sweep`` of 40 tasks (20 eps x 2 replicas, N = 1e4,
``--cpp`` per run, about 0.25 s each on one core) with 1 and with 2 workers,
alternating, ``--repeats`` times, each into a fresh store; prints the
collisions/s of each run (the sweep's own figure: accepted collisions over its
wall time, worker start included), the 2/1 ratio of each pair and their spread,
and the CPU seconds of each run.  Wall-time ratios need 2 idle cores: on a
shared machine they measure the neighbours too.

    python benchmarks/bench_sweep.py [--repeats 3] [--cpp 800] [--skip-scaling] [--json]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import pickle
import resource
import statistics
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

QUICK = dict(eps=0.5, dim=3, particles=10_000, collisions_per_particle=1000)


def _cpu_self() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _cpu_children() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _worker_started() -> float:
    """In a fresh worker: its CPU seconds so far, after importing what a sweep task needs."""
    import sonine.sweep.runner  # noqa: F401 - what unpickling run_task imports

    return _cpu_self()


def _worker_import_cli() -> float:
    """In a worker: the CPU seconds of importing ``sonine.cli``, the main module a `sonine sweep` worker re-imports."""
    t0 = time.process_time()
    import sonine.cli  # noqa: F401

    return time.process_time() - t0


def _worker_task(task) -> float:
    """In a worker: the CPU seconds of one run_task."""
    from sonine.sweep.runner import run_task

    t0 = time.process_time()
    run_task(task)
    return time.process_time() - t0


def _tasks(params, count: int, eps: float = 0.5):
    from sonine.sweep.tasks import Task, eps_key

    return [Task(eps_key(eps), r, params) for r in range(count)]


def measure_overhead(repeats: int = 3) -> dict:
    from sonine.dsmc import DEFAULT_WARMUP_CPP
    from sonine.sweep.runner import _local_pool, run_task
    from sonine.sweep.store import open_store
    from sonine.sweep.tasks import SweepParams

    quick = SweepParams(dim=QUICK["dim"], particles=QUICK["particles"],
                        collisions_per_particle=QUICK["collisions_per_particle"], seed=1,
                        warmup_cpp=DEFAULT_WARMUP_CPP)
    tiny = SweepParams(dim=3, particles=200, collisions_per_particle=5, seed=1, warmup_cpp=1)

    # baseline: one quick-scale task in this process (after a warm-up task)
    run_task(_tasks(tiny, 1)[0])
    task_cpu = []
    for task in _tasks(quick, repeats):
        t0 = time.process_time()
        outcome = run_task(task)
        task_cpu.append(time.process_time() - t0)
    task_s = statistics.median(task_cpu)

    # worker start and Numba cache load, in fresh spawn workers of the sweep's own pool
    start, cache, cli = [], [], []
    for _ in range(repeats):
        pool = _local_pool(1)
        try:
            start.append(pool.submit(_worker_started).result())
            cli.append(pool.submit(_worker_import_cli).result())
            first, second = (pool.submit(_worker_task, t).result() for t in _tasks(tiny, 2))
            cache.append(first - second)
        finally:
            pool.shutdown(wait=True)

    # result transfer: pickle + unpickle of one outcome
    blob = pickle.dumps(outcome)
    t0 = time.process_time()
    for _ in range(50):
        pickle.loads(pickle.dumps(outcome))
    transfer_s = (time.process_time() - t0) / 50

    # store commit: one transaction per task
    with tempfile.TemporaryDirectory() as tmp:
        db = open_store(Path(tmp) / "bench.sqlite", mode="a", params=quick)
        try:
            tasks = _tasks(quick, 40)
            c0, w0 = time.process_time(), time.perf_counter()
            for task in tasks:
                db.add(task, outcome)
            commit_s = (time.process_time() - c0) / len(tasks)
            commit_wall_s = (time.perf_counter() - w0) / len(tasks)
        finally:
            db.close()

    start_s, cache_s, cli_s = statistics.median(start), statistics.median(cache), statistics.median(cli)
    per_worker = start_s + cli_s + cache_s

    def per_task(tasks_per_worker: float) -> dict:
        total = commit_s + transfer_s + per_worker / tasks_per_worker
        return {"tasks_per_worker": tasks_per_worker, "cpu_seconds": total, "fraction_of_quick_task": total / task_s}

    return {
        "quick_task_cpu_seconds": task_s,
        "quick_task_cpu_seconds_all": task_cpu,
        "quick_task_accepted_collisions": outcome["summary"]["accepted_collisions"],
        "worker_start_cpu_seconds": start_s,
        "worker_start_cpu_seconds_all": start,
        "cli_main_import_cpu_seconds": cli_s,
        "cli_main_import_cpu_seconds_all": cli,
        "numba_cache_load_cpu_seconds": cache_s,
        "numba_cache_load_cpu_seconds_all": cache,
        "store_commit_cpu_seconds": commit_s,
        "store_commit_wall_seconds": commit_wall_s,
        "result_transfer_cpu_seconds": transfer_s,
        "result_bytes": len(blob),
        "per_task_quick_paper_sweep": per_task(91 * 16 / 2),
        "per_task_40_task_sweep": per_task(40 / 2),
    }


def measure_scaling(repeats: int, cpp: float, particles: int = 10_000) -> dict:
    from sonine.sweep import run_sweep

    eps = [round(0.1 + 0.045 * i, 3) for i in range(20)]
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(repeats):
            for workers in (1, 2):
                store = Path(tmp) / f"s{rep}-{workers}.sqlite"
                c0, k0 = _cpu_self(), _cpu_children()
                summary = run_sweep(eps, 3, particles, cpp, 2, 7, store, workers=workers, quiet=True)
                runs.append({
                    "repeat": rep, "workers": workers, "collisions_per_second": summary["collisions_per_second"],
                    "wall_seconds": summary["wall_seconds"],
                    "cpu_seconds": (_cpu_self() - c0) + (_cpu_children() - k0),
                    "tasks": summary["tasks_run"],
                })
    ratios = [
        next(r for r in runs if r["repeat"] == rep and r["workers"] == 2)["collisions_per_second"]
        / next(r for r in runs if r["repeat"] == rep and r["workers"] == 1)["collisions_per_second"]
        for rep in range(repeats)
    ]
    return {"particles": particles, "collisions_per_particle": cpp, "tasks": 40, "runs": runs,
            "ratio_2_over_1": ratios, "ratio_median": statistics.median(ratios),
            "ratio_min": min(ratios), "ratio_max": max(ratios)}


def _format(result: dict) -> str:
    lines = []
    o = result.get("overhead")
    if o:
        q = o["quick_task_cpu_seconds"]
        lines += [
            f"quick-scale task (N = 1e4, 1000 cpp, eps = 0.5): {q:.3f} CPU s (baseline; runs "
            + ", ".join(f"{x:.3f}" for x in o["quick_task_cpu_seconds_all"]) + ")",
            f"  worker start (spawn, imports)  {o['worker_start_cpu_seconds']:.3f} CPU s per worker  "
            f"({o['worker_start_cpu_seconds'] / q:.1%} of a quick task)",
            f"  + sonine.cli (`sonine sweep`)  {o['cli_main_import_cpu_seconds']:.3f} CPU s per worker  "
            f"({o['cli_main_import_cpu_seconds'] / q:.1%})",
            f"  Numba cache load               {o['numba_cache_load_cpu_seconds']:.3f} CPU s per worker  "
            f"({o['numba_cache_load_cpu_seconds'] / q:.1%})",
            f"  store commit                   {o['store_commit_cpu_seconds'] * 1e3:.2f} ms CPU per task "
            f"({o['store_commit_cpu_seconds'] / q:.2%}; wall {o['store_commit_wall_seconds'] * 1e3:.1f} ms)",
            f"  result transfer (pickle)       {o['result_transfer_cpu_seconds'] * 1e3:.2f} ms CPU per task "
            f"({o['result_transfer_cpu_seconds'] / q:.2%}; {o['result_bytes'] / 1e3:.0f} kB)",
        ]
        for name, label in (("per_task_quick_paper_sweep", "quick paper sweep"), ("per_task_40_task_sweep", "40-task sweep")):
            p = o[name]
            lines.append(f"  per-task overhead, {label} ({p['tasks_per_worker']:g} tasks/worker): "
                         f"{p['cpu_seconds'] * 1e3:.1f} ms CPU = {p['fraction_of_quick_task']:.2%} of a quick task")
    s = result.get("scaling")
    if s:
        lines.append(f"sweep of 40 tasks (N = {s['particles']:g}, {s['collisions_per_particle']:g} cpp):")
        for r in s["runs"]:
            lines.append(f"  repeat {r['repeat']} workers {r['workers']}: {r['collisions_per_second']:.3e} collisions/s, "
                         f"wall {r['wall_seconds']:.2f} s, CPU {r['cpu_seconds']:.2f} s")
        lines.append(f"  2/1 workers: " + ", ".join(f"{x:.3f}" for x in s["ratio_2_over_1"])
                     + f"  (median {s['ratio_median']:.3f}, range {s['ratio_min']:.3f}-{s['ratio_max']:.3f})")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cpp", type=float, default=800.0, help="sampling cpp of each scaling task")
    parser.add_argument("--skip-scaling", action="store_true")
    parser.add_argument("--skip-overhead", action="store_true")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    result = {"cores": multiprocessing.cpu_count()}
    if not args.skip_overhead:
        result["overhead"] = measure_overhead(args.repeats)
    if not args.skip_scaling:
        result["scaling"] = measure_scaling(args.repeats, args.cpp)
    print(json.dumps(result, indent=2) if args.json else _format(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
