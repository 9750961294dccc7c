"""A results store as a pandas DataFrame: ``sonine.load(store)`` for notebooks.

pandas is imported here only, so ``import sonine`` and the command line do not pay for it.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["load", "task_records"]

# Per-task arrays indexed by k = 0..K that become one column per k >= 2.
_PER_K = {"coefficients": "a{k}", "coefficient_errors": "a{k}_err", "tau_int": "tau_a{k}",
          "moments": "moment_c{twok}"}


def _scalar(value):
    if isinstance(value, np.generic):
        return value.item()
    return value


def task_records(rows) -> list[dict]:
    """One flat dict per stored task (:meth:`Store.rows`): its scalar fields, and a_k,
    a_k_err (batch means), tau_a{k} (cpp) and moment_c{2k} = <c^{2k}> for k >= 2.

    The velocity histograms and per-batch moments are left out (``Store.histograms`` has them).
    """
    records = []
    for row in rows:
        rec: dict = {"eps": row["eps"], "replica": row["replica"]}
        for key, value in row.items():
            if key in rec or key in _PER_K:
                continue
            if key == "seed":
                rec[key] = str(list(value)) if isinstance(value, (list, tuple)) else value
            elif value is None or isinstance(value, (bool, int, float, str, np.generic)):
                rec[key] = _scalar(value)
        for key, pattern in _PER_K.items():
            values = row.get(key)
            if values is None:
                continue
            for k in range(2, len(values)):
                x = float(values[k])
                rec[pattern.format(k=k, twok=2 * k)] = x if math.isfinite(x) else math.nan
        records.append(rec)
    return records


def load(store, tasks: bool = False):
    """Read a results store into a :class:`pandas.DataFrame`.

    Parameters
    ----------
    store : str or pathlib.Path
        A store written by ``sonine sweep`` / :func:`sonine.run_sweep` (opened
        read-only, so it is safe while a sweep is still writing it).
    tasks : bool
        ``False`` (default): the aggregated table, one row per eps (and per
        state, where the store has several), with exactly the columns of
        ``sonine export`` (a{k} the replica mean, a{k}_err its standard error,
        chi^2 of the replicas, ...; :mod:`sonine.sweep.aggregate`).
        ``True``: one row per finished task (eps, replica), see :func:`task_records`.

    Returns
    -------
    pandas.DataFrame
        Empty (with the table's leading columns) when no task has finished yet.
        Missing values (e.g. chi^2 with one replica) are NaN.

    Raises
    ------
    sonine.sweep.StoreError
        If the file does not exist or is not a sonine store.
    """
    import pandas as pd

    from sonine.sweep.export import table_columns
    from sonine.sweep.store import open_store

    with open_store(store, mode="r") as db:
        if tasks:
            records = task_records(db.rows())
            return pd.DataFrame.from_records(records) if records else pd.DataFrame(columns=["eps", "replica"])
        table = db.aggregate()
    return pd.DataFrame.from_records(table, columns=table_columns(table))
