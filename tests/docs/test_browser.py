"""The built site in a real browser, opened from the file system as a reader would open it.

Headless Chromium loads each page from file://, runs its scripts (MathJax, the search) for a
few seconds of virtual time and prints the resulting DOM. The tests skip only where no
Chromium is installed (Debian: `apt-get install chromium`).
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

BROWSER = next((shutil.which(name) for name in ("chromium", "chromium-browser", "google-chrome")
                if shutil.which(name)), None)
pytestmark = pytest.mark.skipif(BROWSER is None, reason="no Chromium installed")
FIGURES = sorted(p.name for p in (Path(__file__).resolve().parents[2] / "docs" / "figures").glob("*.png"))


def dom(url: str, budget_ms: int = 15000) -> str:
    """The DOM of a page after its scripts have run (`--virtual-time-budget`)."""
    proc = subprocess.run(
        [BROWSER, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-extensions",
         f"--virtual-time-budget={budget_ms}", "--dump-dom", url],
        capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "<html" in proc.stdout, proc.stderr[-2000:]
    return proc.stdout


def test_a_navigation_link_lands_on_a_page(site):
    home = dom((site / "index.html").as_uri(), budget_ms=2000)
    hrefs = re.findall(r'<a href="([^"#]+\.html)" class="md-nav__link', home)
    assert "physics.html" in hrefs
    page = dom((site / "physics.html").as_uri(), budget_ms=2000)
    assert "<title>Physics - sonine</title>" in page
    assert 'class="md-content"' in page  # a page of the site, not a folder listing


def test_math_is_rendered(site):
    page = dom((site / "physics.html").as_uri(), budget_ms=30000)
    assert page.count("<mjx-container") >= 30
    assert not re.search(r"<g [^>]*data-mml-node=\"merror\"", page)  # no TeX error box anywhere


def test_gallery_images_are_there(site):
    page = dom((site / "gallery.html").as_uri(), budget_ms=2000)
    shown = re.findall(r'<img[^>]*src="figures/([^"]+\.png)"', page)
    assert sorted(shown) == FIGURES
    assert all((site / "figures" / name).stat().st_size > 10_000 for name in shown)


def test_the_search_box_is_hidden_from_the_file_system(site):
    page = dom((site / "index.html").as_uri())
    assert re.search(r'<html[^>]*class="[^"]*sonine-file', page)  # the stylesheet hides the search there
