r"""The ``cuda`` backend: the chain of the ``parallel`` backend on an NVIDIA GPU (numba-cuda).

The same proposals (Philox4x64-10 counters of the run's seed words), batches of the same B,
the same majorant and cut after a raise or at the target count, the same rollback.  An
interval's batches run in one cooperative launch, scheduled on the device by deterministic
reservations (an atomic minimum per particle) instead of the serial level pass; any such order
gives the same bits (:mod:`sonine.dsmc.kernels_cuda`).  The renormalisation and sampling after
each interval run on the device on a GPU (the formulas of ``parallel``, the sums in a tree),
on the host with the CPU kernel of ``parallel`` in the simulator (``Cuda(close=...)`` chooses).
In the CUDA simulator (``NUMBA_ENABLE_CUDASIM=1`` before numba is imported) the velocities
and every sampled moment are then those of ``parallel`` bit for bit; on a GPU, fused
multiply-adds can change the last bits of a collision and the tree the last bits of the
renormalised state (the same law).

Needs numba-cuda (``pip install 'sonine[gpu]'``) and a CUDA GPU, or the simulator (tiny N
only: it runs every thread in Python).  Renormalised runs only, like ``parallel``.  The device
kernels are compiled in each process on first use (numba-cuda; no disk cache).
"""

from __future__ import annotations

import contextlib
import functools
import importlib.util
import sys
import warnings

import numpy as np

from sonine._validate import ParameterError
from sonine.dsmc import kernels_parallel as kp
from sonine.dsmc.parallel import Parallel, default_batch
from sonine.dsmc.state import TEMPERATURE, RunState

__all__ = ["CLOSES", "Cuda", "NO_GPU", "NO_NUMBA_CUDA", "require_gpu"]

#: The error without numba-cuda.
NO_NUMBA_CUDA = "backend cuda needs numba-cuda: pip install 'sonine[gpu]'"
#: The error without a GPU.
NO_GPU = "backend cuda needs an NVIDIA GPU with CUDA: none found"


def _numba_cuda_installed() -> bool:
    return importlib.util.find_spec("numba_cuda") is not None


def _gpu_found() -> bool:
    """A usable CUDA device, or the CUDA simulator (which numba reads from NUMBA_ENABLE_CUDASIM at import)."""
    from numba import cuda

    return bool(cuda.is_available())


def _simulator() -> bool:
    from numba import config

    return bool(config.ENABLE_CUDASIM)


def require_gpu() -> None:
    """Raise :class:`~sonine._validate.ParameterError` (one line) unless the backend can run here:
    numba-cuda installed, and a CUDA GPU or the CUDA simulator."""
    if not _numba_cuda_installed():
        raise ParameterError(NO_NUMBA_CUDA)
    if not _gpu_found():
        raise ParameterError(NO_GPU)


@functools.lru_cache(maxsize=None)
def _device_kernels(along):
    from sonine.dsmc import kernels_cuda

    return kernels_cuda.device_kernels(along, _simulator())


@contextlib.contextmanager
def _simulated():
    """Settings for a run in the simulator.  Its Philox words are numpy uint64 scalars, whose
    wrap-around (the arithmetic mod 2^64 that Philox is) numpy reports as an overflow: silenced.
    Its block runner polls the block's threads in a loop: a short interpreter switch interval
    hands them the interpreter sooner (about twice as fast)."""
    if not _simulator():
        yield
        return
    interval = sys.getswitchinterval()
    sys.setswitchinterval(2e-5)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", "overflow encountered", RuntimeWarning)
            yield
    finally:
        sys.setswitchinterval(interval)


_NO_MOMENTS = np.zeros((1, 11))
_NO_HIST = np.zeros((1, 0), dtype=np.int64)
_NO_ROWS = np.zeros(1, dtype=np.int64)


#: Where each interval's renormalisation (and snapshot) runs.
CLOSES = ("host", "device")


class Cuda:
    """The ``cuda`` backend (see the module notes).

    ``batch`` and ``margin``: those of :class:`~sonine.dsmc.parallel.Parallel`, checked as it checks
    them; with the same values the chain is that of ``parallel``.  ``close``: where each interval's
    renormalisation and snapshot run: ``"host"``, the CPU kernel of ``parallel`` (its bits; the velocities
    cross the bus twice an interval), or ``"device"`` (:func:`~sonine.dsmc.kernels_cuda.close_device`: the
    same formulas, the sums in another order, so the last bits of the renormalised state differ); None:
    ``"device"`` on a GPU, ``"host"`` in the simulator, whose point is the bits of ``parallel``.
    """

    name = "cuda"

    def __init__(self, batch: int | None = None, margin: float = kp.MARGIN, close: str | None = None):
        self._chain = Parallel(batch=batch, margin=margin)
        self.batch = self._chain.batch
        self.margin = self._chain.margin
        if close is not None and close not in CLOSES:
            raise ParameterError(f"close must be one of {', '.join(CLOSES)}, got {close!r}")
        self.close = close

    def prepare(self, state: RunState) -> None:
        """Check that a GPU (or the simulator) is there, and give the state the counters of ``parallel``."""
        require_gpu()
        self._chain.prepare(state)

    def advance(self, kern, state: RunState, params, steps, moments=None, hist=None, rows=None) -> None:
        """``len(steps)`` intervals of ``steps[k]`` accepted collisions, renormalising after each;
        with ``moments`` a snapshot after each (``hist[rows[k]]`` gets its speeds)."""
        require_gpu()
        from sonine.dsmc.kernels_cuda import device_intervals

        sample = moments is not None
        batch = self.batch if self.batch is not None else default_batch(state.particles)
        on_device = self.close == "device" or (self.close is None and not _simulator())
        with _simulated():
            device_intervals(_device_kernels(kern.along), state.v, np.asarray(steps, dtype=np.int64), params,
                             TEMPERATURE, state.rng, state.istate, state.aux, state.counts, state.scratch,
                             moments if sample else _NO_MOMENTS, hist if sample else _NO_HIST,
                             rows if sample else _NO_ROWS, sample, batch, self.margin, on_device)
