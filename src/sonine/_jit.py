"""The one place for Numba options.

Every compiled kernel in sonine is decorated with :func:`njit` from here, so the
options (on-disk caching, numpy error model) are set once.  ``fastmath`` is not
enabled by default: it is only used where a kernel is written for it.
"""

from __future__ import annotations

import numba

_OPTIONS = {"cache": True, "error_model": "numpy", "nogil": True}


def njit(*args, **kwargs):
    """``numba.njit`` with sonine's default options (cache, numpy error model, nogil)."""
    options = {**_OPTIONS, **kwargs}
    if args and callable(args[0]) and len(args) == 1:
        return numba.njit(**options)(args[0])
    return numba.njit(*args, **options)
