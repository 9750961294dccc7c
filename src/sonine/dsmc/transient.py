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

Driven runs (white noise or a bath, on a :mod:`schedule <sonine.dsmc.schedule>` of drives) run
on the physical clock of the noise kernels, are sampled at times t, and nothing is rescaled:
T/T0 is measured on the synchronised gas, s counted from the accepted collisions (it then
differs between replicas and has an error), and omega from <|g|> of the snapshot.

Rough particles (:class:`~sonine.models.Rough`, a spin per particle) cool freely on the same
clock, the drive off, sampled at times t: the rows hold the spins, which start Maxwellian at
T_rot = theta0 T_tr0.  Their series add T_tr = m<v^2>/d and T_rot = I<w^2>/d_r (units T0,
d_r = d(d-1)/2, I = kappa m sigma^2/4), theta = T_rot/T_tr, the energy (d T_tr + d_r T_rot)/2 and the
cumulants, with c = v/sqrt(2 T_tr/m), w = omega/sqrt(2 T_rot/I),

    a20 = 4<c^4>/[d(d+2)] - 1,   a02 = 4<w^4>/[d_r(d_r+2)] - 1,   a11 = 4<c^2 w^2>/(d d_r) - 1.

The cooling state is the late-time plateau of theta and the cumulants: :meth:`EvolveResult.cooling_state`
averages each replica's samples with s >= s_from, the error over the replicas.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from sonine._jit import cache_is_warm
from sonine._validate import ParameterError, check_dim, check_particles, check_positive, check_times
from sonine._version import __version__
from sonine.dsmc import kernels, kernels_noise
from sonine.dsmc.backends import backend_named, kernels_for
from sonine.dsmc.compile import prepare_kernels
from sonine.dsmc.initial import Stationary, as_initial
from sonine.dsmc.models import as_drive, as_model
from sonine.dsmc.parallel import Parallel
from sonine.dsmc.result import maxwell_mean_relative_speed
from sonine.dsmc.rng import seed_words, xoshiro_state
from sonine.dsmc.schedule import ClockRun, Piece, Schedule
from sonine.dsmc.state import TEMPERATURE, RunState, seed_sequence
from sonine.theory.polynomials import coefficients_from_moments

#: The normal ziggurat of the noise kernels.
_ZIG = kernels_noise.ziggurat_tables()

__all__ = ["SPIN_NAMES", "EvolveResult", "default_steady", "evolve", "maxwell_mean_relative_speed", "spin_observables"]

#: The series of particles with a spin (module notes).
SPIN_NAMES = ("T_tr", "T_rot", "theta", "energy", "a20", "a02", "a11")


@dataclass(frozen=True, eq=False)
class EvolveResult:
    """The time series of :func:`evolve`: ``values[name]`` (replicas, times) and their means and errors.

    Names: ``t`` (units of 1/omega_M(T0)), ``T`` (T/T0), ``lnT``, ``a0`` .. ``a10``,
    ``collision_frequency`` (omega/omega_M(T0)), ``energy_loss`` (1 - T/T0); with spins also
    :data:`SPIN_NAMES` (T the translational temperature).
    """

    restitution: float
    dim: int
    particles: int
    replicas: int
    seed: object
    backend: str
    initial: dict
    times: np.ndarray
    values: dict
    wall_seconds: float = math.nan
    version: str = __version__
    axis: str = "s"
    drive: dict = field(default_factory=lambda: {"state": "hcs"})
    extra: dict = field(default_factory=dict)

    @property
    def s(self) -> np.ndarray:
        """Collisions per particle at each time (the replicas' mean on the t axis)."""
        return self.times if self.axis == "s" else self.mean("s")

    def mean(self, name: str) -> np.ndarray:
        return self.values[name].mean(axis=0)

    def error(self, name: str) -> np.ndarray:
        """Standard error of the mean over the replicas (NaN for one replica)."""
        x = self.values[name]
        if x.shape[0] < 2:
            return np.full(x.shape[1], np.nan)
        return x.std(axis=0, ddof=1) / math.sqrt(x.shape[0])

    def covariance(self, name: str) -> np.ndarray:
        """The covariance across times of the mean of ``name`` (times x times): the replicas are
        independent, so it is their sample covariance / R; its diagonal is ``error(name)**2``
        (NaN for one replica).  A fit of a relaxation rate over several times needs it."""
        x = self.values[name]
        if x.shape[0] < 2:
            return np.full((x.shape[1], x.shape[1]), np.nan)
        return np.atleast_2d(np.cov(x, rowvar=False, ddof=1)) / x.shape[0]

    def series(self) -> list[dict]:
        """One dict per time: s and t (the axis exact, the other with its ``_err``), then each value
        and its ``_err``; a2..a6 among the a_k."""
        other = "t" if self.axis == "s" else "s"
        names = [other, "T", "lnT", *(f"a{k}" for k in range(2, 7)), "collision_frequency", "energy_loss",
                 *(x for x in SPIN_NAMES if x in self.values)]
        out = []
        for i, x in enumerate(self.times):
            row = {self.axis: float(x)}
            for name in names:
                value = float(self.mean(name)[i])
                row[name] = value if math.isfinite(value) or name not in SPIN_NAMES else None
                err = float(self.error(name)[i])
                row[f"{name}_err"] = err if math.isfinite(err) else None
            out.append(row)
        return out

    def cooling_state(self, s_from: float, names=None) -> dict:
        """Late-time (scaling) values: each replica's mean over its samples with s >= ``s_from``, then the
        mean over the replicas and its standard error (``NAME_err``; None for one replica).

        ``names``: default theta, a20, a02, a11 with spins, else a2..a6.  ``samples`` is the fewest
        samples a replica averaged (0: none reached s_from, the values are None)."""
        s_from = check_positive(s_from, "s_from", allow_zero=True)
        if names is None:
            names = ("theta", "a20", "a02", "a11") if "theta" in self.values else tuple(f"a{k}" for k in range(2, 7))
        late = self.values["s"] >= s_from
        counts = late.sum(axis=1)
        out = {"s_from": s_from, "samples": int(counts.min())}
        for name in names:
            if out["samples"] == 0:
                out[name] = out[f"{name}_err"] = None
                continue
            per = np.where(late, self.values[name], 0.0).sum(axis=1) / counts
            out[name] = float(per.mean())
            out[f"{name}_err"] = float(per.std(ddof=1) / math.sqrt(per.size)) if per.size > 1 else None
        return out

    def to_dict(self) -> dict:
        """The ``sonine evolve --json`` object: parameters and ``series``."""
        return {"eps": self.restitution, "dim": self.dim, "particles": self.particles, "replicas": self.replicas,
                "seed": self.seed, "backend": self.backend, "initial": self.initial, **self.drive,
                "axis": self.axis, "series": self.series(),
                "covariance_across_times": {name: (None if self.replicas < 2 else self.covariance(name).tolist())
                                            for name in ("lnT", "a2", "a3", "a4", "a5", "a6")},
                "wall_seconds": self.wall_seconds, "version": self.version}


def _snapshot(state: RunState, moments: np.ndarray) -> None:
    """<c^{2k}> of the current (renormalised) velocities into ``moments`` (length 11)."""
    q = np.einsum("ij,ij->i", state.v, state.v)
    kernels.normalise_power_sums(q, state.dim, moments)


def _start_state(initial, ss, n: int, d: int) -> RunState:
    """The run state at s = 0: velocities from ``initial`` (PCG64 from words 4-7 of ``ss``) at T = 1,
    the collision stream from words 0-3."""
    words = seed_words(ss, 8)
    init = np.random.Generator(np.random.PCG64(np.random.SeedSequence(words[4:].tolist())))
    v = initial.velocities(init, n, d)
    aux = np.zeros(kernels.N_AUX)
    _, aux[kernels.AUX_VMAX2] = kernels.renormalise(v, TEMPERATURE)
    return RunState(v=v, rng=xoshiro_state(words[:4]), aux=aux, scratch=np.zeros(n))


def _one_replica(model, backend, kern, n: int, d: int, s_targets: np.ndarray, initial, ss, progress=None):
    """(s, lnT, t, omega/omega_M(T0), moments (times, 11)) of one run from ``initial``."""
    state = _start_state(initial, ss, n, d)
    backend.prepare(state)
    scaled = model.is_scale_free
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
            if not scaled:  # the rule sees the physical scale, fixed between renormalisations
                params = model.params_at(log_a)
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


def _driven_replica(run, n: int, d: int, t_targets: np.ndarray, schedule, strengths, progress=None, observe=None):
    """(s, lnT, t, omega/omega_M(T0), moments (times, 11), switch times) of one run on ``schedule``;
    ``observe(k)`` is called after the k-th snapshot."""
    pieces = schedule.pieces
    g_m = maxwell_mean_relative_speed(d)
    out = np.zeros((t_targets.size, 4))
    moments = np.zeros((t_targets.size, 11))
    switches = np.full(len(pieces) - 1, np.nan)
    p = 0
    run.set_drive(*strengths[0])
    for k, t_k in enumerate(t_targets):
        while p + 1 < len(pieces):
            nxt = pieces[p + 1]
            if nxt.temperature is None:
                if nxt.time > t_k:
                    break
                run.advance_to(nxt.time)
            elif not run.advance_until(nxt.temperature, t_k):
                break
            p += 1
            run.set_drive(*strengths[p])
            switches[p - 1] = run.time
        run.advance_to(t_k)
        moments[k] = run.moments[0]
        omega = kernels_noise.mean_adjacent_speed(run.state.rows, d) / g_m  # unscaled: omega ~ <|g|>
        out[k] = (2.0 * run.accepted / n, math.log(run.temperature), t_k, omega)
        if observe is not None:
            observe(k)
        if progress is not None:
            progress(1)
    return out[:, 0], out[:, 1], out[:, 2], out[:, 3], moments, switches


def spin_observables(rows: np.ndarray, d: int, inertia: float) -> np.ndarray:
    """(T_tr, T_rot, theta, energy, a20, a02, a11) of the rows of a run with spins (module notes; spins in
    columns 4.., m = sigma = 1, kappa = ``inertia``).  No spin (T_rot = 0) gives NaN for a02 and a11."""
    dr = d * (d - 1) // 2
    moment = 0.25 * inertia  # I = kappa m sigma^2 / 4
    v2 = np.einsum("ij,ij->i", rows[:, :d], rows[:, :d])
    w = rows[:, 4:4 + dr]
    w2 = np.einsum("ij,ij->i", w, w)
    t_tr = float(v2.mean()) / d
    t_rot = moment * float(w2.mean()) / dr
    with np.errstate(divide="ignore", invalid="ignore"):
        a02 = np.float64(moment * moment * float(np.mean(w2 * w2))) / (dr * (dr + 2) * t_rot * t_rot) - 1.0
        a11 = np.float64(moment * float(np.mean(v2 * w2))) / (d * dr * t_tr * t_rot) - 1.0
    a20 = float(np.mean(v2 * v2)) / (d * (d + 2) * t_tr * t_tr) - 1.0
    return np.array([t_tr, t_rot, t_rot / t_tr, 0.5 * (d * t_tr + dr * t_rot), a20, a02, a11])


def _start_spins(ss, n: int, d: int, inertia: float, theta0: float) -> np.ndarray:
    """Maxwellian spins (N, d_r) at T_rot = theta0 exactly (T_tr0 = 1): I<w^2>/d_r = theta0, from PCG64
    seeded by words 12-15 of ``ss`` (the velocities and the collisions keep their words)."""
    dr = d * (d - 1) // 2
    words = seed_words(ss, 16)
    w = np.random.Generator(np.random.PCG64(np.random.SeedSequence(words[12:].tolist()))).standard_normal((n, dr))
    return w * math.sqrt(theta0 * dr * n / (0.25 * inertia * float(np.sum(w * w))))


_SPIN_PREPARED: set = set()

#: The schedule of free cooling on the physical clock: one piece, the drive off.
_FREE = Schedule((Piece(target=0.0, time=0.0, temperature=None),))


def _spin_run(mdl, kern, state: RunState, d: int, spins, backend=None):
    return ClockRun(kern, mdl.params(), state, d, _ZIG, spins=spins, backend=backend)


def _spin_replica(mdl, kern, init, ss, n: int, d: int, t_targets: np.ndarray, theta0: float, progress=None,
                  backend=None):
    """One free-cooling run of particles with spins on the physical clock (the noise kernels, or the
    parallel backend's chain): the series of :func:`_driven_replica` and the :data:`SPIN_NAMES` at each
    time (times, 7)."""
    run = _spin_run(mdl, kern, _start_state(init, ss, n, d), d, _start_spins(ss, n, d, mdl.inertia, theta0), backend)
    obs = np.zeros((t_targets.size, len(SPIN_NAMES)))

    def observe(k):
        obs[k] = spin_observables(run.state.rows, d, mdl.inertia)

    return (*_driven_replica(run, n, d, t_targets, _FREE, [(0.0, 0.0)], progress, observe), obs)


def _prepare_spin_kernels(mdl, kern, d: int, announce, backend=None) -> None:
    """Compile or load the physical-clock kernels of a model with spins on a tiny run (the renormalised
    kernels and :func:`sonine.dsmc.compile.prepare_kernels` hold no spins and must not run its rule);
    ``backend``: the parallel backend's chain instead of the noise kernels."""
    from sonine.dsmc.compile import COLD_COMPILE_SECONDS
    from sonine.dsmc.state import maxwellian_state

    parallel = isinstance(backend, Parallel)
    if (type(mdl), parallel) in _SPIN_PREPARED:
        return
    kernel, what = ((kern.noise_parallel_intervals, "noise parallel") if parallel else (kern.noise_intervals, "noise"))
    if announce is not None and not cache_is_warm(kernel):
        announce(f"compiling the {what} DSMC kernels for {mdl.name} particles (once; about "
                 f"{COLD_COMPILE_SECONDS[what]:.0f} s on 2 cores, then cached)")
    run = _spin_run(mdl, kern, maxwellian_state(np.random.SeedSequence(0), 8, d), d, np.ones((8, d * (d - 1) // 2)),
                    backend)
    run.advance_to(1.0)
    kernels_noise.mean_adjacent_speed(run.state.rows, d)
    _SPIN_PREPARED.add((type(mdl), parallel))


def _check_spin_run(mdl, drv, backend: str, init, schedule, theta0):
    """The checks of a run with spins; returns theta0 (default 1)."""
    if not drv.is_cooling or schedule is not None:
        raise ParameterError(f"state: a drive with {mdl.name} particles is not supported (the thermostats act on "
                             "the velocities only); use free cooling")
    if backend not in ("fast", "parallel"):
        raise ParameterError(f"backend: {mdl.name} particles run on a physical clock whose rows hold the spins: "
                             f"backend fast or parallel, got {backend!r}")
    if isinstance(init, Stationary):
        raise ParameterError(f"initial: a stationary state is a smooth-particle state; {mdl.name} particles start "
                             "from maxwellian, a2=X or given velocities (the spins Maxwellian at theta0)")
    return 1.0 if theta0 is None else check_positive(theta0, "theta0 (initial T_rot/T_tr)", allow_zero=True)


def default_steady(eps: float, dim: int, state: str, friction=None, announce=None):
    """The exact stationary solution of ``state`` at ``eps``: the shipped table for the cooling state on
    its grid, else :func:`sonine.cache.solve_cached` (solved once, a few seconds to a minute, then
    read from the disk cache); ``announce(message)`` is told before a solve."""
    from sonine.cache import solve_cached
    from sonine.theory.boltzmann.table import tabulated

    sol = tabulated(eps, dim) if state == "hcs" else None
    if sol is not None:
        return sol
    tell = None if announce is None else (
        lambda k: announce(f"solving the exact {state} state at eps = {eps:g} (once, then cached)"))
    return solve_cached(eps, dim, state=state, friction=friction, announce=tell)[0]


def _drive_strengths(mdl, drive, d: int, schedule, steady) -> list:
    """(gamma, xi^2) of each piece, from the exact steady mu_2 of the driven state."""
    from sonine.dsmc.schedule import drive_strength

    if all(p.target == 0.0 for p in schedule.pieces):
        return [(0.0, 0.0)] * len(schedule.pieces)
    st = drive.state
    mu2 = steady(mdl.restitution, st.name, st.friction).mu2
    return [drive_strength(p.target, st.gamma, mu2, d) for p in schedule.pieces]  # target 0: (0, 0)


def evolve(restitution: float = 0.5, dim: int = 3, particles: int | None = None, times=(0.0, 1.0, 2.0, 5.0, 10.0),
           replicas: int = 4, seed=1, initial=None, backend: str = "fast", model=None, progress=None,
           announce=None, state=None, friction=None, schedule=None, steady=None, theta0=None,
           s_stationary=None, threads: int | None = None) -> EvolveResult:
    r"""A transient by DSMC from ``initial`` (default: a Maxwellian), sampled at the times ``times``.

    Parameters
    ----------
    restitution : eps in (0, 1] (eq:eps); or ``model`` (:mod:`sonine.models`).
    dim : 2 or 3.  particles : N >= 2 (default 10 000, or the N of given initial velocities).
    times : free cooling: s values in collisions per particle, each rounded to a whole number of
        collisions; driven: t values in units of the initial Maxwellian mean free time
        1/omega_M(T0).  >= 0, strictly increasing (0 is the start).
    replicas : independent runs R >= 1; errors are the standard errors over them.
    seed : int >= 0, Generator or SeedSequence; replica r runs with ``SeedSequence(seed).spawn(R)[r]``.
    initial : 'maxwellian', 'a2=X' (:class:`sonine.dsmc.initial.SoninePrepared`), a ``.npy`` path,
        an (N, d) array or an :class:`~sonine.dsmc.initial.InitialState`.
    state, friction : the drive: None or 'hcs' (free cooling, the default), 'white-noise', or
        'fokker-planck' with the bath's reduced friction gamma* >= 0 (or a :mod:`sonine.models` drive).
    schedule : driven runs only: the drive's pieces (:func:`sonine.dsmc.schedule.as_schedule`,
        e.g. ``"0:0,T=0.5:0.5"``); default one piece holding T0 (target 1 from t = 0).
    steady : callable(eps, state, friction) giving the exact stationary solution that a driven
        run's strength and a stationary initial state need (default :func:`default_steady`, through
        the disk cache).
    model : :class:`~sonine.models.Rough` runs free cooling on the physical clock, so its ``times`` are
        times t; the series add :data:`SPIN_NAMES`; backend fast or parallel, no drive, no stationary
        initial state.
    theta0 : rough particles: the initial T_rot/T_tr >= 0 (default 1); the spins start Maxwellian.
    s_stationary : with it, ``drive["cooling_state"]`` (and the JSON's ``cooling_state``) holds
        :meth:`EvolveResult.cooling_state` from s >= ``s_stationary``.
    backend, threads : "fast", "reference" or "parallel" (particles without spin: the counter-based
        chain of :mod:`sonine.dsmc.kernels_parallel`, or with a drive that of
        :mod:`sonine.dsmc.kernels_noise_parallel`, on ``threads`` threads, the same bits for every thread
        count); a drive runs the noise kernels with any other backend (reported as "noise").
    progress : optional callable(n) called with 1 after each replica-time.

    Returns
    -------
    EvolveResult
    """
    from sonine.dsmc.engine import check_threads, max_particles
    from sonine.dsmc.initial import FromVelocities
    from sonine.dsmc.schedule import ClockRun, as_schedule

    mdl = as_model(model, None if model is not None else restitution)
    drv = as_drive(state, friction)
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
    if backend not in ("fast", "reference", "parallel"):
        raise ParameterError(f"backend must be one of fast, reference, parallel, got {backend!r}")
    threads = check_threads(threads, backend)
    if not mdl.is_scale_free and not drv.is_cooling:
        raise ParameterError(f"model: a drive with {mdl.name} particles is not supported (the drive's strength is "
                             "set from a constant-restitution steady state); use free cooling")
    if drv.is_cooling and schedule is not None:
        raise ParameterError("schedule: a drive schedule needs a driven state (white-noise or fokker-planck)")
    spin = mdl.carries_spin
    if spin:
        th0 = _check_spin_run(mdl, drv, backend, init, schedule, theta0)
        mdl = mdl.for_dim(d)
    elif theta0 is not None:
        raise ParameterError(f"theta0: the initial T_rot/T_tr applies to rough particles, not {mdl.name} ones")
    if s_stationary is not None:
        check_positive(s_stationary, "s_stationary", allow_zero=True)
    sched = _FREE if spin else None if drv.is_cooling else as_schedule(schedule)
    ss, seed_repr, _ = seed_sequence(seed)
    if spin:
        _prepare_spin_kernels(mdl, kernels_for(mdl), d, announce, backend_named(backend, threads))
    else:
        prepare_kernels(mdl, drv, backend, announce=announce)
    if steady is None:
        def steady(eps, name, fr):
            return default_steady(eps, d, name, fr, announce)
    init = init.resolve(mdl.restitution, steady)
    strengths = None if sched is None or spin else _drive_strengths(mdl, drv, d, sched, steady)
    impl = backend_named(backend, threads)
    kern = kernels_for(mdl)
    runs = []
    t0 = time.perf_counter()
    for child in ss.spawn(int(replicas)):
        if spin:
            runs.append(_spin_replica(mdl, kern, init, child, n, d, s, th0, progress, impl))
        elif sched is None:
            runs.append(_one_replica(mdl, impl, kern, n, d, s, init, child, progress))
        else:
            clock_run = ClockRun(kern, mdl.params(), _start_state(init, child, n, d), d, _ZIG, backend=impl)
            runs.append(_driven_replica(clock_run, n, d, s, sched, strengths, progress))
    wall = time.perf_counter() - t0
    log_t = np.array([r[1] for r in runs])
    coeffs = coefficients_from_moments(np.array([r[4] for r in runs]), d)
    values = {"s": np.array([r[0] for r in runs]), "t": np.array([r[2] for r in runs]), "lnT": log_t,
              "T": np.exp(log_t), "collision_frequency": np.array([r[3] for r in runs]),
              "energy_loss": -np.expm1(log_t)}
    for k in range(11):
        values[f"a{k}"] = coeffs[..., k]
    drive_key = {"model": mdl.key(), "state": drv.name}
    extra = {}
    if spin:
        for k, name in enumerate(SPIN_NAMES):
            values[name] = np.array([r[6][:, k] for r in runs])
        drive_key["theta0"] = th0
    elif sched is not None:
        drive_key.update(friction=drv.state.friction, schedule=sched.key())
        extra["switch_times"] = np.array([r[5] for r in runs])
        drive_key["switch_times"] = [
            {"t": float(np.nanmean(col)) if np.any(np.isfinite(col)) else None,
             "t_err": (float(np.nanstd(col, ddof=1) / math.sqrt(np.isfinite(col).sum()))
                       if np.isfinite(col).sum() > 1 else None),
             "replicas_switched": int(np.isfinite(col).sum())}
            for col in extra["switch_times"].T]
    result = EvolveResult(restitution=mdl.restitution, dim=d, particles=n, replicas=int(replicas), seed=seed_repr,
                          backend=backend if sched is None or backend == "parallel" else "noise", initial=init.key(),
                          times=runs[0][0] if sched is None else s, values=values, wall_seconds=wall,
                          axis="s" if sched is None else "t", drive=drive_key, extra=extra)
    if s_stationary is not None:
        drive_key["cooling_state"] = result.cooling_state(s_stationary)
    return result
