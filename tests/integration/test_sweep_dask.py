"""A real Dask cluster: `dask scheduler` and two `dask worker` processes on 127.0.0.1.

The stored results of `sonine sweep --scheduler tcp://...` must equal those of a
local run.  Every process is started in its own session and killed (its whole
process group) when the test ends, passed or failed; every wait has a timeout.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sonine.sweep import open_store, run_sweep

pytestmark = pytest.mark.slow

BIN = Path(sys.executable).parent
EPS, REPLICAS, N, CPP, SEED, WARMUP = "0.5,0.9", 3, 500, 20, 21, 5
START_TIMEOUT = 120


class _Cluster:
    def __init__(self, directory: Path):
        self.directory = directory
        self.procs: list[subprocess.Popen] = []
        self.logs = []

    def start(self, name: str, args: list[str]) -> Path:
        log_path = self.directory / f"{name}.log"
        log = open(log_path, "w")
        self.logs.append(log)
        self.procs.append(subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                                           cwd=self.directory))
        return log_path

    def wait_for(self, log_path: Path, text: str) -> str:
        deadline = time.monotonic() + START_TIMEOUT
        while time.monotonic() < deadline:
            content = log_path.read_text()
            if text in content:
                return content
            for proc in self.procs:
                assert proc.poll() is None, f"a dask process exited early:\n{content}"
            time.sleep(0.2)
        raise AssertionError(f"{log_path.name}: no {text!r} within {START_TIMEOUT} s:\n{log_path.read_text()}")

    def stop(self) -> None:
        for proc in reversed(self.procs):
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        for proc in reversed(self.procs):
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                proc.wait(timeout=15)
        for log in self.logs:
            log.close()


@pytest.fixture
def cluster(tmp_path):
    c = _Cluster(tmp_path)
    try:
        scheduler_file = tmp_path / "scheduler.json"
        log = c.start("scheduler", [str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
                                    "--no-dashboard", "--idle-timeout", "300s",
                                    "--scheduler-file", str(scheduler_file)])
        c.wait_for(log, "Scheduler at:")
        deadline = time.monotonic() + START_TIMEOUT
        while not scheduler_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for i in range(2):
            c.start(f"worker{i}", [str(BIN / "dask"), "worker", address, "--nworkers", "1", "--nthreads", "1",
                                   "--no-dashboard", "--death-timeout", "60", "--name", f"w{i}",
                                   "--local-directory", str(tmp_path / f"w{i}")])
        for i in range(2):
            c.wait_for(tmp_path / f"worker{i}.log", "Registered to:")
        yield address
    finally:
        c.stop()


def test_dask_cluster_results_equal_a_local_run(cluster, tmp_path):
    store = tmp_path / "dask.sqlite"
    proc = subprocess.run(
        [str(BIN / "sonine"), "sweep", "--eps", EPS, "--particles", str(N), "--collisions", str(CPP),
         "--replicas", str(REPLICAS), "--seed", str(SEED), "--warmup", str(WARMUP), "--store", str(store),
         "--scheduler", cluster, "--json"],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["workers"] == 2 and summary["scheduler"] == cluster
    assert summary["tasks_run"] == 2 * REPLICAS and proc.stderr == ""  # --json: no progress bar

    local = tmp_path / "local.sqlite"
    run_sweep(EPS, 3, N, CPP, REPLICAS, SEED, local, workers=1, warmup_cpp=WARMUP, quiet=True)
    with open_store(store) as a, open_store(local) as b:
        assert a.result_texts() == b.result_texts()
        where = [w for (w,) in a._db().execute("SELECT workers FROM invocations")]
    assert where == [f"dask {cluster}"]


def test_unreachable_scheduler_is_one_line_and_writes_nothing(tmp_path):
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    store = tmp_path / "never.sqlite"
    proc = subprocess.run(
        [str(BIN / "sonine"), "sweep", "--eps", "0.5", "--particles", "500", "--collisions", "20",
         "--store", str(store), "--scheduler", f"tcp://127.0.0.1:{port}", "--quiet"],
        capture_output=True, text=True, timeout=120, env={**os.environ, "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "3s"},
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot connect to the Dask scheduler" in lines[0], proc.stderr
    assert list(tmp_path.iterdir()) == []
