"""The SQLite results store: layout, read API, refusals that leave files untouched, the lock."""

import json
import os
import sqlite3

import numpy as np
import pytest

from sonine.sweep import (
    NotAStoreError,
    StoreDamagedError,
    StoreError,
    StoreLockedError,
    StoreMismatchError,
    SweepParams,
    open_store,
    run_sweep,
)
from sonine.sweep.store import APPLICATION_ID, SCHEMA_VERSION

TINY = dict(dim=3, particles=500, collisions_per_particle=20, seed=1, warmup_cpp=5)


def _sweep(path, eps="0.5,0.9", replicas=2, **kw):
    args = {**TINY, **kw}
    return run_sweep(eps, args.pop("dim"), args.pop("particles"), args.pop("collisions_per_particle"),
                     replicas, args.pop("seed"), path, workers=1, quiet=True, **args)


@pytest.fixture(scope="module")
def store_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("store") / "s.sqlite"
    _sweep(path, eps="0.3,0.5,0.9", replicas=3)
    return path


def _snapshot(directory):
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir()) if p.is_file()}


def test_layout_meta_and_pragmas(store_file):
    conn = sqlite3.connect(store_file)
    try:
        assert conn.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID
        assert conn.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        meta = {k: json.loads(v) for k, v in conn.execute("SELECT key, value FROM meta")}
        assert meta["application"] == "sonine" and meta["schema_version"] == SCHEMA_VERSION
        assert meta["params"] == SweepParams(**TINY).to_dict()
        n, = conn.execute("SELECT COUNT(*) FROM tasks").fetchone()
        assert n == 9
        row = conn.execute("SELECT eps, replica, seed, version, finished_utc, wall_seconds, samples, "
                           "accepted_collisions, a2, a2_err, result, result_sha256 FROM tasks "
                           "WHERE eps_key = 500000 AND replica = 2").fetchone()
        eps, replica, seed, version, finished, wall, samples, accepted, a2, a2_err, text, digest = row
        assert (eps, replica, json.loads(seed)) == (0.5, 2, [1, 500000, 2])
        assert finished.endswith("Z") and wall > 0 and samples == 20 and accepted > 0
        result = json.loads(text)
        assert result["coefficients"][2] == a2 and result["coefficient_errors"][2] == a2_err
        for key in ("moments", "batch_moments", "tau_int", "histogram_counts", "histogram_edges",
                    "histogram_overflow", "majorant_exceedances", "rejected_pairs", "samples"):
            assert key in result
        assert not any("seconds" in key for key in result) and "version" not in result
        import hashlib

        assert hashlib.sha256(text.encode()).hexdigest() == digest
        status = conn.execute("SELECT status, tasks_run FROM invocations").fetchall()
        assert status == [("complete", 9)]
    finally:
        conn.close()


def test_read_api(store_file):
    with open_store(store_file) as db:
        assert db.params == SweepParams(**TINY).to_dict()
        assert len(db) == 9 and db.eps_values() == [0.3, 0.5, 0.9]
        rows = list(db.rows())
        assert [(r["eps"], r["replica"]) for r in rows] == [(e, r) for e in (0.3, 0.5, 0.9) for r in range(3)]
        assert rows[0]["coefficients"].shape == (11,) and rows[0]["batch_moments"].shape[1] == 11
        edges, counts = db.histograms(0.5)
        assert counts.dtype == np.int64 and counts.shape == (3, edges.size - 1)
        assert (counts.sum(axis=1) + db.histogram_overflow(0.5) == 500 * 20).all()  # each (particle, snapshot)
        table = db.aggregate()
        assert [t["eps"] for t in table] == [0.3, 0.5, 0.9]
        at = table[1]
        a2 = [r["coefficients"][2] for r in db.rows(0.5)]
        assert at["a2"] == pytest.approx(np.mean(a2)) and at["a2_err"] == pytest.approx(np.std(a2, ddof=1) / np.sqrt(3))
        with pytest.raises(StoreError, match="no finished task"):
            db.histograms(0.7)
        with pytest.raises(StoreError, match="read-only"):
            db.add(None, {})


def test_missing_store_is_not_created(tmp_path):
    with pytest.raises(StoreError, match="does not exist"):
        open_store(tmp_path / "nothing.sqlite")
    assert list(tmp_path.iterdir()) == []


def test_parameter_mismatch_names_it_and_writes_nothing(store_file):
    before = _snapshot(store_file.parent)
    with pytest.raises(StoreMismatchError) as err:
        _sweep(store_file, particles=600)
    msg = str(err.value)
    assert "particles: store 500, asked 600" in msg and "\n" not in msg
    with pytest.raises(StoreMismatchError, match="collisions_per_particle"):
        _sweep(store_file, collisions_per_particle=30)
    with pytest.raises(StoreMismatchError, match="dim: store 3, asked 2"):
        _sweep(store_file, dim=2)
    with pytest.raises(StoreMismatchError, match="seed"):
        _sweep(store_file, seed=2)
    assert _snapshot(store_file.parent) == before


def _refused(path, error, match):
    directory = path.parent
    before = _snapshot(directory)
    with pytest.raises(error, match=match) as err:
        _sweep(path)
    assert "\n" not in str(err.value)
    with pytest.raises(error, match=match):
        open_store(path)
    with pytest.raises(error, match=match):
        open_store(path, mode="a", params=SweepParams(**TINY))
    assert _snapshot(directory) == before  # byte for byte, and no -wal/-shm/.lock beside it


def test_text_file_is_refused_untouched(tmp_path):
    path = tmp_path / "notes.sqlite"
    path.write_text("my precious notes\n" * 20)
    _refused(path, NotAStoreError, "not an SQLite database")


def test_empty_file_is_refused_untouched(tmp_path):
    path = tmp_path / "empty.sqlite"
    path.write_bytes(b"")
    _refused(path, NotAStoreError, "empty file")


def test_foreign_sqlite_is_refused_untouched(tmp_path):
    path = tmp_path / "other.sqlite"
    conn = sqlite3.connect(path)
    conn.execute("CREATE TABLE tasks (x)")
    conn.execute("INSERT INTO tasks VALUES (1)")
    conn.commit()
    conn.close()
    _refused(path, NotAStoreError, "another application")


def test_sqlite_with_our_id_but_no_metadata_is_refused(tmp_path):
    path = tmp_path / "fake.sqlite"
    conn = sqlite3.connect(path)
    conn.execute(f"PRAGMA application_id={APPLICATION_ID}")
    conn.execute("CREATE TABLE x (y)")
    conn.commit()
    conn.close()
    _refused(path, NotAStoreError, "no sonine metadata")


@pytest.mark.parametrize("damage", ["truncate", "garbage"])
def test_damaged_store_is_refused_untouched(store_file, tmp_path, damage):
    data = bytearray(store_file.read_bytes())
    assert len(data) > 6 * 4096
    if damage == "truncate":
        data = data[: len(data) // 2]
    else:
        data[3 * 4096: 3 * 4096 + 3000] = np.random.default_rng(1).integers(0, 256, 3000, dtype=np.uint8).tobytes()
    path = tmp_path / "damaged.sqlite"
    path.write_bytes(bytes(data))
    _refused(path, StoreDamagedError, "damaged")


def test_writer_lock_excludes_a_second_writer_but_not_readers(tmp_path):
    path = tmp_path / "s.sqlite"
    params = SweepParams(**TINY)
    first = open_store(path, mode="a", params=params)
    try:
        with pytest.raises(StoreLockedError) as err:
            open_store(path, mode="a", params=params)
        assert f"pid {os.getpid()}" in str(err.value) and "in use by another sweep" in str(err.value)
        with pytest.raises(StoreLockedError):
            _sweep(path)
        with open_store(path) as reader:  # reading is fine while a sweep writes
            assert len(reader) == 0
        link = tmp_path / "link.sqlite"
        link.symlink_to(path)
        with pytest.raises(StoreLockedError):  # the same lock through another path
            open_store(link, mode="a", params=params)
    finally:
        first.close()
    _sweep(path)  # released on close
    with open_store(path) as db:
        assert len(db) == 4


def test_adding_eps_and_replicas_later_keeps_finished_tasks(tmp_path):
    path = tmp_path / "s.sqlite"
    _sweep(path, eps="0.5", replicas=1)
    with open_store(path) as db:
        first = db.result_texts()
    summary = _sweep(path, eps="0.3,0.5,0.9", replicas=2)
    assert summary["tasks_done_before"] == 1 and summary["tasks_run"] == 5
    with open_store(path) as db:
        texts = db.result_texts()
    assert texts[(500_000, 0)] == first[(500_000, 0)] and len(texts) == 6
    again = _sweep(path, eps="0.3,0.5,0.9", replicas=2)
    assert again["tasks_run"] == 0 and again["tasks_done_before"] == 6


def test_default_warmup_is_stored_as_a_number(tmp_path):
    from sonine.dsmc import DEFAULT_WARMUP_CPP

    path = tmp_path / "w.sqlite"
    run_sweep("0.5", 3, 500, 20, 1, 1, path, workers=1, quiet=True)
    with open_store(path) as db:
        assert db.params["warmup_cpp"] == DEFAULT_WARMUP_CPP
        assert next(db.rows())["warmup_cpp"] == DEFAULT_WARMUP_CPP
    run_sweep("0.5", 3, 500, 20, 2, 1, path, workers=1, quiet=True, warmup_cpp=DEFAULT_WARMUP_CPP)
    with pytest.raises(StoreMismatchError, match="warmup_cpp"):
        run_sweep("0.5", 3, 500, 20, 2, 1, path, workers=1, quiet=True, warmup_cpp=DEFAULT_WARMUP_CPP / 2)


def test_a_store_of_a_newer_result_schema_is_refused_untouched(tmp_path):
    path = tmp_path / "future.sqlite"
    _sweep(path, eps="0.5", replicas=1)
    conn = sqlite3.connect(path)
    conn.execute("UPDATE meta SET value = '3' WHERE key = 'result_schema'")
    conn.commit()
    conn.close()
    _refused(path, StoreError, "result schema 3; this sonine .* reads result schemas 1 to 2")
