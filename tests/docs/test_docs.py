"""The documentation site: it builds with warnings as errors, and every example on its pages runs.

Examples are fenced code blocks of two kinds, executed in page order in one
empty directory per page:

* ``pycon``: Python sessions (``>>>``), run as doctests;
* ``console``: ``$ sonine ...`` commands, run as subprocesses; their stdout is
  compared with the text below the command.

Both compare with doctest's checker, ELLIPSIS and NORMALIZE_WHITESPACE on.
Shell blocks (``sh``) are templates for other machines (make targets, SLURM);
the notebook under docs/notebooks runs in test_notebook.py.
"""

from __future__ import annotations

import doctest
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
#: Fence languages a page may use: executed ones, and non-executed templates/data.
EXECUTED = {"pycon", "console"}
NOT_EXECUTED = {"sh", "text", "bibtex", "yaml", "toml"}

_FENCE = re.compile(r"^(?P<indent> *)```(?P<lang>[\w-]*)[^\n]*\n(?P<body>.*?)^(?P=indent)```\s*$", re.M | re.S)


def pages() -> list[Path]:
    return sorted(p for p in DOCS.rglob("*.md") if "notebooks" not in p.parts)


def blocks(page: Path) -> list[tuple[str, str, int]]:
    """(language, body, line number) of each fenced block of a page."""
    text = page.read_text(encoding="utf-8")
    out = []
    for m in _FENCE.finditer(text):
        indent = len(m.group("indent"))
        body = "\n".join(line[indent:] for line in m.group("body").splitlines())
        out.append((m.group("lang"), body + "\n", text.count("\n", 0, m.start()) + 1))
    return out


def console_commands(body: str) -> list[tuple[str, str]]:
    """Split a console block into (command, expected stdout) pairs."""
    pairs: list[tuple[str, list[str]]] = []
    for line in body.splitlines():
        if line.startswith("$ "):
            pairs.append((line[2:], []))
        elif pairs:
            pairs[-1][1].append(line)
        elif line.strip():
            raise AssertionError(f"console block text before the first command: {line!r}")
    return [(cmd, "\n".join(want).strip("\n") + "\n" if any(w.strip() for w in want) else "") for cmd, want in pairs]


def run_command(command: str, cwd: Path) -> subprocess.CompletedProcess:
    argv = shlex.split(command)
    assert argv[0] == "sonine", f"console examples run sonine only, got {command!r}"
    env = {**os.environ, "MPLBACKEND": "Agg", "COLUMNS": "100"}
    entry = "import sys; from sonine.cli import main; sys.exit(main())"  # what the `sonine` script runs
    return subprocess.run([sys.executable, "-c", entry, *argv[1:]], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def test_every_code_block_is_executed_or_a_declared_template():
    seen = set()
    for page in pages():
        for lang, _body, line in blocks(page):
            assert lang in EXECUTED | NOT_EXECUTED, f"{page.relative_to(ROOT)}:{line}: fence language {lang!r}"
            seen.add(lang)
    assert EXECUTED <= seen  # the runner below has something to run


PAGES_WITH_EXAMPLES = [p for p in pages() if any(lang in EXECUTED for lang, _, _ in blocks(p))]


@pytest.mark.parametrize("page", PAGES_WITH_EXAMPLES, ids=lambda p: str(p.relative_to(DOCS)))
def test_page_examples(page, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    parser = doctest.DocTestParser()
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    checker = doctest.OutputChecker()
    globs: dict = {"__name__": "__docs__"}
    ran = 0
    for lang, body, line in blocks(page):
        where = f"{page.relative_to(ROOT)}:{line}"
        if lang == "pycon":
            test = parser.get_doctest(body, globs, where, str(page), line)
            result = runner.run(test, clear_globs=False)
            globs = test.globs  # DocTest copies its globals: carry them to the next block
            assert result.failed == 0, f"{where}: {result.failed} doctest example(s) failed (output above)"
            ran += result.attempted
        elif lang == "console":
            for command, want in console_commands(body):
                proc = run_command(command, tmp_path)
                assert proc.returncode == 0, f"{where}: `{command}` exited {proc.returncode}: {proc.stderr[-2000:]}"
                if want and not checker.check_output(want, proc.stdout, FLAGS):
                    pytest.fail(f"{where}: `{command}` printed\n{proc.stdout}\nexpected\n{want}")
                ran += 1
    assert ran > 0


def test_site_builds_strict(site):
    """`make docs`: the site builds with warnings as errors, with the generated references in it."""
    cli_page = (site / "reference" / "cli.html").read_text(encoding="utf-8")
    for command in ("theory", "run", "sweep", "export", "report", "paper", "bench"):
        assert f"sonine {command}" in cli_page  # generated from the click group, not retyped
    api_page = (site / "reference" / "api" / "simulate.html").read_text(encoding="utf-8")
    assert "simulate" in api_page and "collisions_per_particle" in api_page  # one page per module
