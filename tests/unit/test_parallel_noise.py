"""The parallel backend's driven states (white noise, the Fokker-Planck bath): the same bits for every thread
count and as a plain loop by the chain's definition, any split of the run over calls, raises of the majorant
undone exactly, the elastic bath's Maxwellian, agreement with the fast noise kernel, and the CLI."""

import hashlib
import json
import math
import os
import subprocess
import sys

import numba
import numpy as np
import pytest

import sonine
from sonine.cli import main
from sonine.dsmc import kernels
from sonine.dsmc import kernels_noise_parallel as knp
from sonine.dsmc import kernels_parallel as kp
from sonine.dsmc.backends import kernels_for
from sonine.dsmc.drive import noise_parameters
from sonine.dsmc.kernels_noise import CLOCK_BETA, CLOCK_GAMMA, CLOCK_T, CLOCK_XI2, N_CLOCK, shift_and_sample
from sonine.dsmc.models import Rough, Smooth
from sonine.dsmc.parallel import Parallel, default_batch
from sonine.dsmc.philox import block, direction, proposal_pair
from sonine.dsmc.result import collision_rate_factor
from sonine.dsmc.rng import to_unit
from sonine.dsmc.rules import smooth_along
from sonine.dsmc.state import maxwellian_state
from sonine.theory.states import as_state

MODEL = Smooth(0.5)
KERN = kernels_for(MODEL)
TWO = min(2, numba.config.NUMBA_NUM_THREADS)


@numba.njit(cache=True)
def _plain(w, d, times, params, clock, rng, batch, margin, vmax2):
    """The driven chain by its definition (kernels_noise_parallel's notes), one candidate after the other,
    each interval ended by the sync and the momentum removal: (candidates consumed, raises, batches, the
    largest |v|^2 at the end)."""
    n = w.shape[0]
    v = w[:, :d]
    tp = w[:, 3]
    nu = np.uint64(n)
    nm1 = np.uint64(n - 1)
    e = np.zeros(d)
    gamma = clock[CLOCK_GAMMA]
    xi2 = clock[CLOCK_XI2]
    rate = clock[CLOCK_BETA] * 0.5 * (n - 1.0)
    k = 0
    raises = 0
    batches = 0
    t = clock[CLOCK_T]
    for s in range(times.shape[0]):
        t_end = times[s]
        done = False
        while not done:
            gmax = 2.0 * math.sqrt(vmax2) * kernels.SAFETY * (1.0 + margin)
            batches += 1
            for _ in range(batch):
                i, j, u = proposal_pair(rng, k, nu, nm1)
                gap = -math.log(1.0 - to_unit(block(rng, k >> 2, knp.EXP_STREAM)[k & 3]))
                k += 1
                t_next = t + gap * (1.0 / (rate * gmax))
                if t_next >= t_end:
                    done = True
                    break
                t = t_next
                z = knp._candidate_normals(rng[0], rng[1], rng[2], rng[3], k - 1, d)
                vi2 = knp._advance(v, tp, i, t, gamma, xi2, z[0], z[1], z[2])
                vj2 = knp._advance(v, tp, j, t, gamma, xi2, z[3], z[4], z[5])
                g2 = 0.0
                for a in range(d):
                    g2 += (v[i, a] - v[j, a]) ** 2
                if (u * gmax) ** 2 < g2:
                    ge = direction(v, i, j, g2, rng, k - 1, e)
                    vi2, vj2 = smooth_along(v, i, j, e, ge, params)
                vmax2 = max(vmax2, vi2, vj2)
                if 2.0 * math.sqrt(max(vi2, vj2)) * kernels.SAFETY > gmax:
                    raises += 1
                    break
        for p in range(n):
            z0, z1, z2 = knp._sync_normals(rng[0], rng[1], rng[2], rng[3], p, s, d)
            knp._advance(v, tp, p, t_end, gamma, xi2, z0, z1, z2)
        t = t_end
        _, vmax2 = shift_and_sample(w, d, np.zeros(0), np.zeros(0, np.int64), 0.0, np.zeros(n))
    return k, raises, batches, vmax2


class _Run:
    """A driven state of n particles (the Maxwellian start at T = 1) and its noise parameters (the bath:
    gamma* = 1)."""

    def __init__(self, n, d=3, state="white-noise", seed=3, eps=0.5, fast=0):
        self.n, self.d, self.eps = n, d, eps
        self.state = maxwellian_state(np.random.SeedSequence(seed), n, d)
        if fast:  # the first ``fast`` particles ten times faster: they raise the majorant when they meet
            self.state.v[:fast] *= 10.0
            _, self.state.aux[kernels.AUX_VMAX2] = kernels.renormalise(self.state.v, 1.0)
        self.state.with_rows()
        noise = noise_parameters(eps, d, as_state(state, 1.0 if state == "fokker-planck" else None))
        clock = np.zeros(N_CLOCK)
        clock[CLOCK_GAMMA] = noise["gamma"]
        clock[CLOCK_XI2] = noise["xi2"]
        clock[CLOCK_BETA] = collision_rate_factor(d)
        self.state.clock = clock
        self.per_cpp = 1.0 / noise["collision_rate"]

    def times(self, intervals, cpp=1.0):
        return np.arange(1, intervals + 1) * cpp * self.per_cpp

    def advance(self, times, threads=1, batch=None, margin=kp.MARGIN, scheduler=None, sample=False):
        backend = Parallel(threads=threads, batch=batch, margin=margin, scheduler=scheduler)
        m = len(times)
        moments = np.zeros((m, 11))
        hist = np.zeros((1, 5), dtype=np.int64)
        temps = np.zeros(m)
        backend.advance_noise(KERN, self.state, Smooth(self.eps).params(), np.asarray(times, float), moments, hist,
                              np.zeros(m, np.int64), temps, sample)
        return moments, hist, temps

    def plain(self, times, batch=None, margin=kp.MARGIN):
        s = self.state
        return _plain(s.rows, self.d, np.asarray(times, float), Smooth(self.eps).params(), s.clock.copy(), s.rng,
                      batch or default_batch(self.n), margin, s.aux[kernels.AUX_VMAX2])


@pytest.mark.parametrize("d, state", [(3, "white-noise"), (2, "white-noise"), (3, "fokker-planck")])
def test_the_same_bits_for_one_and_two_threads_and_as_a_plain_loop(d, state):
    n = 3000
    ref = _Run(n, d, state)
    times = ref.times(4)
    consumed, raises, batches, vmax2 = ref.plain(times)
    runs = {}
    for threads, scheduler in ((1, None), (TWO, None), (1, "rounds")):
        run = _Run(n, d, state)
        run.advance(times, threads=threads, scheduler=scheduler)
        runs[threads, scheduler] = run.state
        np.testing.assert_array_equal(run.state.rows, ref.state.rows)
        ist = run.state.istate
        assert (ist[kp.COUNTER], ist[kp.RAISES], ist[kp.BATCHES]) == (consumed, raises, batches)
        assert ist[knp.SYNCS] == len(times) and run.state.aux[kernels.AUX_VMAX2] == vmax2
        assert run.state.clock[CLOCK_T] == times[-1] and run.state.counts[kernels.EXCEEDED] == 0
    one = runs[1, None]
    # every candidate consumed was processed, accepted or not, but for the one past each interval's end
    assert one.counts[kernels.ACCEPTED] + one.counts[kernels.REJECTED] == consumed - len(times)
    # about n/2 collisions per cpp (the noise holds T near 1)
    assert 0.8 * n / 2 * len(times) < one.accepted < 1.2 * n / 2 * len(times)
    # one thread processes the chain one by one (no rounds, nothing undone); the rounds do the same chain
    assert one.istate[kp.ROUNDS] == one.istate[kp.UNDONE] == 0 < runs[1, "rounds"].istate[kp.ROUNDS]


def test_four_threads_give_the_same_bits():
    # Numba's thread count is fixed at start-up: four threads need a process of their own
    n = 2000
    script = ("import sys, hashlib, numba; sys.path.insert(0, %r); import test_parallel_noise as t; "
              "r = t._Run(%d); r.advance(r.times(3), threads=4); "
              "print(numba.get_num_threads(), hashlib.sha256(r.state.rows.tobytes()).hexdigest())"
              % (os.path.dirname(__file__), n))
    env = {**os.environ, "NUMBA_NUM_THREADS": "4"}
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
    here = _Run(n)
    here.advance(here.times(3))
    assert out.stdout.split() == ["4", hashlib.sha256(here.state.rows.tobytes()).hexdigest()]


def test_splitting_the_run_over_calls_or_sampling_changes_nothing():
    n = 2000
    whole = _Run(n)
    times = whole.times(6, cpp=0.5)
    whole.advance(times, threads=TWO)
    for cut in (1, 3, 5):
        part = _Run(n)
        part.advance(times[:cut], threads=TWO)
        part.advance(times[cut:], threads=1)
        np.testing.assert_array_equal(part.state.rows, whole.state.rows)
        np.testing.assert_array_equal(part.state.istate[: kp.ROUNDS], whole.state.istate[: kp.ROUNDS])
    sampled = _Run(n)
    moments, hist, temps = sampled.advance(times, threads=TWO, sample=True)
    np.testing.assert_array_equal(sampled.state.rows, whole.state.rows)
    assert np.all(moments[:, 0] == 1.0) and hist.sum() == n * len(times)
    # the momentum is removed at each snapshot and T is measured there: <c^2> = d/2
    np.testing.assert_allclose(moments[:, 1], 1.5)
    assert np.all(np.abs(temps - 1.0) < 0.2)


@pytest.mark.parametrize("batch, margin, still", [(64, 0.0, False), (512, 0.0, False), (64, 0.0, True)])
def test_fast_particles_raise_the_majorant_and_the_undo_is_exact(batch, margin, still):
    # a few fast particles among few make new record speeds when they meet (about one interval in two); with
    # ``still`` the drive is off (the rounds screen the candidates and undo only those they processed)
    n = 50

    def start():
        run = _Run(n, fast=5)
        if still:
            run.state.clock[CLOCK_GAMMA] = run.state.clock[CLOCK_XI2] = 0.0
        return run

    ref = start()
    times = ref.times(20)
    consumed, raises, batches, _ = ref.plain(times, batch=batch, margin=margin)
    undone = 0
    for threads, scheduler in ((1, None), (TWO, "rounds"), (1, "rounds")):
        run = start()
        run.advance(times, threads=threads, batch=batch, margin=margin, scheduler=scheduler)
        np.testing.assert_array_equal(run.state.rows, ref.state.rows)
        assert run.state.istate[kp.RAISES] == raises > 0 and run.state.istate[kp.COUNTER] == consumed
        undone += run.state.istate[kp.UNDONE]
    assert undone > 0  # the rounds processed candidates past a cut, and undid them


def test_rough_rows_without_noise_are_the_same_bits_in_rounds_and_one_by_one():
    # rough particles cool freely on the clock: the rows carry the spins (columns 4..6), the rule reads and
    # writes them, the undo restores them; without noise the rounds first test every candidate on the state at
    # the batch start, and the free ones that fail are final
    model = Rough(0.8, 0.3).for_dim(3)
    kern = kernels_for(model)
    n = 3000
    results = []
    for threads, scheduler in ((1, None), (TWO, None), (TWO, "rounds"), (1, "rounds")):
        st = maxwellian_state(np.random.SeedSequence(13), n, 3)
        st.rows = np.zeros((n, 8))
        st.rows[:, :3] = st.v
        st.rows[:, 4:7] = np.random.default_rng(14).standard_normal((n, 3))
        st.clock = np.zeros(N_CLOCK)
        st.clock[CLOCK_BETA] = collision_rate_factor(3)
        spin0 = st.rows[:, 4:7].copy()
        Parallel(threads=threads, scheduler=scheduler).advance_noise(
            kern, st, model.params(), np.array([0.5, 1.0, 2.0]), np.zeros((3, 11)), np.zeros((1, 0), np.int64),
            np.zeros(3, np.int64), np.zeros(3), False)
        results.append(st)
    for st in results[1:]:
        np.testing.assert_array_equal(st.rows, results[0].rows)
    one, rounds = results[0], results[2]
    assert one.istate[kp.ROUNDS] == 0 < results[1].istate[kp.ROUNDS] == rounds.istate[kp.ROUNDS]
    assert one.accepted > n and not np.array_equal(one.rows[:, 4:7], spin0)  # collisions changed the spins
    # the translational energy falls (eps < 1)
    assert np.sum(one.rows[:, :3] ** 2) < np.sum(one.v ** 2)


def test_the_counters_go_on_from_the_cooling_chain_and_back():
    # a state that ran the cooling chain keeps its consumed proposals when it is driven, and the other way
    run = _Run(1000)
    backend = Parallel(threads=1)
    backend.prepare(run.state)
    backend.advance(KERN, run.state, MODEL.params(), np.array([500]))
    cooled = run.state.istate.copy()
    run.advance(run.times(1))
    ist = run.state.istate
    assert ist.shape == (knp.N_NSTATE,) and ist[kp.COUNTER] > cooled[kp.COUNTER] > 0
    assert ist[kp.BATCHES] > cooled[kp.BATCHES] and ist[knp.SYNCS] == 1
    backend.prepare(run.state)
    assert run.state.istate is ist  # kept: the cooling kernels read its first slots


def _driven(backend, state, eps, n, cpp, seed, friction=None, threads=None):
    return sonine.simulate(eps, 3, n, cpp, seed=seed, warmup_cpp=20, state=state, friction=friction,
                           backend=backend, threads=threads)


def test_the_elastic_bath_is_maxwellian_at_its_temperature():
    # eps = 1: no cooling, xi*^2 = gamma*: the bath's equilibrium, a Maxwellian at T = 1
    r = _driven("parallel", "fokker-planck", 1.0, 4000, 200, 5, friction=1.0, threads=TWO)
    assert r.backend == "parallel" and r.majorant_exceedances == 0
    for k in (2, 3):
        assert abs(r.coefficients[k]) < 3 * r.coefficient_errors[k], (k, r.coefficients[k], r.coefficient_errors[k])
    assert abs(r.drive["temperature_mean"] - 1.0) < 3 * r.drive["temperature_err"]


def test_white_noise_agrees_with_the_fast_noise_kernel():
    par = _driven("parallel", "white-noise", 0.5, 5000, 300, 41, threads=TWO)
    fast = _driven("fast", "white-noise", 0.5, 5000, 300, 42)
    assert par.backend == "parallel" and fast.backend == "noise"
    for k in (2, 3):
        sigma = math.hypot(par.coefficient_errors[k], fast.coefficient_errors[k])
        assert abs(par.coefficients[k] - fast.coefficients[k]) < 3 * sigma, (k, par.coefficients, fast.coefficients)
    assert par.coefficients[2] > 5 * par.coefficient_errors[2]  # a2 > 0 is resolved: the comparison has teeth
    dt = math.hypot(par.drive["temperature_err"], fast.drive["temperature_err"])
    assert abs(par.drive["temperature_mean"] - fast.drive["temperature_mean"]) < 3 * dt
    # the collision frequency, from the clock and from the pairs
    for key in ("collision_frequency_clock", "collision_frequency"):
        a = par.drive[key] if key in par.drive else par.collision_frequency
        b = fast.drive[key] if key in fast.drive else fast.collision_frequency
        assert abs(a - b) < 0.01 * b, key


def test_the_cli_runs_a_driven_state_on_threads_and_refuses_the_reference_backend(capsys):
    argv = ["run", "--eps", "0.5", "--particles", "1000", "--collisions", "4", "--warmup", "2", "--state",
            "white-noise", "--backend", "parallel", "--json", "--quiet"]
    outs = []
    for threads in ("1", str(TWO)):
        assert main([*argv, "--threads", threads]) == 0
        outs.append(json.loads(capsys.readouterr().out))
    assert outs[0]["backend"] == "parallel" and outs[0]["state"] == "white-noise"
    assert [o["a2"] for o in outs] == [outs[0]["a2"]] * 2
    assert main([*argv[:-4], "--backend", "reference", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "backend must be 'fast' or 'parallel'" in err
