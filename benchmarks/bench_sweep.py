"""Sweep scaling: the per-task overhead of a sweep, and 1 vs 2 local workers.

Part 1, overhead, in CPU seconds (``time.process_time`` / ``getrusage`` / ``/proc``),
against the baseline of one quick-scale task (N = 1e4, 1000 cpp, eps = 0.5, d = 3,
default warm-up) run in this process, in the same run.  Each repeat builds a 1-worker
pool in a fresh Python process (so the forkserver is a fresh one too), once with the
sweep's start method (``--methods``: ``forkserver``, the sweep's ``_local_pool``) and
once with ``spawn``, the pool that sweeps used before (an interpreter per worker):

* forkserver start: the forkserver's CPU (interpreter, the imports of
  ``sonine.sweep.runner._PRELOAD``) - once per sweep (spawn: none);
* worker start: a worker's CPU from process start (spawn) or fork (forkserver) until
  it can run a task (``sonine.sweep.runner`` imported), plus ``sonine.cli``, the main
  module that a ``sonine sweep`` worker re-imports - once per worker;
* Numba cache load: the first tiny task in that worker minus the second - once per
  worker (the kernels' compiled signatures are counted after each of 3 tiny tasks
  and a quick-scale one: equal counts mean that nothing is loaded after the first task);
* store commit: :meth:`Store.add` of one quick task's outcome (one WAL
  transaction with ``synchronous=FULL``; its wall time is also given, the fsync
  waits without using CPU) - once per task;
* result transfer: pickling and unpickling one outcome (the pipe copy is
  not counted) - once per task.

The per-task overhead of a sweep on W workers is commit + transfer + (forkserver start
+ W (worker start + cache load)) / tasks, given for the quick paper sweep (91 eps x 16
replicas on 2 workers) and for a 40-task sweep.

Part 2, scaling: ``run_sweep`` of 40 tasks (20 eps x 2 replicas, N = 1e4, ``--cpp`` per
run, about 0.25 s each on one core), each in a fresh Python process and a fresh store,
with 1 worker (in-process), with 2 workers of the sweep's pool (``forkserver``), and with
2 ``spawn`` workers (the pool before), alternating, ``--repeats`` times.  Each run's
collisions/s is its accepted collisions over the wall time from the call of
``run_sweep`` (the spawn pool: its creation) to the pool's shutdown, worker start and
Numba cache load included (the parent's imports are not: they come before).  Printed:
each run (with the times after the call at which its first two results were stored,
one per worker: the wait for the workers plus one task), the 2/1 ratio of each repeat
and their median.

Hardware ceiling, in the same repeats: the same 40 tasks (``run_task``, no pool, no
store) run by 1 process alone, and split even/odd between 2 processes started together;
each process is started, imports and runs a warm-up task (compiled, cache loaded)
before the clock starts.  Its 2/1 ratio is what 2 workers can reach on this machine at
best (2 idle independent cores: 2.0; 2 hyperthreads of one core: less), and each
sweep's 2/1 ratio is printed also as a fraction of the ceiling of its repeat.
Wall-time ratios need 2 idle cores: on a shared machine they measure the neighbours
too, so the load average is printed before and after each repeat.

    python benchmarks/bench_sweep.py [--repeats 3] [--cpp 800] [--skip-scaling] [--skip-overhead] [--json]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import pickle
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

QUICK = dict(eps=0.5, dim=3, particles=10_000, collisions_per_particle=1000)
#: The 40 tasks of the scaling sweep: 20 eps x 2 replicas, N = 1e4, seed 7, d = 3.
SCALING_EPS = [round(0.1 + 0.045 * i, 3) for i in range(20)]
SCALING = dict(dim=3, particles=10_000, replicas=2, seed=7)
METHODS = ("forkserver", "spawn")


def _cpu_self() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _cpu_children() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _proc_cpu(pid: int, children: bool = False) -> float:
    """CPU seconds (user + system) of a live process, from /proc (Linux); with its reaped children's."""
    with open(f"/proc/{pid}/stat") as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    ticks = int(fields[11]) + int(fields[12]) + (int(fields[13]) + int(fields[14]) if children else 0)
    return ticks / os.sysconf("SC_CLK_TCK")


def _pool(method: str, workers: int) -> ProcessPoolExecutor:
    """The sweep's own local pool (forkserver), or the spawn pool that sweeps used before."""
    from sonine.sweep import runner

    if method == "forkserver":
        return runner._local_pool(workers)
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=runner._worker_init)


def _forkserver_cpu(method: str, children: bool = False) -> float:
    """The CPU seconds of this process's forkserver (0 for spawn); with its reaped children: its workers."""
    if method != "forkserver":
        return 0.0
    from multiprocessing import forkserver

    pid = forkserver._forkserver._forkserver_pid
    return 0.0 if pid is None else _proc_cpu(pid, children)


def _load() -> float:
    return os.getloadavg()[0]


# ---------------------------------------------------------------- in a worker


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


def _worker_overloads() -> int:
    """In a worker: how many compiled signatures (loaded from the cache) sonine's Numba kernels hold."""
    from numba.core.dispatcher import Dispatcher

    return sum(len(obj.overloads) for name, module in list(sys.modules.items())
               if name.startswith("sonine.") and module is not None
               for obj in vars(module).values() if isinstance(obj, Dispatcher))


def _tasks(params, count: int, eps: float = 0.5):
    from sonine.sweep.tasks import Task, eps_key

    return [Task(eps_key(eps), r, params) for r in range(count)]


def _params(**kwargs):
    from sonine.dsmc import DEFAULT_WARMUP_CPP
    from sonine.sweep.tasks import SweepParams

    return SweepParams(**{"seed": 1, "warmup_cpp": DEFAULT_WARMUP_CPP, **kwargs})


def _quick():
    return _params(dim=QUICK["dim"], particles=QUICK["particles"], collisions_per_particle=QUICK["collisions_per_particle"])


def _tiny():
    return _params(dim=3, particles=200, collisions_per_particle=5, warmup_cpp=1)


# ---------------------------------------------------------------- fresh processes (--child)


def child_start(method: str) -> dict:
    """In a fresh process: the start costs of a 1-worker pool of ``method``."""
    pool = _pool(method, 1)
    try:
        started = pool.submit(_worker_started).result()
        cli = pool.submit(_worker_import_cli).result()
        tiny, overloads = [], []
        for task in _tasks(_tiny(), 3):
            tiny.append(pool.submit(_worker_task, task).result())
            overloads.append(pool.submit(_worker_overloads).result())
        pool.submit(_worker_task, _tasks(_quick(), 1)[0]).result()
        overloads.append(pool.submit(_worker_overloads).result())
        server = _forkserver_cpu(method)
    finally:
        pool.shutdown(wait=True)
    return {"method": method, "forkserver_cpu_seconds": server, "worker_start_cpu_seconds": started,
            "cli_import_cpu_seconds": cli, "tiny_task_cpu_seconds": tiny,
            "overloads_after_tiny_tiny_tiny_quick": overloads}


def child_sweep(mode: str, cpp: float) -> dict:
    """In a fresh process: the 40-task scaling sweep with ``mode`` 1 | forkserver | spawn (the last two: 2 workers)."""
    from sonine.sweep import run_sweep

    with tempfile.TemporaryDirectory() as tmp:
        store = Path(tmp) / "scaling.sqlite"
        args = (SCALING_EPS, SCALING["dim"], SCALING["particles"], cpp, SCALING["replicas"], SCALING["seed"], store)
        c0, k0 = _cpu_self(), _cpu_children()
        t0, w0 = time.time(), time.perf_counter()
        if mode == "1":
            summary = run_sweep(*args, workers=1, quiet=True)
        elif mode == "forkserver":
            summary = run_sweep(*args, workers=2, quiet=True)
        else:  # the spawn pool of before, injected; started at the first submit, as _local_pool's was
            pool = _pool("spawn", 2)
            try:
                summary = run_sweep(*args, executor=pool, quiet=True)
            finally:
                pool.shutdown(wait=True)
        wall = time.perf_counter() - w0
        time.sleep(0.2)  # the forkserver reaps its workers on SIGCHLD
        cpu = (_cpu_self() - c0) + (_cpu_children() - k0) + _forkserver_cpu(mode, children=True)
        from sonine.sweep import open_store

        with open_store(store) as db:
            texts = db.result_texts()
            finished = sorted(row["finished_utc"] for row in db.rows())
    import datetime

    # the store's commit times: when the first two results (one per worker) arrived
    first = [datetime.datetime.strptime(f, "%Y-%m-%dT%H:%M:%S.%fZ").replace(tzinfo=datetime.timezone.utc).timestamp()
             - t0 for f in finished[:2]]
    import hashlib

    digest = hashlib.sha256(json.dumps(sorted((list(k), t) for k, t in texts.items())).encode()).hexdigest()[:16]
    return {"mode": mode, "wall_seconds": wall, "collisions": summary["accepted_collisions"],
            "collisions_per_second": summary["accepted_collisions"] / wall, "cpu_seconds": cpu,
            "tasks": summary["tasks_run"], "results_digest": digest, "first_results_seconds": first}


def _ceiling_worker(tasks, ready, go, out) -> None:
    """A ceiling process: warm up (imports, compile, cache load), wait for ``go``, run ``tasks``, report."""
    from sonine.sweep.runner import run_task

    run_task(_tasks(_tiny(), 1)[0])
    run_task(tasks[0])  # the sweep's own task size, once, so that every kernel it needs is loaded
    ready.release()
    go.wait()
    t0 = time.perf_counter()
    collisions = sum(run_task(task)["summary"]["accepted_collisions"] for task in tasks)
    out.put((t0, time.perf_counter(), collisions))


def child_ceiling(processes: int, cpp: float) -> dict:
    """In a fresh process: the 40 scaling tasks by ``processes`` warm processes (no pool, no store)."""
    from sonine.sweep.tasks import SweepParams, make_tasks, normalize_eps
    from sonine.dsmc import DEFAULT_WARMUP_CPP

    params = SweepParams(dim=SCALING["dim"], particles=SCALING["particles"], collisions_per_particle=cpp,
                         seed=SCALING["seed"], warmup_cpp=DEFAULT_WARMUP_CPP)
    tasks = make_tasks(normalize_eps(SCALING_EPS), SCALING["replicas"], params)
    ctx = multiprocessing.get_context("spawn")
    ready, go, out = ctx.Semaphore(0), ctx.Event(), ctx.Queue()
    procs = [ctx.Process(target=_ceiling_worker, args=(tasks[i::processes], ready, go, out)) for i in range(processes)]
    for proc in procs:
        proc.start()
    for _ in procs:
        ready.acquire()
    go.set()
    reports = [out.get() for _ in procs]
    for proc in procs:
        proc.join()
    wall = max(r[1] for r in reports) - min(r[0] for r in reports)
    collisions = sum(r[2] for r in reports)
    return {"processes": processes, "wall_seconds": wall, "collisions": collisions,
            "collisions_per_second": collisions / wall}


def _in_fresh_process(*argv) -> dict:
    """Run this script with ``--child ARGV`` in a new interpreter (nice level inherited) and return its JSON."""
    proc = subprocess.run([sys.executable, __file__, "--child", *map(str, argv)], capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"bench child {argv} failed:\n{proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


# ---------------------------------------------------------------- part 1


def measure_overhead(repeats: int = 3, methods=METHODS) -> dict:
    from sonine.sweep.runner import run_task
    from sonine.sweep.store import open_store

    quick = _quick()
    # baseline: one quick-scale task in this process (after a warm-up task)
    run_task(_tasks(_tiny(), 1)[0])
    task_cpu = []
    for task in _tasks(quick, repeats):
        t0 = time.process_time()
        outcome = run_task(task)
        task_cpu.append(time.process_time() - t0)
    task_s = statistics.median(task_cpu)

    # pool start costs, each repeat in fresh processes, the methods alternating
    starts = {m: [] for m in methods}
    for _ in range(repeats):
        for method in methods:
            starts[method].append(_in_fresh_process("start", method))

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

    pools = {}
    for method, runs in starts.items():
        server = [r["forkserver_cpu_seconds"] for r in runs]
        start = [r["worker_start_cpu_seconds"] for r in runs]
        cli = [r["cli_import_cpu_seconds"] for r in runs]
        cache = [r["tiny_task_cpu_seconds"][0] - r["tiny_task_cpu_seconds"][1] for r in runs]
        later = [r["tiny_task_cpu_seconds"][2] - r["tiny_task_cpu_seconds"][1] for r in runs]
        overloads = [r["overloads_after_tiny_tiny_tiny_quick"] for r in runs]
        med = {k: statistics.median(v) for k, v in
               (("server", server), ("start", start), ("cli", cli), ("cache", cache))}
        per_worker = med["start"] + med["cli"] + med["cache"]

        def per_task(tasks: int, workers: int = 2) -> dict:
            total = commit_s + transfer_s + (med["server"] + workers * per_worker) / tasks
            return {"tasks": tasks, "workers": workers, "cpu_seconds": total, "fraction_of_quick_task": total / task_s}

        pools[method] = {
            "forkserver_start_cpu_seconds": med["server"], "forkserver_start_cpu_seconds_all": server,
            "worker_start_cpu_seconds": med["start"], "worker_start_cpu_seconds_all": start,
            "cli_main_import_cpu_seconds": med["cli"], "cli_main_import_cpu_seconds_all": cli,
            "numba_cache_load_cpu_seconds": med["cache"], "numba_cache_load_cpu_seconds_all": cache,
            "third_minus_second_tiny_task_cpu_seconds_all": later,
            "overloads_after_tiny_tiny_tiny_quick_all": overloads,
            "start_cpu_seconds_2_workers": med["server"] + 2 * per_worker,
            "per_task_quick_paper_sweep": per_task(91 * 16),
            "per_task_40_task_sweep": per_task(40),
        }
    return {
        "quick_task_cpu_seconds": task_s,
        "quick_task_cpu_seconds_all": task_cpu,
        "quick_task_accepted_collisions": outcome["summary"]["accepted_collisions"],
        "store_commit_cpu_seconds": commit_s,
        "store_commit_wall_seconds": commit_wall_s,
        "result_transfer_cpu_seconds": transfer_s,
        "result_bytes": len(blob),
        "pools": pools,
    }


# ---------------------------------------------------------------- part 2


def measure_scaling(repeats: int, cpp: float, methods=METHODS) -> dict:
    runs, ceilings, loads = [], [], []
    for rep in range(repeats):
        load_before = _load()
        for processes in (1, 2):
            ceilings.append({"repeat": rep, **_in_fresh_process("ceiling", processes, cpp)})
        for mode in ("1", *methods):
            runs.append({"repeat": rep, **_in_fresh_process("sweep", mode, cpp)})
        loads.append((load_before, _load()))

    def rate(rows, rep, **match):
        return next(r for r in rows if r["repeat"] == rep and all(r[k] == v for k, v in match.items()))[
            "collisions_per_second"]

    ceiling = [rate(ceilings, rep, processes=2) / rate(ceilings, rep, processes=1) for rep in range(repeats)]
    ratios = {m: [rate(runs, rep, mode=m) / rate(runs, rep, mode="1") for rep in range(repeats)] for m in methods}
    of_ceiling = {m: [r / c for r, c in zip(ratios[m], ceiling)] for m in methods}
    digests = {r["results_digest"] for r in runs}
    return {"particles": SCALING["particles"], "collisions_per_particle": cpp, "tasks": 40,
            "runs": runs, "ceiling_runs": ceilings, "load_average_before_after": loads,
            "ceiling_ratio_2_over_1": ceiling, "ceiling_ratio_median": statistics.median(ceiling),
            "ratio_2_over_1": ratios, "ratio_median": {m: statistics.median(v) for m, v in ratios.items()},
            "fraction_of_ceiling": of_ceiling,
            "fraction_of_ceiling_median": {m: statistics.median(v) for m, v in of_ceiling.items()},
            "results_identical": len(digests) == 1}


def _format(result: dict) -> str:
    lines = []
    o = result.get("overhead")
    if o:
        q = o["quick_task_cpu_seconds"]
        lines += [
            f"quick-scale task (N = 1e4, 1000 cpp, eps = 0.5): {q:.3f} CPU s (baseline; runs "
            + ", ".join(f"{x:.3f}" for x in o["quick_task_cpu_seconds_all"]) + ")",
            f"  store commit                   {o['store_commit_cpu_seconds'] * 1e3:.2f} ms CPU per task "
            f"({o['store_commit_cpu_seconds'] / q:.2%}; wall {o['store_commit_wall_seconds'] * 1e3:.1f} ms)",
            f"  result transfer (pickle)       {o['result_transfer_cpu_seconds'] * 1e3:.2f} ms CPU per task "
            f"({o['result_transfer_cpu_seconds'] / q:.2%}; {o['result_bytes'] / 1e3:.0f} kB)",
        ]
        for method, m in o["pools"].items():
            runs = ", ".join(f"{x:.3f}" for x in m["numba_cache_load_cpu_seconds_all"])
            lines += [
                f"pool start method {method} (median of {len(m['worker_start_cpu_seconds_all'])} fresh processes):",
                f"  forkserver start (imports)     {m['forkserver_start_cpu_seconds']:.3f} CPU s per sweep  "
                f"({m['forkserver_start_cpu_seconds'] / q:.1%} of a quick task)",
                f"  worker start                   {m['worker_start_cpu_seconds']:.3f} CPU s per worker  "
                f"({m['worker_start_cpu_seconds'] / q:.1%})",
                f"  + sonine.cli (`sonine sweep`)  {m['cli_main_import_cpu_seconds']:.3f} CPU s per worker  "
                f"({m['cli_main_import_cpu_seconds'] / q:.1%})",
                f"  Numba cache load               {m['numba_cache_load_cpu_seconds']:.3f} CPU s per worker  "
                f"({m['numba_cache_load_cpu_seconds'] / q:.1%}; runs {runs})",
                "  later loads: 3rd - 2nd tiny task "
                + ", ".join(f"{x * 1e3:.1f}" for x in m["third_minus_second_tiny_task_cpu_seconds_all"])
                + " ms; compiled signatures after 3 tiny tasks and a quick one "
                + ", ".join("/".join(map(str, x)) for x in m["overloads_after_tiny_tiny_tiny_quick_all"]),
                f"  start of 2 workers in all      {m['start_cpu_seconds_2_workers']:.3f} CPU s",
            ]
            for name, label in (("per_task_quick_paper_sweep", "quick paper sweep"),
                                ("per_task_40_task_sweep", "40-task sweep")):
                p = m[name]
                lines.append(f"  per-task overhead, {label} ({p['tasks']} tasks, {p['workers']} workers): "
                             f"{p['cpu_seconds'] * 1e3:.1f} ms CPU = {p['fraction_of_quick_task']:.2%} of a quick task")
    s = result.get("scaling")
    if s:
        lines.append(f"sweep of 40 tasks (N = {s['particles']:g}, {s['collisions_per_particle']:g} cpp), "
                     "each run in a fresh process:")
        for rep, (before, after) in enumerate(s["load_average_before_after"]):
            lines.append(f"  repeat {rep} (load average {before:.2f} -> {after:.2f}):")
            for r in (r for r in s["ceiling_runs"] if r["repeat"] == rep):
                lines.append(f"    ceiling, {r['processes']} warm process{'es' if r['processes'] > 1 else ''}: "
                             f"{r['collisions_per_second']:.3e} collisions/s, wall {r['wall_seconds']:.2f} s")
            for r in (r for r in s["runs"] if r["repeat"] == rep):
                what = "1 worker" if r["mode"] == "1" else f"2 workers ({r['mode']})"
                lines.append(f"    sweep, {what}: {r['collisions_per_second']:.3e} collisions/s, "
                             f"wall {r['wall_seconds']:.2f} s, CPU {r['cpu_seconds']:.2f} s, first results after "
                             + " and ".join(f"{x:.2f}" for x in r["first_results_seconds"]) + " s")
        lines.append("  ceiling 2/1: " + ", ".join(f"{x:.3f}" for x in s["ceiling_ratio_2_over_1"])
                     + f"  (median {s['ceiling_ratio_median']:.3f})")
        for m, ratios in s["ratio_2_over_1"].items():
            lines.append(f"  sweep 2/1, {m}: " + ", ".join(f"{x:.3f}" for x in ratios)
                         + f"  (median {s['ratio_median'][m]:.3f}); of the ceiling: "
                         + ", ".join(f"{x:.3f}" for x in s["fraction_of_ceiling"][m])
                         + f"  (median {s['fraction_of_ceiling_median'][m]:.3f})")
        lines.append(f"  stored results identical in every run: {s['results_identical']}")
    return "\n".join(lines)


def _child(argv) -> int:
    kind, *rest = argv
    if kind == "start":
        out = child_start(rest[0])
    elif kind == "sweep":
        out = child_sweep(rest[0], float(rest[1]))
    elif kind == "ceiling":
        out = child_ceiling(int(rest[0]), float(rest[1]))
    else:
        raise SystemExit(f"unknown child {kind!r}")
    print(json.dumps(out))
    return 0


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--child"]:
        return _child(argv[1:])
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cpp", type=float, default=800.0, help="sampling cpp of each scaling task")
    parser.add_argument("--methods", default=",".join(METHODS),
                        help="pool start methods to compare: forkserver (the sweep's pool), spawn (before)")
    parser.add_argument("--skip-scaling", action="store_true")
    parser.add_argument("--skip-overhead", action="store_true")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    methods = tuple(m for m in args.methods.split(",") if m)
    if not methods or any(m not in METHODS for m in methods) or args.repeats < 1:
        print(f"bench_sweep: --methods must name some of {', '.join(METHODS)} and --repeats be >= 1",
              file=sys.stderr)
        return 2
    result = {"cores": multiprocessing.cpu_count(), "load_average_start": _load()}
    if not args.skip_overhead:
        result["overhead"] = measure_overhead(args.repeats, methods)
    if not args.skip_scaling:
        result["scaling"] = measure_scaling(args.repeats, args.cpp, methods)
    result["load_average_end"] = _load()
    text = json.dumps(result, indent=2) if args.json else _format(result)
    print(text)
    if not args.json:
        print(f"load average (1 min) {result['load_average_start']:.2f} at the start, "
              f"{result['load_average_end']:.2f} at the end; {result['cores']} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
