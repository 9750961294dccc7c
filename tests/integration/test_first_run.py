"""A user's first `sonine run` with an empty Numba cache says on stderr that it compiles; the second is silent."""

import os
import subprocess
import sys


def _run(cache_dir):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir))
    entry = "import sys; from sonine.cli import main; sys.exit(main())"
    return subprocess.run([sys.executable, "-c", entry, "run", "--eps", "0.5", "--particles", "500",
                           "--collisions", "5", "--warmup", "1"],
                          env=env, capture_output=True, text=True, timeout=600)


def test_first_run_announces_the_compile_and_the_second_loads_the_cache(tmp_path):
    first = _run(tmp_path)
    assert first.returncode == 0, first.stderr
    assert "compiling the fast DSMC kernels" in first.stderr
    assert "# sonine run: DSMC of the homogeneous cooling state" in first.stdout
    second = _run(tmp_path)
    assert second.returncode == 0, second.stderr
    assert "compiling" not in second.stderr
    assert list(tmp_path.rglob("*.nbi"))  # the cache went where NUMBA_CACHE_DIR says
