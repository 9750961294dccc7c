"""A user's first `sonine run` on a machine: wall time with an empty Numba cache, then with it filled.

    .venv/bin/python benchmarks/first_run.py [--repeats R]

Each repeat uses a fresh, empty NUMBA_CACHE_DIR (as after `pip install`): the first command
compiles the kernels it needs, the second loads them.  The command is the getting-started run,
`sonine run --eps 0.5 --particles 1e4 --collisions 200`.  It prints the wall seconds of both, and
whether the first said on stderr that it compiles.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

COMMAND = ["run", "--eps", "0.5", "--particles", "1e4", "--collisions", "200"]


def timed(cache: str) -> tuple[float, str]:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    entry = "import sys; from sonine.cli import main; sys.exit(main())"
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", entry, *COMMAND], env=env, capture_output=True, text=True,
                          check=True)
    return time.perf_counter() - t0, proc.stderr


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args(argv)
    print(f"# sonine {' '.join(COMMAND)}: wall seconds, empty Numba cache (cold) then filled (warm)")
    for rep in range(args.repeats):
        with tempfile.TemporaryDirectory() as cache:
            cold, err = timed(cache)
            warm, _ = timed(cache)
        said = "compiling" in err
        print(f"repeat {rep + 1}: cold {cold:6.1f} s   warm {warm:5.1f} s   announced: {said}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
