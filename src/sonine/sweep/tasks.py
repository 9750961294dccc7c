"""Task identity and seeds of a sweep.

A sweep is the product of a restitution grid and a number of replicas.  Each
(eps, replica) pair is one *task*: one independent DSMC run.  A task is named
by the integer ``eps_key = round(eps * 10**6)`` (eps in units of 1e-6) and its
replica index, never by its position in a list, and its random stream is

    numpy.random.SeedSequence([root_seed, eps_key, replica])

(the cooling state, hcs) or, for a driven state,

    numpy.random.SeedSequence([root_seed, eps_key, replica, state_code, friction_key])

with state_code 1 (white-noise) or 2 (fokker-planck) and friction_key =
round(friction * 10**6) (0 for white noise); an hcs task's entropy has no state
entries.  Adding eps values or replicas to a sweep later changes no finished task,
and the stored results do not depend on the worker count or the order in
which tasks run (HOOMD-style counter-based seeding, STYLE habit 5).

A *transient* sweep (``sonine sweep --evolve``, :class:`TransientParams`) runs the product of
the eps grid, a list of initial states and the replicas; each (eps, initial, replica) task is
one replica of :func:`sonine.dsmc.transient.evolve` at the sweep's times and drive, with the
stream

    numpy.random.SeedSequence([root_seed, eps_key, replica, state_code, friction_key,
                               TRANSIENT_MARK, *words(initial), *words(times), *words(schedule)])

state_code 0 for free cooling (1, 2 as above for a drive), friction_key as above (0 without a
bath), TRANSIENT_MARK = 1 (non-zero, so no transient entropy equals a stationary task's: a
SeedSequence pads its entropy with zeros).  Each ``words(x)`` is the first 128 bits of the
SHA-256 of a byte encoding of x, as four 32-bit big-endian integers (a fixed width, so that the
concatenation is unambiguous):

* initial: the UTF-8 of the canonical JSON of the initial state's ``key()`` (sorted keys, no
  spaces, floats by ``repr``, -0.0 written as 0.0; :func:`initial_identity`), e.g.
  ``{"a2":0.2,"initial":"a2"}``; a stationary start's eps is null when it is the run's own;
* times: the requested times as little-endian float64 bytes, in order;
* schedule: the UTF-8 of the schedule's text (:meth:`sonine.dsmc.schedule.Schedule.key`,
  e.g. ``0:0,T=0.5:0.5``), the empty string for free cooling.

These encodings are exact and the same on every platform and Python version, so a task's
stream depends on its physics only, never on the order of the lists or on the worker count.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field

import numpy as np

from sonine._validate import (
    ParameterError,
    check_dim,
    check_particles,
    check_restitution,
    check_run,
    check_times,
    parse_eps,
)
from sonine.theory.states import as_state

__all__ = [
    "EPS_SCALE",
    "RETIRED_BACKENDS",
    "runnable_backends",
    "SweepParams",
    "Task",
    "eps_key",
    "eps_from_key",
    "normalize_eps",
    "root_seed",
    "make_tasks",
    "make_round_tasks",
    "task_seed",
    "check_count",
    "TRANSIENT_MARK",
    "TransientParams",
    "TransientTask",
    "initial_identity",
    "initial_label",
    "normalize_initials",
    "make_transient_tasks",
]

#: eps is identified by round(eps * EPS_SCALE): a grid resolution of 1e-6.
EPS_SCALE = 1_000_000

#: The seed code of each driven state (hcs adds nothing to the seed).
STATE_CODES = {"white-noise": 1, "fokker-planck": 2}

#: The random stream of the driven-state noise kernel (dsmc.kernels_noise).  It is part of a
#: driven store's parameters, so a driven store written by an earlier kernel (stream 1, which
#: drew its numbers in another order; such stores have no ``noise_stream`` key) is refused on
#: resume instead of mixing rows of two streams.  hcs stores never carry it.
NOISE_STREAM = 2


#: Collision backends that a store may record but this version no longer runs, each with the last
#: release that can resume such a store.  Their stores still open, export and report; a sweep
#: refuses to add tasks to them, since no other backend continues their random stream.
RETIRED_BACKENDS = {"buckets": "0.1.0"}


def runnable_backends() -> tuple[str, ...]:
    """The collision backends a sweep can run: the engine's, without :data:`RETIRED_BACKENDS`."""
    from sonine.dsmc.engine import BACKENDS

    return tuple(b for b in BACKENDS if b not in RETIRED_BACKENDS)


def eps_key(eps) -> int:
    """The integer identity of a restitution value: round(eps * 10**6).

    eps must lie in (0, 1] and be a multiple of 1e-6 (to within 1e-9 of a
    grid point, so that float drift as in ``numpy.arange(0.1, 1, 0.01)`` is
    absorbed); a value between grid points would share a seed with its
    neighbour and is refused.
    """
    x = check_restitution(eps)
    scaled = x * EPS_SCALE
    key = round(scaled)
    if abs(scaled - key) > 1e-3:
        raise ParameterError(f"eps must be a multiple of 1e-6 in (0, 1], got {eps!r}")
    return int(key)


def eps_from_key(key: int) -> float:
    """The canonical float of an eps key (the float nearest key / 10**6)."""
    return float(key) / EPS_SCALE


def normalize_eps(eps) -> list[int]:
    """Parse eps (a str as for ``--eps``, a number or an iterable) into sorted unique keys.

    Repeated values are refused: a sweep lists each eps once.
    """
    if isinstance(eps, str):
        values = parse_eps(eps).tolist()
    elif isinstance(eps, (int, float, np.integer, np.floating)):
        values = [eps]
    else:
        try:
            values = list(np.asarray(eps, dtype=object).ravel())
        except Exception:  # noqa: BLE001 - anything that is not a list of numbers
            raise ParameterError(f"eps must be a number or a list of numbers in (0, 1], got {eps!r}") from None
    if not values:
        raise ParameterError("eps must list at least one value in (0, 1]")
    keys = [eps_key(v) for v in values]
    if len(set(keys)) != len(keys):
        seen, dup = set(), None
        for k in keys:
            if k in seen:
                dup = k
                break
            seen.add(k)
        raise ParameterError(f"eps lists {eps_from_key(dup):g} more than once")
    return sorted(keys)


def check_count(value, name: str, minimum: int = 1) -> int:
    """``value`` as an int >= ``minimum`` (a whole float such as 4.0 is accepted); ParameterError naming ``name``."""
    if isinstance(value, bool):
        raise ParameterError(f"{name} must be an integer >= {minimum}, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be an integer >= {minimum}, got {value!r}") from None
    if not math.isfinite(x) or x != int(x) or x < minimum:
        raise ParameterError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(x)


def root_seed(seed) -> int:
    """The sweep's root seed as a non-negative int, which is stored with the sweep.

    Accepts an int >= 0, a :class:`numpy.random.SeedSequence` (its integer
    entropy; it must not be a spawned child) or a :class:`numpy.random.Generator`
    (one 63-bit draw from it, so the same Generator state gives the same sweep).
    """
    if isinstance(seed, np.random.Generator):
        return int(seed.integers(0, 2**63))
    if isinstance(seed, np.random.SeedSequence):
        if seed.spawn_key or not isinstance(seed.entropy, (int, np.integer)):
            raise ParameterError(
                "seed: a SeedSequence for a sweep must have integer entropy and no spawn key"
            )
        return int(seed.entropy)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        if isinstance(seed, float) and math.isfinite(seed) and seed == int(seed) and seed >= 0:
            return int(seed)
        raise ParameterError(f"seed must be an integer >= 0, a SeedSequence or a Generator, got {seed!r}")
    if seed < 0:
        raise ParameterError(f"seed must be an integer >= 0, got {seed!r}")
    return int(seed)


@dataclass(frozen=True)
class SweepParams:
    """The physics parameters shared by every task of a store.

    dim: 2 or 3; particles: N >= 2; collisions_per_particle: sampling length
    in collisions per particle (> 0); warmup_cpp: warm-up length in cpp, or
    None for the engine's default; sample_interval_cpp: cpp between samples;
    backend: the engine backend (one of :data:`RETIRED_BACKENDS` only as read
    from a store); seed: the root seed (int >= 0); state: "hcs"
    (default), "white-noise" or "fokker-planck"; friction: gamma* of the bath;
    noise_stream: the driven noise kernel's random stream (:data:`NOISE_STREAM`; None for hcs).
    An hcs sweep's :meth:`to_dict` has no state keys.
    """

    dim: int
    particles: int
    collisions_per_particle: float
    seed: int
    warmup_cpp: float | None = None
    sample_interval_cpp: float = 1.0
    backend: str = "fast"
    state: str = "hcs"
    friction: float | None = None
    noise_stream: int | None = None

    def __post_init__(self):
        st = as_state(self.state, self.friction)
        object.__setattr__(self, "state", st.name)
        object.__setattr__(self, "friction", st.friction)
        if st.name == "hcs":
            object.__setattr__(self, "noise_stream", None)
        elif self.noise_stream is None:
            object.__setattr__(self, "noise_stream", NOISE_STREAM)
        checked = check_run(self.dim, self.particles, self.collisions_per_particle, self.warmup_cpp,
                            self.sample_interval_cpp)
        for name, value in zip(("dim", "particles", "collisions_per_particle", "warmup_cpp", "sample_interval_cpp"),
                               checked):
            object.__setattr__(self, name, value)
        object.__setattr__(self, "seed", root_seed(self.seed))
        if self.backend not in RETIRED_BACKENDS and self.backend not in runnable_backends():
            raise ParameterError(f"backend must be one of {', '.join(runnable_backends())}, got {self.backend!r}")

    def check_engine_limits(self) -> None:
        """The engine's limits on this machine (memory, one sampling interval), checked
        before a sweep starts so that bad input writes nothing."""
        from sonine.dsmc import max_particles

        maximum = max_particles(self.dim)
        if self.particles > maximum:
            raise ParameterError(
                f"particles must be an integer in [2, {maximum}] (memory of this machine), got {self.particles:.4g}"
            )
        per_sample = max(1, int(round(self.sample_interval_cpp * self.particles / 2)))
        interval = 2.0 * per_sample / self.particles
        if math.floor(self.collisions_per_particle / interval + 1e-9) < 1:
            raise ParameterError(
                "collisions_per_particle must be at least one sampling interval "
                f"({interval:g} cpp), got {self.collisions_per_particle!r}"
            )

    def to_dict(self) -> dict:
        """JSON-able dict (the store's ``params`` metadata); hcs: without state and friction."""
        out = asdict(self)
        if self.state == "hcs":
            del out["state"], out["friction"], out["noise_stream"]
        return out

    @property
    def seed_extra(self) -> list[int]:
        """What a driven state adds to each task's seed entropy: [state_code, friction_key]; [] for hcs."""
        if self.state == "hcs":
            return []
        return [STATE_CODES[self.state], round((self.friction or 0.0) * EPS_SCALE)]

    @classmethod
    def from_dict(cls, data: dict) -> SweepParams:
        data = dict(data)
        if data.get("state", "hcs") != "hcs":
            data.setdefault("noise_stream", 1)  # written before the stream was recorded
        return cls(**data)


class _OnEpsGrid:
    """A task named by its ``eps_key``."""

    @property
    def eps(self) -> float:
        return eps_from_key(self.eps_key)


@dataclass(frozen=True)
class Task(_OnEpsGrid):
    """One DSMC run of a sweep: (eps, replica) under the sweep's parameters.

    ``threads``: the parallel backend's thread count for this run (None: the backend's default, or
    another backend); where it runs, not what: no part of the task's identity, seed or equality.
    """

    eps_key: int
    replica: int
    params: SweepParams
    threads: int | None = field(default=None, compare=False)

    @property
    def seed_entropy(self) -> list[int]:
        """The entropy of this task's SeedSequence: [root_seed, eps_key, replica] (+ the state's, if driven)."""
        return [self.params.seed, self.eps_key, self.replica, *self.params.seed_extra]

    def seed_sequence(self) -> np.random.SeedSequence:
        return task_seed(self.params.seed, self.eps_key, self.replica, self.params.seed_extra)


def task_seed(seed: int, key: int, replica: int, extra=()) -> np.random.SeedSequence:
    """SeedSequence([seed, eps_key, replica, *extra]): independent of list positions (extra: driven states)."""
    return np.random.SeedSequence([int(seed), int(key), int(replica), *(int(x) for x in extra)])


def make_tasks(keys, replicas: int, params: SweepParams, done=frozenset()) -> list[Task]:
    """The tasks of ``keys`` x ``range(replicas)`` not in ``done``.

    Ordered replica-major (all eps of replica 0 first), so an interrupted
    sweep covers the whole grid with fewer replicas rather than part of it.
    """
    return [
        Task(k, r, params)
        for r in range(replicas)
        for k in keys
        if (k, r) not in done
    ]


def make_round_tasks(targets: dict, params: SweepParams, done=frozenset()) -> list[Task]:
    """The tasks (eps_key, r) for r < targets[eps_key] not in ``done`` (an adaptive sweep's round).

    Replica-major like :func:`make_tasks`, which it equals for equal targets.
    """
    top = max(targets.values(), default=0)
    return [
        Task(k, r, params)
        for r in range(top)
        for k in sorted(targets)
        if r < targets[k] and (k, r) not in done
    ]


# ---------------------------------------------------------------- transient sweeps

#: The entropy word that marks a transient task (module notes).
TRANSIENT_MARK = 1
#: The collision backends of :func:`sonine.dsmc.transient.evolve`.
TRANSIENT_BACKENDS = ("fast", "reference", "parallel")


def _words(data: bytes) -> list[int]:
    """The first 128 bits of SHA-256(data) as four 32-bit big-endian integers."""
    digest = hashlib.sha256(data).digest()
    return [int.from_bytes(digest[i:i + 4], "big") for i in range(0, 16, 4)]


def _canonical(value):
    if isinstance(value, float):
        return value + 0.0  # -0.0 -> 0.0
    if isinstance(value, dict):
        return {k: _canonical(v) for k, v in value.items()}
    return value


def _sweep_initial(spec):
    """The :class:`~sonine.dsmc.initial.InitialState` of one ``--initial`` item; given velocities are refused."""
    from sonine.dsmc.initial import FromVelocities, as_initial

    init = as_initial(spec)
    if isinstance(init, FromVelocities):
        raise ParameterError(f"initial: a sweep takes named initial states (maxwellian, a2=X, hcs, white-noise, "
                             f"fokker-planck=G, ...), not given velocities, got {spec!r}")
    return init


def initial_identity(spec) -> str:
    """The canonical JSON of an initial state's ``key()`` (module notes): a transient task's initial."""
    key = _canonical(_sweep_initial(spec).key())
    return json.dumps(key, sort_keys=True, separators=(",", ":"), allow_nan=False)


def initial_label(identity: str) -> str:
    """The ``--initial`` text of an initial identity: 'maxwellian', 'a2=0.2', 'fokker-planck=1.0@0.3:dsmc', ..."""
    key = json.loads(identity)
    name = key["initial"]
    if name == "a2":
        return f"a2={key['a2']!r}"
    if name != "stationary":
        return name
    text = key["state"] + ("" if key.get("friction") is None else f"={key['friction']!r}")
    text += "" if key.get("eps") is None else f"@{key['eps']!r}"
    return text + ("" if key.get("source", "exact") == "exact" else f":{key['source']}")


def normalize_initials(initial) -> list[str]:
    """Initial identities of a comma list (str) or an iterable of specs, sorted by label; repeats refused."""
    items = [x.strip() for x in initial.split(",")] if isinstance(initial, str) else list(initial)
    items = [x for x in items if not (isinstance(x, str) and not x)]
    if not items:
        raise ParameterError("initial must list at least one initial state")
    ids = [initial_identity(x) for x in items]
    if len(set(ids)) != len(ids):
        dup = next(x for x in ids if ids.count(x) > 1)
        raise ParameterError(f"initial lists {initial_label(dup)} more than once")
    return sorted(ids, key=initial_label)


@dataclass(frozen=True)
class TransientParams:
    """The parameters shared by every task of a transient store.

    dim: 2 or 3; particles: N >= 2; times: the sampling times (strictly increasing, >= 0), s in
    collisions per particle for free cooling, t in initial mean free times for a drive; seed: the
    root seed; backend: "fast", "reference" or "parallel"; state, friction: the drive ("hcs": free cooling);
    schedule: a driven run's pieces as text (:meth:`sonine.dsmc.schedule.Schedule.key`; a drive
    without one holds T0, "0:1"), None for free cooling; noise_stream: a drive's noise kernel
    stream (:data:`NOISE_STREAM`; None for free cooling).  Its :meth:`to_dict` carries
    ``kind = "transient"``.
    """

    dim: int
    particles: int
    times: tuple
    seed: int
    backend: str = "fast"
    state: str = "hcs"
    friction: float | None = None
    schedule: str | None = None
    noise_stream: int | None = None

    kind = "transient"

    def __post_init__(self):
        from sonine.dsmc.schedule import as_schedule

        st = as_state(self.state, self.friction)
        checked = {"state": st.name, "friction": st.friction, "dim": check_dim(self.dim),
                   "particles": check_particles(self.particles), "seed": root_seed(self.seed),
                   "times": tuple(float(x) for x in check_times(self.times))}
        for name, value in checked.items():
            object.__setattr__(self, name, value)
        if self.backend not in TRANSIENT_BACKENDS:
            raise ParameterError(f"backend must be one of {', '.join(TRANSIENT_BACKENDS)}, got {self.backend!r}")
        if st.name == "hcs":
            if self.schedule is not None:
                raise ParameterError("schedule: a drive schedule needs a driven state (white-noise or fokker-planck)")
            object.__setattr__(self, "noise_stream", None)
        else:
            object.__setattr__(self, "schedule", as_schedule(self.schedule).key())
            if self.noise_stream is None:
                object.__setattr__(self, "noise_stream", NOISE_STREAM)

    @property
    def axis(self) -> str:
        """The time axis of the stored series: "s" (free cooling) or "t" (a drive)."""
        return "s" if self.state == "hcs" else "t"

    def check_engine_limits(self) -> None:
        """The engine's limit on N on this machine, checked before anything is written."""
        from sonine.dsmc import max_particles

        check_particles(self.particles, maximum=max_particles(self.dim))

    def to_dict(self) -> dict:
        """JSON-able dict (the store's ``params`` metadata)."""
        out = {"kind": self.kind, **asdict(self)}
        out["times"] = list(self.times)
        return out

    @classmethod
    def from_dict(cls, data: dict) -> TransientParams:
        data = {k: v for k, v in data.items() if k != "kind"}
        return cls(**data)

    def seed_words(self, identity: str) -> list[int]:
        """What a transient task adds after [root, eps_key, replica] (module notes)."""
        code = STATE_CODES.get(self.state, 0)
        return [code, round((self.friction or 0.0) * EPS_SCALE), TRANSIENT_MARK, *_words(identity.encode()),
                *_words(np.asarray(self.times, dtype="<f8").tobytes()), *_words((self.schedule or "").encode())]


@dataclass(frozen=True)
class TransientTask(_OnEpsGrid):
    """One replica of a transient sweep: (eps, initial identity, replica) under the sweep's parameters;
    ``threads``: the parallel backend's thread count for this run (None: one), not part of its identity."""

    eps_key: int
    initial: str
    replica: int
    params: TransientParams
    threads: int | None = field(default=None, compare=False)

    @property
    def label(self) -> str:
        return initial_label(self.initial)

    @property
    def seed_entropy(self) -> list[int]:
        return [self.params.seed, self.eps_key, self.replica, *self.params.seed_words(self.initial)]

    def seed_sequence(self) -> np.random.SeedSequence:
        return np.random.SeedSequence(self.seed_entropy)


def make_transient_tasks(keys, initials, replicas: int, params: TransientParams, done=frozenset()) -> list:
    """The tasks of ``keys`` x ``initials`` x ``range(replicas)`` not in ``done`` ((eps_key, initial, replica));
    replica-major, as :func:`make_tasks`."""
    return [TransientTask(k, i, r, params) for r in range(replicas) for k in keys for i in initials
            if (k, i, r) not in done]
