"""The tutorial (docs/tutorial.md) as a user runs it, cold: wall seconds of every step.

    /usr/bin/time -v .venv/bin/python benchmarks/tutorial_time.py [--keep DIR]

In a fresh empty directory, with an empty NUMBA_CACHE_DIR and an empty SONINE_CACHE_DIR (as after
`pip install`) and without SONINE_EXACT (the report's default exact settings; --exact sets it): the page's Python
examples run in this one process, in order, as in one interactive session; its `$ sonine ...`
commands run as the `sonine` script next to this interpreter, in order, between them.  Prints
each step's wall seconds and the total.  The output is not compared (tests/docs does that).
"""

from __future__ import annotations

import argparse
import doctest
import os
import re
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "tutorial.md"
_FENCE = re.compile(r"^(?P<indent> *)```(?P<lang>[\w-]*)[^\n]*\n(?P<body>.*?)^(?P=indent)```\s*$", re.M | re.S)


def steps(text: str):
    """("python", source) and ("console", command) in the page's order."""
    for m in _FENCE.finditer(text):
        lang, body = m.group("lang"), m.group("body")
        if lang == "pycon":
            for ex in doctest.DocTestParser().get_examples(body):
                yield "python", ex.source
        elif lang == "console":
            for line in body.splitlines():
                if line.startswith("$ "):
                    yield "console", line[2:]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--keep", type=Path, default=None, help="run in this (new, empty) directory and keep it")
    parser.add_argument("--exact", default=None, help="SONINE_EXACT for the run (table=off: the report solves "
                        "every exact eps, as without the package's table)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(args.keep or Path(tmp) / "work")
        work.mkdir(parents=True)
        os.environ.pop("SONINE_EXACT", None)
        if args.exact is not None:
            os.environ["SONINE_EXACT"] = args.exact
        os.environ.update(NUMBA_CACHE_DIR=str(Path(tmp) / "numba"), SONINE_CACHE_DIR=str(Path(tmp) / "hcs"),
                          MPLBACKEND="Agg")
        os.chdir(work)
        sonine = str(Path(sys.executable).parent / "sonine")
        globs: dict = {"__name__": "__tutorial__"}
        t_start = time.perf_counter()
        for kind, text in steps(PAGE.read_text(encoding="utf-8")):
            t0 = time.perf_counter()
            if kind == "python":
                exec(compile(text, "<tutorial>", "single" if "\n" not in text.strip() else "exec"), globs)
                label = text.strip().splitlines()[0]
            else:
                argv_ = shlex.split(text)
                subprocess.run([sonine, *argv_[1:]], check=True, stdout=subprocess.DEVNULL)
                label = "$ " + text
            print(f"{time.perf_counter() - t0:7.1f} s  {label[:90]}", file=sys.stderr)
        print(f"{time.perf_counter() - t_start:7.1f} s  total (wall, after the interpreter started)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
