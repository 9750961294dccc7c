r"""How each drive advances a DSMC run: one hook per drive, used by the one step loop.

A hook lays out a run's warm-up and sampling stages, advances the state over a slice of a
stage, observes a snapshot, and adds its own fields to the result.

* :class:`Renormalised` (free cooling): the jump chain counted in collisions per particle
  (cpp = 2 collisions / N).  After every interval the state is renormalised: total momentum
  removed, T = sum v^2 / (d N) set to 1.  The collision rule has no velocity scale, so the
  rescaling leaves the scaled dynamics unchanged.  Snapshots at fixed collision counts
  rather than at fixed scaled times change the stationary averages by O(1/N) only, the order
  of the finite-N effects of DSMC itself.
* :class:`ExactNoise` (white noise, a bath): candidates on a physical clock with the noise's
  exact transition law between touches (:mod:`sonine.dsmc.kernels_noise`; with the ``parallel``
  backend the counter-based chain of :mod:`sonine.dsmc.kernels_noise_parallel`).  Snapshots at
  equal physical times, ``interval`` cpp apart at the expected collision frequency; every
  particle is brought to the snapshot time, the total momentum (which white noise
  random-walks) is removed, and the moments are those of the peculiar velocities with T
  measured on the snapshot (the noise fixes T; nothing is rescaled).

Time unit of the driven runs: nu0 = n sigma^(d-1) v_T = sqrt(2) at T = 1 (m = 1,
n sigma^(d-1) = 1); the pair (i, j) collides at rate beta_d |g| / N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sonine._validate import ParameterError
from sonine.dsmc import kernels, kernels_noise
from sonine.dsmc.parallel import Parallel
from sonine.dsmc.result import collision_rate_factor, maxwell_collision_frequency
from sonine.dsmc.rng import seed_words, xoshiro_state
from sonine.dsmc.state import TEMPERATURE, RunState
from sonine.stats.estimators import batch_layout, batch_means

__all__ = ["ExactNoise", "Layout", "Renormalised", "hook_for", "noise_parameters", "series_mean"]

#: The normal ziggurat of the noise kernels.
_ZIG = kernels_noise.ziggurat_tables()


@dataclass
class Layout:
    """A run's two stages: ``warm`` and ``sample`` are the per-interval targets the hook's kernels
    take (collision counts or physical times); ``batch_index[k]`` is snapshot k's batch."""

    interval: float
    samples: int
    batches: int
    batch_index: np.ndarray
    warm: np.ndarray
    sample: np.ndarray
    warm_cpp: float
    total_cpp: float


def auto_batches(n_samples: int) -> int:
    """Default number of batches: 20 blocks when there are >= 400 snapshots, fewer otherwise."""
    if n_samples >= 400:
        return 20
    if n_samples >= 40:
        return max(2, n_samples // 20)
    return 2 if n_samples >= 4 else 1


def _sampling_layout(cpp: float, interval: float, batches):
    """(snapshots, batches, batch index of each snapshot) of a sampling stage; checks ``batches``."""
    n_samples = math.floor(cpp / interval + 1e-9)
    if n_samples < 1:
        raise ParameterError(
            f"collisions_per_particle must be at least one sampling interval ({interval:g} cpp), got {cpp!r}"
        )
    if batches is None:
        n_batches = auto_batches(n_samples)
    else:
        n_batches = int(batches)
        if n_batches != batches or not 1 <= n_batches <= n_samples:
            raise ParameterError(f"batches must be an integer in [1, {n_samples}], got {batches!r}")
    return n_samples, n_batches, batch_layout(n_samples, n_batches)


def intervals(total: int, step: int) -> np.ndarray:
    """Split ``total`` collisions into intervals of ``step`` (the last one shorter)."""
    if total <= 0:
        return np.zeros(0, dtype=np.int64)
    n_full, rest = divmod(total, step)
    out = np.full(n_full + (1 if rest else 0), step, dtype=np.int64)
    if rest:
        out[-1] = rest
    return out


def series_mean(series: np.ndarray, batch_index: np.ndarray, n_batches: int) -> tuple[float, float]:
    """Mean of a per-snapshot series and its batch-means standard error (NaN for one batch)."""
    means = batch_means(np.asarray(series, dtype=float)[:, None], batch_index, n_batches)[:, 0]
    err = float(np.std(means, ddof=1) / math.sqrt(means.size)) if means.size > 1 else math.nan
    return float(np.mean(series)), err


class Renormalised:
    """Free cooling in scaled variables (see the module notes); ``measure_nu`` adds the pair
    estimator of the collision frequency, from N random pairs of every snapshot."""

    #: Accepted collisions per compiled chunk, between progress calls.
    chunk_collisions = 2_000_000

    def __init__(self, backend, kern, params, n: int, d: int, ss, measure_nu: bool):
        self.backend = backend
        self.kern = kern
        self.params = params
        self.n = n
        self.d = d
        self.measure_nu = measure_nu
        self.nu_rng = xoshiro_state(seed_words(ss, 12)[8:12]) if measure_nu else None
        self.backend_name = backend.name

    def layout(self, cpp: float, warm: float, interval: float, batches) -> Layout:
        n = self.n
        per_sample = max(1, round(interval * n / 2))
        interval = 2.0 * per_sample / n
        n_samples, n_batches, batch_index = _sampling_layout(cpp, interval, batches)
        warm_steps = intervals(round(warm * n / 2), max(1, round(n / 2)))
        warm_cpp = 2.0 * float(warm_steps.sum()) / n
        return Layout(interval, n_samples, n_batches, batch_index, warm_steps,
                      np.full(n_samples, per_sample, dtype=np.int64), warm_cpp, warm_cpp + n_samples * interval)

    def chunk(self, steps: np.ndarray, sampling: bool) -> int:
        if sampling and self.measure_nu:
            return 1  # the pair estimator looks at every snapshot (same dynamics, split calls)
        return max(1, self.chunk_collisions // max(1, int(steps[0]) if steps.size else 1))

    def progress_stride(self, sampling: bool) -> int:
        return 1

    def start(self, state: RunState, layout: Layout) -> None:
        self.backend.prepare(state)
        self.nu_series = np.full(layout.samples, np.nan)
        # collisions done after k intervals of each stage, for the progress calls
        self.done_warm = np.concatenate([[0], np.cumsum(layout.warm)])
        self.done_sample = np.concatenate([[0], np.cumsum(layout.sample)])

    def advance(self, state: RunState, steps, start: int, moments=None, hist=None, rows=None) -> None:
        """Advance over ``steps`` (intervals of accepted collisions); snapshots from index ``start``."""
        self.backend.advance(self.kern, state, self.params, steps, moments, hist, rows)

    def done_cpp(self, state: RunState, layout: Layout, warm_done: int, sample_done: int) -> float:
        return 2.0 * float(self.done_warm[warm_done] + self.done_sample[sample_done]) / self.n

    def observe(self, state: RunState, k: int) -> None:
        if self.measure_nu:  # renormalised: T = 1, v_T = sqrt(2)
            g_mean = kernels.mean_relative_speed(state.v, self.d, self.n, self.nu_rng)
            self.nu_series[k] = collision_rate_factor(self.d) * g_mean / math.sqrt(2.0 * TEMPERATURE)

    def fields(self, state: RunState, layout: Layout, warm_accepted: int, keep_series: bool, moments) -> dict:
        nu = (series_mean(self.nu_series, layout.batch_index, layout.batches) if self.measure_nu
              else (math.nan, math.nan))
        return dict(backend=self.backend_name, warmup_cpp=layout.warm_cpp,
                    collisions_per_particle=layout.samples * layout.interval,
                    extra={"moment_series": moments} if keep_series else {},
                    collision_frequency=nu[0], collision_frequency_err=nu[1])


def noise_parameters(eps: float, dim: int, state) -> dict:
    r"""Physical noise of a driven run whose steady temperature is T = 1 (m = 1, n sigma^(d-1) = 1).

    Time unit: nu0 = n sigma^(d-1) v_T = sqrt(2) at T = 1; the pair (i, j) collides at rate
    beta_d |g| / N.  From gamma* and xi*^2 = gamma* + mu_2/d, with mu_2 of the state's linear
    a2-a3 theory: gamma = gamma* nu0, xi^2 = xi*^2 nu0 v_T^2.  White noise has no other steady
    state (T only sets the clock), so a small error of that mu_2 only moves T slightly; the
    bath's gamma* is then the requested one at T = 1 and ``friction_effective`` = gamma / nu0(<T>)
    at the measured temperature.  Also the expected collision frequency (1 - a2/16) nu_M, which
    converts cpp to time.
    """
    from sonine.theory.predictions import a2_a3_linear, cooling_rate
    from sonine.theory.states import as_state

    st = as_state(state)
    a2, a3 = (float(x) for x in a2_a3_linear(eps, dim, st))
    mu2 = float(cooling_rate(eps, dim, a2, a3))
    nu0 = math.sqrt(2.0 * TEMPERATURE)
    gamma_star = st.gamma
    xi2_star = gamma_star + mu2 / dim
    nu_c = maxwell_collision_frequency(dim) * (1.0 - a2 / 16.0) * nu0
    return {"gamma": gamma_star * nu0, "xi2": xi2_star * nu0 * 2.0 * TEMPERATURE, "nu0": nu0,
            "collision_rate": nu_c, "mu2_theory": mu2, "a2_theory": a2}


class ExactNoise:
    """White noise or a bath with exact noise on a physical clock (see the module notes); ``backend``:
    the parallel backend runs its own driven chain, any other the noise kernels (reported as ``noise``)."""

    def __init__(self, kern, params, model, drive, n: int, d: int, backend=None):
        self.parallel = backend if isinstance(backend, Parallel) else None
        self.backend_name = "parallel" if self.parallel is not None else "noise"
        self.kern = kern
        self.params = params
        self.n = n
        self.d = d
        self.state = drive.state
        self.noise = noise_parameters(model.restitution, d, self.state)
        self.seconds_per_cpp = 1.0 / self.noise["collision_rate"]

    def layout(self, cpp: float, warm: float, interval: float, batches) -> Layout:
        n_samples, n_batches, batch_index = _sampling_layout(cpp, interval, batches)
        n_warm = math.ceil(warm - 1e-9)
        warm_times = (np.arange(1, n_warm + 1) * (warm / n_warm) if n_warm else np.zeros(0)) * self.seconds_per_cpp
        t0 = warm_times[-1] if n_warm else 0.0
        sample_times = t0 + np.arange(1, n_samples + 1) * interval * self.seconds_per_cpp
        self.t0 = t0
        return Layout(interval, n_samples, n_batches, batch_index, warm_times, sample_times, warm,
                      warm + n_samples * interval)

    def chunk(self, steps: np.ndarray, sampling: bool) -> int:
        return 1 if sampling else max(1, steps.size)  # every snapshot is observed; the warm-up in one call

    def progress_stride(self, sampling: bool) -> int:
        return max(1, int(Renormalised.chunk_collisions // max(1.0, self.interval * self.n / 2)))

    def start(self, state: RunState, layout: Layout) -> None:
        state.with_rows()
        clock = np.zeros(kernels_noise.N_CLOCK)
        clock[kernels_noise.CLOCK_GAMMA] = self.noise["gamma"]
        clock[kernels_noise.CLOCK_XI2] = self.noise["xi2"]
        clock[kernels_noise.CLOCK_BETA] = collision_rate_factor(self.d)
        state.clock = clock
        self.temps = np.zeros(layout.samples)
        self.nu_series = np.zeros(layout.samples)
        self.accepted_after = np.zeros(layout.samples, dtype=np.int64)
        self.interval = layout.interval

    def advance(self, state: RunState, times, start: int, moments=None, hist=None, rows=None) -> None:
        """Advance to each physical time of ``times``; with ``moments``, snapshots from index ``start``."""
        sample = moments is not None
        if sample:
            temps = self.temps[start:start + times.size]
        else:
            moments, hist, rows = (np.zeros((1, 11)), np.zeros((1, 0), dtype=np.int64),
                                   np.zeros(times.size, dtype=np.int64))
            temps = np.zeros(times.size)
        if self.parallel is not None:
            self.parallel.advance_noise(self.kern, state, self.params, times, moments, hist, rows, temps, sample)
            return
        self.kern.noise_intervals(state.rows, self.d, times, self.params, state.clock, state.rng, state.aux,
                                  state.counts, state.scratch, moments, hist, rows, temps, sample, _ZIG)

    def done_cpp(self, state: RunState, layout: Layout, warm_done: int, sample_done: int) -> float:
        return (layout.warm_cpp if warm_done else 0.0) + sample_done * layout.interval

    def observe(self, state: RunState, k: int) -> None:
        self.accepted_after[k] = state.counts[kernels.ACCEPTED]
        self.nu_series[k] = collision_rate_factor(self.d) * kernels_noise.mean_adjacent_speed(
            state.rows, self.d) / math.sqrt(2.0 * self.temps[k])

    def fields(self, state: RunState, layout: Layout, warm_accepted: int, keep_series: bool, moments) -> dict:
        n, temps, b, nb = self.n, self.temps, layout.batch_index, layout.batches
        nu_mean, nu_err = series_mean(self.nu_series, b, nb)
        # clock: collisions per particle per unit time over each interval, in units of nu0 = sqrt(2 T)
        per_interval = np.diff(np.concatenate([[warm_accepted], self.accepted_after])) * 2.0 / n
        clock_series = per_interval / (layout.interval * self.seconds_per_cpp) / np.sqrt(2.0 * temps)
        nu_clock, nu_clock_err = series_mean(clock_series, b, nb)
        t_mean = float(temps.mean())
        drive = {
            "gamma": self.noise["gamma"], "xi2": self.noise["xi2"], "temperature_mean": t_mean,
            "temperature_err": series_mean(temps, b, nb)[1],
            "physical_time": float(layout.sample[-1] - self.t0),
            "collision_frequency_clock": nu_clock, "collision_frequency_clock_err": nu_clock_err,
            "friction_effective": ((self.noise["gamma"] / math.sqrt(2.0 * t_mean))
                                   if self.state.name == "fokker-planck" else None),
        }
        return dict(backend=self.backend_name, warmup_cpp=2.0 * warm_accepted / n,
                    collisions_per_particle=2.0 * (state.accepted - warm_accepted) / n,
                    extra={"moment_series": moments, "temperature_series": temps} if keep_series else {},
                    state=self.state.name, friction=self.state.friction,
                    collision_frequency=nu_mean, collision_frequency_err=nu_err, drive=drive)


def hook_for(drive, model, kern, backend, n: int, d: int, ss, measure_nu: bool):
    """The hook that advances ``drive``: :class:`Renormalised` for free cooling, :class:`ExactNoise` otherwise."""
    if drive.is_cooling:
        return Renormalised(backend, kern, model.params(), n, d, ss, measure_nu)
    return ExactNoise(kern, model.params(), model, drive, n, d, backend)
