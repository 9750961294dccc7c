"""Text a user reads cites nothing the user does not have.

The docstrings of public names (rendered on the site by mkdocstrings), ``sonine --help`` and the
help of every subcommand (rendered on the site's command-line page) and the package's message
strings must not point to the project's internal notes ("SPEC"), its tickets ("issue 12"), a
date, or a README that a pip user never sees.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import re
import warnings
from pathlib import Path

import click
from click.testing import CliRunner

import sonine
from sonine.cli import cli

FORBIDDEN = {
    "internal notes": re.compile(r"\bSPEC\b"),
    "ticket": re.compile(r"\b[Ii]ssue #?\d+"),
    "date": re.compile(r"\b20\d\d-\d\d-\d\d\b"),
    "README": re.compile(r"\bREADME\b"),
}


def _offences(text: str | None) -> list[str]:
    """The forbidden references in ``text``, each as 'kind: matched text'."""
    if not text:
        return []
    return [f"{kind}: {m.group(0)!r}" for kind, rx in FORBIDDEN.items() for m in rx.finditer(text)]


def _is_private(dotted: str) -> bool:
    return any(part.startswith("_") for part in dotted.split("."))


def _public_modules():
    """(name, module) of every public module of the package, deprecation shims excepted.

    A shim (a module whose names moved elsewhere) may warn on import; such a module is skipped.
    Its names are never read through its forwarding ``__getattr__``: the walk below only looks
    at what a module really holds (``vars``), so reading a shim never warns either.
    """
    names = ["sonine"] + [info.name for info in pkgutil.walk_packages(sonine.__path__, prefix="sonine.")]
    out = []
    for name in names:
        if _is_private(name):
            continue
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            module = importlib.import_module(name)
        if any(issubclass(w.category, DeprecationWarning) for w in caught):
            continue
        out.append((name, module))
    return out


def _ours(obj) -> bool:
    return str(getattr(obj, "__module__", "") or "").split(".")[0] == "sonine"


def _members(cls):
    """(name, docstring) of the public methods and properties a class defines, and of its __init__."""
    for name, attr in vars(cls).items():
        if name.startswith("_") and name != "__init__":
            continue
        if isinstance(attr, (staticmethod, classmethod)):
            attr = attr.__func__
        if isinstance(attr, property) or inspect.isfunction(attr) or hasattr(attr, "py_func"):
            yield name, attr.__doc__


def _public_docstrings():
    """{'where': docstring} for public modules, their public functions and classes and the classes' methods."""
    docs, seen = {}, set()
    for name, module in _public_modules():
        docs[name] = module.__doc__
        for attr, obj in list(vars(module).items()):
            if attr.startswith("_") or inspect.ismodule(obj) or not _ours(obj) or id(obj) in seen:
                continue
            if not (inspect.isclass(obj) or callable(obj)):
                continue
            seen.add(id(obj))
            where = f"{obj.__module__}.{getattr(obj, '__qualname__', attr)}"
            docs[where] = obj.__doc__
            if inspect.isclass(obj):
                for method, doc in _members(obj):
                    docs[f"{where}.{method}"] = doc
    return docs


def _commands(group: click.Group, path=()):
    """Every command path below ``group``, the group itself first."""
    yield path
    ctx = click.Context(group)
    for name in group.list_commands(ctx):
        command = group.get_command(ctx, name)
        if isinstance(command, click.Group):
            yield from _commands(command, (*path, name))
        elif command is not None:
            yield (*path, name)


def test_public_docstrings_cite_nothing_internal():
    docs = _public_docstrings()
    assert len(docs) > 50, "the walk found too few public names"
    bad = {where: found for where, doc in docs.items() if (found := _offences(doc))}
    assert not bad, "docstrings of public names cite internal references:\n" + "\n".join(
        f"  {where}: {', '.join(found)}" for where, found in sorted(bad.items()))


def test_cli_help_cites_nothing_internal():
    runner = CliRunner()
    paths = list(_commands(cli))
    assert len(paths) > 5, "the walk found too few subcommands"
    bad = {}
    for path in paths:
        result = runner.invoke(cli, [*path, "--help"], prog_name="sonine")
        assert result.exit_code == 0, (path, result.output)
        if found := _offences(result.output):
            bad[" ".join(("sonine", *path))] = found
    assert not bad, "--help cites internal references:\n" + "\n".join(
        f"  {cmd} --help: {', '.join(found)}" for cmd, found in sorted(bad.items()))


def _string_literals(path: Path):
    """(line, text) of every string constant in a source file: messages, help texts and docstrings."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            yield node.lineno, node.value


def test_messages_cite_nothing_internal():
    """Messages a user may read (errors, warnings, progress lines) are string literals in the source."""
    root = Path(sonine.__file__).parent
    bad = [f"  {path.relative_to(root).as_posix()}:{line}: {', '.join(found)}"
           for path in sorted(root.rglob("*.py")) for line, text in _string_literals(path) if (found := _offences(text))]
    assert not bad, "string literals in src/sonine cite internal references:\n" + "\n".join(bad)
