"""Plain JSON values from numpy ones: the one conversion the store and the CLI share."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["jsonable"]


def jsonable(value, nonfinite_to_none: bool = False):
    """``value`` with numpy arrays, scalars and booleans turned into lists, ints, floats and bools.

    Dict keys become strings.  With ``nonfinite_to_none`` NaN and +-inf become None (JSON null);
    otherwise they stay floats (the store's canonical text writes them as NaN / Infinity).
    """
    if isinstance(value, dict):
        return {str(k): jsonable(v, nonfinite_to_none) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v, nonfinite_to_none) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist(), nonfinite_to_none)
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, (np.floating, float)):
        x = float(value)
        return None if nonfinite_to_none and not math.isfinite(x) else x
    return value
