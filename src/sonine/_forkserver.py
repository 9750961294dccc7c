"""The forkserver that local sweep workers are forked from: what it preloads, and starting it early.

Light on purpose (the standard library only), so that ``sonine sweep`` and ``sonine paper``
can start it before their own imports (about 0.9 s): the forkserver's imports (about 1.2 s)
then run beside them instead of after them.  :mod:`sonine.sweep.runner` builds its pools on it.
"""

from __future__ import annotations

import multiprocessing
import os

__all__ = ["PRELOAD", "pool_context", "start", "start_for_command", "usable_cores"]

#: What the forkserver imports once, so that each worker forked from it starts with them loaded:
#: the engine, and the Numba modules its first compile (a cache load too) would import in every
#: worker (those of ``numba.core.cpu.CPUContext.load_additional_registries``; the forkserver
#: skips a name that this Numba lacks).
PRELOAD = (
    "sonine.sweep.runner", "sonine.dsmc.engine",
    "numba.cpython.builtins", "numba.cpython.charseq", "numba.cpython.enumimpl", "numba.cpython.hashing",
    "numba.cpython.heapq", "numba.cpython.iterators", "numba.cpython.listobj", "numba.cpython.numbers",
    "numba.cpython.rangeobj", "numba.cpython.setobj", "numba.cpython.slicing", "numba.cpython.tupleobj",
    "numba.cpython.unicode", "numba.core.optional", "numba.core.inline_closurecall", "numba.misc.gdb_hook",
    "numba.misc.literal", "numba.np.linalg", "numba.np.arraymath", "numba.np.arrayobj",
    "numba.np.random.generator_core", "numba.np.random.generator_methods", "numba.np.random.legacy",
    "numba.np.polynomial.polynomial_core", "numba.np.polynomial.polynomial_functions",
    "numba.typed.typeddict", "numba.typed.dictimpl", "numba.typed.typedlist", "numba.typed.listobject",
    "numba.typed.typedset", "numba.typed.setobject", "numba.experimental.jitclass",
    "numba.experimental.function_type", "numba.np.types.datetime_registry", "numba.np.npdatetime",
    "numba.np.npyimpl", "numba.cpython.cmathimpl", "numba.cpython.mathimpl", "numba.cpython.printimpl",
    "numba.cpython.randomimpl", "numba.misc.cffiimpl",
)


def usable_cores() -> int:
    """The number of cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - macOS
        return max(1, os.cpu_count() or 1)


def pool_context() -> multiprocessing.context.BaseContext:
    """The start method of local workers: a forkserver that has imported :data:`PRELOAD`, else spawn.

    Both start each worker from a clean single-threaded process, never by forking this
    (possibly threaded) one.  The forkserver is a fresh interpreter that imports the engine
    once and forks every worker from itself, so a worker no longer pays the imports (about
    1 CPU s); it starts with this process's first local pool and serves later ones (its
    preload list is set only if it is not running yet), so the workers of a later pool get
    the environment variables of that start (sys.path and the working directory are sent
    with each worker, as for spawn).  Spawn, where there is no forkserver (Windows), starts
    an interpreter per worker.
    """
    if "forkserver" not in multiprocessing.get_all_start_methods():  # pragma: no cover - Windows
        return multiprocessing.get_context("spawn")
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(list(PRELOAD))
    return context


def start() -> None:
    """Start the forkserver now, if this platform has one; it imports :data:`PRELOAD` in the background."""
    if pool_context().get_start_method() != "forkserver":  # pragma: no cover - Windows
        return
    from multiprocessing import forkserver

    try:
        forkserver.ensure_running()
    except OSError:  # pragma: no cover - the pool will say what is wrong
        pass


def _workers_flag(args: list[str]) -> int | None | bool:
    """The value of ``--workers`` in ``args``: an int, None if absent, False if unreadable."""
    for k, arg in enumerate(args):
        if arg == "--workers" or arg.startswith("--workers="):
            text = arg.split("=", 1)[1] if "=" in arg else (args[k + 1] if k + 1 < len(args) else "")
            try:
                return int(text)
            except ValueError:
                return False
    return None


def start_for_command(args: list[str]) -> bool:
    """Start the forkserver if ``args`` (the command line after ``sonine``) will run a local pool.

    That is ``sweep`` or ``paper`` without ``--help``, ``--scheduler`` or ``--workers 1`` (and more
    than one core when ``--workers`` is not given).  A command that then stops early (bad input, a
    finished store) leaves the forkserver unused; it ends with this process.  Returns whether it
    was started.
    """
    if not args or args[0] not in ("sweep", "paper"):
        return False
    rest = args[1:]
    if any(a in ("-h", "--help") or a == "--scheduler" or a.startswith("--scheduler=") for a in rest):
        return False
    workers = _workers_flag(rest)
    if workers is False or (workers is None and usable_cores() < 2) or (workers is not None and workers < 2):
        return False
    start()
    return True
