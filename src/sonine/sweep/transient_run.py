"""Run (or resume) a transient sweep through the runner and the store (tasks and tables: :mod:`sonine.sweep.transient`)."""

from __future__ import annotations

import dataclasses

import sys

from sonine._validate import parse_times
from sonine.sweep import runner
from sonine.sweep.store import stored_backend
from sonine.sweep.tasks import (
    TransientParams, check_count, initial_label, make_transient_tasks, normalize_eps, normalize_initials,
)

__all__ = ["run_transient_sweep"]


def _prepare_steady(tasks, params: TransientParams, quiet: bool) -> None:
    """Solve (or read from the disk cache) the exact steady states the tasks' drives and stationary starts
    need, once here rather than in every worker at once; it changes no result."""
    from sonine.dsmc.initial import Stationary, as_initial
    from sonine.dsmc.transient import default_steady

    def announce(message):
        if not quiet:
            print(f"sonine: {message} ...", file=sys.stderr)

    needed = set()
    for task in tasks:
        if params.state != "hcs":
            needed.add((task.eps, params.state, params.friction))
        init = as_initial(task.label)
        if isinstance(init, Stationary) and (init.source == "exact" or init.state != "hcs"):
            needed.add((task.eps if init.eps is None else init.eps, init.state, init.friction))
    for eps, name, friction in sorted(needed, key=str):
        default_steady(eps, params.dim, name, friction, announce)


def run_transient_sweep(eps, initial="maxwellian", times=(0.0, 1.0, 2.0, 5.0, 10.0), replicas: int = 1, dim: int = 3,
                        particles: int = 10_000, seed=1, store=None, *, state=None, friction=None, schedule=None,
                        backend: str | None = None, threads_per_task: int | None = None,
                        workers: int | None = None, executor=None,
                        scheduler: str | None = None, quiet: bool = False, _evolve=None) -> dict:
    """Run (or resume) a transient sweep: one replica of a transient per (eps, initial state, replica).

    eps: values in (0, 1], multiples of 1e-6 (as for :func:`sonine.sweep.run_sweep`); initial: a
    comma list or an iterable of initial states ('maxwellian', 'a2=X', 'hcs', 'white-noise@0.3',
    'fokker-planck=G:dsmc', ...; not given velocities); times: the sampling times, increasing,
    >= 0 (a list, or text as for ``--times``: '0,1,2' or 'log:a:b:n'), s in collisions per particle
    for free cooling, t in initial mean free times with a drive; state, friction, schedule: the
    drive (:func:`sonine.dsmc.transient.evolve`); backend: None keeps an existing store's, else
    "fast"; threads_per_task: with "parallel", the threads T of each task (None: 1; the pool then runs
    cores // T workers unless told).  Where the tasks run and how the store is kept: as
    :func:`sonine.sweep.run_sweep`.

    Task (eps, initial, r) draws from its own SeedSequence (:mod:`sonine.sweep.tasks`), so the
    stored series do not depend on the lists' order, on the worker count or on resuming.
    Returns the sweep's summary dict with ``kind`` "transient", ``initial`` (the labels), ``times``.
    """
    runner._start_pool_early(workers, executor, scheduler)
    if isinstance(times, str):
        times = parse_times(times)
    if backend is None:
        backend = stored_backend(store) or "fast"
    params = TransientParams(dim=dim, particles=particles, times=times, seed=seed, backend=backend,
                             state="hcs" if state is None else state, friction=friction, schedule=schedule)
    params.check_engine_limits()
    threads = runner.check_threads_per_task(threads_per_task, params)
    keys = normalize_eps(eps)
    initials = normalize_initials(initial)
    from sonine.dsmc.initial import as_initial

    for identity in initials:
        init = as_initial(initial_label(identity))
        if hasattr(init, "check"):
            init.check(params.dim)
    replicas = check_count(replicas, "replicas")
    workers, store_path = runner.check_where(workers, executor, scheduler, store)
    if threads is not None and workers is None and executor is None and scheduler is None:
        workers = max(1, runner.default_workers() // threads)  # workers x threads <= cores

    def first(db, done_before):
        tasks = make_transient_tasks(keys, initials, replicas, params, done_before)
        if threads is not None:
            tasks = [dataclasses.replace(t, threads=threads) for t in tasks]
        if tasks:
            _prepare_steady(tasks, params, quiet)
        return {(k, i, r) for k in keys for i in initials for r in range(replicas)}, tasks, None

    summary, _ = runner.execute(store_path, params, keys, replicas, first, workers=workers, executor=executor,
                                scheduler=scheduler, quiet=quiet, simulate=_evolve, threads=threads)
    summary.update(kind="transient", initial=[initial_label(i) for i in initials], times=list(params.times),
                   axis=params.axis)
    return summary
