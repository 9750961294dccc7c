"""MkDocs hook: the site's notebooks executed at build time, with their outputs and an .ipynb to download.

``docs/notebooks/*.md`` are Jupytext Markdown notebooks. At each build every one is converted to
a notebook (jupytext), run top to bottom in a fresh IPython kernel (nbclient) inside a temporary
directory, and then

* written into the site beside its page, executed, as ``<name>.ipynb``, linked from the page;
* rendered into its page: code cells as Python blocks, each followed by its outputs -- text as
  text blocks, DataFrames as Markdown tables, images as PNG files of the site.

A cell that raises fails the build, so the page never shows a traceback. The notebooks are
written to run at a small scale (seconds), which keeps ``mkdocs build`` quick.
"""

from __future__ import annotations

import base64
import os
import re
import tempfile
from html.parser import HTMLParser
from pathlib import Path, PurePosixPath

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File

#: The folder of docs/ whose Markdown pages are notebooks.
NOTEBOOKS = "notebooks/"
#: The longest a single cell may run at build time, in seconds.
CELL_TIMEOUT = 300
#: The class of the block that holds a cell's outputs (styled by docs/notebooks/notebook.css).
OUTPUT_CLASS = "notebook-output"


def execute(source: str, name: str):
    """The notebook of the Jupytext Markdown ``source``, executed in a fresh kernel in a scratch directory."""
    try:
        import ipykernel  # noqa: F401 (the kernel nbclient starts)
        import jupytext
        import nbclient
        from traitlets.config import Config
    except ImportError:
        raise PluginError("the notebook pages are executed at build time: pip install -e '.[docs]' "
                          "(jupytext, nbclient and ipykernel)") from None
    notebook = jupytext.reads(source, fmt="md")
    notebook.metadata.pop("jupytext", None)  # the download is a plain notebook, paired with nothing
    with tempfile.TemporaryDirectory(prefix="sonine-notebook-") as scratch:
        # the kernel talks over Unix sockets in the scratch directory, not over local TCP ports
        kernel = Config({"KernelManager": {"transport": "ipc", "ip": str(Path(scratch) / "kernel")}})
        client = nbclient.NotebookClient(notebook, config=kernel, kernel_name="python3", timeout=CELL_TIMEOUT,
                                         resources={"metadata": {"path": scratch}})
        # figures inline, as in Jupyter, whatever backend the build's environment names
        env = {**os.environ, "MPLBACKEND": "module://matplotlib_inline.backend_inline"}
        try:
            client.execute(env=env)
        except nbclient.exceptions.CellExecutionError as error:
            raise PluginError(f"{name}: a cell failed at build time\n{error}") from None
    return notebook


def fence(text: str, lang: str) -> str:
    """``text`` as a fenced code block, the fence longer than any run of backticks inside."""
    ticks = "`" * max(3, 1 + max((len(run) for run in re.findall(r"`+", text)), default=0))
    return f"{ticks}{lang}\n{text.rstrip()}\n{ticks}"


class _Table(HTMLParser):
    """The cells of a simple HTML table (a pandas DataFrame's ``text/html``), row by row."""

    def __init__(self):
        super().__init__()
        self.rows: list[list[str]] = []
        self.header_rows = 0
        self.simple = True
        self._cell: list[str] | None = None
        self._in_head = False
        self.tables = 0

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self.tables += 1
        elif tag == "thead":
            self._in_head = True
        elif tag == "tr":
            self.rows.append([])
            self.header_rows += self._in_head
        elif tag in {"th", "td"}:
            self.simple &= not any(key in {"colspan", "rowspan"} for key, _ in attrs)
            self._cell = []

    def handle_endtag(self, tag):
        if tag == "thead":
            self._in_head = False
        elif tag in {"th", "td"} and self._cell is not None and self.rows:
            self.rows[-1].append(" ".join("".join(self._cell).split()))
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def markdown_table(html: str) -> str | None:
    """The HTML table as a Markdown table, or None where it is not one header row over plain rows."""
    parser = _Table()
    parser.feed(html)
    rows = parser.rows
    if parser.tables != 1 or not parser.simple or parser.header_rows != 1 or len(rows) < 2:
        return None
    if len({len(row) for row in rows}) != 1:
        return None

    def line(cells):
        return "| " + " | ".join(cell.replace("|", r"\|") for cell in cells) + " |"

    return "\n".join([line(rows[0]), line(["---:"] * len(rows[0])), *map(line, rows[1:])])


def render_output(output, image_uri: str, images: dict[str, bytes], alt: str) -> str:
    """One output of a code cell as Markdown; an image is added to ``images`` under ``image_uri``."""
    if output.output_type == "stream":
        return fence(output.text, "text")
    data = output.get("data", {})
    if "image/png" in data:
        images[image_uri] = base64.b64decode(data["image/png"])
        return f"![{alt}]({image_uri})"
    if "text/html" in data and (table := markdown_table(data["text/html"])):
        return table
    if "text/markdown" in data:
        return data["text/markdown"]
    if "text/plain" in data:
        return fence(data["text/plain"], "text")
    return ""


def render(notebook, stem: str, images: dict[str, bytes]) -> str:
    """The executed notebook as the page's Markdown, a download link under its title.

    ``stem`` is the notebook's name (the page is ``stem.md``, the download ``stem.ipynb``);
    image outputs go to ``images``, keyed by their path in the site relative to the page's folder.
    """
    blocks: list[str] = []
    download = f"[Download this notebook, executed ({stem}.ipynb)]({stem}.ipynb){{ .md-button download=\"{stem}.ipynb\" }}"
    code_cells = 0
    for cell in notebook.cells:
        if cell.cell_type == "markdown":
            text = cell.source
            if download and re.match(r"#\s", text):
                title, _, rest = text.partition("\n")
                text = f"{title}\n\n{download}\n\n{rest.lstrip()}"
                download = ""
            blocks.append(text)
        elif cell.cell_type == "code":
            code_cells += 1
            blocks.append(fence(cell.source, "python"))
            shown = [render_output(output, f"{stem}_files/cell-{code_cells}-{number}.png", images,
                                   f"Output of code cell {code_cells}")
                     for number, output in enumerate(cell.get("outputs", []), 1)]
            shown = [block for block in shown if block]
            if shown:
                blocks.append(f'<div class="{OUTPUT_CLASS}" markdown>\n\n' + "\n\n".join(shown) + "\n\n</div>")
    if download:
        blocks.insert(0, download)
    return "\n\n".join(blocks) + "\n"


def on_files(files, config):
    for page in [file for file in files.documentation_pages() if file.src_uri.startswith(NOTEBOOKS)]:
        stem = PurePosixPath(page.src_uri).stem
        folder = PurePosixPath(page.src_uri).parent
        notebook = execute(page.content_string, page.src_uri)
        import nbformat  # a dependency of jupytext, there once execute() ran
        images: dict[str, bytes] = {}
        page.content_string = render(notebook, stem, images)
        for uri, png in images.items():
            files.append(File.generated(config, str(folder / uri), content=png))
        files.append(File.generated(config, str(folder / f"{stem}.ipynb"), content=nbformat.writes(notebook)))
    return files
