"""Crash safety with real processes: kill -9 mid-sweep then resume; the writer lock across processes."""

import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sonine.sweep import open_store, run_sweep

pytestmark = pytest.mark.slow

SONINE = str(Path(sys.executable).with_name("sonine")) if Path(sys.executable).with_name("sonine").exists() \
    else shutil.which("sonine")
# 2 eps x 6 replicas, each task ~0.3 s on one core
EPS, REPLICAS, N, CPP, SEED, WARMUP = "0.4,0.8", 6, 2000, 1000, 5, 5
ARGS = ["--eps", EPS, "--dim", "3", "--particles", str(N), "--collisions", str(CPP),
        "--replicas", str(REPLICAS), "--seed", str(SEED), "--warmup", str(WARMUP), "--quiet"]


def _rows(path) -> int:
    if not path.exists():
        return 0
    try:
        conn = sqlite3.connect(path, timeout=5)
        try:
            return conn.execute("SELECT COUNT(*) FROM tasks").fetchone()[0]
        finally:
            conn.close()
    except sqlite3.DatabaseError:  # between creation and rename, or no table yet
        return 0


def _children(pid: int) -> list[int]:
    out: list[int] = []
    if not os.path.isdir("/proc"):
        return out
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(entry))
    return out


def _cmdline(pid: int) -> bytes:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as fh:
            return fh.read()
    except OSError:
        return b""


def _pool_workers(pid: int) -> list[int]:
    """The multiprocessing pool workers of ``pid``: spawned children, or the children of its forkserver."""
    out = []
    for child in _children(pid):
        cmdline = _cmdline(child)
        if b"spawn_main" in cmdline:
            out.append(child)
        elif b"multiprocessing.forkserver" in cmdline:
            out += _children(child)
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def kill_9_once_stored(argv, store, log_path, rows: int, poll: float = 0.02) -> list[int]:
    """Run ``sonine ARGV --store STORE --workers 2``, kill -9 it once ``store`` holds ``rows`` tasks,
    and return its pool workers' pids (already dead: they die with their parent)."""
    log = open(log_path, "w+")
    proc = subprocess.Popen([SONINE, *argv, "--store", str(store), "--workers", "2"],
                            stdout=log, stderr=subprocess.STDOUT)
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 120
        while _rows(store) < rows:
            assert proc.poll() is None, Path(log_path).read_text()
            assert time.monotonic() < deadline, f"the sweep stored fewer than {rows} tasks in 120 s"
            time.sleep(poll)
        workers = _pool_workers(proc.pid)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        log.close()
    assert proc.returncode == -signal.SIGKILL
    # the workers die with their parent (PR_SET_PDEATHSIG) instead of running on as orphans
    deadline = time.monotonic() + 5
    while any(_alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(p) for p in workers)
    return workers


def test_kill_9_mid_sweep_then_resume_equals_uninterrupted(tmp_path):
    store = tmp_path / "killed.sqlite"
    workers = kill_9_once_stored(["sweep", *ARGS], store, tmp_path / "sweep.log", rows=2)
    assert len(workers) == 2 or not os.path.isdir("/proc")

    with open_store(store) as db:  # consistent: passes quick_check, rows decode
        done = len(db)
        assert all(row["coefficients"].shape == (11,) for row in db.rows())
        statuses = [s for (s,) in db._db().execute("SELECT status FROM invocations")]
    assert 2 <= done < REPLICAS * 2, "the sweep ended before it could be killed"
    assert statuses == ["running"]  # it never got to record its end

    # the same command resumes (the dead sweep's lock is gone) and runs only what is missing
    summary = run_sweep(EPS, 3, N, CPP, REPLICAS, SEED, store, workers=1, warmup_cpp=WARMUP, quiet=True)
    assert summary["tasks_done_before"] == done and summary["tasks_run"] == REPLICAS * 2 - done

    reference = tmp_path / "reference.sqlite"
    run_sweep(EPS, 3, N, CPP, REPLICAS, SEED, reference, workers=1, warmup_cpp=WARMUP, quiet=True)
    with open_store(store) as a, open_store(reference) as b:
        assert a.result_texts() == b.result_texts()


def test_second_writer_is_refused_by_the_cli_and_nothing_changes(tmp_path):
    store = tmp_path / "busy.sqlite"
    run_sweep(EPS, 3, N, 5, 1, SEED, store, workers=1, warmup_cpp=WARMUP, quiet=True)
    with open_store(store) as db:
        params = db.sweep_params
    holder = open_store(store, mode="a", params=params)  # as a sweep in progress holds it
    try:
        before = store.read_bytes()
        proc = subprocess.run([SONINE, "sweep", *ARGS[:6], "--collisions", "5", "--replicas", "2",
                               "--seed", str(SEED), "--warmup", str(WARMUP), "--quiet", "--store", str(store)],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and "in use by another sweep" in lines[0] and f"pid {os.getpid()}" in lines[0]
        assert proc.stdout == ""
        assert store.read_bytes() == before
    finally:
        holder.close()
    with open_store(store) as db:
        assert len(db) == 2


def test_lock_of_a_killed_holder_is_not_stale(tmp_path):
    store = tmp_path / "stale.sqlite"
    code = (
        "import sys, time\n"
        "from sonine.sweep import SweepParams, open_store\n"
        f"s = open_store({str(store)!r}, mode='a', params=SweepParams(dim=3, particles=500,"
        " collisions_per_particle=20, seed=1, warmup_cpp=5))\n"
        "print('locked', flush=True)\n"
        "time.sleep(600)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "locked"
        with pytest.raises(Exception, match="in use by another sweep"):
            run_sweep("0.5", 3, 500, 20, 1, 1, store, workers=1, quiet=True, warmup_cpp=5)
        proc.kill()  # SIGKILL: no clean-up runs in the holder
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
    summary = run_sweep("0.5", 3, 500, 20, 1, 1, store, workers=1, quiet=True, warmup_cpp=5)
    assert summary["tasks_run"] == 1


# the Ctrl-C test's sweep: 80 tasks, more than it can run in the test's 30 s wait after the signal (it is
# interrupted after the first)
CTRL_C_REPLICAS = 40


def _as_from_a_terminal():
    """In the child before it runs sonine: Ctrl-C as a terminal leaves it (default, not blocked).  Both are
    inherited from the pytest worker, where another test's libraries may have left them otherwise: the
    sweep then ignored the signal and ran to its end (exit 0), twice in the full suite."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def test_ctrl_c_stops_workers_at_once_and_keeps_finished_tasks(tmp_path):
    store = tmp_path / "interrupted.sqlite"
    log = open(tmp_path / "sweep.log", "w+")
    args = [*ARGS[:ARGS.index("--replicas")], "--replicas", str(CTRL_C_REPLICAS), *ARGS[ARGS.index("--replicas") + 2:]]
    proc = subprocess.Popen([SONINE, "sweep", *args, "--store", str(store), "--workers", "2"],
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                            preexec_fn=_as_from_a_terminal)
    try:
        deadline = time.monotonic() + 120
        while _rows(store) < 1:
            assert proc.poll() is None, (tmp_path / "sweep.log").read_text()
            assert time.monotonic() < deadline, "the sweep stored nothing in 120 s"
            time.sleep(0.02)
        workers = _pool_workers(proc.pid)
        assert len(workers) == 2 or not os.path.isdir("/proc")
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        log.close()
    assert proc.returncode == 130 and "sonine: aborted" in (tmp_path / "sweep.log").read_text()
    assert not any(_alive(p) for p in workers)  # terminated by the parent, not left to finish
    with open_store(store) as db:
        done = len(db)
        statuses = [tuple(r) for r in db._db().execute("SELECT status, tasks_run FROM invocations")]
    assert 1 <= done < CTRL_C_REPLICAS * 2 and statuses == [("interrupted", done)]
