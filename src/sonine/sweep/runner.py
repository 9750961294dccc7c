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
own SeedSequence the stored results are bit-identical whatever runs them.
"""

from __future__ import annotations

import json
import math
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
from sonine._validate import ParameterError, SonineError
from sonine._version import __version__
from sonine.sweep.store import Store, StoreError, open_store, stored_backend
from sonine.sweep.tasks import SweepParams, Task, eps_from_key, eps_key, make_round_tasks, make_tasks, normalize_eps

__all__ = ["run_sweep", "run_task", "outcome_from_result", "SweepTaskError", "default_workers", "check_scheduler",
           "check_targets", "evaluate_targets", "next_replicas", "plan_adaptive"]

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


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return float(value)
    return value


def outcome_from_result(task: Task, result) -> dict:
    """What a worker sends back for one task: the canonical result text and its timings.

    ``result`` is a :class:`sonine.dsmc.SimulationResult`.  The stored text is
    ``json.dumps`` of its ``to_dict()`` without the timings and the per-batch
    histograms, with sorted keys and the seed written as the task's
    SeedSequence entropy [root, eps_key, replica]; float64 values round-trip
    exactly through ``repr``, so equal texts mean bit-identical results.
    """
    data = _jsonable(result.to_dict())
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
    backend, histogram=True)``.  ``simulate`` replaces the engine (a test hook).
    """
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
    )
    return outcome_from_result(task, result)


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


def _check_count(value, name: str, minimum: int = 1) -> int:
    if isinstance(value, bool):
        raise ParameterError(f"{name} must be an integer >= {minimum}, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be an integer >= {minimum}, got {value!r}") from None
    if not math.isfinite(x) or x != int(x) or x < minimum:
        raise ParameterError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(x)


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
        short = _short_eps(plan)
        listed = ", ".join(f"{e:g}" for e in short[:4]) + (", ..." if len(short) > 4 else "")
        self.bar.total = total
        self.bar.set_description_str(f"sweep round {plan['round']}, {len(short)} eps short ({listed})", refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _describe(task: Task) -> str:
    return f"eps={task.eps:g} replica {task.replica}"


# ---------------------------------------------------------------- adaptive precision


#: Replicas per eps of an adaptive sweep when --max-replicas is not given.
DEFAULT_MAX_REPLICAS = 64
#: The most an eps's replica count grows in one round (a noisy sigma cannot overshoot by more).
_GROWTH = 2


def check_targets(target_error, target_power, max_replicas, replicas) -> tuple[float | None, float | None, int | None]:
    """Checked (target_error, target_power, max_replicas) of an adaptive sweep; ParameterError otherwise.

    At most one target; a target is a finite number > 0; max_replicas an integer >= 1
    (default :data:`DEFAULT_MAX_REPLICAS`) and >= the first round's replicas; without a
    target max_replicas is refused (it would mean nothing).
    """
    from sonine._validate import check_positive

    if target_error is not None and target_power is not None:
        raise ParameterError("give at most one of target_error and target_power")
    if target_error is None and target_power is None:
        if max_replicas is not None:
            raise ParameterError("max_replicas needs target_error or target_power")
        return None, None, None
    if target_error is not None:
        target_error = check_positive(target_error, "target_error")
    if target_power is not None:
        target_power = check_positive(target_power, "target_power")
    max_replicas = DEFAULT_MAX_REPLICAS if max_replicas is None else _check_count(max_replicas, "max_replicas")
    if replicas > max_replicas:
        raise ParameterError(f"max_replicas must be >= replicas ({replicas}), got {max_replicas}")
    return target_error, target_power, max_replicas


def _histograms(rows) -> dict:
    """{eps: (edges, counts of shape (replicas, nbins))} of the given task rows (as Store.histograms)."""
    groups: dict[float, list[dict]] = {}
    for row in rows:
        groups.setdefault(float(row["eps"]), []).append(row)
    out = {}
    for eps, group in groups.items():
        if group[0].get("histogram_counts") is None:
            raise SonineError(f"the stored runs at eps={eps:g} hold no velocity histogram (needed for target_power)")
        out[eps] = (np.asarray(group[0]["histogram_edges"], dtype=float),
                    np.stack([np.asarray(row["histogram_counts"], dtype=np.int64) for row in group]))
    return out


def evaluate_targets(rows, params: dict, target_error=None, target_power=None) -> dict[int, dict]:
    """Per eps key, how far the stored ``rows`` are from the target.

    The errors are the sweep's quoted ones, :func:`sonine.sweep.aggregate.aggregate_rows`
    (``a{k}_err``, pooled over neighbouring eps).  target_error: ratio = a2_err / E.
    target_power: ratio = max over k = 2..6 of sigma(a_k)/sigma_paper / P, with sigma_paper
    from :func:`sonine.paper.paper_power` and sigma(a_k) the larger of the two errors there:
    the quoted one (``ratio_a{k}``) and the batch-means one (``ratio_batch_a{k}``, which
    decides ``at_least_paper``).  Stopping on one noisy estimate stops where it happens to
    fall low: on 6 lone eps at full scale the quoted ratio alone stopped 4 of them with
    the batch ratio at 1.00-1.13.  Each entry: {"eps", "replicas", "ratio", "met" (ratio
    <= 1), "sigma" {a2..a6}, and for power "power" {a2..a6} (the larger ratio),
    "power_quoted", "power_batch" and "limiting_k"}.
    """
    from sonine.sweep.aggregate import aggregate_rows

    rows = list(rows)
    table = aggregate_rows(rows, params)
    power = {}
    if target_power is not None:
        from sonine.paper import paper_power  # the paper's error model lives with the paper

        for entry in paper_power(table, _histograms(rows), int(params["dim"])):
            power[entry["eps"]] = entry
    out = {}
    for row in table:
        sigma = {f"a{k}": float(row[f"a{k}_err"]) for k in range(2, 7)}
        entry = {"eps": row["eps"], "replicas": int(row["replicas"]), "sigma": sigma}
        if target_power is None:
            ratio = sigma["a2"] / target_error
        else:
            p = power[float(row["eps"])]
            quoted = {k: p[f"ratio_a{k}"] for k in range(2, 7)}
            batch = {k: p[f"ratio_batch_a{k}"] for k in range(2, 7)}
            # the larger of the two; where one is NaN (a run of one batch has no batch error) the other
            larger = {k: quoted[k] if math.isnan(batch[k]) else batch[k] if math.isnan(quoted[k])
                      else max(quoted[k], batch[k]) for k in range(2, 7)}
            entry["power"] = {f"a{k}": larger[k] for k in range(2, 7)}
            entry["power_quoted"] = {f"a{k}": quoted[k] for k in range(2, 7)}
            entry["power_batch"] = {f"a{k}": batch[k] for k in range(2, 7)}
            entry["limiting_k"] = max(range(2, 7), key=lambda k: -math.inf if math.isnan(larger[k]) else larger[k])
            ratios = list(larger.values())
            ratio = math.nan if any(math.isnan(r) for r in ratios) else max(ratios) / target_power
        entry["ratio"] = float(ratio)
        entry["met"] = bool(ratio <= 1.0)  # NaN (no error yet) is not met
        out[eps_key(row["eps"])] = entry
    return out


def next_replicas(replicas: int, ratio: float, max_replicas: int) -> int:
    """Replicas for the next round of an eps at ``ratio`` = sigma/target with ``replicas`` now.

    sigma falls as 1/sqrt(R), so R * ratio^2 replicas meet the target; a round adds at
    least one and at most doubles R (a noisy sigma from few replicas must not overshoot far),
    and never passes max_replicas.  ratio <= 1: unchanged.
    """
    if ratio <= 1.0:
        return replicas
    want = replicas * ratio**2 if math.isfinite(ratio) else _GROWTH * replicas
    want = math.ceil(want * (1 - 1e-12))
    return int(min(max_replicas, max(replicas + 1, min(_GROWTH * replicas, want))))


def plan_adaptive(rows, keys, params: dict, first: int, max_replicas: int,
                  target_error=None, target_power=None) -> dict:
    """Replay an adaptive sweep's rounds from its stored task ``rows``; the round to run now.

    Round 1 runs replicas 0..first-1 at every eps.  When a round is complete, each eps
    gets :func:`next_replicas` from :func:`evaluate_targets` of the rows of that round and
    before (replica < its count), so a decision depends only on results that any run of
    the sweep stores identically (each task's seed is fixed): an interrupted sweep
    resumes into the same rounds.  Returns {"targets" {key: replicas}, "round",
    "finished", "evaluation" (of the last complete round; None before), "history"
    (the targets of every round so far)}.
    """
    rows = [row for row in rows if row["eps_key"] in set(keys)]
    done = {(row["eps_key"], row["replica"]) for row in rows}
    targets = {k: first for k in keys}
    evaluation = None
    history = [targets]
    while True:
        if any((k, r) not in done for k in keys for r in range(targets[k])):
            return {"targets": targets, "round": len(history), "finished": False, "evaluation": evaluation,
                    "history": history}
        used = [row for row in rows if row["replica"] < targets[row["eps_key"]]]
        evaluation = evaluate_targets(used, params, target_error, target_power)
        new = {k: next_replicas(targets[k], evaluation[k]["ratio"], max_replicas) for k in keys}
        if new == targets:
            return {"targets": targets, "round": len(history), "finished": True, "evaluation": evaluation,
                    "history": history}
        targets = new
        history.append(targets)


def _short_eps(plan: dict) -> list[float]:
    """The eps still short of the target (all of them before the first evaluation)."""
    if plan["evaluation"] is None:
        return [eps_from_key(k) for k in sorted(plan["targets"])]
    return [e["eps"] for k, e in sorted(plan["evaluation"].items()) if not e["met"]]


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
    with it; "fast" for a new store).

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
    (:func:`next_replicas`, at most ``max_replicas``, default 64), until every
    eps meets the target or has max_replicas.  The decisions are replayed from
    the stored results (:func:`plan_adaptive`), so a killed sweep resumes into
    the same rounds and the same final store.  The summary then holds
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
    params = SweepParams(
        dim=dim,
        particles=particles,
        collisions_per_particle=collisions_per_particle,
        seed=seed,
        warmup_cpp=warmup_cpp,
        sample_interval_cpp=sample_interval_cpp,
        backend=backend,
        state="hcs" if state is None else state,
        friction=friction,
    )
    params.check_engine_limits()
    keys = normalize_eps(eps)
    replicas = _check_count(replicas, "replicas")
    target_error, target_power, max_replicas = check_targets(target_error, target_power, max_replicas, replicas)
    adaptive = max_replicas is not None
    chosen = [name for name, value in (("workers", workers), ("executor", executor), ("scheduler", scheduler))
              if value is not None]
    if len(chosen) > 1:
        raise ParameterError(f"give at most one of workers, executor and scheduler, got {' and '.join(chosen)}")
    if workers is not None:
        workers = _check_count(workers, "workers")
    check_scheduler(scheduler)
    if executor is not None and not isinstance(executor, Executor):
        raise ParameterError(f"executor must be a concurrent.futures.Executor, got {type(executor).__name__}")
    if not isinstance(store, Store):
        store_path = Path(store)
    else:
        raise ParameterError("store must be a path (run_sweep opens and locks it itself)")

    start = time.perf_counter()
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
        plan = None
        if adaptive:
            plan = _replan(db, keys, replicas, max_replicas, target_error, target_power)
            tasks = make_round_tasks(plan["targets"], params, done=done_before)
            wanted = {(k, r) for k, n in plan["targets"].items() for r in range(n)}
        else:
            wanted = {(k, r) for k in keys for r in range(replicas)}
            tasks = make_tasks(keys, replicas, params, done=done_before)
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
            if not adaptive:
                n_workers = min(n_workers, max(len(tasks), 1))
            executor_used = None if n_workers == 1 else "pool"
            where = f"{n_workers} local worker{'s' if n_workers != 1 else ''}"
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
                    stored += _run_tasks(db, tasks, executor_used, _simulate, progress)
                if plan is None:
                    break
                plan = _replan(db, keys, replicas, max_replicas, target_error, target_power)
                if plan["finished"]:
                    break
                tasks = make_round_tasks(plan["targets"], params, done=db.done())
                progress.show_round(plan, sum(plan["targets"].values()))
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
    if plan is not None:
        wanted = {(k, r) for k, n in plan["targets"].items() for r in range(n)}
    summary = {
        "store": str(store_path),
        "eps": [eps_from_key(k) for k in keys],
        "replicas": replicas,
        "tasks_total": len(wanted),
        "tasks_done_before": len(wanted & done_before),
        "tasks_run": stored,
        "workers": n_workers,
        "scheduler": scheduler,
        "wall_seconds": wall,
        "accepted_collisions": progress.collisions,
        "collisions_per_second": progress.collisions / wall if wall > 0 else float("nan"),
        "status": status,
    }
    if plan is not None:
        evaluation = plan["evaluation"]
        summary["adaptive"] = {
            "target_error": target_error,
            "target_power": target_power,
            "max_replicas": max_replicas,
            "first_replicas": replicas,
            "rounds": plan["round"],
            "replicas_per_round": [[t[k] for k in sorted(t)] for t in plan["history"]],
            "all_met": all(e["met"] for e in evaluation.values()),
            "eps_short": _short_eps(plan),
            "eps": [evaluation[k] for k in sorted(evaluation)],
        }
    return summary


def _replan(db: Store, keys, first: int, max_replicas: int, target_error, target_power) -> dict:
    """:func:`plan_adaptive` of what ``db`` holds now."""
    wanted = set(keys)
    rows = [row for row in db.rows() if row["eps_key"] in wanted]
    return plan_adaptive(rows, keys, db.params, first, max_replicas, target_error, target_power)
