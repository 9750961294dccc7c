"""Disk cache of exact HCS solutions, keyed by (eps, d, resolution), so a point is never solved twice.

A driven state's solutions (``state``, ``friction``) have their own files: the state (and the
friction of the bath) lead the name, as ``hcs`` leads the cooling state's.

The cache directory is ``$SONINE_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/sonine/hcs``, else
``~/.cache/sonine/hcs`` (never inside the source tree).  One ``.npz`` file per solution holds f's
nodal values, its coefficients and diagnostics, the resolution and the package version; a file
that cannot be read, or was written for another key, is ignored and solved again (never
trusted).  The refinement tolerance is not part of the key: the stored refinement change is
judged against the tolerance asked for.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np

from sonine._version import __version__
from sonine.theory.boltzmann import HCSSolution, Resolution, solve_hcs
from sonine.theory.states import as_state

__all__ = ["cache_dir", "solve_cached", "cache_path"]

_SCALARS = ("eps", "dim", "mu2", "lam", "tail_b", "tail_prefactor", "residual", "refinement_change",
            "converged", "seconds", "weight_b", "length", "message", "newton_converged")


def cache_dir() -> Path:
    """Where solutions are cached (see the module docstring)."""
    env = os.environ.get("SONINE_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "sonine" / "hcs"


def cache_path(eps: float, dim: int, resolution: Resolution, directory: Path | None = None, state=None) -> Path:
    """The file of one solution: ``STATE[-gFRICTION]-dD-epsEPS-RESOLUTION.npz`` in ``directory``
    (default :func:`cache_dir`), eps and friction written with ``repr`` so that equal floats share a file."""
    d = cache_dir() if directory is None else Path(directory)
    st = as_state(state)
    lead = st.name + (f"-g{float(st.friction)!r}" if st.friction is not None else "")
    return d / f"{lead}-d{int(dim)}-eps{float(eps)!r}-{resolution.key()}.npz"


def _save(sol: HCSSolution, path: Path) -> None:
    meta = {k: getattr(sol, k) for k in _SCALARS}
    if sol.state != "hcs":
        meta.update(state=sol.state, friction=sol.friction, tail_A=sol.tail_A)
    meta.update(coefficients={str(k): v for k, v in sol.coefficients.items()},
                moments={str(k): v for k, v in sol.moments.items()},
                tail_window=sol.tail_window, resolution=sol.resolution.__dict__, version=__version__,
                key=path.name)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    os.close(fd)
    with open(tmp, "wb") as fh:
        np.savez(fh, c=sol.c, f=sol.f, h=sol.h, meta=np.array(json.dumps(meta)))
    os.replace(tmp, path)


def _load(path: Path) -> HCSSolution | None:
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            c, f, h = data["c"], data["f"], data["h"]
        if meta.get("key") != path.name:
            return None
        kw = {k: meta[k] for k in _SCALARS}
        kw["eps"], kw["dim"] = float(kw["eps"]), int(kw["dim"])
        if "state" in meta:
            kw.update(state=meta["state"], friction=meta["friction"], tail_A=meta["tail_A"])
        return HCSSolution(
            c=c, f=f, h=h, coefficients={int(k): v for k, v in meta["coefficients"].items()},
            moments={int(k): v for k, v in meta["moments"].items()},
            tail_window=tuple(meta["tail_window"]) if meta["tail_window"] else None,
            resolution=Resolution(**meta["resolution"]), **kw,
        )
    except Exception:  # unreadable or foreign: solve again
        return None


def solve_cached(eps, dim: int, *, resolution: Resolution | None = None, tolerance: float | None = None,
                 directory: Path | None = None, progress=None, state=None, friction=None,
                 announce=None) -> list[HCSSolution]:
    """:func:`sonine.theory.boltzmann.solve_hcs` through the disk cache; results in the order of ``eps``.

    ``announce(n)`` is called with the number of values to solve before solving them (not at all
    when every value is in the cache).

    ``state``, ``friction``: a driven state's solutions (:func:`sonine.theory.states.as_state`).

    Only the values missing from the cache are solved (in one continuation from eps = 1);
    each new solution is written as soon as it is finished, so an interrupted grid resumes.
    """
    from sonine.theory.boltzmann import DEFAULT_TOLERANCE

    st = as_state(state, friction)
    values = [float(e) for e in np.atleast_1d(np.asarray(eps, dtype=float))]

    def res_for(e: float) -> Resolution:
        return Resolution.default(dim, e) if resolution is None else resolution

    tol = DEFAULT_TOLERANCE[int(dim)] if tolerance is None else float(tolerance)
    found: dict[float, HCSSolution] = {}
    for e in set(values):
        sol = _load(cache_path(e, dim, res_for(e), directory, st))
        if sol is not None:
            found[e] = sol
    missing = sorted({e for e in values if e not in found}, reverse=True)
    if missing:
        if announce is not None:
            announce(len(missing))

        def done(sol):
            _save(sol, cache_path(sol.eps, dim, res_for(sol.eps), directory, st))
            if progress is not None:
                progress(sol)

        for sol in solve_hcs(missing, dim, resolution=resolution, tolerance=tol, progress=done, state=st):
            found[sol.eps] = sol
    return [found[e].with_tolerance(tol) for e in values]
