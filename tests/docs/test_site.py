"""What a newcomer meets besides the README: licence, citation, changelog, metadata, and a site
that reads offline from the file system, with rendered math, a gallery and a typed CLI reference."""

from __future__ import annotations

import importlib.util
import re
import tomllib
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import click
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
VERSION = PROJECT["version"]
FIGURES = sorted(p.name for p in (DOCS / "figures").glob("*.png"))
#: Pages written by others (the development notes) or generated from the docstrings.
NOT_OURS = {DOCS / "development.md"}


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "docs_ext" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class _Tags(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags: list[tuple[str, dict]] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))


def tags(html: str) -> list[tuple[str, dict]]:
    parser = _Tags()
    parser.feed(html)
    return parser.tags


# -- the files around the code -------------------------------------------------------------------

def test_licence_file_matches_the_metadata():
    assert PROJECT["license"] == "MIT"
    assert "LICENSE" in PROJECT["license-files"]
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("MIT License") and "Permission is hereby granted, free of charge" in text


def test_citation_file_cites_this_version_and_the_paper():
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    assert cff["cff-version"] == "1.2.0" and cff["type"] == "software"
    assert str(cff["version"]) == VERSION and cff["license"] == PROJECT["license"]
    assert cff["repository-code"] == PROJECT["urls"]["Repository"]
    (paper,) = [ref for ref in cff["references"] if ref["type"] == "article"]
    assert (paper["doi"], paper["volume"], paper["start"], paper["year"]) == ("10.1209/epl/i2005-10555-6", 74, 424, 2006)


def test_cite_page_has_bibtex_for_both_at_this_version():
    page = (DOCS / "how-to" / "cite.md").read_text(encoding="utf-8")
    assert "@article{BrilliantovPoeschel2006" in page and "@software{sonine" in page
    assert re.search(r"version\s*=\s*\{" + re.escape(VERSION) + r"\}", page)


def test_changelog_and_project_urls():
    assert (ROOT / "CHANGELOG.md").read_text(encoding="utf-8").startswith("# Changelog")
    assert {"Homepage", "Documentation", "Repository", "Issues", "Changelog"} <= set(PROJECT["urls"])
    assert all(url.startswith("https://") for url in PROJECT["urls"].values())


def test_make_docs_installs_only_the_docs_extra():
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    (docs_rule,) = re.findall(r"^docs:(.*)$", makefile, re.M)
    stamp = docs_rule.split()
    assert stamp == ["$(DOCS_STAMP)"]
    recipe = re.search(r"^\$\(DOCS_STAMP\):.*\n((?:\t.*\n)+)", makefile, re.M).group(1)
    assert "'.[docs]'" in recipe and "touch $(DOCS_STAMP)" in recipe


# -- the site's sources ---------------------------------------------------------------------------

SOURCES = sorted(p for p in DOCS.rglob("*.md") if p not in NOT_OURS)


@pytest.mark.parametrize("page", SOURCES, ids=lambda p: str(p.relative_to(DOCS)))
def test_sources_cite_no_spec_issue_or_date(page):
    text = page.read_text(encoding="utf-8")
    assert not re.search(r"\bSPEC\b", text)
    assert not re.search(r"\bissue \d+", text, re.I)
    assert not re.search(r"\b(19|20)\d\d-[01]\d-[0-3]\d\b", text)
    assert not re.search(r"\b\d\d:\d\d UTC\b", text)


def test_physics_page_math_is_latex_not_code():
    """Formulas are arithmatex math, not indented code blocks of pseudo-LaTeX."""
    text = (DOCS / "physics.md").read_text(encoding="utf-8")
    assert text.count("$$") >= 12
    assert not re.search(r"^    \S.*[=∼]", text, re.M)  # no formula left in a code box


# -- the built site -------------------------------------------------------------------------------

def pages(site: Path) -> list[Path]:
    """The site's pages; 404.html links from the server root, wherever it is shown."""
    return sorted(p for p in site.rglob("*.html") if p.name != "404.html")


def test_links_work_from_the_file_system(site):
    """With directory URLs a file:// link to a page opens a folder listing: every link names a file."""
    for page in pages(site):
        for tag, attrs in tags(page.read_text(encoding="utf-8")):
            url = attrs.get("href") if tag in {"a", "link"} else attrs.get("src") if tag in {"img", "script"} else None
            if not url or url.startswith(("#", "mailto:")):
                continue
            parts = urlsplit(url)
            if parts.scheme or parts.netloc:
                assert tag == "a", f"{page.relative_to(site)}: {tag} loads {url} from the network"
                continue
            target = (page.parent / unquote(parts.path)).resolve()
            assert target.is_file(), f"{page.relative_to(site)}: {url} is not a file of the site"


def test_no_page_loads_a_script_from_the_network(site):
    index = (site / "index.html").read_text(encoding="utf-8")
    assert "javascripts/file-protocol.js" in index
    for page in site.rglob("*.html"):
        assert not re.search(r'<script[^>]+src="(https?:)?//', page.read_text(encoding="utf-8")), page


def test_math_is_marked_and_mathjax_is_served_from_the_site(site):
    hooks = _load("mkdocs_hooks")
    assert (site / hooks.MATHJAX_URI).stat().st_size > 1_000_000
    for name in ("physics.html", "errors.html"):
        html = (site / name).read_text(encoding="utf-8")
        assert html.count('class="arithmatex"') >= 10, name
        assert hooks.MATHJAX_URI in html and "javascripts/mathjax-config.js" in html


def test_gallery_shows_every_figure(site):
    html = (site / "gallery.html").read_text(encoding="utf-8")
    shown = [attrs["src"] for tag, attrs in tags(html) if tag == "img" and "gallery" in attrs.get("class", "")]
    assert sorted(Path(src).name for src in shown) == FIGURES
    for src in shown:
        assert (site / src).is_file()


def test_version_in_the_footer(site):
    for page in ("index.html", "physics.html", "reference/cli.html"):
        assert f"sonine {VERSION}" in (site / page).read_text(encoding="utf-8")


def test_tables_keep_their_columns(site):
    """A `|` in a cell (|g.e| in a help text) would split the row: every body row has its header's width."""
    for page in pages(site):
        html = page.read_text(encoding="utf-8")
        for table in re.findall(r"<table>(.*?)</table>", html, re.S):
            width = len(re.findall(r"<th\b", table))
            for row in re.findall(r"<tr>(.*?)</tr>", table, re.S)[1:]:
                assert len(re.findall(r"<td\b", row)) == width, f"{page.relative_to(site)}: {row[:200]}"


def test_cli_reference_types_and_defaults(site):
    html = (site / "reference" / "cli.html").read_text(encoding="utf-8")
    rows = []
    for row in re.findall(r"<tr>(.*?)</tr>", html, re.S):
        cells = re.findall(r"<td>(.*?)</td>", row, re.S)
        name = re.match(r"<code>(--[\w-]+)</code>", cells[0]) if len(cells) == 4 else None
        if name:
            rows.append((name.group(1), cells[1], cells[3]))
    assert len(rows) > 40
    types = {name: kind for name, kind, _ in rows}
    for name in ("--particles", "--max-replicas", "--seed", "--replicas"):
        assert types[name].startswith("INT"), (name, types[name])
    for name in ("--collisions", "--warmup", "--tolerance", "--target-error", "--target-power", "--friction"):
        assert types[name].startswith("FLOAT"), (name, types[name])
    assert not any(kind.strip() in {"text", "number", "integer", "float", "boolean"} for kind in types.values())
    assert "Sentinel" not in html and "<td>None</td>" not in html
    defaults = {name: default for name, _, default in rows}
    assert defaults["--seed"] == "<code>1</code>" and defaults["--store"] == "required"


def test_every_text_option_of_the_cli_is_declared():
    """A new option that the CLI takes as text must say what it holds (docs_ext/cli_reference.py)."""
    from sonine.cli import cli

    reference = _load("cli_reference")
    declared = set(reference.VALUE_TYPES) | reference.TEXT_OPTIONS

    def options(command):
        yield from (p for p in command.params if isinstance(p, click.Option))
        for sub in getattr(command, "commands", {}).values():
            yield from options(sub)

    loose = {opt.opts[-1] for opt in options(cli)
             if not opt.is_flag and (opt.type is click.STRING or opt.type.name == "number")}
    assert loose <= declared, loose - declared
