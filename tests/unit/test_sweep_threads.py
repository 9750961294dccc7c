"""Sweeps on the parallel backend (`sonine sweep --backend parallel --threads-per-task T`): the same bits for every
T, the backend and thread count recorded, the workers chosen, bad input refused."""

import sqlite3

import numba
import pytest

from sonine.cli import main
from sonine.sweep import open_store, run_sweep
from sonine.sweep.runner import default_workers
from sonine.sweep.tasks import SweepParams, Task

TWO = min(2, numba.config.NUMBA_NUM_THREADS)
KW = dict(eps="0.5,0.8", dim=3, particles=1000, collisions_per_particle=6, replicas=1, seed=4, warmup_cpp=3,
          quiet=True, backend="parallel")


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    base = tmp_path_factory.mktemp("threads")
    out = {}
    for threads in (1, TWO):
        path = base / f"t{threads}.sqlite"
        out[threads] = (path, run_sweep(store=path, threads_per_task=threads, workers=1, **KW))
    return out


def test_one_and_two_threads_per_task_store_the_same_bits(stores):
    (one, _), (two, _) = stores[1], stores[TWO]
    with open_store(one) as a, open_store(two) as b:
        assert len(a) == 2 and a.result_texts() == b.result_texts()
        assert a.params["backend"] == b.params["backend"] == "parallel"
        assert [r["threads"] for r in a.rows()] == [1, 1] and [r["threads"] for r in b.rows()] == [TWO, TWO]
        assert {r["backend"] for r in b.rows()} == {"parallel"}


def test_the_thread_count_is_provenance_not_identity(stores):
    p = SweepParams(3, 1000, 6.0, 4, warmup_cpp=3, backend="parallel")
    assert Task(500_000, 0, p, threads=2) == Task(500_000, 0, p)
    assert Task(500_000, 0, p, threads=2).seed_entropy == [4, 500_000, 0]
    path, summary = stores[TWO]
    assert summary["threads_per_task"] == TWO and summary["workers"] == 1
    (where,) = sqlite3.connect(path).execute("SELECT workers FROM invocations").fetchone()
    assert where == f"1 local worker, {TWO} thread{'s' if TWO != 1 else ''} per task"
    with open_store(path) as db:  # the seed is the smooth task's, as with any backend
        assert [r["seed"] for r in db.rows()] == [[4, 500_000, 0], [4, 800_000, 0]]


def test_the_pool_runs_cores_over_threads_workers(tmp_path):
    summary = run_sweep(store=tmp_path / "w.sqlite", threads_per_task=TWO, **{**KW, "replicas": 2})
    assert summary["workers"] == min(4, max(1, default_workers() // TWO))


def test_a_resume_keeps_the_backend_and_takes_any_thread_count(stores, tmp_path, capsys):
    path, _ = stores[1]
    copy = tmp_path / "c.sqlite"
    copy.write_bytes(path.read_bytes())
    argv = ["sweep", "--eps", "0.5,0.8,0.9", "--particles", "1000", "--collisions", "6", "--warmup", "3", "--seed",
            "4", "--store", str(copy), "--quiet", "--workers", "1"]
    assert main([*argv, "--threads-per-task", str(TWO)]) == 0  # the store's backend: parallel
    with open_store(copy) as db:
        assert [r["threads"] for r in db.rows()] == [1, 1, TWO]
    capsys.readouterr()
    assert main([*argv, "--backend", "fast"]) == 2
    assert "backend: store 'parallel', asked 'fast'" in capsys.readouterr().err
    fast = tmp_path / "f.sqlite"
    run_sweep(store=fast, workers=1, **{**KW, "backend": "fast"})
    with open_store(fast) as db:
        assert "threads" not in next(db.rows())
    assert "threads" not in {row[1] for row in sqlite3.connect(fast).execute("PRAGMA table_info(tasks)")}
    assert main(["sweep", "--eps", "0.5", "--particles", "1000", "--collisions", "6", "--warmup", "3", "--seed", "4",
                 "--store", str(fast), "--quiet", "--backend", "parallel"]) == 2
    assert "backend: store 'fast', asked 'parallel'" in capsys.readouterr().err


@pytest.mark.parametrize("extra, message", [
    (["--backend", "parallel", "--threads-per-task", "0"], "'--threads-per-task': 0 is not in the range x>=1"),
    (["--threads-per-task", "2", "--backend", "fast"], "--threads-per-task goes with --backend parallel"),
    (["--threads-per-task", "2"], "threads_per_task goes with backend 'parallel', got backend 'fast'"),
    (["--backend", "parallel", "--threads-per-task", "1000"], "threads must be an integer in"),
])
def test_bad_combinations_are_one_line_and_write_nothing(tmp_path, capsys, extra, message):
    argv = ["sweep", "--eps", "0.5", "--particles", "500", "--store", str(tmp_path / "x.sqlite"), "--quiet"]
    if "--evolve" not in extra:
        argv += ["--collisions", "5"]
    assert main([*argv, *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert list(tmp_path.iterdir()) == []


def test_the_api_refuses_threads_without_the_parallel_backend(tmp_path):
    from sonine import ParameterError

    with pytest.raises(ParameterError, match="threads_per_task must be an integer >= 1"):
        run_sweep(store=tmp_path / "a.sqlite", threads_per_task=0, workers=1, **KW)
    with pytest.raises(ParameterError, match="threads_per_task goes with backend 'parallel'"):
        run_sweep(store=tmp_path / "b.sqlite", state="white-noise", threads_per_task=2, workers=1,
                  **{**KW, "backend": "fast"})
    assert list(tmp_path.iterdir()) == []


def test_a_transient_sweep_on_the_parallel_backend_stores_the_same_bits_for_one_and_two_threads(tmp_path):
    from sonine.sweep.transient_run import run_transient_sweep

    paths = [tmp_path / f"e{t}.sqlite" for t in (1, TWO)]
    for path, threads in zip(paths, (1, TWO)):
        run_transient_sweep("0.5", "maxwellian,a2=0.1", "0,1,2", 1, 3, 1000, 4, path, backend="parallel",
                            threads_per_task=threads, workers=1, quiet=True)
    with open_store(paths[0]) as a, open_store(paths[1]) as b:
        assert a.transient and len(a) == 2 and a.result_texts() == b.result_texts()
        assert a.params["backend"] == "parallel"


def test_a_driven_sweep_on_the_parallel_backend_stores_the_same_bits_for_one_and_two_threads(tmp_path):
    kw = {**KW, "eps": "0.5", "collisions_per_particle": 4, "warmup_cpp": 2}
    paths = [tmp_path / f"w{t}.sqlite" for t in (1, TWO)]
    for path, threads in zip(paths, (1, TWO)):
        run_sweep(store=path, state="white-noise", threads_per_task=threads, workers=1, **kw)
    with open_store(paths[0]) as a, open_store(paths[1]) as b:
        assert len(a) == 1 and a.result_texts() == b.result_texts()
        assert a.params["backend"] == "parallel" and a.params["state"] == "white-noise"
        assert {r["backend"] for r in a.rows()} == {"parallel"}


def test_the_parallel_backend_runs_one_thread_per_task_unless_told(tmp_path):
    path = tmp_path / "d.sqlite"
    summary = run_sweep(store=path, **{**KW, "eps": "0.5"})
    assert summary["threads_per_task"] == 1 and summary["workers"] == 1  # one task: one worker
    with open_store(path) as db:
        assert [r["threads"] for r in db.rows()] == [1]
