"""The tutorial notebook under docs/notebooks runs end to end (every code cell, in order, one namespace),
and the site shows it executed: its outputs on the page and the executed .ipynb to download."""

from __future__ import annotations

import json
import re
from pathlib import Path

NOTEBOOK = Path(__file__).resolve().parents[2] / "docs" / "notebooks" / "tutorial.md"


def code_cells() -> list[str]:
    import jupytext
    return [cell.source for cell in jupytext.read(NOTEBOOK).cells if cell.cell_type == "code"]


def test_tutorial_notebook_runs_end_to_end(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt
    monkeypatch.chdir(tmp_path)
    cells = code_cells()
    assert len(cells) >= 6
    namespace: dict = {"__name__": "__notebook__"}
    for number, source in enumerate(cells, 1):
        exec(compile(source, f"{NOTEBOOK.name}, code cell {number}", "exec"), namespace)
    # what the cells claim to have made
    table, tasks = namespace["table"], namespace["tasks"]
    assert list(table["eps"]) == namespace["EPS"]
    assert len(tasks) == len(namespace["EPS"]) * namespace["REPLICAS"]
    assert (tmp_path / "notebook_figures.png").stat().st_size > 10_000
    assert len(namespace["fig"].axes) == 2
    plt.close(namespace["fig"])


def test_site_shows_the_notebook_executed(site):
    """The page has the outputs of the build-time run (text, tables, the figure) and links the .ipynb."""
    page = site / "notebooks" / "tutorial.html"
    html = page.read_text(encoding="utf-8")
    images = re.findall(r'<img[^>]*src="(tutorial_files/[^"]+\.png)"', html)
    assert images, "no output image on the notebook page"
    for src in images:
        assert (page.parent / src).read_bytes().startswith(b"\x89PNG"), src
    assert html.count('<div class="notebook-output">') >= 6  # one per code cell that shows something
    assert "HierarchySolution(" in html and "SimulationResult(" in html  # printed and displayed text
    assert html.count("<table>") >= 3  # the DataFrames, as the site's own tables
    assert any('href="tutorial.ipynb"' in link and "download=" in link for link in re.findall(r"<a\b[^>]*>", html))
    assert "Traceback" not in html


def test_site_offers_the_executed_ipynb(site):
    """The download is a valid notebook with the page's code and every code cell's outputs, an image among them."""
    notebook = json.loads((site / "notebooks" / "tutorial.ipynb").read_text(encoding="utf-8"))
    assert notebook["nbformat"] == 4
    cells = [cell for cell in notebook["cells"] if cell["cell_type"] == "code"]
    assert ["".join(cell["source"]) for cell in cells] == code_cells()
    assert all(cell["execution_count"] for cell in cells)
    outputs = [output for cell in cells for output in cell["outputs"]]
    assert all(cell["outputs"] for cell in cells[1:])  # the first cell only imports and sets the scale
    assert not [output for output in outputs if output["output_type"] == "error"]
    assert any("image/png" in output.get("data", {}) for output in outputs)
    assert any("text/html" in output.get("data", {}) for output in outputs)
