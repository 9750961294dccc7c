r"""The DSMC backends and the compiled kernels of each collision model.

A backend is a way of sampling the same jump chain (:mod:`sonine.dsmc.kernels`):

* ``fast``: the exact conditional law of e (the rule's ``scatter``), two speed classes,
  batched screening and look-ahead prefetch; the default;
* ``reference``: plain random pairs, e uniform, accepted with probability |g.e| / g_max,
  then the rule's ``along``; slow and simple, the check of ``fast``;
* ``parallel`` and ``cuda``: the counter-based chain of :mod:`sonine.dsmc.kernels_parallel` on
  CPU threads or on an NVIDIA GPU (:mod:`sonine.dsmc.kernels_cuda`), the same bits.

The driven states use the noise kernels of :mod:`sonine.dsmc.kernels_noise` (the rule's
``scatter`` on a physical clock; their backend is reported as ``noise``), or with ``parallel`` the
counter-based driven chain of :mod:`sonine.dsmc.kernels_noise_parallel` (reported as ``parallel``).

:func:`kernels_for` gives a model's kernels: for the built-in rules of
:class:`~sonine.models.Smooth` the module kernels (cached on disk); for any other rule
copies compiled against it (:func:`sonine._jit.specialise`: cached on disk under names of their own,
unless the rule has no source file).
"""

from __future__ import annotations

import functools
from types import SimpleNamespace

import numpy as np

from sonine._jit import specialise
from sonine.dsmc import kernels, kernels_noise, rules
from sonine.dsmc.cuda import Cuda
from sonine.dsmc.parallel import Parallel, noise_kernel, parallel_kernel, parts_kernel
from sonine.dsmc.state import TEMPERATURE, RunState

__all__ = ["BACKENDS", "Fast", "Reference", "backend_named", "kernels_for"]


@functools.lru_cache(maxsize=None)
def _kernel_set(scatter, along) -> SimpleNamespace:
    if scatter is rules.smooth_scatter and along is rules.smooth_along:
        return SimpleNamespace(fast_intervals=kernels.fast_intervals,
                               reference_intervals=kernels.reference_intervals,
                               noise_intervals=kernels_noise.run_noise_intervals,
                               parallel_intervals=parallel_kernel(along),
                               parts_intervals=parts_kernel(along),
                               noise_parallel_intervals=noise_kernel(along),
                               along=along)
    fast = specialise(kernels.collide_fast, scatter=scatter)
    reference = specialise(kernels.collide_reference, along=along)
    noise = specialise(kernels_noise.collide_noise, scatter=scatter)
    return SimpleNamespace(
        fast_intervals=specialise(kernels.fast_intervals, collide_fast=fast),
        reference_intervals=specialise(kernels.reference_intervals, collide_reference=reference),
        noise_intervals=specialise(kernels_noise.run_noise_intervals, collide_noise=noise),
        parallel_intervals=parallel_kernel(along),
        parts_intervals=parts_kernel(along),
        noise_parallel_intervals=noise_kernel(along),
        along=along,
    )


def kernels_for(model) -> SimpleNamespace:
    """The interval kernels (``fast_intervals``, ``reference_intervals``, ``noise_intervals``,
    ``parallel_intervals``, ``parts_intervals``, ``noise_parallel_intervals``) of ``model``, and its rule ``along`` (the ``cuda``
    backend retargets it)."""
    return _kernel_set(type(model).scatter, type(model).along)


_NO_MOMENTS = np.zeros((1, 11))
_NO_HIST = np.zeros((1, 0), dtype=np.int64)
_NO_ROWS = np.zeros(1, dtype=np.int64)


class Fast:
    """The ``fast`` backend (see the module notes)."""

    name = "fast"

    def prepare(self, state: RunState) -> None:
        state.with_classes()

    def advance(self, kern, state: RunState, params, steps, moments=None, hist=None, rows=None) -> None:
        """``len(steps)`` intervals of ``steps[k]`` accepted collisions, renormalising after each;
        with ``moments`` a snapshot after each (``hist[rows[k]]`` gets its speeds)."""
        sample = moments is not None
        kern.fast_intervals(state.v, steps, params, TEMPERATURE, state.rng, state.aux, state.counts, state.flags,
                            state.flist, state.table, state.istate, state.scratch,
                            moments if sample else _NO_MOMENTS, hist if sample else _NO_HIST,
                            rows if sample else _NO_ROWS, sample)


class Reference:
    """The ``reference`` backend (see the module notes)."""

    name = "reference"

    def prepare(self, state: RunState) -> None:
        """Nothing to build: the reference sampler has no speed classes."""

    def advance(self, kern, state: RunState, params, steps, moments=None, hist=None, rows=None) -> None:
        """As :meth:`Fast.advance`, with the reference sampler."""
        sample = moments is not None
        kern.reference_intervals(state.v, steps, params, TEMPERATURE, state.rng, state.aux, state.counts,
                                 state.scratch, moments if sample else _NO_MOMENTS, hist if sample else _NO_HIST,
                                 rows if sample else _NO_ROWS, sample)


#: The backends by name.
BACKENDS = {"fast": Fast(), "reference": Reference(), "parallel": Parallel(), "cuda": Cuda()}


def backend_named(name: str, threads: int | None = None):
    """The backend called ``name`` (checked by the caller against :data:`BACKENDS`); ``parallel``
    with ``threads`` (checked by the caller) runs on that many threads."""
    if name == "parallel" and threads is not None:
        return Parallel(threads=threads)
    return BACKENDS[name]
