r"""Initial states of a transient run: velocities (N, d) at temperature T0 = 1, total momentum zero.

* :class:`Maxwellian`: independent Gaussian components.
* :class:`SoninePrepared` (``a2=...``): a positive density with a chosen a2 over the whole
  admissible range a2 >= -2/(d+2):

  - a2 > 0: a mixture of two Maxwellians, weight p at temperature T1 = 1 + (1-p) Delta and
    1-p at T2 = 1 - p Delta (mean 1), for which a2 = p (1-p) Delta^2; p = 1/2 up to a2 = 1/2,
    p = 1/(1 + 2 a2) above, so that T2 > 0 for every a2;
  - a2 < 0: a mixture of a Maxwellian (weight 1-q) and a mono-energetic shell |v| = sqrt(d)
    (c^2 = d/2, weight q), for which a2 = -2 q/(d+2) at equal <c^2>; a2 = -2/(d+2) is the shell.

  a2 is that of the population; the realised a_k of the N sampled particles scatter about it
  (the run reports them).
* :class:`FromVelocities`: given velocities, e.g. from a ``.npy`` file of shape (N, d).

Units: m = 1, T = sum v^2 / (d N); the velocities are shifted to zero total momentum and scaled
to T = 1 (a2 and every a_k are scale-free, so the scaling changes none of them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sonine._validate import ParameterError, _finite_float, check_dim

__all__ = ["FromVelocities", "InitialState", "Maxwellian", "SoninePrepared", "as_initial", "a2_minimum"]


def a2_minimum(dim: int) -> float:
    """The smallest a2 of any positive density: -2/(d+2), that of the mono-energetic shell."""
    return -2.0 / (check_dim(dim) + 2.0)


def _normalised(v: np.ndarray) -> np.ndarray:
    v = v - v.mean(axis=0)
    t = float(np.sum(v * v)) / v.size
    if not t > 0.0:
        raise ParameterError("initial velocities must not all be equal (their temperature is 0)")
    return np.ascontiguousarray(v / math.sqrt(t))


class InitialState:
    """Base: :meth:`velocities` draws N velocities in d dimensions from a numpy Generator."""

    name = ""

    def velocities(self, rng: np.random.Generator, n: int, d: int) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def key(self) -> dict:
        return {"initial": self.name}


@dataclass(frozen=True)
class Maxwellian(InitialState):
    """The Maxwellian at T0 = 1."""

    name = "maxwellian"

    def velocities(self, rng, n, d):
        return _normalised(rng.standard_normal((n, d)))


def _unit_vectors(rng, n: int, d: int) -> np.ndarray:
    x = rng.standard_normal((n, d))
    return x / np.linalg.norm(x, axis=1, keepdims=True)


@dataclass(frozen=True)
class SoninePrepared(InitialState):
    """A positive density with the population value ``a2`` (see the module notes)."""

    a2: float = 0.0
    name = "a2"

    def __post_init__(self):
        object.__setattr__(self, "a2", _finite_float("a2", self.a2))

    def check(self, dim: int) -> None:
        lowest = a2_minimum(dim)
        if self.a2 < lowest - 1e-12:
            raise ParameterError(f"a2 must be >= -2/(d+2) = {lowest:.6g} for d = {dim} (the shell's a2), "
                                 f"got {self.a2!r}")

    def velocities(self, rng, n, d):
        self.check(d)
        if self.a2 >= 0.0:
            p = 0.5 if self.a2 <= 0.5 else 1.0 / (1.0 + 2.0 * self.a2)
            delta = math.sqrt(self.a2 / (p * (1.0 - p)))
            hot = rng.random(n) < p
            scale = np.where(hot, math.sqrt(1.0 + (1.0 - p) * delta), math.sqrt(1.0 - p * delta))
            return _normalised(rng.standard_normal((n, d)) * scale[:, None])
        q = min(1.0, -self.a2 * (d + 2.0) / 2.0)
        shell = rng.random(n) < q
        v = rng.standard_normal((n, d))
        v[shell] = math.sqrt(d) * _unit_vectors(rng, int(shell.sum()), d)
        return _normalised(v)

    def key(self) -> dict:
        return {"initial": self.name, "a2": self.a2}


@dataclass(frozen=True, eq=False)
class FromVelocities(InitialState):
    """Given velocities (N, d): the same N particles in every replica (only the collisions differ)."""

    v: np.ndarray = None
    source: str = "array"
    name = "velocities"

    def velocities(self, rng, n, d):
        v = np.asarray(self.v, dtype=float)
        if v.ndim != 2 or v.shape != (n, d):
            raise ParameterError(f"initial velocities must have shape (N, d) = ({n}, {d}), got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ParameterError("initial velocities must be finite numbers (found NaN or inf)")
        return _normalised(v)

    def key(self) -> dict:
        return {"initial": self.name, "source": self.source}


def _load_npy(path: Path) -> np.ndarray:
    try:
        v = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise ParameterError(f"initial: cannot read {path} as a .npy array of velocities ({exc})") from None
    if v.ndim != 2 or v.shape[1] not in (2, 3) or v.shape[0] < 2:
        raise ParameterError(f"initial: {path} must hold an array of shape (N, d), N >= 2, d = 2 or 3; "
                             f"got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ParameterError(f"initial: {path} holds NaN or inf")
    return v


def as_initial(initial=None) -> InitialState:
    """An :class:`InitialState` from one, from None ('maxwellian'), 'maxwellian', 'a2=X', a path
    to a ``.npy`` file, or an (N, d) array."""
    if initial is None or isinstance(initial, InitialState):
        return initial or Maxwellian()
    if isinstance(initial, np.ndarray):
        return FromVelocities(initial)
    text = str(initial).strip()
    if text == "maxwellian":
        return Maxwellian()
    if text.startswith("a2="):
        return SoninePrepared(text[3:])
    if text.endswith(".npy"):
        path = Path(text)
        return FromVelocities(_load_npy(path), source=str(path))
    raise ParameterError(f"initial must be 'maxwellian', 'a2=X' or a .npy file of velocities, got {initial!r}")
