r"""The transient protocol: free cooling from any initial state, sampled at chosen times.

Time axes:

* s, accepted collisions per particle (2 N_coll / N): what DSMC counts, free of the
  cross-section and of T0;
* t, physical time in units of the initial Maxwellian mean free time 1/omega_M(T0), from
  ds/dt = omega, the collision frequency per particle.  omega is proportional to sqrt(T) <|g|>
  of the scaled state; <|g|> is measured after every interval (at most 1 cpp) from neighbouring
  rows (:func:`sonine.dsmc.kernels_noise.mean_adjacent_speed`; the labels are exchangeable), and
  within an interval T is taken as exponential in s (as in the cooling state) and <|g|> as the
  mean of its end values, so that dt = (g_M / <|g|>) T_a^(-1/2) (2/r) (exp(r ds/2) - 1),
  r = -d ln T/ds over the interval, g_M = <|g|> of the Maxwellian at T = 1.

The series hold, at each time: T/T0 and ln T (from the factors the renormalisations removed,
:attr:`sonine.dsmc.state.RunState.log_temperature`), a_0..a_10 of the snapshot, the collision
frequency omega / omega_M(T0), and the energy lost, 1 - T/T0.  Errors are the standard errors of
the mean over independent replicas (NaN for one replica).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from sonine._validate import ParameterError, check_dim, check_particles, check_times
from sonine._version import __version__
from sonine.dsmc import kernels, kernels_noise
from sonine.dsmc.backends import backend_named, kernels_for
from sonine.dsmc.compile import prepare_kernels
from sonine.dsmc.initial import as_initial
from sonine.dsmc.models import as_drive, as_model
from sonine.dsmc.rng import seed_words, xoshiro_state
from sonine.dsmc.state import TEMPERATURE, RunState, seed_sequence
from sonine.theory.polynomials import coefficients_from_moments

__all__ = ["EvolveResult", "evolve", "maxwell_mean_relative_speed"]


def maxwell_mean_relative_speed(dim: int) -> float:
    """<|v_i - v_j|> of the Maxwellian at T = 1, m = 1: 2 Gamma((d+1)/2) / Gamma(d/2)."""
    return 2.0 * math.gamma(0.5 * (dim + 1)) / math.gamma(0.5 * dim)


@dataclass(frozen=True, eq=False)
class EvolveResult:
    """The time series of :func:`evolve`: ``values[name]`` (replicas, times) and their means and errors.

    Names: ``t`` (units of 1/omega_M(T0)), ``T`` (T/T0), ``lnT``, ``a0`` .. ``a10``,
    ``collision_frequency`` (omega/omega_M(T0)), ``energy_loss`` (1 - T/T0).
    """

    restitution: float
    dim: int
    particles: int
    replicas: int
    seed: object
    backend: str
    initial: dict
    s: np.ndarray
    values: dict
    wall_seconds: float = math.nan
    version: str = __version__
    extra: dict = field(default_factory=dict)

    def mean(self, name: str) -> np.ndarray:
        return self.values[name].mean(axis=0)

    def error(self, name: str) -> np.ndarray:
        """Standard error of the mean over the replicas (NaN for one replica)."""
        x = self.values[name]
        if x.shape[0] < 2:
            return np.full(x.shape[1], np.nan)
        return x.std(axis=0, ddof=1) / math.sqrt(x.shape[0])

    def series(self) -> list[dict]:
        """One dict per time: s, then each value and its ``_err``; a2..a6 among the a_k."""
        names = ["t", "T", "lnT", *(f"a{k}" for k in range(2, 7)), "collision_frequency", "energy_loss"]
        out = []
        for i, s in enumerate(self.s):
            row = {"s": float(s)}
            for name in names:
                row[name] = float(self.mean(name)[i])
                err = float(self.error(name)[i])
                row[f"{name}_err"] = err if math.isfinite(err) else None
            out.append(row)
        return out

    def to_dict(self) -> dict:
        """The ``sonine evolve --json`` object: parameters and ``series``."""
        return {"eps": self.restitution, "dim": self.dim, "particles": self.particles, "replicas": self.replicas,
                "seed": self.seed, "backend": self.backend, "initial": self.initial, "state": "hcs",
                "series": self.series(), "wall_seconds": self.wall_seconds, "version": self.version}


def _snapshot(state: RunState, moments: np.ndarray) -> None:
    """<c^{2k}> of the current (renormalised) velocities into ``moments`` (length 11)."""
    q = np.einsum("ij,ij->i", state.v, state.v)
    kernels.normalise_power_sums(q, state.dim, moments)


def _one_replica(model, backend, kern, n: int, d: int, s_targets: np.ndarray, initial, ss, progress=None):
    """(s, lnT, t, omega/omega_M(T0), moments (times, 11)) of one run from ``initial``."""
    words = seed_words(ss, 8)
    init = np.random.Generator(np.random.PCG64(np.random.SeedSequence(words[4:].tolist())))
    v = initial.velocities(init, n, d)
    aux = np.zeros(kernels.N_AUX)
    _, aux[kernels.AUX_VMAX2] = kernels.renormalise(v, TEMPERATURE)
    state = RunState(v=v, rng=xoshiro_state(words[:4]), aux=aux, scratch=np.zeros(n))
    backend.prepare(state)
    params = model.params()
    g_m = maxwell_mean_relative_speed(d)
    moments = np.zeros((s_targets.size, 11))
    log_t = np.zeros(s_targets.size)
    t_phys = np.zeros(s_targets.size)
    omega = np.zeros(s_targets.size)
    done = 0  # accepted collisions so far
    t_now = 0.0
    g_prev = kernels_noise.mean_adjacent_speed(state.v, d)
    per_cpp = max(1, round(n / 2))
    for k, s_k in enumerate(s_targets):
        target = round(s_k * n / 2)
        while done < target:
            step = min(per_cpp, target - done)
            log_a = state.log_temperature
            backend.advance(kern, state, params, np.array([step], dtype=np.int64))
            done += step
            ds = 2.0 * step / n
            g_now = kernels_noise.mean_adjacent_speed(state.v, d)
            r = -(state.log_temperature - log_a) / ds
            growth = ds if abs(r * ds) < 1e-12 else (2.0 / r) * math.expm1(0.5 * r * ds)
            t_now += (g_m / (0.5 * (g_prev + g_now))) * math.exp(-0.5 * log_a) * growth
            g_prev = g_now
        _snapshot(state, moments[k])
        log_t[k] = state.log_temperature
        t_phys[k] = t_now
        omega[k] = math.exp(0.5 * log_t[k]) * g_prev / g_m
        if progress is not None:
            progress(1)
    s_done = 2.0 * np.array([round(x * n / 2) for x in s_targets]) / n
    return s_done, log_t, t_phys, omega, moments


def evolve(restitution: float = 0.5, dim: int = 3, particles: int | None = None, times=(0.0, 1.0, 2.0, 5.0, 10.0),
           replicas: int = 4, seed=1, initial=None, backend: str = "fast", model=None, progress=None,
           announce=None) -> EvolveResult:
    r"""Free cooling by DSMC from ``initial`` (default: a Maxwellian), sampled at the times ``times``.

    Parameters
    ----------
    restitution : eps in (0, 1] (eq:eps); or ``model`` (:mod:`sonine.models`).
    dim : 2 or 3.  particles : N >= 2 (default 10 000, or the N of given initial velocities).
    times : s values in collisions per particle, >= 0, strictly increasing (s = 0 is the start);
        each is rounded to a whole number of collisions.
    replicas : independent runs R >= 1; errors are the standard errors over them.
    seed : int >= 0, Generator or SeedSequence; replica r runs with ``SeedSequence(seed).spawn(R)[r]``.
    initial : 'maxwellian', 'a2=X' (:class:`sonine.dsmc.initial.SoninePrepared`), a ``.npy`` path,
        an (N, d) array or an :class:`~sonine.dsmc.initial.InitialState`.
    progress : optional callable(n) called with 1 after each replica-time.

    Returns
    -------
    EvolveResult
    """
    from sonine.dsmc.engine import max_particles
    from sonine.dsmc.initial import FromVelocities

    mdl = as_model(model, None if model is not None else restitution)
    init = as_initial(initial)
    if isinstance(init, FromVelocities) and particles is None:
        particles = np.asarray(init.v).shape[0]  # the file's N
    d = check_dim(dim)
    n = check_particles(10_000 if particles is None else particles, maximum=max_particles(d))
    s = check_times(times)
    if isinstance(replicas, bool) or not isinstance(replicas, (int, np.integer)) or replicas < 1:
        raise ParameterError(f"replicas must be an integer >= 1, got {replicas!r}")
    if hasattr(init, "check"):
        init.check(d)
    if backend not in ("fast", "reference"):
        raise ParameterError(f"backend must be one of fast, reference, got {backend!r}")
    ss, seed_repr, _ = seed_sequence(seed)
    prepare_kernels(mdl, as_drive(), backend, announce=announce)
    impl, kern = backend_named(backend), kernels_for(mdl)
    runs = []
    t0 = time.perf_counter()
    for child in ss.spawn(int(replicas)):
        runs.append(_one_replica(mdl, impl, kern, n, d, s, init, child, progress))
    wall = time.perf_counter() - t0
    log_t = np.array([r[1] for r in runs])
    coeffs = coefficients_from_moments(np.array([r[4] for r in runs]), d)
    values = {"t": np.array([r[2] for r in runs]), "lnT": log_t, "T": np.exp(log_t),
              "collision_frequency": np.array([r[3] for r in runs]), "energy_loss": -np.expm1(log_t)}
    for k in range(11):
        values[f"a{k}"] = coeffs[..., k]
    return EvolveResult(restitution=mdl.restitution, dim=d, particles=n, replicas=int(replicas), seed=seed_repr,
                        backend=backend, initial=init.key(), s=runs[0][0], values=values, wall_seconds=wall)
