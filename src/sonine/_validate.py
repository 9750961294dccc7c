"""Parameter checks shared by the API and the CLI.

Every check raises :class:`ParameterError` with one line that names the
parameter and its allowed range; the CLI prints that line and exits with 2.
"""

from __future__ import annotations

import math
from decimal import Decimal, InvalidOperation

import numpy as np

__all__ = [
    "RUN_NAMES",
    "check_times",
    "parse_times",
    "check_run",
    "check_sample_interval",
    "SonineError",
    "ParameterError",
    "check_restitution",
    "check_dim",
    "check_particles",
    "check_positive",
    "parse_eps",
]


class SonineError(Exception):
    """An error a user can act on; the CLI prints its one-line message and exits 2."""


class ParameterError(SonineError, ValueError):
    """A parameter outside its allowed range; the message is one line."""


def _finite_float(name: str, value) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ParameterError(f"{name} must be a finite number, got {value!r}")
    return x


def check_restitution(value, name: str = "eps") -> float:
    """Coefficient of restitution: a finite number in (0, 1]."""
    x = _finite_float(name, value)
    if not 0.0 < x <= 1.0:
        raise ParameterError(f"{name} (restitution) must lie in (0, 1], got {value!r}")
    return x


def check_dim(value, name: str = "dim") -> int:
    """Spatial dimension: 2 (disks) or 3 (spheres)."""
    try:
        d = int(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be 2 or 3, got {value!r}") from None
    if d != value and str(d) != str(value).strip():
        raise ParameterError(f"{name} must be 2 or 3, got {value!r}")
    if d not in (2, 3):
        raise ParameterError(f"{name} must be 2 or 3, got {value!r}")
    return d


def check_particles(value, name: str = "particles", maximum: int | None = None) -> int:
    """Particle count: an integer >= 2 (accepts 1e5-style floats that are integers)."""
    x = _finite_float(name, value)
    if x != int(x):
        raise ParameterError(f"{name} must be an integer >= 2, got {value!r}")
    n = int(x)
    if n < 2:
        raise ParameterError(f"{name} must be an integer >= 2, got {value!r}")
    if maximum is not None and n > maximum:
        raise ParameterError(
            f"{name} must be an integer in [2, {maximum}] (memory of this machine), got {value!r}"
        )
    return n


def check_positive(value, name: str, allow_zero: bool = False) -> float:
    """A finite number > 0 (or >= 0 with ``allow_zero``)."""
    x = _finite_float(name, value)
    if x < 0 or (x == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ParameterError(f"{name} must be a finite number {bound}, got {value!r}")
    return x


#: The most values one ``start:stop:step`` range may hold (a grid of step 1e-6 on (0, 1] has 1e6).
MAX_GRID = 1_000_001


def check_sample_interval(value, name: str = "sample_interval_cpp") -> float:
    """A sampling interval in collisions per particle, in (0, 1]."""
    x = check_positive(value, name)
    if x > 1.0:
        raise ParameterError(f"{name} must lie in (0, 1] collisions per particle, got {value!r}")
    return x


#: The API's names of the run parameters (the CLI passes its flags' names instead).
RUN_NAMES = {"dim": "dim", "particles": "particles", "collisions": "collisions_per_particle",
             "warmup": "warmup_cpp", "interval": "sample_interval_cpp"}


def check_run(dim, particles, collisions, warmup, interval, names=None, max_particles=None):
    """(d, N, cpp, warm-up cpp or None, interval cpp) of one DSMC run, each checked, errors naming ``names``.

    d in {2, 3}; N >= 2 (at most ``max_particles(d)`` when given); cpp > 0; warm-up >= 0 or None
    (the engine's default); interval in (0, 1].
    """
    n_ = {**RUN_NAMES, **(names or {})}
    d = check_dim(dim, n_["dim"])
    n = check_particles(particles, n_["particles"], maximum=None if max_particles is None else max_particles(d))
    cpp = check_positive(collisions, n_["collisions"])
    warm = None if warmup is None else check_positive(warmup, n_["warmup"], allow_zero=True)
    return d, n, cpp, warm, check_sample_interval(interval, n_["interval"])


def _decimal(name: str, text: str, allowed: str = "(0, 1]") -> Decimal:
    try:
        d = Decimal(text.strip())
    except InvalidOperation:
        raise ParameterError(f"{name} must be numbers in {allowed} (a value, a comma list or start:stop:step), "
                             f"got {text!r}") from None
    if not d.is_finite():
        raise ParameterError(f"{name} must be a finite number in {allowed}, got {text!r}")
    return d


def parse_grid(text: str, name: str, allowed: str, check) -> np.ndarray:
    """Parse a grid option: a value, a comma list, or an inclusive ``start:stop:step`` range.

    Ranges are built in decimal arithmetic and converted once, so ``0.1:1.0:0.01`` is exactly
    the 91 floats 0.10, 0.11, ..., 1.00 with no drift.  ``allowed`` names the range in the
    messages; ``check(text, name)`` checks every value (one line, ParameterError).
    """
    text = str(text).strip()
    if not text:
        raise ParameterError(f"{name} must be a value, a comma list or start:stop:step in {allowed}")
    values: list[Decimal] = []
    for part in text.split(","):
        part = part.strip()
        if ":" in part:
            fields = part.split(":")
            if len(fields) != 3 or not all(f.strip() for f in fields):
                raise ParameterError(
                    f"{name} range must be start:stop:step with values in {allowed}, got {part!r}"
                )
            start, stop, step = (_decimal(name, f, allowed) for f in fields)
            if step <= 0 or stop < start:
                raise ParameterError(
                    f"{name} range start:stop:step needs step > 0 and stop >= start, got {part!r}"
                )
            count = int((stop - start) / step)
            if count + 1 > MAX_GRID:
                raise ParameterError(
                    f"{name} range {part!r} has {count + 1} values; at most {MAX_GRID} values are allowed"
                )
            grid = [start + i * step for i in range(count + 1)]
            if stop - grid[-1] != 0:
                raise ParameterError(
                    f"{name} range {part!r}: stop is not start + an integer number of steps"
                )
            values.extend(grid)
        else:
            values.append(_decimal(name, part, allowed))
    for raw in values:
        check(str(raw), name)
    return np.array([float(v) for v in values])


def parse_eps(text: str, name: str = "eps") -> np.ndarray:
    """Parse ``--eps`` (:func:`parse_grid`): every value must lie in (0, 1]."""
    return parse_grid(text, name, "(0, 1]", check_restitution)


def check_times(times) -> np.ndarray:
    """Times s >= 0 in collisions per particle, strictly increasing, finite; at least one."""
    try:
        values = [_finite_float("times", x) for x in np.atleast_1d(np.asarray(times, dtype=object)).ravel()]
    except ParameterError:
        raise ParameterError(f"times must be finite numbers >= 0 in increasing order, got {times!r}") from None
    s = np.array(values, dtype=float)
    if s.size == 0:
        raise ParameterError("times must list at least one time s >= 0 (collisions per particle)")
    if np.any(s < 0):
        raise ParameterError(f"times must be >= 0 collisions per particle, got {s[s < 0][0]:g}")
    if np.any(np.diff(s) <= 0):
        raise ParameterError("times must be in strictly increasing order")
    return s


def parse_times(text: str) -> np.ndarray:
    """A comma list of times and 'log:a:b:n' groups (n log-spaced times from a > 0 to b, both included),
    e.g. '0.5,1,2', 'log:0.1:10:5' or '0,log:0.05:20:13'; strictly increasing, >= 0."""
    times = []
    for item in (x.strip() for x in str(text).split(",")):
        if not item:
            continue
        if not item.startswith("log:"):
            times.append(item)
            continue
        parts = item.split(":")
        if len(parts) != 4:
            raise ParameterError(f"times must be 'log:a:b:n', got {item!r}")
        a, b = _finite_float("times", parts[1]), _finite_float("times", parts[2])
        try:
            n = int(parts[3])
        except ValueError:
            raise ParameterError(f"times: n of 'log:a:b:n' must be an integer >= 2, got {parts[3]!r}") from None
        if not (0 < a < b) or n < 2:
            raise ParameterError(f"times 'log:a:b:n' needs 0 < a < b and n >= 2, got {item!r}")
        times += list(np.geomspace(a, b, n))
    return check_times(times)
