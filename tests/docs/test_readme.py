"""The README is for a user: short, undated, with absolute links (it is the PyPI page too), and its
Python example runs as shown, in an empty directory."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
README = (ROOT / "README.md").read_text(encoding="utf-8")
URLS = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["urls"]
SITE = URLS["Documentation"].rstrip("/") + "/"
REPO = URLS["Repository"].rstrip("/") + "/"
RAW = REPO.replace("https://github.com/", "https://raw.githubusercontent.com/") + "main/"

_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def links() -> list[str]:
    return _LINK.findall(README)


def test_size_limits():
    lines = README.splitlines()
    assert len(lines) <= 150
    assert len(README) <= 10_000
    assert max(len(line) for line in lines) <= 200


def test_no_development_log():
    for pattern in (r"\b(19|20)\d\d-[01]\d-[0-3]\d\b", r"\bissue \d+", r"\.venv/bin", r"\btests/\w+",
                    r"not adopted", r"load average", r"\bSPEC\b", r"\bUTC\b"):
        assert not re.search(pattern, README, re.I), pattern


def test_install_and_the_two_commands():
    assert "pip install ." in README
    assert "make paper" in README and "make test" in README


def test_links_are_absolute_and_point_at_this_project():
    """PyPI shows the README with no repository around it: relative links and images would break."""
    found = links()
    assert found, "no links"
    for url in found:
        assert url.startswith("https://"), url
    # every link into the repository or the site names a file or page that exists here
    for url in found:
        if url.startswith(RAW):
            assert (ROOT / url[len(RAW):]).is_file(), url
        elif url.startswith(REPO + "blob/main/") or url.startswith(REPO + "tree/main/"):
            assert (ROOT / url.split("/main/", 1)[1]).exists(), url
        elif url.startswith(SITE):
            page = url[len(SITE):].split("#")[0]
            assert page.endswith(".html"), url  # the site is built without directory URLs
            assert (ROOT / "docs" / page.replace(".html", ".md")).is_file(), url
    images = re.findall(r"!\[[^\]]*\]\(([^)\s]+)\)", README)
    assert images and all(image.startswith(RAW) for image in images)


def test_site_anchors_exist(site):
    """Each #anchor of a README link into the site is an id on the built page."""
    for url in links():
        if url.startswith(SITE) and "#" in url:
            page, anchor = url[len(SITE):].split("#")
            html = (site / page).read_text(encoding="utf-8")
            assert f'id="{anchor}"' in html, url


def python_example() -> str:
    blocks = re.findall(r"^```python\n(.*?)^```", README, re.M | re.S)
    assert len(blocks) == 1, "the README has one Python example"
    return blocks[0]


def test_python_example_is_five_lines():
    assert len([line for line in python_example().splitlines() if line.strip()]) <= 5


def test_python_example_runs_with_no_files_at_hand(tmp_path):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, "-c", python_example()], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "a2 = " in proc.stdout and "DSMC a2 = " in proc.stdout
    assert list(tmp_path.iterdir()) == []  # it writes nothing either
