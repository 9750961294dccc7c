r"""The DSMC engine: state set-up, warm-up, sampling loop -> :class:`SimulationResult`.

``simulate`` runs the homogeneous cooling state of N inelastic hard spheres
(d = 3) or disks (d = 2) with constant restitution eps (SPEC sections 1, 4):

1. v_k ~ Maxwellian (a numpy Generator seeded from the run's SeedSequence),
   total momentum removed, T = sum v^2 / (d N) set to 1.
2. Warm-up of ``warmup_cpp`` collisions per particle (cpp), renormalising
   (momentum removed, T -> 1) after every cpp.
3. Sampling over ``collisions_per_particle`` cpp: after every
   ``sample_interval_cpp`` the state is renormalised and a snapshot of
   <c^{2k}>, k = 0..10, c^2 = v^2 / (2T) (eq:ckT), and of the speed histogram
   is taken.
4. a_0..a_10 from the mean moments (eq:ckak), batch-means errors, tau_int.

Time is counted in collisions per particle: cpp = 2 (accepted collisions) / N.
Because the collision rule has no velocity scale, rescaling at
renormalisation does not change the scaled dynamics.  Sampling at fixed
collision counts (the jump chain) rather than at fixed scaled times changes the
stationary averages by O(1/N) only, the order of the finite-N effects of DSMC
itself.

Warm-up.  From the Maxwellian start a2 relaxes with an e-folding time of
1.2-2 cpp at every eps; a2..a6, averaged over 16 replicas of N = 1e5, show no
deviation from their stationary values beyond 2-3 sigma after 10 cpp, at
eps = 0.01, 0.05, 0.2, 0.5, 0.9 (d = 3) and 0.01, 0.2, 0.5, 0.9 (d = 2)
(``benchmarks/warmup_dsmc.py``).  Extrapolating the slowest observed decay
(a6 at eps <= 0.05, e-folding ~ 4 cpp) gives a bias below 1e-3 of a6 and
below 1e-5 of a2 after 25 cpp.  The default, :data:`DEFAULT_WARMUP_CPP` =
100 cpp, is four times that: safe for every eps in (0, 1] at a cost of 5 % of
a 2000-cpp run.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field, fields

import numpy as np

from sonine._validate import (
    ParameterError,
    check_dim,
    check_particles,
    check_positive,
    check_restitution,
)
from sonine._version import __version__
from sonine.dsmc import kernels
from sonine.dsmc.estimators import (
    batch_layout,
    batch_means,
    coefficient_errors,
    integrated_autocorrelation_time,
    speed_edges,
)
from sonine.dsmc.rng import seed_words, xoshiro_state
from sonine.theory.polynomials import coefficients_from_moments

__all__ = ["BACKENDS", "DEFAULT_WARMUP_CPP", "KMAX", "SimulationResult", "final_velocities", "max_particles", "simulate"]

#: Highest moment order sampled: <c^{2k}> for k = 0..KMAX.
KMAX = 10

#: Default warm-up in collisions per particle (safe for every eps in (0, 1]; see the module notes).
DEFAULT_WARMUP_CPP = 100.0

#: Names of the collision backends.
BACKENDS = ("fast", "reference")

_BACKEND_CODE = {"fast": 0, "reference": 1}

#: Target number of accepted collisions per compiled chunk (between progress calls).
_CHUNK_COLLISIONS = 2_000_000

#: Temperature after renormalisation (m = 1).
_TEMPERATURE = 1.0


class _State:
    """The mutable state of one run: velocities, RNG words and the fast backend's classes."""

    def __init__(self, v, rng_state, aux):
        n = v.shape[0]
        self.v = v
        self.rng_state = rng_state
        self.aux = aux
        self.counts = np.zeros(kernels.N_COUNTS, dtype=np.int64)
        self.flags = np.zeros(n, dtype=np.uint8)
        self.flist = np.zeros(n, dtype=np.int64)
        self.table = np.zeros(kernels.TABLE_SIZE, dtype=np.int32)
        self.istate = np.zeros(kernels.N_ISTATE, dtype=np.int64)
        self.scratch = np.zeros(n)
        v2_slow = kernels.KAPPA * kernels.KAPPA * _TEMPERATURE
        self.istate[kernels.NF] = kernels.classify(v, v2_slow, self.flags, self.flist)

    def advance(self, backend: int, steps, eps, moments=None, hist=None, rows=None):
        sample = moments is not None
        if not sample:
            moments = np.zeros((1, 11))
            hist = np.zeros((1, 0), dtype=np.int64)
            rows = np.zeros(1, dtype=np.int64)
        kernels.run_intervals(backend, self.v, steps, eps, _TEMPERATURE, self.rng_state, self.aux, self.counts,
                              self.flags, self.flist, self.table, self.istate, self.scratch, moments, hist,
                              rows, sample)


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


def _seed_sequence(seed):
    """(SeedSequence, seed to store, spawn key) for int | Generator | SeedSequence."""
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


def _auto_batches(n_samples: int) -> int:
    """Default number of batches: 20 blocks when there are >= 400 snapshots, fewer otherwise."""
    if n_samples >= 400:
        return 20
    if n_samples >= 40:
        return max(2, n_samples // 20)
    return 2 if n_samples >= 4 else 1


def _ensure_compiled() -> float:
    """Compile (or load from the on-disk cache) every kernel once; returns the seconds spent."""
    global _COMPILED
    if _COMPILED:
        return 0.0
    t0 = time.perf_counter()
    for d in (2, 3):
        v, rng_state, aux = _initial_state(np.random.SeedSequence(0), 8, d)
        aux[1] = 50.0
        state = _State(v, rng_state, aux)
        mom = np.zeros((1, KMAX + 1))
        hist = np.zeros((1, 601), dtype=np.int64)
        for b in (0, 1):
            state.advance(b, np.array([4], dtype=np.int64), 0.5, mom, hist, np.zeros(1, dtype=np.int64))
    _COMPILED = True
    return time.perf_counter() - t0


_COMPILED = False


def _nan_to_none(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, list):
        return [_nan_to_none(y) for y in x]
    return x


@dataclass(frozen=True, eq=False)
class SimulationResult:
    r"""Outcome of one :func:`simulate` run.  Reduced speed c = v / sqrt(2T); time in cpp.

    Arrays are indexed by k = 0..10: ``moments[k]`` = mean <c^{2k}>,
    ``coefficients[k]`` = a_k (a_0 = 1, a_1 = 0 to round-off), with
    batch-means ``coefficient_errors`` and ``tau_int`` (cpp, NaN for k < 2).
    ``histogram_counts[b]`` counts (particle, snapshot) pairs with
    edges[b] <= c < edges[b+1]; c >= edges[-1] goes to ``histogram_overflow``;
    ``histogram_batch_counts`` is the same per batch.
    ``accepted_collisions`` / ``rejected_pairs`` include the warm-up.
    ``wall_seconds`` excludes the JIT compile / cache load (``compile_seconds``);
    ``cpu_seconds`` is the process CPU time of the same stretch (one core).
    """

    restitution: float
    dim: int
    particles: int
    seed: object
    seed_spawn_key: tuple
    backend: str
    warmup_cpp: float
    collisions_per_particle: float
    sample_interval_cpp: float
    samples: int
    batches: int
    moments: np.ndarray
    coefficients: np.ndarray
    coefficient_errors: np.ndarray
    batch_moments: np.ndarray
    tau_int: np.ndarray
    histogram_edges: np.ndarray
    histogram_counts: np.ndarray
    histogram_overflow: int
    histogram_batch_counts: np.ndarray
    accepted_collisions: int
    rejected_pairs: int
    majorant_exceedances: int
    wall_seconds: float
    compile_seconds: float
    collisions_per_second: float
    cpu_seconds: float = math.nan
    version: str = __version__
    extra: dict = field(default_factory=dict)

    @property
    def acceptance_fraction(self) -> float:
        """Accepted / proposed pairs."""
        total = self.accepted_collisions + self.rejected_pairs
        return self.accepted_collisions / total if total else math.nan

    @property
    def batch_length_cpp(self) -> float:
        """Length of one batch in cpp."""
        return (self.samples // max(self.batches, 1)) * self.sample_interval_cpp

    def __repr__(self) -> str:
        """Parameters and a2..a6 +- batch-means error on two lines (the arrays are in the fields)."""
        coefficients = ", ".join(
            f"a{k} = {self.coefficients[k]:+.5f} ± {self.coefficient_errors[k]:.5f}"
            for k in range(2, min(7, len(self.coefficients))))
        return (f"SimulationResult(eps = {self.restitution:g}, d = {self.dim}, N = {self.particles}, "
                f"{self.collisions_per_particle:g} cpp after {self.warmup_cpp:g} cpp warm-up, seed = {self.seed}, "
                f"{self.backend} backend;\n  {coefficients})")

    def summary(self) -> dict:
        """The ``sonine run --json`` object (issue 5), key for key."""
        out = {
            "eps": self.restitution,
            "dim": self.dim,
            "particles": self.particles,
            "seed": self.seed,
            "warmup_cpp": self.warmup_cpp,
            "collisions_per_particle": self.collisions_per_particle,
            "samples": self.samples,
        }
        for k in range(2, 7):
            out[f"a{k}"] = float(self.coefficients[k])
            out[f"a{k}_err"] = float(self.coefficient_errors[k])
        out["tau_a2"] = float(self.tau_int[2])
        out["accepted_collisions"] = int(self.accepted_collisions)
        out["rejected_pairs"] = int(self.rejected_pairs)
        out["majorant_exceedances"] = int(self.majorant_exceedances)
        out["wall_seconds"] = float(self.wall_seconds)
        out["collisions_per_second"] = float(self.collisions_per_second)
        out["version"] = self.version
        return out

    def to_dict(self) -> dict:
        """A JSON-able dict (arrays as lists, NaN as None); inverse of :meth:`from_dict`."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                value = _nan_to_none(value.tolist())
            elif isinstance(value, tuple):
                value = list(value)
            elif isinstance(value, float):
                value = _nan_to_none(value)
            elif isinstance(value, (np.integer,)):
                value = int(value)
            elif isinstance(value, dict):
                value = {k: _nan_to_none(x.tolist()) if isinstance(x, np.ndarray) else x for k, x in value.items()}
            out[f.name] = value
        return out

    @classmethod
    def from_dict(cls, data: dict) -> SimulationResult:
        """Rebuild a result from :meth:`to_dict` output."""
        kwargs = dict(data)
        float_arrays = ("moments", "coefficients", "coefficient_errors", "batch_moments", "tau_int",
                        "histogram_edges")
        int_arrays = ("histogram_counts", "histogram_batch_counts")
        for name in float_arrays:
            arr = kwargs[name]
            kwargs[name] = np.array(
                [np.nan if x is None else x for x in arr] if arr and not isinstance(arr[0], list)
                else [[np.nan if x is None else x for x in row] for row in arr],
                dtype=float,
            )
        for name in int_arrays:
            kwargs[name] = np.array(kwargs[name], dtype=np.int64)
        kwargs["seed_spawn_key"] = tuple(kwargs.get("seed_spawn_key", ()))
        for name in ("wall_seconds", "compile_seconds", "collisions_per_second", "cpu_seconds"):
            if kwargs.get(name) is None:
                kwargs[name] = math.nan
        kwargs.setdefault("extra", {})
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in kwargs.items() if k in names})


def _intervals(total: int, step: int) -> np.ndarray:
    """Split ``total`` collisions into intervals of ``step`` (the last one shorter)."""
    if total <= 0:
        return np.zeros(0, dtype=np.int64)
    n_full, rest = divmod(total, step)
    out = np.full(n_full + (1 if rest else 0), step, dtype=np.int64)
    if rest:
        out[-1] = rest
    return out


def _initial_state(ss: np.random.SeedSequence, n: int, d: int):
    """Maxwellian velocities (momentum removed, T = 1), the xoshiro state and aux = [max|v|^2, 1/dc].

    The words of ``ss`` are used as: 0-3 the xoshiro256++ state of the
    collisions, 4-7 the PCG64 seed of the initial velocities.
    """
    words = seed_words(ss, 8)
    rng_state = xoshiro_state(words[:4])
    init = np.random.Generator(np.random.PCG64(np.random.SeedSequence(words[4:].tolist())))
    v = np.ascontiguousarray(init.standard_normal((n, d)))
    aux = np.zeros(4)
    _, aux[0] = kernels.renormalise(v, _TEMPERATURE)
    return v, rng_state, aux


def final_velocities(restitution: float = 1.0, dim: int = 3, particles: int = 10_000,
                     collisions_per_particle: float = 20.0, seed=1, backend: str = "fast") -> np.ndarray:
    """Velocities (N, d) after ``collisions_per_particle`` cpp from the Maxwellian start.

    Same stream and schedule as the warm-up of :func:`simulate` (renormalised
    every cpp: zero momentum, T = 1).  For tests of the velocity distribution.
    """
    eps = check_restitution(restitution, "restitution")
    d = check_dim(dim)
    n = check_particles(particles, maximum=max_particles(d))
    cpp = check_positive(collisions_per_particle, "collisions_per_particle", allow_zero=True)
    if backend not in BACKENDS:
        raise ParameterError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    ss, _, _ = _seed_sequence(seed)
    _ensure_compiled()
    v, rng_state, aux = _initial_state(ss, n, d)
    steps = _intervals(round(cpp * n / 2), max(1, round(n / 2)))
    if steps.size:
        _State(v, rng_state, aux).advance(_BACKEND_CODE[backend], steps, eps)
    return v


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
) -> SimulationResult:
    r"""Simulate the homogeneous cooling state by DSMC and measure a_2..a_10.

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
    backend : "fast" (exact |g.e| law, one word per proposal) or "reference"
        (plain random pairs, e uniform, acceptance |g.e| / 2 max|v|).
    histogram : record the speed histogram (edges :func:`~sonine.dsmc.estimators.speed_edges`).
    progress : optional callable(done_cpp, total_cpp, accepted_collisions), called between chunks.
    keep_series : also return the per-snapshot moments, shape (samples, 11), as
        ``result.extra["moment_series"]`` (for relaxation and autocorrelation studies).

    Returns
    -------
    SimulationResult
    """
    eps = check_restitution(restitution, "restitution")
    d = check_dim(dim)
    n = check_particles(particles, maximum=max_particles(d))
    cpp = check_positive(collisions_per_particle, "collisions_per_particle")
    warm = DEFAULT_WARMUP_CPP if warmup_cpp is None else check_positive(warmup_cpp, "warmup_cpp",
                                                                         allow_zero=True)
    interval = check_positive(sample_interval_cpp, "sample_interval_cpp")
    if interval > 1.0:
        raise ParameterError(f"sample_interval_cpp must lie in (0, 1], got {sample_interval_cpp!r}")
    if backend not in BACKENDS:
        raise ParameterError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    ss, seed_repr, spawn_key = _seed_sequence(seed)

    per_sample = max(1, round(interval * n / 2))
    interval = 2.0 * per_sample / n
    n_samples = math.floor(cpp / interval + 1e-9)
    if n_samples < 1:
        raise ParameterError(
            f"collisions_per_particle must be at least one sampling interval ({interval:g} cpp), got {cpp!r}"
        )
    if batches is None:
        n_batches = _auto_batches(n_samples)
    else:
        n_batches = int(batches)
        if n_batches != batches or not 1 <= n_batches <= n_samples:
            raise ParameterError(f"batches must be an integer in [1, {n_samples}], got {batches!r}")
    batch_index = batch_layout(n_samples, n_batches)

    compile_seconds = _ensure_compiled()

    v, rng_state, aux = _initial_state(ss, n, d)
    edges = speed_edges() if histogram else np.zeros(0)
    nbins = max(edges.size - 1, 0)
    aux[1] = (1.0 / (edges[1] - edges[0])) if histogram else 0.0
    state = _State(v, rng_state, aux)
    counts = state.counts
    code = _BACKEND_CODE[backend]

    warm_steps = _intervals(round(warm * n / 2), max(1, round(n / 2)))
    sample_steps = np.full(n_samples, per_sample, dtype=np.int64)
    warm_actual = 2.0 * float(warm_steps.sum()) / n
    total_cpp = warm_actual + n_samples * interval
    moments = np.zeros((n_samples, KMAX + 1))
    hist = np.zeros((n_batches, nbins + 1 if histogram else 0), dtype=np.int64)

    t_start = time.perf_counter()
    c_start = time.process_time()
    done = 0
    for steps, is_sample in ((warm_steps, False), (sample_steps, True)):
        chunk = max(1, _CHUNK_COLLISIONS // max(1, int(steps[0]) if steps.size else 1))
        for start in range(0, steps.size, chunk):
            part = steps[start:start + chunk]
            if is_sample:
                state.advance(code, part, eps, moments[start:start + chunk], hist,
                              batch_index[start:start + chunk])
            else:
                state.advance(code, part, eps)
            done += int(part.sum())
            if progress is not None:
                progress(2.0 * done / n, total_cpp, int(counts[kernels.ACCEPTED]))
    wall = time.perf_counter() - t_start
    cpu = time.process_time() - c_start

    mean_moments = moments.mean(axis=0)
    coeffs = coefficients_from_moments(mean_moments, d)
    bm = batch_means(moments, batch_index, n_batches)
    errs = coefficient_errors(bm, d)
    per_snapshot = coefficients_from_moments(moments, d)
    tau = np.full(KMAX + 1, np.nan)
    for k in range(2, KMAX + 1):
        tau[k] = integrated_autocorrelation_time(per_snapshot[:, k]) * interval
    if histogram:
        hist_counts = hist[:, :nbins].sum(axis=0)
        overflow = int(hist[:, nbins].sum())
        hist_batch = hist[:, :nbins].copy()
    else:
        hist_counts = np.zeros(0, dtype=np.int64)
        overflow = 0
        hist_batch = np.zeros((n_batches, 0), dtype=np.int64)
    accepted = int(counts[kernels.ACCEPTED])
    return SimulationResult(
        restitution=eps,
        dim=d,
        particles=n,
        seed=seed_repr,
        seed_spawn_key=spawn_key,
        backend=backend,
        warmup_cpp=warm_actual,
        collisions_per_particle=n_samples * interval,
        sample_interval_cpp=interval,
        samples=n_samples,
        batches=n_batches,
        moments=mean_moments,
        coefficients=coeffs,
        coefficient_errors=errs,
        batch_moments=bm,
        tau_int=tau,
        histogram_edges=edges,
        histogram_counts=hist_counts,
        histogram_overflow=overflow,
        histogram_batch_counts=hist_batch,
        accepted_collisions=accepted,
        rejected_pairs=int(counts[kernels.REJECTED]),
        majorant_exceedances=int(counts[kernels.EXCEEDED]),
        wall_seconds=wall,
        compile_seconds=compile_seconds,
        collisions_per_second=accepted / wall if wall > 0 else math.nan,
        cpu_seconds=cpu,
        extra={"moment_series": moments} if keep_series else {},
    )
