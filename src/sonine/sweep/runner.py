"""Executor-injected execution of a sweep: local processes or a Dask cluster.

The parent process owns the store: it submits one call of :func:`run_task`
per missing (eps, replica) to a :class:`concurrent.futures.Executor` and
commits each result the moment it arrives.  The executor is

* a local :class:`~concurrent.futures.ProcessPoolExecutor` (``workers``
  processes forked from a forkserver that has imported the engine, default
  all cores; ``workers=1`` runs in-process),
* ``distributed.Client(scheduler).get_executor()`` for ``scheduler=
  "tcp://HOST:PORT"`` (a Dask cluster), or
* any Executor the caller injects (``executor=``).

The code path after that choice is the same, and since every task carries its
own SeedSequence the stored results are bit-identical whatever runs them.  Which
tasks an adaptive sweep runs in each round is decided by :mod:`sonine.sweep.adaptive`;
this module runs them.
"""

from __future__ import annotations

import dataclasses
import json
import multiprocessing
import os
import re
import signal
import socket
import sys
import time
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from sonine import _forkserver
from sonine._json import jsonable
from sonine._validate import ParameterError, SonineError
from sonine._version import __version__
from sonine.stats._moved import forward
from sonine.sweep import adaptive
from sonine.sweep.rough import RoughTask
from sonine.sweep.store import Store, StoreError, open_store, stored_backend
from sonine.sweep.tasks import (
    SweepParams, Task, TransientTask, check_count, eps_from_key, make_round_tasks, make_tasks, normalize_eps,
)

__all__ = ["run_sweep", "run_task", "outcome_from_result", "SweepTaskError", "default_workers", "check_scheduler",
           "check_threads_per_task", "check_where", "execute"]

# The targets and rounds of an adaptive sweep live in sonine.sweep.adaptive; the old names warn and forward.
__getattr__ = forward(__name__, {name: "sonine.sweep.adaptive" for name in
                                 ("check_targets", "evaluate_targets", "next_replicas", "plan_adaptive",
                                  "DEFAULT_MAX_REPLICAS")})

#: Result fields that differ between identical runs; kept out of the stored ``result`` text.
_TIMING_KEYS = {"wall_seconds", "compile_seconds", "collisions_per_second", "version"}
#: Result fields not stored: per-batch histograms (the replicas' spread gives the histogram errors).
_DROPPED_KEYS = {"histogram_batch_counts"}
_SCHEDULER_RE = re.compile(r"^(tcp|tls|ucx|ws|wss)://[^\s/:]+:\d{1,5}$")


def check_scheduler(scheduler) -> str | None:
    """A Dask scheduler address like tcp://HOST:PORT (None passes); ParameterError otherwise."""
    if scheduler is not None and not _SCHEDULER_RE.match(str(scheduler)):
        raise ParameterError(f"scheduler must be an address like tcp://HOST:PORT, got {scheduler!r}")
    return scheduler


class SweepTaskError(SonineError):
    """A task of the sweep failed; the tasks finished before it are stored."""


def default_workers() -> int:
    """The number of cores this process may run on."""
    return _forkserver.usable_cores()


# ---------------------------------------------------------------- one task


def outcome_from_result(task: Task, result) -> dict:
    """What a worker sends back for one task: the canonical result text and its timings.

    ``result`` is a :class:`sonine.dsmc.SimulationResult`.  The stored text is
    ``json.dumps`` of its ``to_dict()`` without the timings and the per-batch
    histograms, with sorted keys and the seed written as the task's
    SeedSequence entropy [root, eps_key, replica]; float64 values round-trip
    exactly through ``repr``, so equal texts mean bit-identical results.
    """
    data = jsonable(result.to_dict())
    timings = {key: data.pop(key, None) for key in list(data) if key in _TIMING_KEYS or "seconds" in key}
    for key in _DROPPED_KEYS:
        data.pop(key, None)
    data["seed"] = task.seed_entropy
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=True)
    coefficients = np.asarray(data["coefficients"], dtype=float)
    errors = np.asarray(data["coefficient_errors"], dtype=float)
    summary = {
        "samples": data["samples"],
        "accepted_collisions": data["accepted_collisions"],
        "rejected_pairs": data["rejected_pairs"],
        "majorant_exceedances": data["majorant_exceedances"],
        "warmup_cpp": data.get("warmup_cpp"),
    }
    for k in range(2, 7):
        summary[f"a{k}"] = float(coefficients[k])
        summary[f"a{k}_err"] = float(errors[k])
    return {
        "result": text,
        "summary": summary,
        "wall_seconds": timings.get("wall_seconds"),
        "collisions_per_second": timings.get("collisions_per_second"),
        "version": timings.get("version") or __version__,
        "host": socket.gethostname(),
    }


def run_task(task: Task, simulate=None) -> dict:
    """Run one task (in a worker) and return :func:`outcome_from_result` of it.

    Calls ``sonine.dsmc.simulate(task.eps, dim, particles, collisions_per_particle,
    seed=SeedSequence([root, eps_key, replica]), warmup_cpp, sample_interval_cpp,
    backend, histogram=True)`` (and ``threads=task.threads`` where the task has them: the
    parallel backend).  ``simulate`` replaces the engine (a test hook).
    """
    if isinstance(task, TransientTask):  # one replica of a transient (sonine.sweep.transient)
        from sonine.sweep.transient import run_transient_task

        return run_transient_task(task, simulate)
    if isinstance(task, RoughTask):  # one replica of the rough cooling state (sonine.sweep.rough)
        from sonine.sweep.rough import run_rough_task

        return run_rough_task(task, simulate)
    if simulate is None:
        from sonine.dsmc import simulate
    p = task.params
    result = simulate(
        restitution=task.eps,
        dim=p.dim,
        particles=p.particles,
        collisions_per_particle=p.collisions_per_particle,
        seed=task.seed_sequence(),
        warmup_cpp=p.warmup_cpp,
        sample_interval_cpp=p.sample_interval_cpp,
        backend=p.backend,
        histogram=True,
        **({} if p.state == "hcs" else {"state": p.state, "friction": p.friction}),
        **({} if task.threads is None else {"threads": task.threads}),
    )
    outcome = outcome_from_result(task, result)
    outcome["summary"]["threads"] = task.threads
    return outcome


# ---------------------------------------------------------------- executors


def _worker_init() -> None:
    """Local worker set-up: die with the parent (Linux), leave Ctrl-C to the parent.

    The parent of a worker is the forkserver (:func:`_pool_context`).  It ends when the
    write ends of its "alive" pipe are all closed; multiprocessing gives one to every
    process it forks, so a worker closes its own here: then the forkserver ends with the
    sweep's process (a kill -9 included), and its workers with it.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    server = getattr(sys.modules.get("multiprocessing.forkserver"), "_forkserver", None)
    alive = getattr(server, "_forkserver_alive_fd", None)
    if isinstance(alive, int) and multiprocessing.parent_process() is not None:  # in a forked worker
        os.close(alive)
        server._forkserver_alive_fd = None  # a process this worker starts would use a forkserver of its own
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
            if os.getppid() == 1:  # the parent died before prctl took effect
                os._exit(1)
        except (OSError, AttributeError):  # pragma: no cover - no prctl
            pass


#: What the forkserver imports once (:data:`sonine._forkserver.PRELOAD`).
_PRELOAD = _forkserver.PRELOAD

#: The start method of local workers (:func:`sonine._forkserver.pool_context`).
_pool_context = _forkserver.pool_context


def _start_pool_early(workers, executor, scheduler) -> None:
    """Start the forkserver now if the sweep will likely run a local pool of several workers.

    It then imports the engine in the background while this process imports it too (for
    the default warm-up) and reads the store, instead of after that.  A sweep that turns
    out to have at most one task to run leaves it unused (it ends with this process).
    ``sonine sweep`` and ``sonine paper`` start it earlier still, before their own imports
    (:func:`sonine._forkserver.start_for_command`); then this finds it running.
    """
    if executor is not None or scheduler is not None or isinstance(workers, bool):
        return
    if workers is None:
        several = default_workers() > 1
    else:
        several = isinstance(workers, (int, np.integer)) and workers > 1
    if several:
        _forkserver.start()


def _local_pool(workers: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=workers, mp_context=_pool_context(), initializer=_worker_init)


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Shut a local pool down now: cancel queued tasks and end running workers."""
    processes = list((getattr(pool, "_processes", None) or {}).values())  # shutdown() forgets them
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        try:
            proc.terminate()
        except Exception:  # noqa: BLE001 - already gone
            pass
    for proc in processes:
        proc.join(timeout=10)


def _dask_client(address: str):
    try:
        from distributed import Client
    except ImportError:
        raise SonineError("--scheduler needs dask.distributed: pip install 'sonine[dask]'") from None
    try:
        # connect timeout: dask's distributed.comm.timeouts.connect (default 30 s;
        # environment: DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT)
        return Client(address, set_as_default=False)
    except (OSError, TimeoutError) as err:
        message = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise SonineError(f"cannot connect to the Dask scheduler at {address}: {message}") from None


# ---------------------------------------------------------------- the sweep


class _Progress:
    """tqdm bar on stderr: tasks done, ETA, and collisions/s of this run."""

    def __init__(self, total: int, initial: int, quiet: bool):
        self.bar = None
        self.collisions = 0
        self.start = time.perf_counter()
        if not quiet:
            from tqdm import tqdm

            self.bar = tqdm(
                total=total, initial=initial, unit="task", desc="sweep", file=sys.stderr,
                dynamic_ncols=True, smoothing=0.05,
                # a log file (CI, make, nohup) gets a line every 30 s, not one per task
                mininterval=0.2 if sys.stderr.isatty() else 30.0,
            )

    def update(self, collisions: int) -> None:
        self.collisions += collisions
        if self.bar is not None:
            rate = self.collisions / max(time.perf_counter() - self.start, 1e-9)
            self.bar.set_postfix_str(f"{rate:.3g} collisions/s", refresh=False)
            self.bar.update(1)

    def show_round(self, plan: dict, total: int) -> None:
        """An adaptive sweep's round: the new total and the eps still short of the target."""
        if self.bar is None:
            return
        short = adaptive.short_eps(plan)
        listed = ", ".join(f"{e:g}" for e in short[:4]) + (", ..." if len(short) > 4 else "")
        self.bar.total = total
        self.bar.set_description_str(f"sweep round {plan['round']}, {len(short)} eps short ({listed})", refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _describe(task: Task) -> str:
    initial = f" initial {task.label}" if isinstance(task, TransientTask) else ""
    initial = f" {task.label}" if isinstance(task, RoughTask) else initial
    return f"eps={task.eps:g}{initial} replica {task.replica}"


def _run_tasks(store: Store, tasks: list[Task], executor: Executor | None, simulate, progress: _Progress) -> int:
    """Run ``tasks`` and commit each result as it arrives; return how many were stored."""
    stored = 0
    if executor is None:  # in-process, one after the other
        for task in tasks:
            try:
                outcome = run_task(task, simulate)
            except SonineError as err:
                raise SweepTaskError(f"task {_describe(task)} failed: {err}") from err
            except Exception as err:  # noqa: BLE001 - reported as one line
                raise SweepTaskError(f"task {_describe(task)} failed: {type(err).__name__}: {err}") from err
            store.add(task, outcome)
            stored += 1
            progress.update(outcome["summary"]["accepted_collisions"])
        return stored

    args = () if simulate is None else (simulate,)
    pending = {executor.submit(run_task, task, *args): task for task in tasks}
    failure: tuple[Task, BaseException] | None = None
    try:
        for future in as_completed(list(pending)):
            task = pending.pop(future)
            if future.cancelled():
                continue
            err = future.exception()
            if err is not None:
                if failure is None:
                    failure = (task, err)
                    for other in pending:  # let running tasks finish, drop queued ones
                        other.cancel()
                continue
            outcome = future.result()
            store.add(task, outcome)
            stored += 1
            progress.update(outcome["summary"]["accepted_collisions"])
    except BaseException:
        for other in pending:
            other.cancel()
        raise
    if failure is not None:
        task, err = failure
        text = str(err).splitlines()[0] if str(err) else ""
        what = text if isinstance(err, SonineError) else f"{type(err).__name__}: {text}"
        raise SweepTaskError(
            f"task {_describe(task)} failed: {what} ({stored} tasks of this run are stored; rerun to resume)"
        ) from err
    return stored


def run_sweep(
    eps,
    dim: int,
    particles: int,
    collisions_per_particle: float,
    replicas: int,
    seed,
    store,
    workers: int | None = None,
    executor: Executor | None = None,
    scheduler: str | None = None,
    warmup_cpp: float | None = None,
    quiet: bool = False,
    *,
    sample_interval_cpp: float = 1.0,
    backend: str | None = None,
    state: str | None = None,
    friction: float | None = None,
    target_error: float | None = None,
    target_power: float | None = None,
    max_replicas: int | None = None,
    threads_per_task: int | None = None,
    _simulate=None,
) -> dict:
    """Run (or resume) a sweep: one DSMC run per (eps, replica), stored in an SQLite file.

    eps: values in (0, 1], multiples of 1e-6 (a list, a number, or a string
    as for ``--eps``: ``"0.1:1.0:0.01"``); dim: 2 or 3; particles: N >= 2;
    collisions_per_particle: sampling length in cpp; replicas: independent runs
    per eps (>= 1); seed: the root seed (int >= 0, SeedSequence or Generator);
    store: path of the results store (created if missing); warmup_cpp: warm-up
    per run in cpp (None: the engine's DEFAULT_WARMUP_CPP, stored as a number);
    state, friction: the homogeneous state (hcs, white-noise, fokker-planck with gamma*),
    part of the store's parameters and of every driven task's seed; backend: the engine's
    collision backend (None: that of an existing store, so a resume continues bit for bit
    with it; "fast" for a new store); threads_per_task: the threads T of each task of the
    "parallel" backend (default 1; the cooling state only; not part of a task's identity: every
    count gives the same bits; each result records it), and then the local pool runs cores // T
    workers unless ``workers`` says otherwise.

    Each task's stream is ``SeedSequence([seed, round(eps*1e6), replica])``,
    so results do not depend on the eps list, on the worker count or on
    resuming.  Tasks already in the store are skipped.  Where they run:
    ``executor`` (any concurrent.futures.Executor, left open), else
    ``scheduler="tcp://HOST:PORT"`` (a Dask cluster), else ``workers``
    local processes (default: all cores; 1 runs in this process).

    Adaptive precision: with ``target_error=E`` (or ``target_power=P``) the
    sweep runs in rounds.  Round 1 runs ``replicas`` per eps; after each
    complete round every eps whose quoted sigma(a2) is above E (or whose
    sigma(a_k)/sigma_paper exceeds P for some k = 2..6) gets more replicas
    (:func:`sonine.sweep.adaptive.next_replicas`, at most ``max_replicas``,
    default 64), until every eps meets the target or has max_replicas.  The
    decisions are replayed from the stored results
    (:func:`sonine.sweep.adaptive.plan_adaptive`), so a killed sweep resumes
    into the same rounds and the same final store.  The summary then holds
    ``adaptive``: per eps the replicas used, the final sigma(a2..a6), the
    ratio to the target and whether it is met.

    Returns a summary dict: store, tasks_total, tasks_done_before, tasks_run,
    wall_seconds, accepted_collisions, collisions_per_second, workers, scheduler.
    Raises :class:`sonine.SonineError` subclasses (one-line messages) for bad
    input, an unusable or busy store, or a failed task.
    """
    _start_pool_early(workers, executor, scheduler)
    if warmup_cpp is None:  # store the value, so that a later change of the default is caught
        from sonine.dsmc import DEFAULT_WARMUP_CPP

        warmup_cpp = DEFAULT_WARMUP_CPP
    if backend is None:
        backend = stored_backend(store) or "fast"
    params = SweepParams(dim=dim, particles=particles, collisions_per_particle=collisions_per_particle, seed=seed,
                         warmup_cpp=warmup_cpp, sample_interval_cpp=sample_interval_cpp, backend=backend,
                         state="hcs" if state is None else state, friction=friction)
    params.check_engine_limits()
    threads = check_threads_per_task(threads_per_task, params)
    keys = normalize_eps(eps)
    replicas = check_count(replicas, "replicas")
    target_error, target_power, max_replicas = adaptive.check_targets(target_error, target_power, max_replicas,
                                                                       replicas)
    workers, store_path = check_where(workers, executor, scheduler, store)
    if threads is not None and workers is None and executor is None and scheduler is None:
        workers = max(1, default_workers() // threads)  # workers x threads <= cores

    def threaded(tasks):
        return tasks if threads is None else [dataclasses.replace(t, threads=threads) for t in tasks]

    def first(db, done_before):
        if max_replicas is None:
            return ({(k, r) for k in keys for r in range(replicas)},
                    threaded(make_tasks(keys, replicas, params, done_before)), None)
        plan = adaptive.replan(db, keys, replicas, max_replicas, target_error, target_power)
        wanted = {(k, r) for k, n in plan["targets"].items() for r in range(n)}
        return wanted, threaded(make_round_tasks(plan["targets"], params, done=done_before)), plan

    def again(db):
        plan = adaptive.replan(db, keys, replicas, max_replicas, target_error, target_power)
        wanted = {(k, r) for k, n in plan["targets"].items() for r in range(n)}
        return plan, wanted, None if plan["finished"] else threaded(make_round_tasks(plan["targets"], params,
                                                                                       done=db.done()))

    summary, plan = execute(store_path, params, keys, replicas, first, None if max_replicas is None else again,
                            workers=workers, executor=executor, scheduler=scheduler, quiet=quiet, simulate=_simulate,
                            threads=threads)
    if plan is not None:
        summary["adaptive"] = adaptive.adaptive_summary(plan, replicas, max_replicas, target_error, target_power)
    return summary


def check_threads_per_task(threads, params: SweepParams) -> int | None:
    """The threads of each task: an integer >= 1 (at most Numba's thread count), only with the parallel
    backend, which runs every kind of sweep (``params``: its SweepParams, TransientParams or RoughParams;
    None: 1 there, so that a pool of one worker per core does not run cores x cores threads; None
    elsewhere); ParameterError otherwise."""
    if threads is None:
        return 1 if params.backend == "parallel" else None
    threads = check_count(threads, "threads_per_task")
    if params.backend != "parallel":
        raise ParameterError(f"threads_per_task goes with backend 'parallel', got backend {params.backend!r}")
    from sonine.dsmc.engine import check_threads

    return check_threads(threads, "parallel")


def check_where(workers, executor, scheduler, store) -> tuple[int | None, Path]:
    """Check where a sweep runs (at most one of ``workers``, ``executor``, ``scheduler``) and its ``store``
    path; return (workers, the store's Path)."""
    chosen = [name for name, value in (("workers", workers), ("executor", executor), ("scheduler", scheduler))
              if value is not None]
    if len(chosen) > 1:
        raise ParameterError(f"give at most one of workers, executor and scheduler, got {' and '.join(chosen)}")
    if workers is not None:
        workers = check_count(workers, "workers")
    check_scheduler(scheduler)
    if executor is not None and not isinstance(executor, Executor):
        raise ParameterError(f"executor must be a concurrent.futures.Executor, got {type(executor).__name__}")
    if isinstance(store, Store):
        raise ParameterError("store must be a path (run_sweep opens and locks it itself)")
    return workers, Path(store)


def execute(store_path: Path, params, keys, replicas: int, first, again=None, *, workers=None, executor=None,
            scheduler=None, quiet=False, simulate=None, threads=None) -> tuple[dict, dict | None]:
    """Run the missing tasks of a sweep into its store: the one runner of stationary and transient sweeps.

    ``first(db, done_before)`` gives (wanted task names, tasks to run, adaptive plan or None);
    ``again(db)``, for an adaptive sweep, after each round (plan, wanted, next tasks or None when
    finished).  Opens the store with ``params`` (lock, checks), picks the executor, records the
    invocation (``threads``: each task's, named in it), shows the progress bar, commits each task as
    it ends.  Returns the summary dict and the last plan.
    """
    start = time.perf_counter()
    in_rounds = again is not None
    client = None
    if scheduler is not None:
        client = _dask_client(scheduler)
    try:
        db = open_store(store_path, mode="a", params=params)
    except BaseException:
        if client is not None:
            client.close()
        raise

    pool = None
    invocation = None
    status = "failed"
    stored = 0
    try:
        done_before = db.done()
        wanted, tasks, plan = first(db, done_before)
        n_workers: int | None
        if client is not None:
            executor_used = client.get_executor(pure=False)
            n_workers = len(client.scheduler_info().get("workers", {}))
            where = f"dask {scheduler}"
            if n_workers == 0 and not quiet:
                print(f"sonine: the Dask scheduler {scheduler} has no workers yet; waiting for them",
                      file=sys.stderr)
        elif executor is not None:
            executor_used, n_workers, where = executor, None, f"executor {type(executor).__name__}"
        else:
            # an adaptive sweep's later rounds may have more tasks than its first
            n_workers = workers or default_workers()
            if not in_rounds:
                n_workers = min(n_workers, max(len(tasks), 1))
            executor_used = None if n_workers == 1 else "pool"
            where = f"{n_workers} local worker{'s' if n_workers != 1 else ''}"
        if threads is not None:
            where += f", {threads} thread{'s' if threads != 1 else ''} per task"
        invocation = db.begin_invocation(keys, replicas, where)
        progress = _Progress(total=len(wanted), initial=len(wanted) - len(tasks), quiet=quiet)
        if plan is not None:
            progress.show_round(plan, len(wanted))
        try:
            while True:
                if tasks:
                    if pool is None and executor_used == "pool":  # one pool for all rounds
                        pool = _local_pool(n_workers)
                        executor_used = pool
                    stored += _run_tasks(db, tasks, executor_used, simulate, progress)
                if not in_rounds:
                    break
                plan, wanted, tasks = again(db)
                if tasks is None:
                    break
                progress.show_round(plan, len(wanted))
            status = "complete"
        except KeyboardInterrupt:
            status = "interrupted"
            raise
        finally:
            progress.close()
            if pool is not None:
                if status == "complete":
                    pool.shutdown(wait=True)
                else:
                    _stop_pool(pool)
    finally:
        try:
            if invocation is not None:
                stored = len(db.done() - done_before)
                db.end_invocation(invocation, stored, status)
        except StoreError:  # pragma: no cover - the store was closed under us
            pass
        db.close()
        if client is not None:
            client.close()

    wall = time.perf_counter() - start
    summary = {
        "store": str(store_path),
        "eps": [eps_from_key(k) for k in keys],
        "replicas": replicas,
        "tasks_total": len(wanted),
        "tasks_done_before": len(wanted & done_before),
        "tasks_run": stored,
        "workers": n_workers,
        "threads_per_task": threads,
        "scheduler": scheduler,
        "wall_seconds": wall,
        "accepted_collisions": progress.collisions,
        "collisions_per_second": progress.collisions / wall if wall > 0 else float("nan"),
        "status": status,
    }
    return summary, plan
