"""Transients on the parallel backend: free cooling, the driven states and rough particles from any initial
state on the counter-based chains, the same bits for every thread count, the law of the fast backend, and the
combinations it refuses."""

import json
import os
import subprocess
import sys

import numba
import numpy as np
import pytest

from sonine._validate import ParameterError
from sonine.dsmc.transient import evolve
from sonine.models import Rough, Viscoelastic

TIMES = [0.0, 0.5, 1.0, 2.0, 4.0]
TWO = min(2, numba.config.NUMBA_NUM_THREADS)


def _mean_err(x):
    return x.mean(axis=0), x.std(axis=0, ddof=1) / np.sqrt(x.shape[0])


@pytest.mark.parametrize("model", [None, Viscoelastic(0.2)], ids=["smooth", "viscoelastic"])
def test_the_same_bits_for_one_and_two_threads(model):
    kw = dict(restitution=0.5, dim=3, particles=3000, times=TIMES, replicas=2, seed=4, initial="a2=0.1",
              backend="parallel", model=model)
    one = evolve(threads=1, **kw)
    two = evolve(threads=TWO, **kw)
    for name in ("s", "lnT", "a2", "a3", "a6", "t"):
        assert np.array_equal(one.values[name], two.values[name]), name
    assert one.backend == "parallel"


def test_free_cooling_agrees_with_the_fast_backend():
    kw = dict(restitution=0.3, dim=3, particles=4000, times=TIMES, replicas=32, initial="a2=0.15")
    par = evolve(backend="parallel", seed=5, **kw)
    fast = evolve(backend="fast", seed=6, **kw)
    # 8 comparisons at 3 sigma (sigma from 32 replicas each): a chance failure has odds of about 2 %
    for name in ("lnT", "a2"):
        (a, ea), (b, eb) = _mean_err(par.values[name][:, 1:]), _mean_err(fast.values[name][:, 1:])
        assert np.all(np.abs(a - b) < 3 * np.hypot(ea, eb)), name
    # the initial a2 = 0.15 relaxes towards the cooling state's (at eps = 0.3: 0.118 in the first Sonine approximation,
    # 0.089 with a3; sonine theory --eps 0.3)
    assert par.values["a2"][:, 0].mean() > par.values["a2"][:, -1].mean()


@pytest.mark.parametrize("schedule", [None, "0:0,T=0.7:0.7"], ids=["holding", "to-T-0.7"])
def test_a_driven_transient_is_the_same_bits_for_one_and_two_threads(schedule):
    # the second schedule switches the drive off at t = 0 and, at the event T = 0.7 (advance_until's short steps,
    # each consuming the candidate past its end), on again to hold T = 0.7
    kw = dict(restitution=0.5, dim=3, particles=2000, times=[0.0, 0.5, 1.0, 3.0], replicas=2, seed=7,
              initial="a2=0.1", state="white-noise", schedule=schedule, backend="parallel")
    one = evolve(threads=1, **kw)
    two = evolve(threads=TWO, **kw)
    for name in ("lnT", "a2", "a3", "t"):
        assert np.array_equal(one.values[name], two.values[name]), name
    assert one.backend == "parallel" and np.all(np.isfinite(one.values["lnT"]))


@pytest.mark.parametrize("schedule", [None, "0:0,T=0.7:0.7"], ids=["holding", "off-then-on"])
def test_a_driven_transient_agrees_with_the_fast_noise_kernel(schedule):
    # "off-then-on": free cooling from t = 0 until T = 0.7, then the drive holds T = 0.7 (a Kovacs-like protocol;
    # the noise switched on must start from the event, not from the last time the particles had noise)
    kw = dict(restitution=0.5, dim=3, particles=2000, times=[0.0, 0.5, 1.0, 2.0, 4.0], replicas=32,
              initial="a2=0.15", state="white-noise", schedule=schedule)
    par = evolve(backend="parallel", seed=8, **kw)
    fast = evolve(backend="fast", seed=9, **kw)
    assert fast.backend == "noise"
    # 8 comparisons at 3 sigma (sigma from 32 replicas each): a chance failure has odds of about 2 %
    for name in ("lnT", "a2"):
        (a, ea), (b, eb) = _mean_err(par.values[name][:, 1:]), _mean_err(fast.values[name][:, 1:])
        assert np.all(np.abs(a - b) < 3 * np.hypot(ea, eb)), name
    # the initial a2 = 0.15 relaxes towards white noise's (about 0.025 at eps = 0.5) and, off-then-on, T falls to
    # 0.7 and stays there: the comparison has teeth
    assert par.values["a2"][:, 0].mean() > par.values["a2"][:, -1].mean() + 0.05
    if schedule is not None:
        assert abs(par.values["T"][:, -1].mean() - 0.7) < 0.05 < 1.0 - par.values["T"][:, -1].mean()


@pytest.mark.parametrize("dim", [3, 2])
def test_rough_particles_are_the_same_bits_for_one_and_two_threads(dim):
    kw = dict(restitution=0.8, dim=dim, particles=1500, times=[0.0, 0.5, 2.0], replicas=2, seed=10,
              model=Rough(0.8, 0.3), theta0=0.5, backend="parallel")
    one = evolve(threads=1, **kw)
    two = evolve(threads=TWO, **kw)
    for name in ("lnT", "theta", "a2", "a20", "a11", "t"):
        assert np.array_equal(one.values[name], two.values[name]), name
    assert one.backend == "parallel"


def test_rough_particles_agree_with_the_noise_kernels():
    # free cooling on the physical clock from theta0 = 0.5: T_tr and T_rot relax towards theta of the
    # two-temperature theory while the gas cools
    kw = dict(restitution=0.8, dim=3, particles=2000, times=[0.0, 0.5, 1.0, 2.0, 4.0], replicas=32,
              model=Rough(0.8, 0.3), theta0=0.5)
    par = evolve(backend="parallel", seed=11, **kw)
    fast = evolve(backend="fast", seed=12, **kw)
    assert par.backend == "parallel" and fast.backend == "noise"
    # 8 comparisons at 3 sigma (sigma from 32 replicas each): a chance failure has odds of about 2 %
    for name in ("lnT", "theta"):
        (a, ea), (b, eb) = _mean_err(par.values[name][:, 1:]), _mean_err(fast.values[name][:, 1:])
        assert np.all(np.abs(a - b) < 3 * np.hypot(ea, eb)), name
    # theta moves away from its start by many sigma: the comparison has teeth
    theta, err = _mean_err(par.values["theta"])
    assert abs(theta[-1] - theta[0]) > 10 * err[-1]


@pytest.mark.parametrize("kw, match", [
    (dict(model=Rough(0.9, 0.0), backend="reference"), "backend fast or parallel"),
    (dict(threads=0), "threads must be an integer"),
])
def test_refused_combinations(kw, match):
    with pytest.raises(ParameterError, match=match):
        evolve(restitution=0.5, particles=100, times=[0.0, 1.0], replicas=1, **{"backend": "parallel", **kw})


def test_threads_without_the_parallel_backend_is_refused():
    with pytest.raises(ParameterError, match="threads goes with backend 'parallel'"):
        evolve(restitution=0.5, particles=100, times=[0.0, 1.0], replicas=1, threads=2)


def _cli(*args):
    entry = "import sys; from sonine.cli import main; sys.exit(main())"
    return subprocess.run([sys.executable, "-c", entry, "evolve", *args], capture_output=True, text=True,
                          env=dict(os.environ), timeout=300)


def test_the_command_line_runs_it_and_reports_the_backend():
    ok = _cli("--eps", "0.5", "--particles", "500", "--replicas", "2", "--times", "0,1,2", "--backend", "parallel",
              "--threads", "1", "--json")
    assert ok.returncode == 0, ok.stderr
    assert json.loads(ok.stdout)["backend"] == "parallel"
    bad = _cli("--particles", "500", "--backend", "parallel", "--threads", "0")
    assert bad.returncode == 2
    assert len(bad.stderr.strip().splitlines()) == 1 and "threads must be an integer" in bad.stderr
