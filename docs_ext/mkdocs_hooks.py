"""MkDocs hooks for the sonine site."""

from __future__ import annotations


def on_page_content(html, page, config, files):
    # click >= 8.3 reports "no default" as a sentinel; mkdocs-click prints it verbatim
    return html.replace("<td><code>Sentinel.UNSET</code></td>", "<td>–</td>")
