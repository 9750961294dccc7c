"""Speed benchmark of the DSMC engine: accepted collisions per second on one core.

For each (d, N, eps) it times, in the same process and interleaved,

* the ``fast`` and the ``reference`` backends through :func:`simulate`
  (warm-up, sampling and histogram included: the rate of a real run), and
* the plain vectorised-numpy DSMC of ``benchmarks/numpy_baseline.py`` (a biased
  disjoint-pair scheme, a speed baseline only),

each the best of ``repeats`` timings, and prints the ratios.  It also times the
driven states (white noise, the Fokker-Planck bath at gamma* = 1; exact noise)
against the cooling state's fast backend, interleaved, at the
sizes of :data:`DRIVEN` (:func:`run_driven_benchmark`).  Rates are per
CPU second of this process (robust against other processes on a shared
machine), the wall-clock rates are kept as ``*_wall``.  The JIT compile
time is measured separately in fresh interpreters: once with an empty Numba
cache (compile) and once with the cache just written (load).
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["DRIVEN", "ENGINE", "FULL", "QUICK", "compile_times", "format_benchmark", "run_benchmark", "run_driven_benchmark"]

#: The full grid.
FULL = {"dims": (2, 3), "sizes": (1_000, 10_000, 100_000, 1_000_000), "eps": (0.5, 0.9),
        "seconds": 1.0, "repeats": 3}
#: A grid that runs in about a minute.
QUICK = {"dims": (2, 3), "sizes": (1_000, 100_000), "eps": (0.5,), "seconds": 0.5, "repeats": 2}

#: The engine's cases: d = 3, eps = 0.5, N = 1e4, 1e5, 1e6.
ENGINE = {"dims": (3,), "sizes": (10_000, 100_000, 1_000_000), "eps": (0.5,), "seconds": 1.0, "repeats": 3}

#: Where the driven states are timed against the cooling state (N = 1e5, eps = 0.5).
DRIVEN = {"cases": ((3, 100_000, 0.5), (2, 100_000, 0.5)), "seconds": 1.0, "repeats": 3}

# Rough rates used only to size each timed run to about ``seconds``.
_GUESS = {"fast": 1.0e7, "reference": 2.5e6, "white-noise": 1.5e6, "fokker-planck": 1.5e6}


def _load_numpy_baseline():
    """The numpy baseline module from the source tree's ``benchmarks/`` (None if absent)."""
    path = Path(__file__).resolve().parents[3] / "benchmarks" / "numpy_baseline.py"
    if not path.is_file():
        return None
    spec = importlib.util.spec_from_file_location("sonine_numpy_baseline", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _time_engine(backend: str, dim: int, particles: int, eps: float, seconds: float, seed: int,
                 state: str | None = None, friction: float | None = None) -> dict:
    from sonine.dsmc import simulate

    cpp = max(2.0, 2.0 * _GUESS[state or backend] * seconds / particles)
    r = simulate(eps, dim, particles, cpp, seed=seed, warmup_cpp=1.0, backend=backend, histogram=True,
                 state=state, friction=friction)
    return {"collisions_per_second": r.collisions_per_second,
            "collisions_per_cpu_second": r.accepted_collisions / r.cpu_seconds,
            "acceptance_fraction": r.acceptance_fraction,
            "majorant_exceedances": r.majorant_exceedances}


def _best(runs: list[dict]) -> dict:
    """The run with the highest CPU-time rate, and the best wall-clock rate."""
    best = dict(max(runs, key=lambda x: x["collisions_per_cpu_second"]))
    best["collisions_per_second"] = max(x["collisions_per_second"] for x in runs)
    return best


def compile_times() -> dict:
    """Seconds to compile every kernel with an empty on-disk cache, and to load them from it."""
    code = "from sonine.dsmc.compile import prepare_all; print(prepare_all())"
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for key in ("compile_seconds", "cache_load_seconds"):
            proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                                  check=True)
            out[key] = float(proc.stdout.strip().splitlines()[-1])
    return out


def run_driven_benchmark(cases=DRIVEN["cases"], seconds=DRIVEN["seconds"], repeats=DRIVEN["repeats"],
                         progress=None) -> list[dict]:
    """Accepted collisions per CPU second: hcs (fast backend) vs white noise vs the bath (gamma* = 1).

    The three are interleaved in this process; each rate is the best of ``repeats``; the
    ratios ``white_noise_over_hcs`` and ``fokker_planck_over_hcs`` compare like with like.
    """
    from sonine.dsmc.compile import prepare_all

    prepare_all()
    rows = []
    for d, n, e in cases:
        runs = {"hcs": [], "white-noise": [], "fokker-planck": []}
        for rep in range(repeats):
            runs["hcs"].append(_time_engine("fast", d, n, e, seconds, rep + 1))
            runs["white-noise"].append(_time_engine("fast", d, n, e, seconds, rep + 1, state="white-noise"))
            runs["fokker-planck"].append(_time_engine("fast", d, n, e, seconds, rep + 1, state="fokker-planck",
                                                      friction=1.0))
        row = {"dim": d, "particles": n, "eps": e}
        for name, key in (("hcs", "hcs"), ("white-noise", "white_noise"), ("fokker-planck", "fokker_planck")):
            best = _best(runs[name])
            row[key] = best["collisions_per_cpu_second"]
            row[f"{key}_acceptance"] = best["acceptance_fraction"]
            row[f"{key}_exceedances"] = max(x["majorant_exceedances"] for x in runs[name])
        row["white_noise_over_hcs"] = row["white_noise"] / row["hcs"]
        row["fokker_planck_over_hcs"] = row["fokker_planck"] / row["hcs"]
        rows.append(row)
        if progress is not None:
            progress(row)
    return rows


def run_benchmark(dims=FULL["dims"], sizes=FULL["sizes"], eps=FULL["eps"], seconds=FULL["seconds"],
                  repeats=FULL["repeats"], numpy_baseline: bool = True, reference: bool = True,
                  compile: bool = True, progress=None, driven: bool = True) -> dict:
    """Time the backends on the grid; returns {"rows": [...], "driven": [...], "compile": {...}, "machine": {...}}.

    Each row has the ``fast`` backend, ``reference`` and the numpy baseline, timed
    interleaved, and their ratios.
    """
    from sonine._version import __version__
    from sonine.dsmc.compile import prepare_all

    prepare_all()
    baseline = _load_numpy_baseline() if numpy_baseline else None
    rows = []
    for d in dims:
        for n in sizes:
            for e in eps:
                runs = {"fast": [], "reference": [], "numpy": []}
                # interleaved, so that all of them see the same machine load
                for rep in range(repeats):
                    runs["fast"].append(_time_engine("fast", d, n, e, seconds, rep + 1))
                    if reference:
                        runs["reference"].append(_time_engine("reference", d, n, e, seconds, rep + 1))
                    if baseline is not None:
                        runs["numpy"].append(baseline.time_numpy_baseline(d, n, e, seconds, seed=rep))
                row = {"dim": d, "particles": n, "eps": e}
                for name in ("fast", "reference", "numpy"):
                    if runs[name]:
                        best = _best(runs[name])
                        row[name] = best["collisions_per_cpu_second"]
                        row[f"{name}_wall"] = best["collisions_per_second"]
                        row[f"{name}_acceptance"] = best["acceptance_fraction"]
                    else:
                        row[name] = row[f"{name}_wall"] = row[f"{name}_acceptance"] = None
                row["fast_exceedances"] = max(x["majorant_exceedances"] for x in runs["fast"])
                row["fast_over_reference"] = row["fast"] / row["reference"] if row["reference"] else None
                row["fast_over_numpy"] = row["fast"] / row["numpy"] if row["numpy"] else None
                rows.append(row)
                if progress is not None:
                    progress(row)
    result = {
        "rows": rows,
        "driven": run_driven_benchmark(seconds=seconds, repeats=repeats) if driven else [],
        "compile": compile_times() if compile else None,
        "machine": {"cpus": os.cpu_count(), "load_average": list(os.getloadavg()),
                    "python": sys.version.split()[0], "version": __version__,
                    "time": time.strftime("%Y-%m-%dT%H:%M:%S%z")},
        "notes": (f"accepted collisions per CPU second of this process (one core), best of {repeats} "
                  "interleaved runs (*_wall: per wall-clock second); fast and reference via "
                 "sonine.simulate "
                  "(renormalisation, sampling and histogram included); numpy = benchmarks/numpy_baseline.py, "
                  "a biased disjoint-pair scheme, speed baseline only"),
    }
    if baseline is None and numpy_baseline:
        result["notes"] += "; numpy baseline not found (benchmarks/ is only in a source checkout)"
    return result


def _fmt(x, spec):
    return "-" if x is None else format(x, spec)


def format_benchmark(result: dict) -> str:
    """A readable table of :func:`run_benchmark` output (rates in 1e6 accepted collisions/s)."""
    lines = ["# sonine bench (rates in 1e6/s): " + result["notes"],
             f"# load average at the end: {', '.join(f'{x:.2f}' for x in result['machine']['load_average'])}"]
    head = f"{'d':>2} {'N':>9} {'eps':>5} {'fast':>8} {'ref':>8} {'numpy':>8} " \
           f"{'fast/ref':>9} {'fast/np':>8} {'acc_fast':>9} {'acc_ref':>8} {'fast_wall':>10}"
    lines.append(head)
    for r in result["rows"]:
        lines.append(
            f"{r['dim']:>2} {r['particles']:>9} {r['eps']:>5.2f} {r['fast'] / 1e6:>8.2f} "
            f"{_fmt(r['reference'] and r['reference'] / 1e6, '>8.2f')} {_fmt(r['numpy'] and r['numpy'] / 1e6, '>8.3f')} "
            f"{_fmt(r['fast_over_reference'], '>9.2f')} {_fmt(r['fast_over_numpy'], '>8.1f')} "
            f"{r['fast_acceptance']:>9.3f} "
            f"{_fmt(r['reference_acceptance'], '>8.3f')} "
            f"{r['fast_wall'] / 1e6:>10.2f}"
        )
    if result.get("driven"):
        lines.append("# driven states (exact noise) against the cooling state's fast backend, interleaved "
                     "(rates in 1e6 accepted collisions per CPU second):")
        lines.append(f"{'d':>2} {'N':>9} {'eps':>5} {'hcs':>8} {'wn':>8} {'fp(G=1)':>8} {'wn/hcs':>7} {'fp/hcs':>7} "
                     f"{'acc_wn':>7}")
        for r in result["driven"]:
            lines.append(f"{r['dim']:>2} {r['particles']:>9} {r['eps']:>5.2f} {r['hcs'] / 1e6:>8.2f} "
                         f"{r['white_noise'] / 1e6:>8.2f} {r['fokker_planck'] / 1e6:>8.2f} "
                         f"{r['white_noise_over_hcs']:>7.3f} {r['fokker_planck_over_hcs']:>7.3f} "
                         f"{r['white_noise_acceptance']:>7.3f}")
    if result.get("compile"):
        c = result["compile"]
        lines.append(f"# JIT: compile {c['compile_seconds']:.2f} s (empty cache), "
                     f"load {c['cache_load_seconds']:.2f} s (on-disk cache)")
    return "\n".join(lines)
