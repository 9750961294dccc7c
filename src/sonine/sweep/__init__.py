"""Many DSMC runs: task identity and seeds, the SQLite results store, execution, aggregation.

    run_sweep(eps, dim, particles, collisions_per_particle, replicas, seed, store,
              workers=None, executor=None, scheduler=None, warmup_cpp=None, quiet=False) -> dict
    run_transient_sweep(eps, initial, times, replicas, dim, particles, seed, store, ...) -> dict
    run_rough_sweep(eps, roughness, replicas, dim, particles, seed, store, inertia=None, ...) -> dict
    open_store(path, mode="r") -> Store   # .params .aggregate() .histograms(eps) .rows()

Modules: :mod:`~sonine.sweep.tasks` (task identity, seeds, parameters), :mod:`~sonine.sweep.layout`
and :mod:`~sonine.sweep.store` (the SQLite file), :mod:`~sonine.sweep.runner` (execution),
:mod:`~sonine.sweep.adaptive` (targets and rounds), :mod:`~sonine.sweep.aggregate` (replicas
combined per eps), :mod:`~sonine.sweep.export` and :mod:`~sonine.sweep.dataframe` (tables),
:mod:`~sonine.sweep.transient` (sweeps in time: one replica of a transient per task),
:mod:`~sonine.sweep.rough` (the cooling state of rough particles per (eps, roughness, replica)).
"""

from sonine.sweep.aggregate import P_INCONSISTENT, aggregate_rows, combine_replicas
from sonine.sweep.rough import RoughParams, RoughTask
from sonine.sweep.rough_run import run_rough_sweep
from sonine.sweep.runner import SweepTaskError, default_workers, run_sweep, run_task
from sonine.sweep.store import (
    NotAStoreError,
    Store,
    StoreDamagedError,
    StoreError,
    StoreLockedError,
    StoreMismatchError,
    StoreRetiredError,
    open_store,
)
from sonine.sweep.tasks import SweepParams, Task, TransientParams, TransientTask, eps_key, make_tasks, task_seed
from sonine.sweep.transient_run import run_transient_sweep

__all__ = [
    "run_sweep",
    "run_transient_sweep",
    "run_rough_sweep",
    "RoughParams",
    "RoughTask",
    "TransientParams",
    "TransientTask",
    "run_task",
    "open_store",
    "Store",
    "StoreError",
    "NotAStoreError",
    "StoreDamagedError",
    "StoreLockedError",
    "StoreMismatchError",
    "StoreRetiredError",
    "SweepTaskError",
    "SweepParams",
    "Task",
    "eps_key",
    "make_tasks",
    "task_seed",
    "aggregate_rows",
    "combine_replicas",
    "P_INCONSISTENT",
    "default_workers",
]
