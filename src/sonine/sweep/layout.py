"""The on-disk layout of a sonine store: its tables and metadata, the checks that recognise one, a new file.

Layout (schema version 1)::

    PRAGMA application_id = 0x534F4E49 ('SONI'), PRAGMA user_version = 1, WAL journal

    meta(key TEXT PRIMARY KEY, value TEXT)      -- JSON values:
        application    "sonine"
        schema_version 1                  (the tables below)
        result_schema  2                  (the content of ``result``; absent: 1)
        params         {"dim", "particles", "collisions_per_particle", "seed",
                        "warmup_cpp", "sample_interval_cpp", "backend"}
                       (+ "state", "friction", "noise_stream" for a driven state)
        created_utc, created_version

    tasks(eps_key, replica) PRIMARY KEY        -- one row per finished task
        eps, seed (JSON [root, eps_key, replica]), the physics parameters,
        samples, accepted_collisions, rejected_pairs, majorant_exceedances,
        a2..a6 and a2_err..a6_err (batch-means errors) for quick SQL looks,
        result         canonical JSON of SimulationResult.to_dict() without the
                       timings and the per-batch histograms: moments (11,),
                       coefficients a_0..a_10, coefficient_errors (batch means),
                       batch_moments (batches, 11), tau_int (11,), samples, batches,
                       histogram_edges, histogram_counts, histogram_overflow,
                       accepted_collisions, rejected_pairs, majorant_exceedances, ...
        result_sha256  sha256 of ``result``
        version, finished_utc, host, wall_seconds, collisions_per_second

    invocations(id) -- one row per sweep run: started_utc, finished_utc, host,
        pid, version, eps (JSON), replicas, workers (where it ran), tasks_run,
        status (running | complete | failed | interrupted; "running" after a kill)

A *transient* store (``sonine sweep --evolve``) has the same meta table, with ``params``
``{"kind": "transient", "dim", "particles", "times", "seed", "backend", "state", "friction",
"schedule"}`` and ``result_schema`` 3, and its own tasks table::

    tasks(eps_key, initial, replica) PRIMARY KEY  -- initial: the canonical JSON of the
        initial state's key (sonine.sweep.tasks.initial_identity)
        eps, seed (JSON, the task's entropy), result (canonical JSON: eps, dim, particles,
        backend, axis, times, initial (the key as run), drive, values {name: series of
        this replica at every time: s, t, T, lnT, a0..a10, collision_frequency,
        energy_loss}, switch_times), result_sha256, version, finished_utc, host,
        wall_seconds

A *rough-particle* store (``sonine sweep --model rough``) has ``params`` ``{"kind": "rough", "dim",
"particles", "seed", "inertia", "s_from", "s_end", "sample_interval", "backend", "theta0"}``,
``result_schema`` 4 and the tasks table::

    tasks(eps_key, roughness_key, replica) PRIMARY KEY  -- roughness_key = round(beta * 1e6)
        eps, roughness, seed (JSON, the task's entropy), theta, a20, a02, a11 and their _err
        (for quick SQL looks), result (canonical JSON: model, dim, particles, backend, theta0,
        s_from, s_end, sample_interval, times, series {name: every sample of the run},
        cooling_state {theta, a20, a02, a11, rate_tr, rate_rot, a2..a6 and each _err, samples}),
        result_sha256, version, finished_utc, host, wall_seconds

A stationary store of the ``parallel`` backend adds the column ``threads`` (the thread count each
task ran on: provenance, not identity; every thread count gives the same bits).

``result`` holds only what the same seed and parameters reproduce bit for bit
(floats are written with ``repr``, which round-trips float64 exactly), so two
stores made with any worker counts, at once or resumed, have equal ``result``
texts.  Timings and provenance live in their own columns.

Two versions are recorded.  ``schema_version`` (and ``PRAGMA user_version``) is that of the
tables; a store of another one is refused.  ``result_schema`` is that of the ``result`` JSON:
stores made by sonine 0.1.0 lack the key and hold schema 1, and schema 2 holds the same fields,
so both are read and resumed alike; the number is there so that a later change of the
result's fields is told from the file instead of guessed.  A store of a result schema newer
than :data:`RESULT_SCHEMA` is refused, except a transient store's :data:`TRANSIENT_RESULT_SCHEMA`
and a rough store's :data:`ROUGH_RESULT_SCHEMA` (an earlier sonine, which reads 1 and 2 only,
refuses them).
A store is never migrated in place: resuming an older store leaves its metadata as it was.
"""

from __future__ import annotations

import datetime as _dt
import json
import sqlite3
import struct
from pathlib import Path

from sonine._validate import SonineError
from sonine._version import __version__
from sonine.sweep.tasks import SweepParams

__all__ = ["APPLICATION_ID", "SCHEMA_VERSION", "RESULT_SCHEMA", "TRANSIENT_RESULT_SCHEMA", "ROUGH_RESULT_SCHEMA",
           "KIND_RESULT_SCHEMAS", "KMAX_COLUMNS", "is_transient", "store_kind", "utc_now", "check_header",
           "read_meta", "build", "StoreError", "NotAStoreError", "StoreDamagedError", "StoreLockedError",
           "StoreMismatchError", "StoreRetiredError"]

APPLICATION_ID = 0x534F4E49  # 'SONI'
#: The version of the tables (also ``PRAGMA user_version``).
SCHEMA_VERSION = 1
#: The version of the ``result`` JSON that new stores record (a store without one holds 1).
RESULT_SCHEMA = 2
#: The version of a transient store's ``result`` JSON (the time series of one replica).
TRANSIENT_RESULT_SCHEMA = 3
#: The version of a rough-particle store's ``result`` JSON (one replica's cooling state and series).
ROUGH_RESULT_SCHEMA = 4
#: The result schema of each store kind other than the stationary one (which reads 1 to RESULT_SCHEMA).
KIND_RESULT_SCHEMAS = {"transient": TRANSIENT_RESULT_SCHEMA, "rough": ROUGH_RESULT_SCHEMA}
_SQLITE_MAGIC = b"SQLite format 3\x00"
#: The coefficients with their own columns in ``tasks``.
KMAX_COLUMNS = range(2, 7)

SCHEMA_SQL = """
CREATE TABLE meta (
    key   TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
CREATE TABLE tasks (
    eps_key                 INTEGER NOT NULL,
    replica                 INTEGER NOT NULL,
    eps                     REAL    NOT NULL,
    seed                    TEXT    NOT NULL,
    dim                     INTEGER NOT NULL,
    particles               INTEGER NOT NULL,
    collisions_per_particle REAL    NOT NULL,
    warmup_cpp              REAL,
    sample_interval_cpp     REAL    NOT NULL,
    backend                 TEXT    NOT NULL,
    samples                 INTEGER NOT NULL,
    accepted_collisions     INTEGER NOT NULL,
    rejected_pairs          INTEGER NOT NULL,
    majorant_exceedances    INTEGER NOT NULL,
    a2 REAL, a2_err REAL, a3 REAL, a3_err REAL, a4 REAL, a4_err REAL,
    a5 REAL, a5_err REAL, a6 REAL, a6_err REAL,
    result                  TEXT    NOT NULL,
    result_sha256           TEXT    NOT NULL,
    version                 TEXT    NOT NULL,
    finished_utc            TEXT    NOT NULL,
    host                    TEXT,
    wall_seconds            REAL,
    collisions_per_second   REAL,
    PRIMARY KEY (eps_key, replica)
);
CREATE TABLE invocations (
    id           INTEGER PRIMARY KEY,
    started_utc  TEXT NOT NULL,
    finished_utc TEXT,
    host         TEXT,
    pid          INTEGER,
    version      TEXT,
    eps          TEXT,
    replicas     INTEGER,
    workers      TEXT,
    tasks_run    INTEGER,
    status       TEXT
);
"""

TRANSIENT_TASKS_SQL = """
CREATE TABLE tasks (
    eps_key INTEGER NOT NULL, initial TEXT NOT NULL, replica INTEGER NOT NULL, eps REAL NOT NULL,
    seed TEXT NOT NULL, result TEXT NOT NULL, result_sha256 TEXT NOT NULL, version TEXT NOT NULL,
    finished_utc TEXT NOT NULL, host TEXT, wall_seconds REAL,
    PRIMARY KEY (eps_key, initial, replica)
)"""

ROUGH_TASKS_SQL = """
CREATE TABLE tasks (
    eps_key INTEGER NOT NULL, roughness_key INTEGER NOT NULL, replica INTEGER NOT NULL, eps REAL NOT NULL,
    roughness REAL NOT NULL, seed TEXT NOT NULL, theta REAL, theta_err REAL, a20 REAL, a20_err REAL,
    a02 REAL, a02_err REAL, a11 REAL, a11_err REAL, result TEXT NOT NULL, result_sha256 TEXT NOT NULL,
    version TEXT NOT NULL, finished_utc TEXT NOT NULL, host TEXT, wall_seconds REAL,
    PRIMARY KEY (eps_key, roughness_key, replica)
)"""

#: The tasks table of each store kind other than the stationary one.
KIND_TASKS_SQL = {"transient": TRANSIENT_TASKS_SQL, "rough": ROUGH_TASKS_SQL}


def store_kind(params) -> str:
    """The kind of a store from its parameters (a dict, or the parameters object): "transient",
    "rough" or "stationary" (the cooling or a driven state; its parameters carry no kind)."""
    kind = params.get("kind") if isinstance(params, dict) else getattr(params, "kind", None)
    return kind if kind in KIND_RESULT_SCHEMAS else "stationary"


def is_transient(params) -> bool:
    """Whether a store's parameters (a dict, or the parameters object) are those of a transient sweep."""
    return store_kind(params) == "transient"


class StoreError(SonineError):
    """A store that cannot be used as asked; nothing was written to it."""


class NotAStoreError(StoreError):
    """The file is not a sonine store (not SQLite, or another application's database)."""


class StoreDamagedError(StoreError):
    """The file claims to be a sonine store but SQLite finds it damaged."""


class StoreLockedError(StoreError):
    """Another sweep holds the store's writer lock."""


class StoreMismatchError(StoreError):
    """The store was made with other physics parameters than those asked for."""


class StoreRetiredError(StoreError):
    """The store was made by a collision backend this version no longer runs: it reads, it does not resume."""


def utc_now() -> str:
    """The current UTC time, ISO 8601 with microseconds and a 'Z'."""
    return _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


# ---------------------------------------------------------------- file checks


def check_header(path: Path) -> None:
    """Refuse, from the raw 100-byte header, files that are not sonine stores.

    Reading the header ourselves means a foreign file is never even opened by
    SQLite (which could create -wal/-shm files beside it).
    """
    try:
        with open(path, "rb") as fh:
            header = fh.read(100)
    except IsADirectoryError:
        raise StoreError(f"store {path} is a directory, not a file") from None
    except OSError as err:
        raise StoreError(f"cannot read store {path}: {err.strerror}") from None
    if not header:
        raise NotAStoreError(f"{path} is an empty file, not a sonine store; refusing to touch it")
    if len(header) < 100 or not header.startswith(_SQLITE_MAGIC):
        raise NotAStoreError(f"{path} is not an SQLite database, so not a sonine store; refusing to touch it")
    (app_id,) = struct.unpack(">I", header[68:72])
    if app_id != APPLICATION_ID:
        raise NotAStoreError(
            f"{path} is an SQLite database of another application (application_id {app_id:#x}), "
            "not a sonine store; refusing to touch it"
        )


def read_meta(conn: sqlite3.Connection, path: Path) -> dict:
    """The store's metadata (JSON-decoded); refuse a file that is not a sonine store of a version this reads."""
    try:
        rows = conn.execute("SELECT key, value FROM meta").fetchall()
    except sqlite3.DatabaseError as err:
        if "no such table" in str(err):
            raise NotAStoreError(f"{path} has no sonine metadata, not a sonine store; refusing to touch it") from None
        raise
    meta = {}
    for key, value in rows:
        meta[key] = json.loads(value)
    if meta.get("application") != "sonine":
        raise NotAStoreError(f"{path} has no sonine metadata, not a sonine store; refusing to touch it")
    version = meta.get("schema_version")
    if version != SCHEMA_VERSION:
        raise StoreError(
            f"store {path} has schema version {version!r}; this sonine {__version__} reads version {SCHEMA_VERSION}"
        )
    result = meta.get("result_schema", 1)
    kind = store_kind(meta.get("params") or {})
    if kind != "stationary":
        if isinstance(result, bool) or result != KIND_RESULT_SCHEMAS[kind]:
            raise StoreError(f"store {path} is a {kind} store of result schema {result!r}; this sonine "
                             f"{__version__} reads {kind} result schema {KIND_RESULT_SCHEMAS[kind]}")
    elif isinstance(result, bool) or result not in range(1, RESULT_SCHEMA + 1):
        raise StoreError(
            f"store {path} has result schema {result!r}; this sonine {__version__} reads result schemas "
            f"1 to {RESULT_SCHEMA}"
        )
    if "params" not in meta:
        raise StoreDamagedError(f"store {path} is damaged (its parameters are missing); it was not modified")
    return meta


def build(tmp: Path, params: SweepParams) -> None:
    """Write a new, empty store of ``params`` (a :class:`SweepParams`, a transient sweep's
    :class:`~sonine.sweep.tasks.TransientParams` or a rough sweep's :class:`~sonine.sweep.rough.RoughParams`)
    at ``tmp`` (the caller moves it into place)."""
    if tmp.exists():
        tmp.unlink()
    conn = sqlite3.connect(str(tmp), isolation_level=None)
    try:
        conn.execute("PRAGMA journal_mode=WAL")
        conn.execute(f"PRAGMA application_id={APPLICATION_ID}")
        conn.execute(f"PRAGMA user_version={SCHEMA_VERSION}")
        conn.execute("BEGIN IMMEDIATE")
        kind = store_kind(params)
        for statement in SCHEMA_SQL.split(";"):
            if statement.strip():
                if "CREATE TABLE tasks" in statement:
                    statement = KIND_TASKS_SQL.get(kind, statement)
                    if getattr(params, "backend", None) == "parallel" and kind == "stationary":
                        statement = statement.replace("PRIMARY KEY (eps_key, replica)",
                                                      "threads INTEGER,\n    PRIMARY KEY (eps_key, replica)")
                conn.execute(statement)
        meta = {
            "application": "sonine",
            "schema_version": SCHEMA_VERSION,
            "result_schema": KIND_RESULT_SCHEMAS.get(kind, RESULT_SCHEMA),
            "params": params.to_dict(),
            "created_utc": utc_now(),
            "created_version": __version__,
        }
        conn.executemany("INSERT INTO meta (key, value) VALUES (?, ?)", [(k, json.dumps(v)) for k, v in meta.items()])
        conn.execute("COMMIT")
    finally:
        conn.close()
