r"""Transient sweep tasks and tables: one replica of :func:`sonine.dsmc.transient.evolve` per (eps, initial state, replica).

The sweep itself, ``run_transient_sweep(eps, initial, times, replicas, dim, particles, seed, store, ...)``,
is in :mod:`sonine.sweep.transient_run` (it drives the runner, which runs the tasks of this
module; the store reads its tables through this module).  A transient sweep runs through the same runner, store, lock and progress bar as a stationary
one (:func:`sonine.sweep.runner.execute`); its parameters are
:class:`~sonine.sweep.tasks.TransientParams` and its tasks
:class:`~sonine.sweep.tasks.TransientTask` (identity and seeds: :mod:`sonine.sweep.tasks`).
Each task stores the whole time series of its replica (every name of ``EvolveResult.values``
at every time, and a schedule's switch times), so the replicas combine afterwards:

* :func:`aggregate_transient`: one row per (eps, initial, time) with the mean over the R
  replicas of T, lnT, s or t (the other axis; the sampled one is exact), a2..a6,
  collision_frequency and energy_loss, each with its standard error std(ddof=1)/sqrt(R)
  (NaN for R = 1);
* :func:`transient_covariances`: per (eps, initial) the covariance across times of the mean of
  lnT and a2..a6, the replicas' sample covariance / R (its diagonal the squared errors).
"""

from __future__ import annotations

import json
import math
import socket
from collections.abc import Iterator

import numpy as np

from sonine._json import jsonable
from sonine._version import __version__
from sonine.sweep.tasks import TransientTask, initial_label

__all__ = ["SERIES", "COVARIANCE_NAMES", "run_transient_task", "outcome_from_evolve", "transient_rows",
           "aggregate_transient", "transient_covariances", "export_transient"]

#: The series of a transient table, after the time axes.
SERIES = ("T", "lnT", "a2", "a3", "a4", "a5", "a6", "collision_frequency", "energy_loss")
#: The series whose covariance across times the export carries.
COVARIANCE_NAMES = ("lnT", "a2", "a3", "a4", "a5", "a6")


def outcome_from_evolve(task: TransientTask, result) -> dict:
    """What a worker sends back for one transient task: the canonical result text and its timing.

    The text is ``json.dumps`` (sorted keys, floats by ``repr``, exact) of the replica's series
    ``values`` {name: [value at each time]}, the times asked, the axis, the initial state as run,
    the drive (without the replicas' switch-time summary), the switch times and the task's entropy.
    """
    switches = result.extra.get("switch_times")
    data = {"eps": result.restitution, "dim": result.dim, "particles": result.particles, "backend": result.backend,
            "axis": result.axis, "times": list(task.params.times), "initial": result.initial,
            "drive": {k: v for k, v in result.drive.items() if k != "switch_times"},
            "values": {name: np.asarray(x)[0].tolist() for name, x in sorted(result.values.items())},
            "switch_times": None if switches is None else np.asarray(switches)[0].tolist(),
            "seed": task.seed_entropy}
    text = json.dumps(jsonable(data), sort_keys=True, separators=(",", ":"), allow_nan=True)
    s_end = float(np.asarray(result.values["s"])[0, -1])
    return {"result": text, "summary": {"accepted_collisions": int(round(s_end * result.particles / 2))},
            "wall_seconds": result.wall_seconds, "collisions_per_second": None, "version": __version__,
            "host": socket.gethostname()}


def run_transient_task(task: TransientTask, evolve=None) -> dict:
    """Run one transient task (in a worker): ``evolve(eps, dim, particles, times, replicas=1,
    seed=task.seed_sequence(), initial, backend, state, friction, schedule)``; ``evolve`` replaces
    :func:`sonine.dsmc.transient.evolve` (a test hook)."""
    if evolve is None:
        from sonine.dsmc.transient import evolve
    p = task.params
    result = evolve(task.eps, p.dim, p.particles, np.asarray(p.times), replicas=1, seed=task.seed_sequence(),
                    initial=task.label, backend=p.backend, state=p.state, friction=p.friction, schedule=p.schedule,
                    **({} if task.threads is None else {"threads": task.threads}))
    return outcome_from_evolve(task, result)


def transient_rows(conn, key: int | None = None) -> Iterator[dict]:
    """The stored tasks of a transient store (sorted by eps, initial, replica), optionally one eps key.

    Each dict: eps, eps_key, initial (the ``--initial`` text), initial_identity, replica, seed,
    version, finished_utc, host, wall_seconds, result_sha256 and the result's fields (``values``
    as numpy arrays, ``initial_key`` the initial state as run).
    """
    query = ("SELECT eps_key, initial, replica, eps, seed, version, finished_utc, host, wall_seconds, result_sha256, "
             "result FROM tasks" + ("" if key is None else " WHERE eps_key = ?") + " ORDER BY eps_key, initial, replica")
    found = conn.execute(query, () if key is None else (int(key),)).fetchall()
    for k, identity, replica, eps, seed, version, finished, host, wall, digest, text in found:
        data = json.loads(text)
        data["initial_key"] = data.pop("initial")
        data["values"] = {name: np.asarray(x, dtype=float) for name, x in data["values"].items()}
        if data.get("switch_times") is not None:
            data["switch_times"] = np.asarray(data["switch_times"], dtype=float)
        data.update(eps=eps, eps_key=k, initial=initial_label(identity), initial_identity=identity, replica=replica,
                    seed=json.loads(seed), version=version, finished_utc=finished, host=host, wall_seconds=wall,
                    result_sha256=digest)
        yield data


def grouped(rows) -> list[dict]:
    """The replicas of each (eps, initial), sorted by eps then initial: {eps, initial, axis, times (the
    sampled axis), replicas, values {name: (R, times)}, switch_times (R, switches) or None}."""
    groups: dict = {}
    for row in rows:
        groups.setdefault((row["eps_key"], row["initial"]), []).append(row)
    out = []
    for (_, label), members in sorted(groups.items()):
        first = members[0]
        values = {name: np.array([m["values"][name] for m in members]) for name in first["values"]}
        switches = None if first.get("switch_times") is None else np.array([m["switch_times"] for m in members])
        axis = first["axis"]
        out.append({"eps": first["eps"], "initial": label, "initial_key": first["initial_key"], "axis": axis,
                    "times": values[axis][0], "replicas": len(members), "values": values, "switch_times": switches,
                    "dim": first["dim"], "particles": first["particles"]})
    return out


def _mean_err(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r = x.shape[0]
    err = x.std(axis=0, ddof=1) / math.sqrt(r) if r > 1 else np.full(x.shape[1], np.nan)
    return x.mean(axis=0), err


def aggregate_transient(rows, params: dict) -> list[dict]:
    """One dict per (eps, initial, time): the replicas' mean and standard error of each series (module notes)."""
    table = []
    for g in grouped(rows):
        axis = g["axis"]
        other = "t" if axis == "s" else "s"
        stats = {name: _mean_err(g["values"][name]) for name in (other, *SERIES)}
        for i, x in enumerate(g["times"]):
            row = {"eps": g["eps"], "initial": g["initial"], "state": params.get("state", "hcs"),
                   "friction": params.get("friction"), "schedule": params.get("schedule"), "dim": g["dim"],
                   "particles": g["particles"], "axis": axis, axis: float(x)}
            for name, (mean, err) in stats.items():
                row[name], row[f"{name}_err"] = float(mean[i]), float(err[i])
            row["replicas"] = g["replicas"]
            table.append(row)
    return table


def transient_covariances(rows) -> list[dict]:
    """Per (eps, initial): the covariance across times of the mean of lnT and a2..a6 (times x times,
    nested lists; None for one replica), with the sampled times."""
    out = []
    for g in grouped(rows):
        entry = {"eps": g["eps"], "initial": g["initial"], "replicas": g["replicas"], "axis": g["axis"],
                 "times": g["times"].tolist()}
        for name in COVARIANCE_NAMES:
            x = g["values"][name]
            entry[name] = (None if x.shape[0] < 2 else
                           (np.atleast_2d(np.cov(x, rowvar=False, ddof=1)) / x.shape[0]).tolist())
        out.append(entry)
    return out


def export_transient(store) -> dict:
    """The ``sonine export --json`` object of an open transient store: params, rows, covariance_across_times."""
    rows = list(store.rows())
    return {"kind": "transient", "params": store.params, "rows": aggregate_transient(rows, store.params),
            "covariance_across_times": transient_covariances(rows)}
