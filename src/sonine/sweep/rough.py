r"""Rough-particle sweeps: the cooling state of rough spheres or disks, one DSMC replica per (eps, beta, replica).

The sweep itself, ``run_rough_sweep(eps, roughness, replicas, dim, particles, seed, store, ...)``, is in
:mod:`sonine.sweep.rough_run`; this module holds its parameters, tasks, seeds, one task's run and the
tables the store reads.

Protocol of one task (the measurement of the rough validation tier): free cooling of N rough
particles (:class:`sonine.models.Rough`, inertia kappa = 4I/(m sigma^2)) on the physical clock, the
spins Maxwellian at t = 0 at theta0 = T_rot/T_tr of the two-temperature (Maxwellian) theory
(:func:`sonine.theory.rough.temperature_ratio`), sampled every ``sample_interval`` collisions per
particle up to ``s_end``.  The sampling times t (units of the initial mean free time 1/omega_M(T0))
are those of the theory's cooling state, where T_tr = exp(-zeta s) and dt/ds = (T0/T_tr)^(1/2):

    t(s) = (2/zeta) (exp(zeta s/2) - 1),     zeta = :func:`sonine.theory.rough.rough_cooling_rate`

(t = s at zeta = 0); the s a replica reaches at t is its own.  The cooling state is the average over
the samples with s >= ``s_from``:

* theta = T_rot/T_tr, the cumulants a20, a02, a11 (:mod:`sonine.dsmc.transient`) and the
  translational Sonine coefficients a2..a6 of c = v/sqrt(2T_tr/m): the mean over the window;
* ``rate_tr`` = -d ln T_tr/ds and ``rate_rot`` = -d ln T_rot/ds: the mean rates over the window,
  -(ln T(s_last) - ln T(s_first))/(s_last - s_first);
* each with ``NAME_err``, the task's own error: the window cut into :data:`BATCHES` contiguous
  batches, std(batch values, ddof=1)/sqrt(B) (batch means; the rates: each batch's mean rate).
  Batches of a few collisions per particle are about one relaxation time of theta long, so this
  error is rough; the aggregate of two or more replicas quotes their spread instead.

theta relaxes to its cooling state at the rate lambda_theta (:func:`sonine.theory.rough.theta_relaxation_rate`,
about 0.16 per collision at (eps, beta) = (0.9, 0), slower as beta -> -1); starting at the Maxwellian
theta leaves only the theory's error (at most ~10 %) to relax, so a sweep needs s_from >= 3/lambda_theta
at every point (:data:`MIN_RELAXATIONS`; then less than 5 % of it, below 0.5 % of theta, is left) and
refuses a grid where it is not.  beta = -1 (smooth particles: the spin decouples, theta grows without
bound) has no cooling state of theta and is refused.

Identity and seed.  A task is named (eps_key, roughness_key, replica), roughness_key = round(beta * 10**6)
like ``eps_key``, and draws from

    SeedSequence([root_seed, eps_key, replica, 0, 0, ROUGH_MARK, *words(identity)])

ROUGH_MARK = 2 (no rough entropy equals a stationary, driven or transient task's, whose sixth word
is absent, absent or 1), ``words`` the first 128 bits of SHA-256 as in :mod:`sonine.sweep.tasks`, and
``identity`` the canonical JSON (sorted keys, no spaces, floats by ``repr``) of the model's key
(restitution, roughness, inertia) and the sampling (s_end, sample_interval, theta0 "two-temperature").
s_from, d and N are the store's parameters (a resume with others is refused), not the seed's.
"""

from __future__ import annotations

import json
import math
import socket
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field

import numpy as np

from sonine._json import jsonable
from sonine._validate import ParameterError, _finite_float, check_dim, check_particles, check_positive, parse_grid
from sonine._version import __version__
from sonine.sweep.tasks import EPS_SCALE, _OnEpsGrid, _words, eps_from_key, root_seed

__all__ = ["ROUGH_MARK", "DEFAULT_S_FROM", "DEFAULT_S_END", "default_s_end", "MIN_RELAXATIONS", "BATCHES", "QUANTITIES", "RoughParams", "RoughTask", "roughness_key",
           "normalize_roughness", "clock_times", "make_rough_tasks", "run_rough_task", "outcome_from_rough",
           "window_values", "rough_rows", "aggregate_rough", "export_rough"]

#: The entropy word that marks a rough task (module notes).
ROUGH_MARK = 2
#: The default start of the averaging window and end of a run, in collisions per particle (those of the
#: rough validation tier); the end is at least twice the start (:func:`default_s_end`).
DEFAULT_S_FROM, DEFAULT_S_END = 30.0, 60.0
#: The fewest relaxation times 1/lambda_theta that s_from must span.
MIN_RELAXATIONS = 3.0
#: Batches of the window for a task's own errors.
BATCHES = 5
#: The stored cooling-state values (each with ``_err``).
QUANTITIES = ("theta", "a20", "a02", "a11", "rate_tr", "rate_rot", "a2", "a3", "a4", "a5", "a6")
#: The series a task stores (the whole run, every sample).
SERIES = ("s", "t", "lnT", "T_rot", "theta", "energy", "a20", "a02", "a11", "a2", "a3", "a4", "a5", "a6",
          "collision_frequency")
_MEANS = ("theta", "a20", "a02", "a11", "a2", "a3", "a4", "a5", "a6")


def roughness_key(beta) -> int:
    """round(beta * 10**6) of a roughness beta in (-1, 1], a multiple of 1e-6 (as :func:`~sonine.sweep.tasks.eps_key`)."""
    scaled = _check_roughness(beta) * EPS_SCALE
    if abs(scaled - round(scaled)) > 1e-3:
        raise ParameterError(f"roughness must be a multiple of 1e-6 in [-1, 1], got {beta!r}")
    return int(round(scaled))


def _check_roughness(value, name: str = "roughness") -> float:
    x = _finite_float(name, value)
    if not -1.0 <= x <= 1.0:
        raise ParameterError(f"{name} (tangential restitution beta) must lie in [-1, 1], got {value!r}")
    return x


def normalize_roughness(roughness) -> list[int]:
    """Sorted unique roughness keys of a text (as ``--roughness``), a number or an iterable; repeats refused."""
    if isinstance(roughness, str):
        values = parse_grid(roughness, "roughness", "[-1, 1]", _check_roughness).tolist()
    else:
        values = list(np.atleast_1d(np.asarray(roughness, dtype=object)).ravel())
    if not values:
        raise ParameterError("roughness must list at least one value in [-1, 1]")
    keys = [roughness_key(v) for v in values]
    repeated = sorted({k for k in keys if keys.count(k) > 1})
    if repeated:
        raise ParameterError(f"roughness lists {eps_from_key(repeated[0]):g} more than once")
    return sorted(keys)


def default_s_end(s_from) -> float:
    """The default end of a run: :data:`DEFAULT_S_END`, or 2 s_from where that is more."""
    return max(DEFAULT_S_END, 2.0 * check_positive(s_from, "s_from", allow_zero=True))


def clock_times(eps: float, beta: float, kappa: float, dim: int, s_end: float, interval: float) -> np.ndarray:
    """The sampling times t (units 1/omega_M(T0)) at s = 0, interval, ..., s_end of the two-temperature
    cooling state, t = (2/zeta) expm1(zeta s/2) (module notes)."""
    from sonine.theory.rough import rough_cooling_rate

    s = interval * np.arange(int(math.floor(s_end / interval + 1e-9)) + 1)
    zeta = float(rough_cooling_rate(eps, beta, kappa, dim))
    return s.copy() if abs(zeta) < 1e-12 else (2.0 / zeta) * np.expm1(0.5 * zeta * s)


@dataclass(frozen=True)
class RoughParams:
    """The parameters shared by every task of a rough-particle store.

    dim: 2 or 3; particles: N >= 2; seed: the root seed; inertia: kappa = 4I/(m sigma^2) > 0 (None:
    the uniform body, 2/5 sphere or 1/2 disk, stored resolved); s_from: start of the averaging window
    and s_end: end of the run, in collisions per particle (s_end - s_from at least 3 sample
    intervals); sample_interval: collisions per particle between samples, in (0, 1]; backend: "fast"
    (the noise kernels' physical clock, whose rows hold the spins) or "parallel" (the parallel
    backend's clock chain, the same bits for every thread count; other bits than "fast", so part of
    the store's parameters).  Its :meth:`to_dict` carries ``kind = "rough"``.
    """

    dim: int
    particles: int
    seed: int
    inertia: float | None = None
    s_from: float = 30.0
    s_end: float = 60.0
    sample_interval: float = 1.0
    backend: str = "fast"
    theta0: str = "two-temperature"

    kind = "rough"

    def __post_init__(self):
        from sonine.models import Rough

        d = check_dim(self.dim)
        kappa = Rough(1.0, 0.0, self.inertia).for_dim(d).inertia  # checks kappa > 0
        checked = {"dim": d, "particles": check_particles(self.particles), "seed": root_seed(self.seed),
                   "inertia": kappa, "s_from": check_positive(self.s_from, "s_from", allow_zero=True),
                   "s_end": check_positive(self.s_end, "s_end"),
                   "sample_interval": check_positive(self.sample_interval, "sample_interval")}
        for name, value in checked.items():
            object.__setattr__(self, name, value)
        if self.sample_interval > 1.0:
            raise ParameterError(f"sample_interval must lie in (0, 1] collisions per particle, got {self.sample_interval!r}")
        if self.s_end - self.s_from < 3 * self.sample_interval:
            raise ParameterError(f"s_end must exceed s_from by at least 3 sample intervals "
                                 f"({3 * self.sample_interval:g} collisions per particle), got s_from {self.s_from:g}, "
                                 f"s_end {self.s_end:g}")
        if self.backend not in ("fast", "parallel"):
            raise ParameterError(f"backend: rough particles run on a physical clock whose rows hold the spins: "
                                 f"backend fast or parallel, got {self.backend!r}")
        if self.theta0 != "two-temperature":
            raise ParameterError(f"theta0 must be 'two-temperature', got {self.theta0!r}")

    def check_engine_limits(self) -> None:
        """The engine's limit on N on this machine, checked before anything is written."""
        from sonine.dsmc import max_particles

        check_particles(self.particles, maximum=max_particles(self.dim))

    def check_relaxation(self, eps_keys, beta_keys) -> None:
        """Refuse a grid where s_from spans fewer than :data:`MIN_RELAXATIONS` relaxation times of theta
        (or holds beta = -1); the message names the slowest point and the s_from it needs."""
        from sonine.theory.rough import theta_relaxation_rate

        if -EPS_SCALE in beta_keys:
            raise ParameterError("roughness -1 is smooth particles: the spin decouples and theta = T_rot/T_tr grows "
                                 "without bound, so there is no cooling state to measure; use roughness > -1 "
                                 "(or the smooth sweep)")
        worst = min(((float(theta_relaxation_rate(eps_from_key(e), eps_from_key(b), self.inertia, self.dim)), e, b)
                     for e in eps_keys for b in beta_keys))
        rate, e, b = worst
        if self.s_from * rate < MIN_RELAXATIONS:
            need = math.ceil(MIN_RELAXATIONS / rate)
            raise ParameterError(
                f"s_from {self.s_from:g} is below {MIN_RELAXATIONS:g} relaxation times of theta at (eps, roughness) = "
                f"({eps_from_key(e):g}, {eps_from_key(b):g}), 1/lambda_theta = {1 / rate:.3g} collisions per particle; "
                f"give s_from (--s-from) >= {need} and s_end above it")

    def identity(self, eps_key: int, beta_key: int) -> str:
        """The canonical JSON of a task's model and sampling (module notes)."""
        key = {"model": "rough", "restitution": eps_from_key(eps_key), "roughness": eps_from_key(beta_key) + 0.0,
               "inertia": self.inertia, "s_end": self.s_end, "sample_interval": self.sample_interval,
               "theta0": self.theta0}
        return json.dumps(key, sort_keys=True, separators=(",", ":"), allow_nan=False)

    def to_dict(self) -> dict:
        """JSON-able dict (the store's ``params`` metadata)."""
        return {"kind": self.kind, **asdict(self)}

    @classmethod
    def from_dict(cls, data: dict) -> RoughParams:
        return cls(**{k: v for k, v in data.items() if k != "kind"})


@dataclass(frozen=True)
class RoughTask(_OnEpsGrid):
    """One replica of a rough sweep: (eps, roughness, replica) under the sweep's parameters; ``threads``:
    the parallel backend's thread count for this run (None: one), not part of its identity (the same
    bits for every count)."""

    eps_key: int
    roughness_key: int
    replica: int
    params: RoughParams
    threads: int | None = field(default=None, compare=False)

    @property
    def roughness(self) -> float:
        return eps_from_key(self.roughness_key) + 0.0

    @property
    def label(self) -> str:
        return f"roughness {self.roughness:g}"

    def model(self):
        from sonine.models import Rough

        return Rough(self.eps, self.roughness, self.params.inertia)

    @property
    def seed_entropy(self) -> list[int]:
        return [self.params.seed, self.eps_key, self.replica, 0, 0, ROUGH_MARK,
                *_words(self.params.identity(self.eps_key, self.roughness_key).encode())]

    def seed_sequence(self) -> np.random.SeedSequence:
        return np.random.SeedSequence(self.seed_entropy)


def make_rough_tasks(eps_keys, beta_keys, replicas: int, params: RoughParams, done=frozenset()) -> list:
    """The tasks of ``eps_keys`` x ``beta_keys`` x ``range(replicas)`` not in ``done`` ((eps_key, roughness_key,
    replica)); replica-major, as :func:`sonine.sweep.tasks.make_tasks`."""
    return [RoughTask(e, b, r, params) for r in range(replicas) for e in eps_keys for b in beta_keys
            if (e, b, r) not in done]


# ---------------------------------------------------------------- one task


def _batch_error(values: np.ndarray) -> float | None:
    return float(values.std(ddof=1) / math.sqrt(values.size)) if values.size > 1 else None


def window_values(series: dict, s_from: float) -> dict:
    """The cooling state of one replica's series (1-d arrays by name, as stored): each of
    :data:`QUANTITIES` and its ``_err`` over the samples with s >= ``s_from`` (module notes), and
    ``samples`` (how many; 0: none, the values None)."""
    s = np.asarray(series["s"], dtype=float)
    late = np.flatnonzero(s >= s_from)
    out: dict = {"samples": int(late.size)}
    if late.size < 2:
        return {**out, **{name: None for q in QUANTITIES for name in (q, f"{q}_err")}}
    cuts = np.array_split(late, min(BATCHES, late.size // 2))
    for name in _MEANS:
        x = np.asarray(series[name], dtype=float)
        out[name] = float(x[late].mean())
        out[f"{name}_err"] = _batch_error(np.array([x[c].mean() for c in cuts]))
    edges = [c[0] for c in cuts] + [late[-1]]
    for name, log in (("rate_tr", np.asarray(series["lnT"], dtype=float)),
                      ("rate_rot", np.log(np.asarray(series["T_rot"], dtype=float)))):
        out[name] = float(-(log[late[-1]] - log[late[0]]) / (s[late[-1]] - s[late[0]]))
        out[f"{name}_err"] = _batch_error(np.array([-(log[b] - log[a]) / (s[b] - s[a])
                                                    for a, b in zip(edges[:-1], edges[1:]) if s[b] > s[a]]))
    return out


def outcome_from_rough(task: RoughTask, result) -> dict:
    """What a worker sends back for one rough task: the canonical result text and its timing.

    The text is ``json.dumps`` (sorted keys, floats by ``repr``, exact) of the model's key, d, N, the
    sampling (theta0, s_from, s_end, sample_interval, the times t), the run's :data:`SERIES` at
    every sample, its ``cooling_state`` (:func:`window_values`) and the task's entropy.
    """
    p = task.params
    series = {name: np.asarray(result.values[name])[0].tolist() for name in SERIES}
    state = window_values(series, p.s_from)
    data = {"model": task.model().key(), "dim": result.dim, "particles": result.particles, "backend": result.backend,
            "theta0": result.drive.get("theta0"), "s_from": p.s_from, "s_end": p.s_end,
            "sample_interval": p.sample_interval, "times": np.asarray(result.times).tolist(), "series": series,
            "cooling_state": state, "seed": task.seed_entropy}
    text = json.dumps(jsonable(data), sort_keys=True, separators=(",", ":"), allow_nan=True)
    s_end = float(series["s"][-1])
    return {"result": text, "summary": {"accepted_collisions": int(round(s_end * result.particles / 2)),
                                        **{k: state.get(k) for k in ("theta", "theta_err", "a20", "a20_err", "a02",
                                                                     "a02_err", "a11", "a11_err")}},
            "wall_seconds": result.wall_seconds, "collisions_per_second": None, "version": __version__,
            "host": socket.gethostname()}


def run_rough_task(task: RoughTask, evolve=None) -> dict:
    """Run one rough task (in a worker): ``evolve(model=Rough(eps, beta, kappa), dim, particles, times=
    clock_times(...), replicas=1, seed=task.seed_sequence(), theta0=temperature_ratio(...))``, its cooling
    state from :func:`window_values` (batch means within the one run); ``evolve`` replaces :func:`sonine.dsmc.transient.evolve` (a test hook)."""
    from sonine.theory.rough import temperature_ratio

    if evolve is None:
        from sonine.dsmc.transient import evolve
    p = task.params
    theta0 = float(temperature_ratio(task.eps, task.roughness, p.inertia, p.dim))
    times = clock_times(task.eps, task.roughness, p.inertia, p.dim, p.s_end, p.sample_interval)
    result = evolve(model=task.model(), dim=p.dim, particles=p.particles, times=times, replicas=1,
                    seed=task.seed_sequence(), theta0=theta0, backend=p.backend,
                    **({} if task.threads is None else {"threads": task.threads}))
    return outcome_from_rough(task, result)


# ---------------------------------------------------------------- the tables


def rough_rows(conn, key: int | None = None) -> Iterator[dict]:
    """The stored tasks of a rough store (sorted by eps, roughness, replica), optionally one eps key.

    Each dict: eps, eps_key, roughness, roughness_key, replica, seed, version, finished_utc, host,
    wall_seconds, result_sha256 and the result's fields (``series`` as numpy arrays, ``cooling_state``).
    """
    query = ("SELECT eps_key, roughness_key, replica, seed, version, finished_utc, host, wall_seconds, result_sha256, "
             "result FROM tasks" + ("" if key is None else " WHERE eps_key = ?")
             + " ORDER BY eps_key, roughness_key, replica")
    for k, b, replica, seed, version, finished, host, wall, digest, text in conn.execute(
            query, () if key is None else (int(key),)).fetchall():
        data = json.loads(text)
        data["series"] = {name: np.asarray(x, dtype=float) for name, x in data["series"].items()}
        data.update(eps=eps_from_key(k), eps_key=k, roughness=eps_from_key(b) + 0.0, roughness_key=b, replica=replica,
                    seed=json.loads(seed), version=version, finished_utc=finished, host=host, wall_seconds=wall,
                    result_sha256=digest)
        yield data


def _number(x) -> float:
    return math.nan if x is None else float(x)


def aggregate_rough(rows, params: dict) -> list[dict]:
    """One dict per (eps, roughness), sorted: the replicas combined (:func:`sonine.sweep.aggregate.combine_replicas`).

    Keys: eps, roughness, inertia, dim, particles, s_from, s_end, replicas, samples (the fewest of a
    replica), err_source ("replicas" for R >= 2: std/sqrt(R); "batch" for R = 1: the run's batch-means
    error), then for each of :data:`QUANTITIES` its mean, ``_err`` and ``_err_batch``
    (sqrt(sum of the squared own errors)/R), then seed, wall_seconds (sum), version.
    """
    from sonine.sweep.aggregate import combine_replicas

    groups: dict = {}
    for row in rows:
        groups.setdefault((row["eps_key"], row["roughness_key"]), []).append(row)
    table = []
    for (_, _), members in sorted(groups.items()):
        states = [m["cooling_state"] for m in sorted(members, key=lambda m: m["replica"])]
        first = members[0]
        entry = {"eps": first["eps"], "roughness": first["roughness"], "inertia": params.get("inertia"),
                 "dim": params.get("dim"), "particles": params.get("particles"), "s_from": params.get("s_from"),
                 "s_end": params.get("s_end"), "replicas": len(members),
                 "samples": min(int(s["samples"]) for s in states),
                 "err_source": "replicas" if len(members) >= 2 else "batch"}
        for q in QUANTITIES:
            values = np.array([_number(s.get(q)) for s in states])
            if not np.all(np.isfinite(values)):
                entry[q] = entry[f"{q}_err"] = entry[f"{q}_err_batch"] = math.nan
                continue
            c = combine_replicas(values, np.array([_number(s.get(f"{q}_err")) for s in states]))
            entry[q], entry[f"{q}_err"], entry[f"{q}_err_batch"] = c["mean"], c["err"], c["err_batch"]
        entry.update(seed=params.get("seed"), wall_seconds=float(sum(m["wall_seconds"] or 0.0 for m in members)),
                     version=",".join(sorted({m["version"] for m in members})))
        table.append(entry)
    return table


def export_rough(store) -> dict:
    """The ``sonine export --json`` object of an open rough store: kind, params, rows (:func:`aggregate_rough`)."""
    return {"kind": "rough", "params": store.params, "rows": store.aggregate()}
