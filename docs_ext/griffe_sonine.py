"""Griffe extension for sonine's docstrings (used by mkdocstrings when building the site).

sonine's numpy-style sections often put the description on the name's line,
``name : eps in (0, 1], the coefficient ...``, where numpy style expects a type.
This rewrites such entries to ``name`` + an indented description, so the type
column shows the signature's annotation and the text lands in the description.
Entries whose text after the colon reads like a type (``str or pathlib.Path``,
``bool``, ``int, optional``) are left alone.  Sphinx roles (``:func:`x```) become
plain code, since Markdown does not read them.
"""

from __future__ import annotations

import re

from griffe import Extension

_SECTIONS = {"Parameters", "Attributes", "Other Parameters", "Returns", "Yields", "Raises"}
_ENTRY = re.compile(r"^(?P<indent>)(?P<name>[A-Za-z_][\w, ]*?)\s+:\s+(?P<text>.+)$")
_ROLE = re.compile(r":(?:func|class|meth|mod|data|attr|obj|exc):`~?([^`]+)`")
_TYPE = re.compile(r"^[\w.\[\]]+(\s*(or|\|)\s*[\w.\[\]]+)*(, optional)?$")


def _rewrite(doc: str) -> str:
    lines = doc.splitlines()
    out, section = [], None
    for i, line in enumerate(lines):
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        if nxt.strip() and set(nxt.strip()) == {"-"} and line.strip() in _SECTIONS:
            section = line.strip()
        m = _ENTRY.match(line) if section in {"Parameters", "Attributes", "Other Parameters"} else None
        if m and not _TYPE.match(m.group("text").strip()):
            out += [f"{m.group('indent')}{m.group('name')}", f"{m.group('indent')}    {m.group('text')}"]
            continue
        out.append(line)
    return _ROLE.sub(lambda m: f"`{m.group(1)}`", "\n".join(out))


class NumpyDescriptions(Extension):
    def on_instance(self, *, node, obj, agent, **kwargs):
        if obj.docstring is not None:
            obj.docstring.value = _rewrite(obj.docstring.value)
