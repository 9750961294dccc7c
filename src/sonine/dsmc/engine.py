r"""The DSMC entry points: :func:`simulate` and :func:`final_velocities`, with their checks.

``simulate`` runs N inelastic hard spheres (d = 3) or disks (d = 2) of a collision model
(today :class:`~sonine.models.Smooth`, constant restitution eps) under a drive (free
cooling, white noise or a bath) through the steady-state protocol
(:func:`sonine.dsmc.protocols.stationary`).

Warm-up.  From the Maxwellian start a2 relaxes with an e-folding time of 1.2-2 cpp at
every eps; a2..a6, averaged over 16 replicas of N = 1e5, show no deviation from their
stationary values beyond 2-3 sigma after 10 cpp, at eps = 0.01, 0.05, 0.2, 0.5, 0.9
(d = 3) and 0.01, 0.2, 0.5, 0.9 (d = 2) (``benchmarks/warmup_dsmc.py``).  Extrapolating
the slowest observed decay (a6 at eps <= 0.05, e-folding ~ 4 cpp) gives a bias below 1e-3
of a6 and below 1e-5 of a2 after 25 cpp.  The default, :data:`DEFAULT_WARMUP_CPP` = 100
cpp, is four times that: safe for every eps in (0, 1] at a cost of 5 % of a 2000-cpp run.
"""

from __future__ import annotations

import os

import numpy as np

from sonine._validate import (
    ParameterError,
    check_dim,
    check_particles,
    check_positive,
    check_run,
)
from sonine.dsmc.backends import backend_named, kernels_for
from sonine.dsmc.compile import prepare_kernels
from sonine.dsmc.drive import intervals
from sonine.dsmc.protocols import KMAX, stationary
from sonine.dsmc.result import SimulationResult
from sonine.dsmc.state import maxwellian_state, seed_sequence
from sonine.dsmc.models import as_drive, as_model

__all__ = ["BACKENDS", "DEFAULT_WARMUP_CPP", "KMAX", "SimulationResult", "final_velocities", "max_particles", "simulate"]

#: Default warm-up in collisions per particle (safe for every eps in (0, 1]; see the module notes).
DEFAULT_WARMUP_CPP = 100.0

#: Names of the collision backends of the cooling state.
BACKENDS = ("fast", "reference", "parallel", "cuda")


def max_particles(dim: int) -> int:
    """Largest particle count whose state fits in the available memory, with a factor 2 margin.

    A run holds 16 d + 17 bytes per particle (velocities, their initial draw,
    the fast backend's class flags and list, a scratch array).
    """
    try:
        with open("/proc/meminfo") as fh:
            info = {line.split(":")[0]: line.split()[1] for line in fh}
        available = int(info.get("MemAvailable", info["MemTotal"])) * 1024
    except (OSError, KeyError, ValueError, IndexError):
        available = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    return max(2, min(available // (2 * (16 * dim + 17)), 2**32 - 1))


def _check_backend(backend) -> str:
    if backend == "buckets":
        raise ParameterError("backend 'buckets' was removed after sonine 0.1.0; use 'fast' (the default) "
                             "or 'reference'")
    if backend not in BACKENDS:
        raise ParameterError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "cuda":
        from sonine.dsmc.cuda import require_gpu

        require_gpu()
    return backend


def check_threads(threads, backend: str):
    """``threads``: None (Numba's default) or the parallel backend's thread count (checked by
    :class:`~sonine.dsmc.parallel.Parallel`); with any other backend it is refused."""
    if threads is None:
        return None
    if backend != "parallel":
        raise ParameterError(f"threads goes with backend 'parallel', got backend {backend!r}")
    from sonine.dsmc.parallel import Parallel

    return Parallel(threads=threads).threads


def _stationary_model(model, restitution):
    """The run's model, refused when it has no scaling state (a stationary protocol needs one)."""
    mdl = as_model(model, None if model is not None else restitution)
    if mdl.carries_spin:
        raise ParameterError(f"model: {mdl.name} particles carry a spin, which the stationary kernels do not hold; "
                             "only the transient protocol applies (sonine evolve, free cooling)")
    if not mdl.is_scale_free:
        raise ParameterError(f"model: {mdl.name} particles have no scaling state (the restitution depends on the "
                             "impact speed); only the transient protocol applies (sonine evolve)")
    return mdl


def final_velocities(restitution: float = 1.0, dim: int = 3, particles: int = 10_000,
                     collisions_per_particle: float = 20.0, seed=1, backend: str = "fast",
                     model=None) -> np.ndarray:
    """Velocities (N, d) after ``collisions_per_particle`` cpp of free cooling from the Maxwellian start.

    Same stream and schedule as the warm-up of :func:`simulate` (renormalised every cpp:
    zero momentum, T = 1).  For tests of the velocity distribution.
    """
    mdl = _stationary_model(model, restitution)
    d = check_dim(dim)
    n = check_particles(particles, maximum=max_particles(d))
    cpp = check_positive(collisions_per_particle, "collisions_per_particle", allow_zero=True)
    impl = backend_named(_check_backend(backend))
    ss, _, _ = seed_sequence(seed)
    prepare_kernels(mdl, as_drive(), backend)
    state = maxwellian_state(ss, n, d)
    impl.prepare(state)
    steps = intervals(round(cpp * n / 2), max(1, round(n / 2)))
    if steps.size:
        impl.advance(kernels_for(mdl), state, mdl.params(), steps)
    return state.v


def simulate(
    restitution: float = 0.5,
    dim: int = 3,
    particles: int = 100_000,
    collisions_per_particle: float = 2000,
    seed=1,
    warmup_cpp: float | None = None,
    sample_interval_cpp: float = 1.0,
    batches: int | None = None,
    backend: str = "fast",
    histogram: bool = True,
    progress=None,
    keep_series: bool = False,
    state: str | None = None,
    friction: float | None = None,
    collision_frequency: bool | None = None,
    model=None,
    threads: int | None = None,
) -> SimulationResult:
    r"""Simulate a homogeneous granular gas by DSMC and measure a_2..a_10.

    The cooling state (``state="hcs"``, the default) is sampled in scaled variables,
    renormalised after every interval.  ``state="white-noise"`` or ``"fokker-planck"``
    (with ``friction`` gamma* >= 0) runs the driven gas with exact noise on a physical clock
    (:mod:`sonine.dsmc.drive`).

    Parameters
    ----------
    restitution : eps in (0, 1], the constant coefficient of normal restitution (eq:eps).
    dim : 2 (disks) or 3 (spheres).
    particles : N >= 2 (limited by the available memory).
    collisions_per_particle : length of the sampling stage in cpp (> 0), warm-up excluded.
    seed : int >= 0, numpy Generator or SeedSequence; the same seed and parameters
        give bit-identical results on the same machine.
    warmup_cpp : warm-up in cpp (default :data:`DEFAULT_WARMUP_CPP`).
    sample_interval_cpp : cpp between snapshots, in (0, 1]; rounded to a whole number of
        collisions, 2 m / N with m = round(interval N / 2) >= 1.
    batches : number of batch-means blocks (default: 20 for >= 400 snapshots, fewer for short runs).
    backend : "fast" (exact |g.e| law, one word per proposal), "reference" (plain random
        pairs, e uniform, acceptance |g.e| / 2 max|v|) or "parallel" (counter-based proposals in
        conflict-free rounds on ``threads`` threads, bit-identical for every thread count;
        :mod:`sonine.dsmc.kernels_parallel`) or "cuda" (that chain on an NVIDIA GPU, numba-cuda:
        ``pip install 'sonine[gpu]'``; :mod:`sonine.dsmc.kernels_cuda`).  The driven states run the noise kernels,
        reported as backend "noise", or with "parallel" its counter-based driven chain
        (:mod:`sonine.dsmc.kernels_noise_parallel`, reported as "parallel").
    histogram : record the speed histogram (edges :func:`sonine.stats.estimators.speed_edges`).
    progress : optional callable(done_cpp, total_cpp, accepted_collisions), called between chunks.
    keep_series : also return the per-snapshot moments, shape (samples, 11), as
        ``result.extra["moment_series"]`` (for relaxation and autocorrelation studies).
    state, friction : the homogeneous state (hcs, white-noise, fokker-planck) and the bath's
        reduced friction gamma* = gamma/nu0 (fokker-planck only); or a drive of
        :mod:`sonine.models` as ``state``.
    collision_frequency : measure the collision frequency nu_c = beta_d <|g|>, in units of
        nu0 = n sigma^(d-1) v_T, from N random pairs of every snapshot (batch-means error):
        ``result.collision_frequency``.  Default: on for the driven states, off for hcs.
    model : a collision model of :mod:`sonine.models` instead of ``restitution``
        (default: :class:`~sonine.models.Smooth` of ``restitution``).
    threads : threads of the parallel backend (default: Numba's, all cores); not part of the
        result, which is the same for every thread count.

    Returns
    -------
    SimulationResult
    """
    mdl = _stationary_model(model, restitution)
    d, n, cpp, warm, interval = check_run(dim, particles, collisions_per_particle, warmup_cpp, sample_interval_cpp,
                                          max_particles=max_particles)
    warm = DEFAULT_WARMUP_CPP if warm is None else warm
    _check_backend(backend)
    threads = check_threads(threads, backend)
    drive = as_drive(state, friction)
    if not drive.is_cooling and backend not in ("fast", "parallel"):
        raise ParameterError(f"backend must be 'fast' or 'parallel' for state {drive.state.name!r} (exact noise on "
                             f"a physical clock), got {backend!r}")
    ss, seed_repr, spawn_key = seed_sequence(seed)
    measure_nu = bool(collision_frequency) if drive.is_cooling else True
    compile_seconds = prepare_kernels(mdl, drive, backend, measure_nu=measure_nu)
    return stationary(mdl, drive, backend_named(backend, threads), n, d, cpp, warm, interval, batches, histogram,
                      ss, seed_repr, spawn_key, progress=progress, keep_series=keep_series, measure_nu=measure_nu,
                      compile_seconds=compile_seconds)


#: Names that moved out of this module: where they live now.
_MOVED = {"maxwell_collision_frequency": "sonine.dsmc.result", "collision_rate_factor": "sonine.dsmc.result",
          "noise_parameters": "sonine.dsmc.drive"}
_WARNED: set = set()


def __getattr__(name):
    if name in _MOVED:
        import importlib
        import warnings

        if name not in _WARNED:
            _WARNED.add(name)
            warnings.warn(f"sonine.dsmc.engine.{name} moved to {_MOVED[name]}.{name}", DeprecationWarning,
                          stacklevel=2)
        return getattr(importlib.import_module(_MOVED[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
