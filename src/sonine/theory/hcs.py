"""Deprecated import path of :mod:`sonine.theory.boltzmann`, the exact Boltzmann solver.

Every public name of the old module (solve_hcs, HCSSolution, Resolution, DEFAULT_TOLERANCE, ...)
is still served from here, with a DeprecationWarning on its first use.
"""

from __future__ import annotations

import warnings

from sonine.theory import boltzmann as _boltzmann

__all__ = list(_boltzmann.__all__)


def __getattr__(name: str):
    if name not in __all__:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    warnings.warn(f"sonine.theory.hcs is deprecated: import {name} from sonine.theory.boltzmann",
                  DeprecationWarning, stacklevel=2)
    value = globals()[name] = getattr(_boltzmann, name)
    return value
