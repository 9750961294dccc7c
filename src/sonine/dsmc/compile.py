r"""Compile, or load from Numba's on-disk cache, only the kernels a run needs.

The first run on a machine compiles the kernels of its backend and drive (a fresh
install has no cache); later runs load them from the cache in well under a second.
:func:`prepare_kernels` runs a tiny instance of the requested run (8 particles, a few
collisions), so that the compile is kept out of the run's timings, and tells ``announce``
beforehand when the cache is cold.
"""

from __future__ import annotations

import time

import numba
import numpy as np

from sonine._jit import cache_is_warm
from sonine.dsmc import kernels, kernels_noise
from sonine.dsmc.backends import backend_named, kernels_for
from sonine.dsmc.parallel import PARTS_FROM

__all__ = ["COLD_COMPILE_SECONDS", "needs_compile", "prepare_all", "prepare_kernels"]

#: Measured cold-compile times on 2 cores (seconds), by what a run needs; the announcement quotes them.
#: cuda: its CPU kernels (the renormalisation); numba-cuda compiles the device kernels on first use.
COLD_COMPILE_SECONDS = {"fast": 12.0, "reference": 6.0, "noise": 12.0, "parallel": 14.0, "cuda": 5.0,
                        "noise parallel": 25.0}

_PREPARED: set = set()


def _needed(model, drive, backend: str, measure_nu: bool) -> list:
    kern = kernels_for(model)
    if drive.is_cooling and backend == "cuda":
        from sonine.dsmc import kernels_parallel

        return [kernels_parallel._close_interval, kernels.renormalise,
                *([kernels.mean_relative_speed] if measure_nu else [])]
    if drive.is_cooling and backend == "parallel":
        # the parts' kernel where the default thread count runs it (scheduler_for)
        parts = [kern.parts_intervals] if numba.config.NUMBA_NUM_THREADS >= PARTS_FROM else []
        return [kern.parallel_intervals, *parts, kernels.renormalise_classify, kernels.renormalise,
                *([kernels.mean_relative_speed] if measure_nu else [])]
    if drive.is_cooling:
        out = [kern.fast_intervals if backend == "fast" else kern.reference_intervals, kernels.renormalise]
        if backend == "fast":
            out.append(kernels.classify)
        if measure_nu:
            out.append(kernels.mean_relative_speed)
        return out
    if backend == "parallel":
        return [kern.noise_parallel_intervals, kernels_noise.mean_adjacent_speed, kernels.renormalise]
    return [kern.noise_intervals, kernels_noise.mean_adjacent_speed, kernels.renormalise]


def needs_compile(model, drive, backend: str = "fast", measure_nu: bool = False) -> bool:
    """Whether a run of this model, drive and backend would compile (no fresh cache for a kernel)."""
    return not all(cache_is_warm(k) for k in _needed(model, drive, backend, measure_nu))


def prepare_kernels(model, drive, backend: str = "fast", measure_nu: bool = False, announce=None) -> float:
    """Compile or load the kernels of this run; returns the seconds spent (0 when already done).

    ``announce(message)`` is called before a compile that the cache cannot spare, with
    what is compiled and about how long it takes on 2 cores.
    """
    from sonine.dsmc.drive import hook_for
    from sonine.dsmc.protocols import KMAX
    from sonine.dsmc.state import maxwellian_state

    what = backend if drive.is_cooling else "noise parallel" if backend == "parallel" else "noise"
    tag = (type(model), type(drive), what, measure_nu)
    if tag in _PREPARED:
        return 0.0
    t0 = time.perf_counter()
    if announce is not None and needs_compile(model, drive, backend, measure_nu):
        seconds = COLD_COMPILE_SECONDS[what] + (3.0 if measure_nu and drive.is_cooling else 0.0)
        announce(f"compiling the {what} DSMC kernels for this machine (once; about {seconds:.0f} s on 2 cores, "
                 "then cached)")
    ss = np.random.SeedSequence(0)
    hook = hook_for(drive, model, kernels_for(model), backend_named(backend), 8, 3, ss, measure_nu)
    layout = hook.layout(2.0, 1.0, 1.0, None)
    state = maxwellian_state(ss, 8, 3, 50.0)
    hook.start(state, layout)
    moments = np.zeros((layout.samples, KMAX + 1))
    hist = np.zeros((layout.batches, 601), dtype=np.int64)
    from sonine.dsmc.step import advance_stages

    advance_stages(hook, state, layout, moments, hist)
    if drive.is_cooling and backend == "parallel":
        # a run on fewer threads than the default needs the other schedulers' kernel (one thread: the same)
        from sonine.dsmc.parallel import Parallel

        small = maxwellian_state(ss, 8, 3)
        one = Parallel(threads=1)
        one.prepare(small)
        one.advance(kernels_for(model), small, model.params(), np.array([4], dtype=np.int64))
    _PREPARED.add(tag)
    return time.perf_counter() - t0


def prepare_all() -> float:
    """Compile or load every built-in kernel (both backends, the noise kernels, the pair estimator);
    returns the seconds spent."""
    from sonine.dsmc.models import Cooling, Smooth, WhiteNoise

    model = Smooth(0.5)
    return (prepare_kernels(model, Cooling(), "fast", measure_nu=True)
            + prepare_kernels(model, Cooling(), "reference") + prepare_kernels(model, WhiteNoise(), "fast"))
