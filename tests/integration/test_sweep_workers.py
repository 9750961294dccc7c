"""The local pool of a sweep: workers forked from a forkserver that has the engine imported."""

import multiprocessing
import os
import sys

import pytest

from sonine.sweep import open_store, run_sweep
from sonine.sweep.runner import _PRELOAD, _local_pool, _stop_pool

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif("forkserver" not in multiprocessing.get_all_start_methods(), reason="no forkserver")]


def _worker_state() -> dict:
    """In a worker, before it ran any task: where it came from and what it has imported."""
    return {"pid": os.getpid(), "ppid": os.getppid(), "engine": "sonine.dsmc.engine" in sys.modules,
            "numba_registries": "numba.np.arraymath" in sys.modules}


def test_workers_are_forked_from_a_preloaded_forkserver():
    import sonine.sweep.runner as runner

    assert "sonine.dsmc.engine" in _PRELOAD and "sonine.sweep.runner" in _PRELOAD
    pool = _local_pool(2)
    try:
        state = pool.submit(_worker_state).result(timeout=120)
        from multiprocessing import forkserver

        server = forkserver._forkserver._forkserver_pid
    finally:
        _stop_pool(pool)
    assert state["pid"] != os.getpid() and state["ppid"] == server != os.getpid()
    # neither this test module nor sonine.sweep imports the engine: the forkserver did
    assert state["engine"] and state["numba_registries"]
    assert runner._pool_context().get_start_method() == "forkserver"


def test_stop_pool_ends_forked_workers_at_once():
    pool = _local_pool(2)
    futures = [pool.submit(_worker_state) for _ in range(4)]
    pids = {f.result(timeout=120)["pid"] for f in futures}
    processes = list(pool._processes.values())
    _stop_pool(pool)
    assert pids and all(not p.is_alive() for p in processes)
    for pid in pids:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


def test_two_forked_workers_store_what_one_in_process_worker_stores(tmp_path):
    args = ("0.3,0.7", 3, 400, 30, 3, 17)
    one, two = tmp_path / "one.sqlite", tmp_path / "two.sqlite"
    run_sweep(*args, one, workers=1, warmup_cpp=5, quiet=True)
    summary = run_sweep(*args, two, workers=2, warmup_cpp=5, quiet=True)
    assert summary["workers"] == 2 and summary["tasks_run"] == 6
    with open_store(one) as a, open_store(two) as b:
        assert a.result_texts() == b.result_texts()


def test_forkserver_starts_early_only_for_several_local_workers(tmp_path):
    import subprocess

    code = (
        "import sys\n"
        "from multiprocessing import forkserver\n"
        "from sonine.sweep import run_sweep, runner\n"
        "pool = runner._local_pool\n"
        "def spy(workers):\n"
        "    print('running before the pool:', forkserver._forkserver._forkserver_pid is not None)\n"
        "    return pool(workers)\n"
        "runner._local_pool = spy\n"
        "if __name__ == '__main__':\n"
        "    workers = int(sys.argv[1])\n"
        "    run_sweep('0.5', 3, 200, 5, 2, 3, sys.argv[2], workers=workers, warmup_cpp=1, quiet=True)\n"
        "    print('running at the end:', forkserver._forkserver._forkserver_pid is not None)\n"
    )
    script = tmp_path / "sweep_once.py"
    script.write_text(code)
    expected = {1: ["running at the end: False"],
                2: ["running before the pool: True", "running at the end: True"]}
    for workers, lines in expected.items():
        proc = subprocess.run([sys.executable, str(script), str(workers), str(tmp_path / f"w{workers}.sqlite")],
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr
        assert proc.stdout.split("\n")[:-1] == lines


def test_sonine_sweep_starts_the_forkserver_before_its_own_imports(tmp_path):
    """``sonine sweep``/``paper`` with several local workers start the forkserver before importing
    sonine.sweep (so that its imports overlap the command's); --workers 1, --scheduler and --help
    start none."""
    import subprocess

    code = (
        "import sys\n"
        "from multiprocessing import forkserver\n"
        "seen = []\n"
        "real = forkserver.ensure_running\n"
        "def spy():\n"
        "    seen.append('sonine.sweep' in sys.modules)\n"
        "    return real()\n"
        "forkserver.ensure_running = spy\n"
        "from sonine.cli import main\n"
        "if __name__ == '__main__':\n"
        "    code = main(sys.argv[1:])\n"
        "    print('starts', len(seen), 'first before sonine.sweep', bool(seen) and not seen[0], 'exit', code)\n"
    )
    script = tmp_path / "cli_once.py"
    script.write_text(code)
    sweep = ["sweep", "--eps", "0.5", "--particles", "200", "--collisions", "5", "--warmup", "1",
             "--replicas", "2", "--seed", "3", "--quiet"]
    cases = {
        "two": ([*sweep, "--workers", "2", "--store", str(tmp_path / "two.sqlite")], "first before sonine.sweep True"),
        "one": ([*sweep, "--workers", "1", "--store", str(tmp_path / "one.sqlite")], "starts 0 "),
        "help": (["sweep", "--help"], "starts 0 "),
        "scheduler": (["paper", "--scheduler", "not-an-address", "--out", str(tmp_path / "p")], "starts 0 "),
    }
    for name, (argv, expected) in cases.items():
        proc = subprocess.run([sys.executable, str(script), *argv], capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, (name, proc.stderr)
        assert expected in proc.stdout.splitlines()[-1], (name, proc.stdout)
    with open_store(tmp_path / "one.sqlite") as a, open_store(tmp_path / "two.sqlite") as b:
        assert a.result_texts() == b.result_texts() and len(b.done()) == 2
