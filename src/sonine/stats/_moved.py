"""Old import paths of names that moved: a module ``__getattr__`` that forwards them and warns.

A module whose names now live elsewhere keeps only ``__getattr__ = forward(__name__, target)``:
``from old import name`` then returns the new object and warns once per name with a
DeprecationWarning that gives the new path (the value is then kept in the old module, so a
second read is a plain attribute).
"""

from __future__ import annotations

import importlib
import sys
import warnings

__all__ = ["forward"]


def forward(old: str, target):
    """A module ``__getattr__`` for the module named ``old``.

    target: the module name every name moved to, or {name: module name} where only those
    names moved (any other name raises AttributeError as usual).
    """

    def __getattr__(name: str):
        where = target if isinstance(target, str) else target.get(name)
        if where is None or name.startswith("__"):
            raise AttributeError(f"module {old!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(where), name)
        warnings.warn(f"{old}.{name} has moved to {where}.{name}; import it from there",
                      DeprecationWarning, stacklevel=2)
        setattr(sys.modules[old], name, value)
        return value

    return __getattr__
