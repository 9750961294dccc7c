r"""The state of one DSMC run and how it starts.

A :class:`RunState` holds everything the kernels advance in place: the velocities, the
xoshiro256++ words of the collision stream, the majorant and the histogram's bin width
(``aux``, slots named in :mod:`sonine.dsmc.kernels`), the counters, and the fast
backend's speed classes.  A driven run also has ``rows`` (velocity and last-advance time
per particle, one cache line each) and a ``clock`` (physical time and noise parameters).

Seeds.  A run's :class:`numpy.random.SeedSequence` gives 8 words: 0-3 the xoshiro256++
state of the collisions, 4-7 the PCG64 seed of the initial velocities; words 8-11 of the
same sequence seed the pair estimator of the collision frequency, which the dynamics
never see.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sonine._validate import ParameterError
from sonine.dsmc import kernels
from sonine.dsmc.rng import seed_words, xoshiro_state

__all__ = ["TEMPERATURE", "RunState", "maxwellian_state", "seed_sequence"]

#: Temperature after renormalisation (m = 1); the steady temperature of the driven runs.
TEMPERATURE = 1.0


@dataclass(eq=False)
class RunState:
    """The arrays one run advances in place (see the module notes)."""

    v: np.ndarray
    rng: np.ndarray
    aux: np.ndarray
    counts: np.ndarray = field(default_factory=lambda: np.zeros(kernels.N_COUNTS, dtype=np.int64))
    flags: np.ndarray | None = None
    flist: np.ndarray | None = None
    table: np.ndarray | None = None
    istate: np.ndarray | None = None
    scratch: np.ndarray | None = None
    rows: np.ndarray | None = None
    clock: np.ndarray | None = None

    @property
    def particles(self) -> int:
        return self.v.shape[0]

    @property
    def dim(self) -> int:
        return self.v.shape[1]

    @property
    def accepted(self) -> int:
        return int(self.counts[kernels.ACCEPTED])

    @property
    def log_temperature(self) -> float:
        """ln(T / T_0) of the free-cooling gas since the start, T_0 = 1: the product of the factors
        that the renormalisations removed (0 for a driven run, whose temperature the noise fixes)."""
        return float(self.aux[kernels.AUX_LOG_T])

    def with_classes(self) -> RunState:
        """Build the fast backend's speed classes (|v| > KAPPA sqrt(T) flagged) for the current velocities."""
        n = self.particles
        self.flags = np.zeros(n, dtype=np.uint8)
        self.flist = np.zeros(n, dtype=np.int64)
        self.table = np.zeros(kernels.TABLE_SIZE, dtype=np.int32)
        self.istate = np.zeros(kernels.N_ISTATE, dtype=np.int64)
        v2_slow = kernels.KAPPA * kernels.KAPPA * TEMPERATURE
        self.istate[kernels.NF] = kernels.classify(self.v, v2_slow, self.flags, self.flist)
        return self

    def with_rows(self) -> RunState:
        """Copy the velocities into the driven kernels' (N, 4) rows [v_k, t_k] (all t_k = 0)."""
        w = np.zeros((self.particles, 4))
        w[:, : self.dim] = self.v
        self.rows = w
        return self


def seed_sequence(seed):
    """(SeedSequence, seed to store, spawn key) for an int >= 0, a numpy Generator or a SeedSequence."""
    if isinstance(seed, np.random.SeedSequence):
        return seed, seed.entropy, tuple(int(k) for k in seed.spawn_key)
    if isinstance(seed, np.random.Generator):
        hi, lo = (int(x) for x in seed.integers(0, 2**63, size=2, dtype=np.int64))
        entropy = (hi << 63) | lo
        return np.random.SeedSequence(entropy), entropy, ()
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise ParameterError(
            f"seed must be a non-negative integer, a numpy Generator or a SeedSequence, got {seed!r}"
        )
    if seed < 0:
        raise ParameterError(f"seed must be a non-negative integer, got {seed!r}")
    return np.random.SeedSequence(int(seed)), int(seed), ()


def maxwellian_state(ss: np.random.SeedSequence, n: int, d: int, inv_dc: float = 0.0) -> RunState:
    """N Maxwellian velocities in d dimensions, total momentum removed, T = 1 (:data:`TEMPERATURE`).

    ``inv_dc`` is 1/dc of the speed histogram (0: none).  The words of ``ss``: see the module notes.
    """
    words = seed_words(ss, 8)
    rng = xoshiro_state(words[:4])
    init = np.random.Generator(np.random.PCG64(np.random.SeedSequence(words[4:].tolist())))
    v = np.ascontiguousarray(init.standard_normal((n, d)))
    aux = np.zeros(kernels.N_AUX)
    _, aux[kernels.AUX_VMAX2] = kernels.renormalise(v, TEMPERATURE)
    aux[kernels.AUX_INV_DC] = inv_dc
    return RunState(v=v, rng=rng, aux=aux, scratch=np.zeros(n))
