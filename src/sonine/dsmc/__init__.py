"""The DSMC engine for the homogeneous cooling state (issue 5).

``simulate(...)`` -> :class:`SimulationResult`; kernels in :mod:`sonine.dsmc.kernels`,
estimators in :mod:`sonine.dsmc.estimators`, random streams in :mod:`sonine.dsmc.rng`.
"""

from sonine.dsmc.engine import (
    BACKENDS,
    DEFAULT_WARMUP_CPP,
    KMAX,
    SimulationResult,
    final_velocities,
    max_particles,
    simulate,
)

__all__ = ["BACKENDS", "DEFAULT_WARMUP_CPP", "KMAX", "SimulationResult", "final_velocities", "max_particles", "simulate"]
