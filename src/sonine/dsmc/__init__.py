"""DSMC of homogeneous granular gases: ``simulate(...)`` -> :class:`SimulationResult`.

Layers, bottom up: collision rules (:mod:`sonine.dsmc.rules`) and kernels
(:mod:`sonine.dsmc.kernels`, :mod:`sonine.dsmc.kernels_noise`); models and drives
(:mod:`sonine.dsmc.models`), the run state (:mod:`sonine.dsmc.state`), backends, drive hooks
and the one step loop (:mod:`sonine.dsmc.step`), protocols, and the entry points
(:mod:`sonine.dsmc.engine`).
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
