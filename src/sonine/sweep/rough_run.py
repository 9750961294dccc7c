"""Run (or resume) a rough-particle sweep through the runner and the store (tasks and tables: :mod:`sonine.sweep.rough`)."""

from __future__ import annotations

import dataclasses

from sonine.sweep import runner
from sonine.sweep.store import stored_backend
from sonine.sweep.rough import DEFAULT_S_FROM, RoughParams, default_s_end, make_rough_tasks, normalize_roughness
from sonine.sweep.tasks import check_count, eps_from_key, normalize_eps

__all__ = ["run_rough_sweep"]


def run_rough_sweep(eps, roughness, replicas: int = 1, dim: int = 3, particles: int = 10_000, seed=1, store=None, *,
                    inertia=None, s_from: float = DEFAULT_S_FROM, s_end: float | None = None,
                    sample_interval: float = 1.0, backend: str | None = None, threads_per_task: int | None = None,
                    workers: int | None = None, executor=None, scheduler: str | None = None, quiet: bool = False,
                    _evolve=None) -> dict:
    """Run (or resume) a rough sweep: the cooling state of rough particles per (eps, roughness, replica).

    eps: normal restitution values in (0, 1], multiples of 1e-6 (as :func:`sonine.sweep.run_sweep`);
    roughness: tangential restitution values beta in (-1, 1] (a list, a number, or text as for
    ``--roughness``: '0,0.5' or '-0.5:1:0.5'); inertia: kappa = 4I/(m sigma^2) > 0 (None: the uniform
    sphere's 2/5 or disk's 1/2); s_from, s_end: the averaging window's start and the run's end in
    collisions per particle (s_from at least 3 relaxation times of theta at every point, else a
    ParameterError names the s_from needed; s_end None: :func:`sonine.sweep.rough.default_s_end`); sample_interval:
    collisions per particle between samples; backend: "fast" or "parallel" (None: the store's own, else
    fast), threads_per_task: the parallel backend's threads T of each task (None: 1; the pool then
    runs cores // T workers unless told), as :func:`sonine.sweep.run_sweep`.  Each task is one replica of the protocol of
    :mod:`sonine.sweep.rough` with its own seed, so the stored values do not depend on the lists' order,
    on the worker count or on resuming.  Where the tasks run and how the store is kept: as
    :func:`sonine.sweep.run_sweep`.

    Returns the sweep's summary dict with ``kind`` "rough" and ``roughness`` (the values).
    """
    runner._start_pool_early(workers, executor, scheduler)
    if backend is None:
        backend = stored_backend(store) or "fast"
    params = RoughParams(dim=dim, particles=particles, seed=seed, inertia=inertia, s_from=s_from,
                         s_end=default_s_end(s_from) if s_end is None else s_end, sample_interval=sample_interval,
                         backend=backend)
    params.check_engine_limits()
    threads = runner.check_threads_per_task(threads_per_task, params)
    keys = normalize_eps(eps)
    betas = normalize_roughness(roughness)
    params.check_relaxation(keys, betas)
    replicas = check_count(replicas, "replicas")
    workers, store_path = runner.check_where(workers, executor, scheduler, store)
    if threads is not None and workers is None and executor is None and scheduler is None:
        workers = max(1, runner.default_workers() // threads)  # workers x threads <= cores

    def first(db, done_before):
        tasks = make_rough_tasks(keys, betas, replicas, params, done_before)
        if threads is not None:
            tasks = [dataclasses.replace(t, threads=threads) for t in tasks]
        return {(k, b, r) for k in keys for b in betas for r in range(replicas)}, tasks, None

    summary, _ = runner.execute(store_path, params, keys, replicas, first, workers=workers, executor=executor,
                                scheduler=scheduler, quiet=quiet, simulate=_evolve, threads=threads)
    summary.update(kind="rough", roughness=[eps_from_key(b) + 0.0 for b in betas], inertia=params.inertia,
                   s_from=params.s_from, s_end=params.s_end)
    return summary
