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
from sonine.dsmc import kernels, kernels_buckets, kernels_noise
from sonine.dsmc.estimators import (
    batch_layout,
    batch_means,
    coefficient_errors,
    integrated_autocorrelation_time,
    speed_edges,
)
from sonine.dsmc.rng import seed_words, xoshiro_state
from sonine.theory.polynomials import coefficients_from_moments
from sonine.theory.states import as_state

__all__ = ["BACKENDS", "DEFAULT_WARMUP_CPP", "KMAX", "SimulationResult", "final_velocities", "max_particles", "simulate"]

#: Highest moment order sampled: <c^{2k}> for k = 0..KMAX.
KMAX = 10

#: Default warm-up in collisions per particle (safe for every eps in (0, 1]; see the module notes).
DEFAULT_WARMUP_CPP = 100.0

#: Names of the collision backends (``buckets``: :mod:`sonine.dsmc.kernels_buckets`, opt-in).
BACKENDS = ("fast", "reference", "buckets")

_BACKEND_CODE = {"fast": 0, "reference": 1, "buckets": 2}

#: Target number of accepted collisions per compiled chunk (between progress calls).
_CHUNK_COLLISIONS = 2_000_000

#: Temperature after renormalisation (m = 1); the steady temperature of the driven runs.
_TEMPERATURE = 1.0

#: The normal ziggurat of the noise kernels.
_ZIG = kernels_noise.ziggurat_tables()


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
        self.buckets = None

    def _bucket_arrays(self) -> tuple:
        """The buckets backend's arrays, built from the current speeds on first use."""
        if self.buckets is None:
            n = self.v.shape[0]
            k = kernels_buckets.N_BUCKETS
            hvec = np.array([kernels_buckets.BUCKET_WIDTH * math.sqrt(_TEMPERATURE)])
            arrays = (np.zeros((n, 1), dtype=np.uint8), np.zeros(n, dtype=np.int32),
                      np.empty((k, n), dtype=np.int32),  # pages are touched only as the lists fill
                      np.zeros(k, dtype=np.int64), np.zeros(k, dtype=np.int64), np.zeros(k, dtype=np.int64),
                      np.zeros(k), np.zeros(kernels_buckets.GUIDE, dtype=np.int64),
                      np.zeros(kernels_buckets.N_BSTATE, dtype=np.int64))
            kernels_buckets.build_buckets(np.einsum("ij,ij->i", self.v, self.v), hvec[0], *arrays)
            self.buckets = (hvec, *arrays)
        return self.buckets

    def advance(self, backend: int, steps, eps, moments=None, hist=None, rows=None):
        sample = moments is not None
        if not sample:
            moments = np.zeros((1, 11))
            hist = np.zeros((1, 0), dtype=np.int64)
            rows = np.zeros(1, dtype=np.int64)
        if backend == _BACKEND_CODE["buckets"]:
            kernels_buckets.run_intervals_buckets(self.v, steps, eps, _TEMPERATURE, self.rng_state, self.aux,
                                                  self.counts, *self._bucket_arrays(), self.scratch, moments,
                                                  hist, rows, sample)
            return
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
        for b in (0, 1, 2):
            state.advance(b, np.array([4], dtype=np.int64), 0.5, mom, hist, np.zeros(1, dtype=np.int64))
        clock = np.array([0.0, 0.5, 1.0, 2.0])
        w = _rows(state.v)
        kernels_noise.run_noise_intervals(w, d, np.array([0.1]), 0.5, clock, state.rng_state, aux,
                                          np.zeros(kernels.N_COUNTS, dtype=np.int64), np.zeros(8), mom, hist,
                                          np.zeros(1, dtype=np.int64), np.zeros(1), True, _ZIG)
        kernels_noise.mean_adjacent_speed(w, d)
        kernels.mean_relative_speed(state.v, d, 4, state.rng_state)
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
    state: str = "hcs"
    friction: float | None = None
    collision_frequency: float = math.nan
    collision_frequency_err: float = math.nan
    drive: dict = field(default_factory=dict)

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
        if self.state != "hcs" or math.isfinite(self.collision_frequency):
            out["state"] = self.state
            out["friction"] = self.friction
            out["collision_frequency"] = _nan_to_none(float(self.collision_frequency))
            out["collision_frequency_err"] = _nan_to_none(float(self.collision_frequency_err))
            out["collision_frequency_maxwell"] = maxwell_collision_frequency(self.dim)
            for key in ("collision_frequency_clock", "collision_frequency_clock_err", "temperature_mean"):
                if key in self.drive:
                    out[key] = _nan_to_none(float(self.drive[key]))
        return out

    def to_dict(self) -> dict:
        """A JSON-able dict (arrays as lists, NaN as None); inverse of :meth:`from_dict`."""
        out = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in _STATE_FIELDS and _is_default(f.name, value):
                continue  # an hcs result is written exactly as before the driven states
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


#: Result fields of the driven states; left out of :meth:`SimulationResult.to_dict` at their defaults.
_STATE_FIELDS = ("state", "friction", "collision_frequency", "collision_frequency_err", "drive")


def _is_default(name: str, value) -> bool:
    if name == "state":
        return value == "hcs"
    if name == "friction":
        return value is None
    if name == "drive":
        return not value
    return isinstance(value, float) and math.isnan(value)


def collision_rate_factor(dim: int) -> float:
    """beta_d = int de Theta(g^.e)(g^.e) over the unit sphere: pi (d = 3), 2 (d = 2)."""
    return math.pi ** (0.5 * (dim - 1)) / math.gamma(0.5 * (dim + 1))


def maxwell_collision_frequency(dim: int) -> float:
    r"""Collision frequency per particle of the Maxwellian in units of nu0 = n sigma^(d-1) v_T:

        nu_M / nu0 = beta_d <|g|>_M / v_T = beta_d sqrt(2) Gamma((d+1)/2) / Gamma(d/2)

    (2 sqrt(2 pi) = 5.013 in d = 3, sqrt(2 pi) = 2.507 in d = 2).  To first order in a2 the
    collision frequency of f = phi (1 + a2 S2 + ...) is (1 - a2/16) nu_M (SPEC section 8).
    """
    return collision_rate_factor(dim) * math.sqrt(2.0) * math.gamma(0.5 * (dim + 1)) / math.gamma(0.5 * dim)


def _intervals(total: int, step: int) -> np.ndarray:
    """Split ``total`` collisions into intervals of ``step`` (the last one shorter)."""
    if total <= 0:
        return np.zeros(0, dtype=np.int64)
    n_full, rest = divmod(total, step)
    out = np.full(n_full + (1 if rest else 0), step, dtype=np.int64)
    if rest:
        out[-1] = rest
    return out


def _sampling_start(ss, n: int, d: int, histogram: bool):
    """The initial state and the speed histogram's bins: (v, rng_state, aux, edges, nbins); aux[1] = 1/dc."""
    v, rng_state, aux = _initial_state(ss, n, d)
    edges = speed_edges() if histogram else np.zeros(0)
    aux[1] = (1.0 / (edges[1] - edges[0])) if histogram else 0.0
    return v, rng_state, aux, edges, max(edges.size - 1, 0)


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
    state: str | None = None,
    friction: float | None = None,
    collision_frequency: bool | None = None,
) -> SimulationResult:
    r"""Simulate a homogeneous granular gas by DSMC and measure a_2..a_10.

    The cooling state (``state="hcs"``, the default) runs as it always has (bit
    for bit).  ``state="white-noise"`` or ``"fokker-planck"`` (with ``friction``
    gamma* >= 0) runs the driven gas with exact noise on a physical clock
    (:func:`_simulate_driven`, SPEC section 8).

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
    backend : "fast" (exact |g.e| law, one word per proposal), "reference"
        (plain random pairs, e uniform, acceptance |g.e| / 2 max|v|) or "buckets" (the same
        law with the majorant |v_i| + |v_j| over speed buckets, :mod:`sonine.dsmc.kernels_buckets`;
        about twice the acceptance of "fast", but slower per collision on the machines measured).
    histogram : record the speed histogram (edges :func:`~sonine.dsmc.estimators.speed_edges`).
    progress : optional callable(done_cpp, total_cpp, accepted_collisions), called between chunks.
    keep_series : also return the per-snapshot moments, shape (samples, 11), as
        ``result.extra["moment_series"]`` (for relaxation and autocorrelation studies).
    state, friction : the homogeneous state (hcs, white-noise, fokker-planck) and the bath's
        reduced friction gamma* = gamma/nu0 (fokker-planck only).
    collision_frequency : measure the collision frequency nu_c = beta_d <|g|>, in units of
        nu0 = n sigma^(d-1) v_T, from N random pairs of every snapshot (batch-means error):
        ``result.collision_frequency``.  Default: on for the driven states, off for hcs
        (whose stored results then stay exactly as before).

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
    st = as_state(state, friction)
    if not st.is_hcs and backend != "fast":
        raise ParameterError(f"backend must be 'fast' for state {st.name!r} (its noise kernel), got {backend!r}")
    ss, seed_repr, spawn_key = _seed_sequence(seed)
    if not st.is_hcs:
        return _simulate_driven(eps, d, n, cpp, warm, interval, batches, histogram, progress, keep_series, st,
                                ss, seed_repr, spawn_key)
    measure_nu = bool(collision_frequency)

    per_sample = max(1, round(interval * n / 2))
    interval = 2.0 * per_sample / n
    n_samples, n_batches, batch_index = _sampling_layout(cpp, interval, batches)

    compile_seconds = _ensure_compiled()

    v, rng_state, aux, edges, nbins = _sampling_start(ss, n, d, histogram)
    state = _State(v, rng_state, aux)
    counts = state.counts
    code = _BACKEND_CODE[backend]

    warm_steps = _intervals(round(warm * n / 2), max(1, round(n / 2)))
    sample_steps = np.full(n_samples, per_sample, dtype=np.int64)
    warm_actual = 2.0 * float(warm_steps.sum()) / n
    total_cpp = warm_actual + n_samples * interval
    moments = np.zeros((n_samples, KMAX + 1))
    hist = np.zeros((n_batches, nbins + 1 if histogram else 0), dtype=np.int64)

    nu_series = np.full(n_samples, np.nan)
    nu_state = xoshiro_state(seed_words(ss, 12)[8:12])  # its own stream: the dynamics never see it

    t_start = time.perf_counter()
    c_start = time.process_time()
    done = 0
    for steps, is_sample in ((warm_steps, False), (sample_steps, True)):
        chunk = max(1, _CHUNK_COLLISIONS // max(1, int(steps[0]) if steps.size else 1))
        if is_sample and measure_nu:
            chunk = 1  # the pair estimator looks at every snapshot (same dynamics, split calls)
        for start in range(0, steps.size, chunk):
            part = steps[start:start + chunk]
            if is_sample:
                state.advance(code, part, eps, moments[start:start + chunk], hist,
                              batch_index[start:start + chunk])
                if measure_nu:  # renormalised: T = 1, v_T = sqrt(2)
                    g_mean = kernels.mean_relative_speed(state.v, d, n, nu_state)
                    nu_series[start] = collision_rate_factor(d) * g_mean / math.sqrt(2.0 * _TEMPERATURE)
            else:
                state.advance(code, part, eps)
            done += int(part.sum())
            if progress is not None:
                progress(2.0 * done / n, total_cpp, int(counts[kernels.ACCEPTED]))
    wall = time.perf_counter() - t_start
    cpu = time.process_time() - c_start
    nu_mean, nu_err = _series_mean(nu_series, batch_index, n_batches) if measure_nu else (math.nan, math.nan)

    mean_moments, coeffs, bm, errs, tau, hist_counts, overflow, hist_batch = _estimates(
        moments, batch_index, n_batches, d, interval, hist if histogram else None, nbins)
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
        **_measured(mean_moments, coeffs, errs, bm, tau, edges, hist_counts, overflow, hist_batch, counts, wall,
                    compile_seconds, cpu),
        extra={"moment_series": moments} if keep_series else {},
        collision_frequency=nu_mean,
        collision_frequency_err=nu_err,
    )


def _estimates(moments, batch_index, n_batches: int, d: int, interval: float, hist, nbins: int):
    """Mean moments, a_k, batch means, their errors, tau_int (cpp) and the histogram sums."""
    mean_moments = moments.mean(axis=0)
    coeffs = coefficients_from_moments(mean_moments, d)
    bm = batch_means(moments, batch_index, n_batches)
    errs = coefficient_errors(bm, d)
    per_snapshot = coefficients_from_moments(moments, d)
    tau = np.full(KMAX + 1, np.nan)
    for k in range(2, KMAX + 1):
        tau[k] = integrated_autocorrelation_time(per_snapshot[:, k]) * interval
    if hist is not None:
        hist_counts = hist[:, :nbins].sum(axis=0)
        overflow = int(hist[:, nbins].sum())
        hist_batch = hist[:, :nbins].copy()
    else:
        hist_counts = np.zeros(0, dtype=np.int64)
        overflow = 0
        hist_batch = np.zeros((n_batches, 0), dtype=np.int64)
    return mean_moments, coeffs, bm, errs, tau, hist_counts, overflow, hist_batch


def _sampling_layout(cpp: float, interval: float, batches):
    """(snapshots, batches, batch index of each snapshot) of a sampling stage; checks ``batches``."""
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
    return n_samples, n_batches, batch_layout(n_samples, n_batches)


def _measured(mean_moments, coeffs, errs, bm, tau, edges, hist_counts, overflow, hist_batch, counts, wall,
              compile_seconds, cpu) -> dict:
    """The measured fields of a :class:`SimulationResult` (estimates, counts, timings)."""
    accepted = int(counts[kernels.ACCEPTED])
    return dict(
        moments=mean_moments, coefficients=coeffs, coefficient_errors=errs, batch_moments=bm, tau_int=tau,
        histogram_edges=edges, histogram_counts=hist_counts, histogram_overflow=overflow,
        histogram_batch_counts=hist_batch, accepted_collisions=accepted,
        rejected_pairs=int(counts[kernels.REJECTED]), majorant_exceedances=int(counts[kernels.EXCEEDED]),
        wall_seconds=wall, compile_seconds=compile_seconds,
        collisions_per_second=accepted / wall if wall > 0 else math.nan, cpu_seconds=cpu,
    )


def _series_mean(series: np.ndarray, batch_index: np.ndarray, n_batches: int) -> tuple[float, float]:
    """Mean of a per-snapshot series and its batch-means standard error (NaN for one batch)."""
    means = batch_means(np.asarray(series, dtype=float)[:, None], batch_index, n_batches)[:, 0]
    err = float(np.std(means, ddof=1) / math.sqrt(means.size)) if means.size > 1 else math.nan
    return float(np.mean(series)), err


def _rows(v: np.ndarray) -> np.ndarray:
    """(N, 4) rows [v_k, t_k] of the driven kernels (velocity and last-advance time in one cache line)."""
    w = np.zeros((v.shape[0], 4))
    w[:, : v.shape[1]] = v
    return w


def noise_parameters(eps: float, dim: int, state) -> dict:
    r"""Physical noise of a driven run whose steady temperature is T = 1 (m = 1, n sigma^(d-1) = 1).

    Time unit: nu0 = n sigma^(d-1) v_T = sqrt(2) at T = 1; the pair (i, j) collides at rate
    beta_d |g| / N.  From gamma* and xi*^2 = gamma* + mu_2/d (SPEC section 8), with mu_2 of
    the state's linear a2-a3 theory: gamma = gamma* nu0, xi^2 = xi*^2 nu0 v_T^2.  White
    noise has no other steady state (T only sets the clock), so a small error of that
    mu_2 only moves T slightly; the bath's gamma* is then the requested one at T = 1 and
    ``friction_effective`` = gamma / nu0(<T>) at the measured temperature.
    Also the expected collision frequency (1 - a2/16) nu_M, which converts cpp to time.
    """
    from sonine.theory.predictions import a2_a3_linear, cooling_rate

    st = as_state(state)
    a2, a3 = (float(x) for x in a2_a3_linear(eps, dim, st))
    mu2 = float(cooling_rate(eps, dim, a2, a3))
    nu0 = math.sqrt(2.0 * _TEMPERATURE)
    gamma_star = st.gamma
    xi2_star = gamma_star + mu2 / dim
    nu_c = maxwell_collision_frequency(dim) * (1.0 - a2 / 16.0) * nu0
    return {"gamma": gamma_star * nu0, "xi2": xi2_star * nu0 * 2.0 * _TEMPERATURE, "nu0": nu0,
            "collision_rate": nu_c, "mu2_theory": mu2, "a2_theory": a2}


def _simulate_driven(eps, d, n, cpp, warm, interval, batches, histogram, progress, keep_series, st, ss,
                     seed_repr, spawn_key) -> SimulationResult:
    """:func:`simulate` of a driven state: exact noise on a physical clock (SPEC section 8).

    Snapshots at equal physical times, ``interval`` cpp apart at the expected collision
    frequency; every particle is brought to the snapshot time by its exact noise law, the
    total momentum (which white noise random-walks) is removed, and the moments are those
    of the peculiar velocities with T measured on the snapshot (no rescaling: the noise
    fixes T).  The warm-up is synced every cpp.  ``collisions_per_particle`` reports the
    collisions actually done.
    """
    noise = noise_parameters(eps, d, st)
    seconds_per_cpp = 1.0 / noise["collision_rate"]
    n_samples, n_batches, batch_index = _sampling_layout(cpp, interval, batches)
    compile_seconds = _ensure_compiled()

    v, rng_state, aux, edges, nbins = _sampling_start(ss, n, d, histogram)
    w = _rows(v)
    clock = np.zeros(kernels_noise.N_CLOCK)
    clock[kernels_noise.CLOCK_GAMMA] = noise["gamma"]
    clock[kernels_noise.CLOCK_XI2] = noise["xi2"]
    clock[kernels_noise.CLOCK_BETA] = collision_rate_factor(d)
    counts = np.zeros(kernels.N_COUNTS, dtype=np.int64)
    scratch = np.zeros(n)
    n_warm = math.ceil(warm - 1e-9)
    warm_times = (np.arange(1, n_warm + 1) * (warm / n_warm) if n_warm else np.zeros(0)) * seconds_per_cpp
    t0 = warm_times[-1] if n_warm else 0.0
    sample_times = t0 + np.arange(1, n_samples + 1) * interval * seconds_per_cpp
    moments = np.zeros((n_samples, KMAX + 1))
    hist = np.zeros((n_batches, nbins + 1 if histogram else 0), dtype=np.int64)
    temps = np.zeros(n_samples)
    nu_series = np.zeros(n_samples)
    accepted_after = np.zeros(n_samples, dtype=np.int64)
    total_cpp = warm + n_samples * interval
    per_chunk = max(1, int(_CHUNK_COLLISIONS // max(1.0, interval * n / 2)))

    t_start = time.perf_counter()
    c_start = time.process_time()
    no_mom = np.zeros((1, KMAX + 1))
    no_hist = np.zeros((1, 0), dtype=np.int64)
    if n_warm:
        kernels_noise.run_noise_intervals(w, d, warm_times, eps, clock, rng_state, aux, counts, scratch, no_mom,
                                          no_hist, np.zeros(n_warm, dtype=np.int64), np.zeros(n_warm), False, _ZIG)
    warm_accepted = int(counts[kernels.ACCEPTED])
    if progress is not None:
        progress(warm, total_cpp, warm_accepted)
    for k in range(n_samples):
        kernels_noise.run_noise_intervals(w, d, sample_times[k:k + 1], eps, clock, rng_state, aux, counts,
                                          scratch, moments[k:k + 1], hist, batch_index[k:k + 1], temps[k:k + 1],
                                          True, _ZIG)
        accepted_after[k] = counts[kernels.ACCEPTED]
        nu_series[k] = collision_rate_factor(d) * kernels_noise.mean_adjacent_speed(w, d) / math.sqrt(
            2.0 * temps[k])
        if progress is not None and ((k + 1) % per_chunk == 0 or k + 1 == n_samples):
            progress(warm + (k + 1) * interval, total_cpp, int(counts[kernels.ACCEPTED]))
    wall = time.perf_counter() - t_start
    cpu = time.process_time() - c_start

    mean_moments, coeffs, bm, errs, tau, hist_counts, overflow, hist_batch = _estimates(
        moments, batch_index, n_batches, d, interval, hist if histogram else None, nbins)
    nu_mean, nu_err = _series_mean(nu_series, batch_index, n_batches)
    # clock: collisions per particle per unit time over each interval, in units of nu0 = sqrt(2 T)
    per_interval = np.diff(np.concatenate([[warm_accepted], accepted_after])) * 2.0 / n
    clock_series = per_interval / (interval * seconds_per_cpp) / np.sqrt(2.0 * temps)
    nu_clock, nu_clock_err = _series_mean(clock_series, batch_index, n_batches)
    accepted = int(counts[kernels.ACCEPTED])
    t_mean = float(temps.mean())
    drive = {
        "gamma": noise["gamma"], "xi2": noise["xi2"], "temperature_mean": t_mean,
        "temperature_err": _series_mean(temps, batch_index, n_batches)[1],
        "physical_time": float(sample_times[-1] - t0),
        "collision_frequency_clock": nu_clock, "collision_frequency_clock_err": nu_clock_err,
        "friction_effective": (noise["gamma"] / math.sqrt(2.0 * t_mean)) if st.name == "fokker-planck" else None,
    }
    extra = {"moment_series": moments, "temperature_series": temps} if keep_series else {}
    return SimulationResult(
        restitution=eps,
        dim=d,
        particles=n,
        seed=seed_repr,
        seed_spawn_key=spawn_key,
        backend="fast",
        warmup_cpp=2.0 * warm_accepted / n,
        collisions_per_particle=2.0 * (accepted - warm_accepted) / n,
        sample_interval_cpp=interval,
        samples=n_samples,
        batches=n_batches,
        **_measured(mean_moments, coeffs, errs, bm, tau, edges, hist_counts, overflow, hist_batch, counts, wall,
                    compile_seconds, cpu),
        extra=extra,
        state=st.name,
        friction=st.friction,
        collision_frequency=nu_mean,
        collision_frequency_err=nu_err,
        drive=drive,
    )
