"""The tutorial notebook under docs/notebooks runs end to end (every code cell, in order, one namespace)."""

from __future__ import annotations

from pathlib import Path

NOTEBOOK = Path(__file__).resolve().parents[2] / "docs" / "notebooks" / "tutorial.md"


def test_tutorial_notebook_runs_end_to_end(tmp_path, monkeypatch):
    import jupytext
    monkeypatch.chdir(tmp_path)
    notebook = jupytext.read(NOTEBOOK)
    cells = [cell for cell in notebook.cells if cell.cell_type == "code"]
    assert len(cells) >= 6
    namespace: dict = {"__name__": "__notebook__"}
    for number, cell in enumerate(cells, 1):
        exec(compile(cell.source, f"{NOTEBOOK.name}, code cell {number}", "exec"), namespace)
    # what the cells claim to have made
    table, tasks = namespace["table"], namespace["tasks"]
    assert list(table["eps"]) == namespace["EPS"]
    assert len(tasks) == len(namespace["EPS"]) * namespace["REPLICAS"]
    assert (tmp_path / "notebook_figures.png").stat().st_size > 10_000
    assert len(namespace["fig"].axes) == 2
