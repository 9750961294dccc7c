r"""Drive schedules of a transient run, and the run on the physical clock that follows one.

A schedule is a list of pieces.  Each piece holds one drive (white noise or a bath, see
:mod:`sonine.dsmc.models`) from its start until the next piece starts, and is named by its
**target**: the steady temperature T_s / T0 that the drive alone would hold the gas at
(0: the drive off, free cooling).  A piece starts either

* at a time t (units of the initial Maxwellian mean free time 1/omega_M(T0), the time axis
  of :func:`sonine.dsmc.transient.evolve`), or
* at an event, the first moment T/T0 reaches a value (``T=0.5``): the Kovacs protocol
  switches when the temperature reaches its final value, not at a fixed time.

Text form (``sonine evolve --schedule``): comma-separated ``START:TARGET``, START a number or
``T=x``; the first piece starts at 0.  Example, the Kovacs protocol from a steady white-noise
state at T0: ``0:0,T=0.5:0.5`` (noise off, then at T = 0.5 T0 the noise that holds 0.5 T0).

The drive's strength at target T_s (m = 1, n sigma^(d-1) = 1, time unit of the noise
kernels, in which nu0 = sqrt(2 T)):

    gamma = gamma* sqrt(2 T_s),      xi^2 = (gamma* + mu_2/d) (2 T_s)^(3/2),

with gamma* the bath's reduced friction (0: white noise) and mu_2 the exact steady cooling
rate of that driven state (:func:`sonine.cache.solve_cached`), so that the steady temperature
is T_s up to the O(1/N) effects of DSMC.

How the run meets an event: the gas is synchronised (every particle advanced to the same time
by the exact noise law, which changes nothing in the process) at times that close in on the
crossing, aimed from the temperature's measured rate of change, down to steps of about one
collision; the switch happens at the first synchronised time past the crossing.  The overshoot
in ln T is then of the order of one collision's energy loss, O(1/N).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sonine.dsmc import kernels, kernels_noise
from sonine.dsmc.parallel import Parallel
from sonine.dsmc.result import collision_rate_factor, maxwell_mean_relative_speed
from sonine.dsmc.state import RunState
from sonine.theory.boltzmann.driven_transient import DrivePiece as Piece
from sonine.theory.boltzmann.driven_transient import drive_pieces
from sonine.theory.boltzmann.driven_transient import schedule_key

__all__ = ["ClockRun", "Piece", "Schedule", "as_schedule", "drive_strength", "warmed_velocities"]


@dataclass(frozen=True)
class Schedule:
    """Pieces in order (:class:`~sonine.theory.boltzmann.driven_transient.DrivePiece`: ``target``,
    ``time``, ``temperature``); the first starts at t = 0 (see the module notes)."""

    pieces: tuple

    def key(self) -> str:
        return schedule_key(self.pieces)


def as_schedule(schedule=None) -> Schedule:
    """A :class:`Schedule` from text (``"0:0,T=0.5:0.5"``), a list of (start, target) or of pieces, or
    None (one piece: target 1 from t = 0); bad input raises ParameterError.  The exact solver reads
    schedules with the same parser (:func:`sonine.theory.boltzmann.driven_transient.drive_pieces`)."""
    if isinstance(schedule, Schedule):
        return schedule
    return Schedule(drive_pieces(schedule))


def drive_strength(target: float, friction: float, mu2: float, dim: int) -> tuple[float, float]:
    """(gamma, xi^2) of the drive whose steady temperature is ``target`` (module notes)."""
    two_t = 2.0 * target
    return friction * math.sqrt(two_t), (friction + mu2 / dim) * two_t**1.5


class ClockRun:
    """One run on the physical clock of the noise kernels, started from velocities at T = 1.

    Times are in the noise kernels' unit (nu0 = sqrt(2) at T = 1); :attr:`omega_m` converts:
    t / (1/omega_M(T0)) = omega_m t_code, omega_M = beta_d <|g|>_M the Maxwellian collision
    frequency per particle at T0 = 1 (N -> infinity).

    ``spins`` (N, d(d-1)/2), for a model that carries them (:class:`~sonine.models.Rough`): the rows
    are then (N, 8), [v (columns 0..d-1), last-advance time (3), spin (4..)]; otherwise (N, 4).
    """

    #: Width of the rows that hold a spin, and the spin's first column.
    SPIN_ROW_WIDTH = 8
    SPIN_COLUMN = 4

    def __init__(self, kern, params, state: RunState, dim: int, zig, spins=None, backend=None):
        self.kern, self.params, self.state, self.d, self.zig = kern, params, state, dim, zig
        # the parallel backend runs its own chain on the clock (the spins too); any other, the noise kernels
        self.parallel = backend if isinstance(backend, Parallel) else None
        if spins is None:
            state.with_rows()
        else:
            w = np.zeros((state.particles, self.SPIN_ROW_WIDTH))
            w[:, :dim] = state.v
            spins = np.asarray(spins, dtype=float)
            w[:, self.SPIN_COLUMN:self.SPIN_COLUMN + spins.shape[1]] = spins
            state.rows = w
        state.clock = np.zeros(kernels_noise.N_CLOCK)
        state.clock[kernels_noise.CLOCK_BETA] = collision_rate_factor(dim)
        self.omega_m = collision_rate_factor(dim) * maxwell_mean_relative_speed(dim)
        self.moments = np.zeros((1, 11))
        self.temperature = float(np.sum(state.rows[:, :dim] ** 2)) / (dim * state.particles)
        self._time = 0.0
        self._hist = np.zeros((1, 0), dtype=np.int64)
        self._rows = np.zeros(1, dtype=np.int64)
        self._temps = np.zeros(1)

    @property
    def time(self) -> float:
        """The clock in units of 1/omega_M(T0) (as last set by :meth:`advance_to`)."""
        return self._time

    def set_drive(self, gamma: float, xi2: float) -> None:
        """Change the drive; the gas must be synchronised (it is after :meth:`advance_to`)."""
        self.state.clock[kernels_noise.CLOCK_GAMMA] = gamma
        self.state.clock[kernels_noise.CLOCK_XI2] = xi2

    def advance_to(self, t: float) -> None:
        """Advance to time ``t`` (units 1/omega_M(T0)), synchronise, remove the momentum and take
        the snapshot: :attr:`temperature` (T/T0) and :attr:`moments` (<c^2k>, k = 0..10)."""
        s = self.state
        end = np.array([t / self.omega_m])
        if self.parallel is not None:
            self.parallel.advance_noise(self.kern, s, self.params, end, self.moments, self._hist, self._rows, self._temps,
                                        True)
        else:
            self.kern.noise_intervals(s.rows, self.d, end, self.params, s.clock, s.rng, s.aux, s.counts, s.scratch,
                                      self.moments, self._hist, self._rows, self._temps, True, self.zig)
        self.temperature = float(self._temps[0])
        self._time = float(t)

    def advance_until(self, temperature: float, t_limit: float) -> bool:
        """Advance until T/T0 first passes ``temperature`` or the time ``t_limit``, whichever comes
        first (module notes); True when the temperature was reached."""
        n = self.state.particles
        side = math.copysign(1.0, self.temperature - temperature)
        if side * (self.temperature - temperature) <= 0:
            return True
        t_start, ln_start = self.time, math.log(self.temperature)
        dt = 0.0
        while True:
            # about one collision: 2/N collisions per particle, at a rate ~ sqrt(T) per unit time
            t_min = 2.0 / (n * math.sqrt(self.temperature))
            ln_now = math.log(self.temperature)
            gap = math.log(temperature) - ln_now
            rate = (ln_now - ln_start) / (self.time - t_start) if self.time > t_start else 0.0
            # aim at 80 % of the gap at the mean rate since the start (so the gap shrinks about
            # five-fold per step, down to about one collision), growing the step at most four-fold
            aim = 0.8 * gap / rate if rate * gap > 0 else math.inf
            dt = max(t_min, min(aim, 4.0 * dt if dt > 0 else t_min))
            self.advance_to(min(t_limit, self.time + dt))
            if side * (self.temperature - temperature) <= 0:
                return True
            if self.time >= t_limit:
                return False

    @property
    def accepted(self) -> int:
        return int(self.state.counts[kernels.ACCEPTED])


def warmed_velocities(eps: float, dim: int, n: int, gamma_star: float, mu2: float, warm: float, ss) -> np.ndarray:
    """Velocities (N, d) of a DSMC run brought to the steady state of white noise (``gamma_star`` = 0)
    or of a bath: a Maxwellian at T = 1 driven for a time ``warm`` (units 1/omega_M) by the drive
    that holds T = 1, ``mu2`` its exact steady cooling rate; streams from ``ss`` as a run's."""
    from sonine.dsmc.backends import kernels_for
    from sonine.dsmc.models import Smooth
    from sonine.dsmc.state import maxwellian_state

    model = Smooth(eps)
    run = ClockRun(kernels_for(model), model.params(), maxwellian_state(ss, n, dim), dim,
                   kernels_noise.ziggurat_tables())
    run.set_drive(*drive_strength(1.0, gamma_star, mu2, dim))
    run.advance_to(warm)
    return np.ascontiguousarray(run.state.rows[:, :dim])
