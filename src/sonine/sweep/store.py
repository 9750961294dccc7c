"""The crash-safe results store of a sweep: one SQLite file (standard library).

The file's tables and metadata are described in :mod:`sonine.sweep.layout`.

Safety:

* each finished task is one transaction (WAL, ``synchronous=FULL``), so a
  sweep killed at any moment (kill -9 included) loses only running tasks;
* a new store is built under a temporary name and renamed into place, so a
  crash while creating it leaves no half-made store behind;
* one writer at a time: an exclusive ``flock`` on ``<store>.lock``, which the
  kernel releases when the holder dies, so a killed sweep leaves no stale lock;
* a file is checked before anything is written: a file that is not an SQLite
  database, an SQLite file of another application, a damaged store, a store
  of other physics parameters, or (for a sweep) a store of a retired backend
  raises a :class:`StoreError` and is left as it was, byte for byte.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import sqlite3
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import quote

import numpy as np

from sonine._validate import ParameterError
from sonine._version import __version__
from sonine.sweep.layout import (
    APPLICATION_ID,
    KMAX_COLUMNS,
    RESULT_SCHEMA,
    SCHEMA_VERSION,
    NotAStoreError,
    StoreDamagedError,
    StoreError,
    StoreLockedError,
    StoreMismatchError,
    StoreRetiredError,
    build,
    check_header,
    read_meta,
    store_kind,
    utc_now,
)
from sonine.sweep.rough import RoughParams, RoughTask
from sonine.sweep.tasks import (
    RETIRED_BACKENDS, SweepParams, Task, TransientParams, TransientTask, eps_from_key, eps_key, runnable_backends,
)

try:  # POSIX only; the lock needs flock
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None

# The layout's public names (the errors, APPLICATION_ID, SCHEMA_VERSION, RESULT_SCHEMA, utc_now) are
# importable from here as well.
__all__ = ["Store", "open_store", "stored_backend"]


# ---------------------------------------------------------------- file checks


def _connect(path: Path, readonly: bool) -> sqlite3.Connection:
    """A connection; a reader's cannot change data.

    A reader normally uses a read-write connection made ``query_only``: the
    last connection to close then removes the -wal and -shm files as usual,
    instead of leaving them beside the store.  If a -wal file is already there
    (a writer is running, or one was killed), the reader opens with ``mode=ro``,
    so that closing it never checkpoints that journal into the main file.
    """
    try:
        if readonly and Path(str(path) + "-wal").exists():
            uri = "file:" + quote(str(path.resolve()), safe="/") + "?mode=ro"
            conn = sqlite3.connect(uri, uri=True, isolation_level=None, timeout=30.0)
        else:
            conn = sqlite3.connect(str(path), isolation_level=None, timeout=30.0)
    except sqlite3.OperationalError as err:
        raise StoreError(f"cannot open store {path}: {err}") from None
    if readonly:
        conn.execute("PRAGMA query_only=1")
    return conn


def _open_checked(path: Path, readonly: bool) -> tuple[sqlite3.Connection, dict]:
    """Open an existing store and check it; raise a StoreError (file untouched) if it is unusable."""
    check_header(path)
    conn = None
    try:
        conn = _connect(path, readonly)
        check = conn.execute("PRAGMA quick_check").fetchall()
        if check != [("ok",)]:
            first = str(check[0][0]).splitlines()[0] if check else "unknown"
            raise StoreDamagedError(f"store {path} is damaged (sqlite quick_check: {first}); it was not modified")
        meta = read_meta(conn, path)
        columns = {row[1] for row in conn.execute("PRAGMA table_info(tasks)")}
        if not {"eps_key", "replica", "result"} <= columns:
            raise StoreDamagedError(f"store {path} is damaged (its tasks table is missing); it was not modified")
    except StoreError:
        if conn is not None:
            conn.close()
        raise
    except sqlite3.DatabaseError as err:
        if conn is not None:
            conn.close()
        message = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise StoreDamagedError(f"store {path} is damaged (sqlite: {message}); it was not modified") from None
    return conn, meta


# ---------------------------------------------------------------- the lock


class _WriterLock:
    """An exclusive, non-blocking ``flock`` on ``<store>.lock`` holding 'pid host utc'.

    The kernel drops the lock when the holder exits or is killed, so there is
    no stale lock to clean up.  The lock file itself is left in place (removing
    it would race with a process that has just opened it).
    """

    def __init__(self, store_path: Path):
        self.store_path = store_path
        real = store_path.resolve()  # one lock file for every path (symlink) to the store
        self.path = real.with_name(real.name + ".lock")
        self.fd: int | None = None

    def acquire(self) -> None:
        if fcntl is None:  # pragma: no cover - Windows
            raise StoreError("the store's writer lock needs a POSIX system (fcntl.flock)")
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as err:
            raise StoreError(f"cannot create the lock file {self.path}: {err.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 200, 0).decode("utf-8", "replace").split()
            os.close(fd)
            who = f"pid {holder[0]} on {holder[1]}, since {holder[2]}" if len(holder) >= 3 else "another process"
            raise StoreLockedError(
                f"store {self.store_path} is in use by another sweep ({who}); "
                "wait for it to finish or stop it"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()} {socket.gethostname()} {utc_now()}\n".encode(), 0)
        self.fd = fd

    def release(self) -> None:
        if self.fd is not None:
            try:
                os.ftruncate(self.fd, 0)
                fcntl.flock(self.fd, fcntl.LOCK_UN)
            finally:
                os.close(self.fd)
                self.fd = None


# ---------------------------------------------------------------- the store


def _decode_result(text: str) -> dict:
    """The stored result JSON with its arrays as numpy arrays."""
    data = json.loads(text)
    for name in ("moments", "coefficients", "coefficient_errors", "batch_moments", "tau_int", "histogram_edges"):
        if data.get(name) is not None:
            data[name] = np.asarray(data[name], dtype=float)
    for name in ("histogram_counts", "histogram_overflow"):
        if isinstance(data.get(name), list):
            data[name] = np.asarray(data[name], dtype=np.int64)
    return data


class Store:
    """An open sonine store.  Use :func:`open_store`; close it (or use ``with``).

    Read API (for reports): :attr:`params`, :attr:`meta`, :meth:`rows`,
    :meth:`aggregate`, :meth:`histograms`, :meth:`histogram_overflow`, :meth:`eps_values`, :meth:`done`,
    :meth:`result_texts`.  Writing (:meth:`add`) needs mode ``"a"``, which holds
    the writer lock.  A transient store (:attr:`transient`) names its tasks (eps_key, initial,
    replica) in :meth:`done` and :meth:`result_texts`, and its :meth:`rows` and :meth:`aggregate`
    are those of :mod:`sonine.sweep.transient`; a rough store's (:attr:`kind` "rough") are
    (eps_key, roughness_key, replica) and those of :mod:`sonine.sweep.rough`.
    """

    def __init__(self, path: Path, conn: sqlite3.Connection, meta: dict, lock: _WriterLock | None):
        self.path = path
        self._conn = conn
        self.meta = meta
        self._lock = lock

    # -- life cycle
    @property
    def writable(self) -> bool:
        return self._lock is not None

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass

    def _db(self) -> sqlite3.Connection:
        if self._conn is None:
            raise StoreError(f"store {self.path} is closed")
        return self._conn

    # -- metadata
    @property
    def params(self) -> dict:
        """The sweep's physics parameters (dim, particles, collisions_per_particle, seed, warmup_cpp, ...)."""
        return dict(self.meta["params"])

    @property
    def result_schema(self) -> int:
        """The version of the stored ``result`` JSON (:data:`sonine.sweep.layout.RESULT_SCHEMA`; 1 where unrecorded)."""
        return int(self.meta.get("result_schema", 1))

    @property
    def kind(self) -> str:
        """The store's kind: "stationary" (cooling or driven state), "transient" or "rough"."""
        return store_kind(self.meta["params"])

    @property
    def transient(self) -> bool:
        """Whether this is a transient store (``sonine sweep --evolve``)."""
        return self.kind == "transient"

    @property
    def sweep_params(self) -> SweepParams | TransientParams | RoughParams:
        return _PARAMS[self.kind].from_dict(self.meta["params"])

    def _key_columns(self) -> str:
        return _KEY_COLUMNS[self.kind]

    def _columns(self) -> set[str]:
        return {row[1] for row in self._db().execute("PRAGMA table_info(tasks)")}

    # -- reading
    def __len__(self) -> int:
        return self._db().execute("SELECT COUNT(*) FROM tasks").fetchone()[0]

    def done(self) -> set[tuple]:
        """The finished tasks as {(eps_key, replica)} ({(eps_key, initial, replica)} in a transient store,
        {(eps_key, roughness_key, replica)} in a rough one)."""
        return set(self._db().execute(f"SELECT {self._key_columns()} FROM tasks").fetchall())

    def eps_values(self) -> list[float]:
        """The eps values with at least one finished task, sorted."""
        keys = self._db().execute("SELECT DISTINCT eps_key FROM tasks ORDER BY eps_key").fetchall()
        return [eps_from_key(k) for (k,) in keys]

    def result_texts(self) -> dict[tuple, str]:
        """{(eps_key, replica): stored result JSON}: the bit-exact content of a store (keyed as :meth:`done`)."""
        rows = self._db().execute(f"SELECT {self._key_columns()}, result FROM tasks").fetchall()
        return {tuple(row[:-1]): row[-1] for row in rows}

    def rows(self, eps=None) -> Iterator[dict]:
        """The stored task results (sorted by eps, then replica), optionally one eps only.

        Each dict holds the row's columns (eps, replica, seed, version,
        finished_utc, host, wall_seconds, collisions_per_second, ...) and the
        engine's result fields (moments, coefficients, coefficient_errors,
        batch_moments, tau_int, histogram_edges, histogram_counts, samples,
        accepted_collisions, ...) with arrays as numpy arrays, and ``threads`` where the store records
        it (the parallel backend).  A transient store's: :func:`sonine.sweep.transient.transient_rows`;
        a rough store's: :func:`sonine.sweep.rough.rough_rows`.
        """
        if self.kind != "stationary":
            from sonine.sweep.rough import rough_rows
            from sonine.sweep.transient import transient_rows

            reader = transient_rows if self.transient else rough_rows
            yield from reader(self._db(), None if eps is None else eps_key(eps))
            return
        threads = ", threads" if "threads" in self._columns() else ", NULL"
        query = (
            "SELECT eps_key, replica, seed, version, finished_utc, host, wall_seconds, "
            f"collisions_per_second, result_sha256{threads}, result FROM tasks"
        )
        args: tuple = ()
        if eps is not None:
            query += " WHERE eps_key = ?"
            args = (eps_key(eps),)
        query += " ORDER BY eps_key, replica"
        for key, replica, seed, version, finished, host, wall, rate, digest, nthreads, text in self._db().execute(
                query, args):
            row = _decode_result(text)
            row.update(
                eps=eps_from_key(key),
                eps_key=key,
                replica=replica,
                seed=json.loads(seed),
                version=version,
                finished_utc=finished,
                host=host,
                wall_seconds=wall,
                collisions_per_second=rate,
                result_sha256=digest,
            )
            if nthreads is not None:
                row["threads"] = nthreads
            yield row

    def aggregate(self) -> list[dict]:
        """One dict per eps (sorted): replicas combined into a_k +- error; see :mod:`sonine.sweep.aggregate`."""
        if self.transient:  # one row per (eps, initial, time)
            from sonine.sweep.transient import aggregate_transient

            return aggregate_transient(self.rows(), self.params)
        if self.kind == "rough":  # one row per (eps, roughness)
            from sonine.sweep.rough import aggregate_rough

            return aggregate_rough(self.rows(), self.params)
        from sonine.sweep.aggregate import aggregate_rows

        return aggregate_rows(self.rows(), self.params)

    def histograms(self, eps) -> tuple[np.ndarray, np.ndarray]:
        """(edges, counts) of the velocity histograms of all replicas at ``eps``.

        ``edges`` has shape (nbins + 1,); ``counts`` is int64 of shape
        (replicas, nbins), one row per replica in replica order.  The binning
        (variable and units) is the engine's: see SimulationResult.
        """
        if self.transient:
            raise StoreError(f"store {self.path} is a transient store: it holds time series, no velocity histograms")
        if self.kind == "rough":
            raise StoreError(f"store {self.path} is a rough store: it holds cooling-state values, no velocity "
                             "histograms")
        rows = list(self.rows(eps))
        if not rows:
            raise StoreError(f"store {self.path} has no finished task at eps={float(eps):g}")
        edges = rows[0].get("histogram_edges")
        if edges is None or rows[0].get("histogram_counts") is None:
            raise StoreError(f"store {self.path} holds no velocity histograms (the runs recorded none)")
        for row in rows[1:]:
            if not np.array_equal(row["histogram_edges"], edges):
                raise StoreError(f"store {self.path}: the histogram bins differ between replicas at eps={float(eps):g}")
        counts = np.stack([np.asarray(row["histogram_counts"], dtype=np.int64) for row in rows])
        return np.asarray(edges, dtype=float), counts

    def histogram_overflow(self, eps) -> np.ndarray:
        """Counts beyond the last histogram edge, int64 of shape (replicas,), replica order."""
        rows = list(self.rows(eps))
        if not rows:
            raise StoreError(f"store {self.path} has no finished task at eps={float(eps):g}")
        return np.array([int(row.get("histogram_overflow") or 0) for row in rows], dtype=np.int64)

    # -- writing
    def add(self, task: Task, outcome: dict) -> None:
        """Commit one finished task (one transaction).  ``outcome`` comes from ``runner.run_task``."""
        if not self.writable:
            raise StoreError(f"store {self.path} is open read-only")
        p = task.params
        res = outcome["summary"]
        text = outcome["result"]
        if isinstance(task, TransientTask):
            self._insert(task, {
                "eps_key": task.eps_key, "initial": task.initial, "replica": task.replica, "eps": task.eps,
                "seed": json.dumps(task.seed_entropy), "result": text,
                "result_sha256": hashlib.sha256(text.encode()).hexdigest(), "version": outcome["version"],
                "finished_utc": utc_now(), "host": outcome.get("host"), "wall_seconds": outcome.get("wall_seconds")})
            return
        if isinstance(task, RoughTask):
            self._insert(task, {
                "eps_key": task.eps_key, "roughness_key": task.roughness_key, "replica": task.replica, "eps": task.eps,
                "roughness": task.roughness, "seed": json.dumps(task.seed_entropy), "result": text,
                **{k: res.get(k) for k in ("theta", "theta_err", "a20", "a20_err", "a02", "a02_err", "a11", "a11_err")},
                "result_sha256": hashlib.sha256(text.encode()).hexdigest(), "version": outcome["version"],
                "finished_utc": utc_now(), "host": outcome.get("host"), "wall_seconds": outcome.get("wall_seconds")})
            return
        values = {
            "eps_key": task.eps_key,
            "replica": task.replica,
            "eps": task.eps,
            "seed": json.dumps(task.seed_entropy),
            "dim": p.dim,
            "particles": p.particles,
            "collisions_per_particle": p.collisions_per_particle,
            "warmup_cpp": res.get("warmup_cpp"),
            "sample_interval_cpp": p.sample_interval_cpp,
            "backend": p.backend,
            "samples": int(res["samples"]),
            "accepted_collisions": int(res["accepted_collisions"]),
            "rejected_pairs": int(res["rejected_pairs"]),
            "majorant_exceedances": int(res["majorant_exceedances"]),
            "result": text,
            "result_sha256": hashlib.sha256(text.encode()).hexdigest(),
            "version": outcome["version"],
            "finished_utc": utc_now(),
            "host": outcome.get("host"),
            "wall_seconds": outcome.get("wall_seconds"),
            "collisions_per_second": outcome.get("collisions_per_second"),
        }
        for k in KMAX_COLUMNS:
            values[f"a{k}"] = res.get(f"a{k}")
            values[f"a{k}_err"] = res.get(f"a{k}_err")
        if res.get("threads") is not None and "threads" in self._columns():
            values["threads"] = int(res["threads"])
        self._insert(task, values)

    def _insert(self, task, values: dict) -> None:
        """One row into ``tasks``, in its own transaction."""
        names = ", ".join(values)
        marks = ", ".join("?" for _ in values)
        db = self._db()
        try:
            db.execute("BEGIN IMMEDIATE")
            try:
                db.execute(f"INSERT INTO tasks ({names}) VALUES ({marks})", tuple(values.values()))
                db.execute("COMMIT")
            except BaseException:
                if db.in_transaction:
                    db.execute("ROLLBACK")
                raise
        except sqlite3.Error as err:
            what = f"{task.eps:g}/{task.label}/{task.replica}" if isinstance(task, (TransientTask, RoughTask)) else \
                f"{task.eps:g}/{task.replica}"
            raise StoreError(f"cannot write task {what} to store {self.path}: {err}") from None

    def begin_invocation(self, eps_keys, replicas: int, workers: str) -> int:
        db = self._db()
        db.execute("BEGIN IMMEDIATE")
        cur = db.execute(
            "INSERT INTO invocations (started_utc, host, pid, version, eps, replicas, workers, tasks_run, status) "
            "VALUES (?, ?, ?, ?, ?, ?, ?, 0, 'running')",
            (utc_now(), socket.gethostname(), os.getpid(), __version__,
             json.dumps([eps_from_key(k) for k in eps_keys]), replicas, workers),
        )
        db.execute("COMMIT")
        return cur.lastrowid

    def end_invocation(self, invocation: int, tasks_run: int, status: str) -> None:
        db = self._db()
        db.execute("BEGIN IMMEDIATE")
        db.execute(
            "UPDATE invocations SET finished_utc = ?, tasks_run = ?, status = ? WHERE id = ?",
            (utc_now(), tasks_run, status, invocation),
        )
        db.execute("COMMIT")


#: The parameters, the task key columns and the description of each store kind.
_PARAMS = {"stationary": SweepParams, "transient": TransientParams, "rough": RoughParams}
_KEY_COLUMNS = {"stationary": "eps_key, replica", "transient": "eps_key, initial, replica",
                "rough": "eps_key, roughness_key, replica"}
_KIND_TEXT = {"stationary": "a stationary sweep", "transient": "a transient sweep (sonine sweep --evolve)",
              "rough": "a rough-particle sweep (sonine sweep --model rough)"}


def _create(path: Path, params: SweepParams) -> None:
    """Build a new store under a temporary name, then move it into place."""
    tmp = path.with_name(f".{path.name}.creating-{os.getpid()}")
    try:
        build(tmp, params)
    except (sqlite3.Error, OSError) as err:
        for leftover in (tmp, Path(str(tmp) + "-wal"), Path(str(tmp) + "-shm")):
            if leftover.exists():
                leftover.unlink()
        raise StoreError(f"cannot create store {path}: {getattr(err, 'strerror', None) or err}") from None
    try:
        try:
            os.link(tmp, path)
        except FileExistsError:
            raise StoreError(f"store {path} appeared while it was being created; run the sweep again") from None
        except OSError:  # a file system without hard links
            if path.exists():
                raise StoreError(f"store {path} appeared while it was being created; run the sweep again") from None
            os.rename(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _check_params(path: Path, stored: dict, wanted: SweepParams) -> None:
    """Refuse to add ``wanted``'s tasks to a store of other parameters, or of a retired backend."""
    last = RETIRED_BACKENDS.get(stored.get("backend"))
    if last is not None:
        raise StoreRetiredError(
            f"store {path} was made with the {stored['backend']} backend, which this sonine {__version__} "
            f"no longer runs; sonine {last} is the last release that can resume it (this one reads, exports "
            "and reports it)"
        )
    have, asked = store_kind(stored), store_kind(wanted)
    if have != asked:
        raise StoreMismatchError(f"store {path} holds {_KIND_TEXT[have]}, not {_KIND_TEXT[asked]}; use another store")
    want = wanted.to_dict()
    # an hcs sweep's params have no state keys: a driven store's state must still be compared
    for key, default in (("state", "hcs"), ("friction", None)):
        if key in stored and key not in want:
            want[key] = default
    diffs = [f"{key}: store {stored.get(key)!r}, asked {want[key]!r}" for key in want if stored.get(key) != want[key]]
    if "noise_stream" in want and "noise_stream" not in stored:
        raise StoreMismatchError(
            f"store {path} holds a driven sweep made by an earlier noise kernel, whose random stream this "
            "version cannot continue; export it (sonine export) and start a new store"
        )
    if diffs:
        raise StoreMismatchError(
            f"store {path} holds a sweep with other parameters ({'; '.join(diffs)}); "
            "use another store or the store's parameters"
        )


def stored_backend(path) -> str | None:
    """The collision backend recorded in the store at ``path``; None if there is no file there
    (a store that cannot be read raises its :class:`StoreError`, as :func:`open_store` does)."""
    if not isinstance(path, (str, os.PathLike)) or not Path(path).exists():
        return None
    with open_store(path, mode="r") as db:
        return db.sweep_params.backend


def open_store(path, mode: str = "r", params: SweepParams | None = None) -> Store:
    """Open a sonine store.

    mode ``"r"``: read an existing store (no lock; safe while a sweep writes it).
    mode ``"a"``: open for a sweep with ``params``: create the store if it does
    not exist, otherwise check that it is a sonine store made with the same
    parameters; take the writer lock.  Any problem raises a :class:`StoreError`
    with a one-line message and leaves the file as it was.
    """
    path = Path(path)
    if mode == "r":
        if not path.exists():
            raise StoreError(f"store {path} does not exist")
        conn, meta = _open_checked(path, readonly=True)
        return Store(path, conn, meta, None)
    if mode != "a":
        raise ValueError(f"mode must be 'r' or 'a', got {mode!r}")
    if not isinstance(params, tuple(_PARAMS.values())):
        raise TypeError("open_store(mode='a') needs params=SweepParams(...), TransientParams(...) or RoughParams(...)")
    if not path.parent.is_dir():
        raise StoreError(f"the directory of store {path} does not exist")
    if path.exists() or path.is_symlink():  # check before writing anything, even the lock file
        conn, meta = _open_checked(path, readonly=True)
        conn.close()
        _check_params(path, meta["params"], params)
    elif params.backend in RETIRED_BACKENDS:
        raise ParameterError(f"backend must be one of {', '.join(runnable_backends())}, got {params.backend!r}")
    lock = _WriterLock(path)
    lock.acquire()
    try:
        if not path.exists():
            _create(path, params)
        conn, meta = _open_checked(path, readonly=False)
        try:
            _check_params(path, meta["params"], params)
            conn.execute("PRAGMA synchronous=FULL")
            mode_now = conn.execute("PRAGMA journal_mode").fetchone()[0]
            if mode_now.lower() != "wal":
                raise StoreDamagedError(f"store {path} is not in WAL mode ({mode_now}); it was not modified")
        except BaseException:
            conn.close()
            raise
    except BaseException:
        lock.release()
        raise
    return Store(path, conn, meta, lock)
