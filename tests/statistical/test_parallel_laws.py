"""The exactness suite of the fast backend (test_dsmc_laws.py, test_dsmc_statistics.py) applied to the
other backends of the free-cooling chain (:data:`BACKENDS`).

One collision at a time: many independent runs of one accepted collision from one fixed state of six
particles, two of them fast, through the backend's own ``prepare`` and ``advance`` (the interval's
renormalisation included, undone from the temperature it removed).  The accepted pair must have
probability ~ |g_ij| (chi^2), the scattering direction the law of Theta(g.e) |g.e| (KS) and the lost
energy (1 - eps^2)/4 (g.e)^2 its exact law (KS against the mixture over the pairs).  A backend that
processes proposals in batches (``parallel``: batches of 64 here, in rounds, the proposals after the
first acceptance undone) is exercised in every trial.

Whole runs: the elastic gas against the microcanonical a_2..a_4 of its N (sigma from replicas), and the
a_k of the cooling state against those of ``fast`` at the same N (sigma from both runs' batch means),
for the k whose one-run error the engine trusts at the run's size: a_2, a_3 at eps = 0.2, 0.5, 0.9 with
N = 4000 and at N = 20, a_2..a_6 at N x cpp = 1.6e8 (``validate``).  Every test also checks that it has
the power to reject a nearby wrong law or to resolve a_2.
"""

import itertools
import math

import numpy as np
import pytest
from scipy import stats

from sonine.dsmc import kernels, simulate
from sonine.dsmc.backends import BACKENDS as REGISTRY
from sonine.dsmc.backends import kernels_for
from sonine.dsmc.parallel import Parallel
from sonine.dsmc.rng import xoshiro_state
from sonine.dsmc.state import RunState
from sonine.models import Smooth
from sonine.stats.uncertainty import reliable_single_run
from sonine.theory.polynomials import coefficients_from_moments, maxwell_moment

#: The backends under test (each against the exact laws and against ``fast``).
BACKENDS = ["parallel"]  # cuda: the same laws in the CUDA simulator, test_cuda_laws.py

TRIALS = 12_000
PAIRS = list(itertools.combinations(range(6), 2))


@pytest.fixture(params=BACKENDS)
def backend(request):
    return request.param


# The parallel backend runs on one thread here: its bits are the same for every thread count
# (tests/unit/test_parallel_backend.py), and a second thread on a core that another test holds only
# waits at the barriers.
def _impl(name):
    """The backend object that runs ``name``."""
    return Parallel(threads=1) if name == "parallel" else REGISTRY[name]


def _options(name):
    """The keywords :func:`sonine.simulate` takes for the backend ``name``."""
    return {"backend": name, "threads": 1} if name == "parallel" else {"backend": name}


def _base(dim):
    """Six particles, zero momentum, T = 1; particles 0 and 1 several times faster than the rest."""
    v = np.random.default_rng(50 + dim).standard_normal((6, dim)) * 0.4
    v[0, 0] += 3.0
    v[1, 1] -= 2.5
    _, vmax2 = kernels.renormalise(v, 1.0)
    return v, vmax2


def _collide_once(impl, model, base, vmax2, words):
    """The velocities after one accepted collision from ``base``: ``advance`` renormalises after it (zero
    momentum, T = 1), so the velocities are scaled back by sqrt(T after the collision)."""
    aux = np.zeros(kernels.N_AUX)
    aux[kernels.AUX_VMAX2] = vmax2
    state = RunState(v=base.copy(), rng=xoshiro_state(words), aux=aux, scratch=np.zeros(base.shape[0]))
    impl.prepare(state)
    impl.advance(kernels_for(model), state, model.params(), np.array([1], dtype=np.int64))
    assert state.accepted == 1 and state.counts[kernels.EXCEEDED] == 0
    return state.v * math.sqrt(math.exp(state.log_temperature))


def _trials(name, dim, eps, trials=TRIALS, seed=700):
    """(pair counts, the scattering variate and the lost energy of each trial, |g| of each pair of the
    base state)."""
    base, vmax2 = _base(dim)
    impl, model = _impl(name), Smooth(eps)
    words = np.random.default_rng(seed + dim).integers(1, 2**62, size=(trials, 4))
    counts = np.zeros(len(PAIRS), dtype=int)
    law, loss = np.zeros(trials), np.zeros(trials)
    for t in range(trials):
        v = _collide_once(impl, model, base, vmax2, words[t])
        i, j = np.flatnonzero(np.abs(v - base).max(axis=1) > 1e-9)
        counts[PAIRS.index((i, j))] += 1
        g = base[i] - base[j]
        g2 = g @ g
        dvi = v[i] - base[i]
        # e along -dv_i, oriented so that g.e > 0 (the collision rule: dv_i = -(1 + eps)/2 (g.e) e)
        e = -dvi / np.linalg.norm(dvi)
        if dim == 3:  # cos(chi) = sigma.g^ with sigma = g^ - 2 (g^.e) e: uniform on [-1, 1]
            law[t] = 1.0 - 2.0 * (g @ e) ** 2 / g2
        else:
            law[t] = (g[0] * e[1] - g[1] * e[0]) / math.sqrt(g2)  # sin(angle(g, e)): uniform on (-1, 1)
        loss[t] = 0.5 * (base[i] @ base[i] + base[j] @ base[j] - v[i] @ v[i] - v[j] @ v[j])
    rates = np.array([np.linalg.norm(base[i] - base[j]) for i, j in PAIRS])
    return counts, law, loss, rates


def _loss_cdf(dim, eps, rates, weights):
    """CDF of the energy lost in one collision, (1 - eps^2)/4 |g|^2 x^2 with x = g^.e: pair p with
    probability weights[p], and x^2 under p(e) ~ Theta(g.e) |g.e| uniform for d = 3, with the CDF
    1 - sqrt(1 - y) for d = 2 (x = cos t, sin t uniform on (-1, 1))."""
    scale = 0.25 * (1.0 - eps**2) * rates**2

    def cdf(loss):
        y = np.clip(np.asarray(loss)[..., None] / scale, 0.0, 1.0)
        return (y if dim == 3 else 1.0 - np.sqrt(1.0 - y)) @ weights

    return cdf


def _chi2_sf(counts, p):
    expected = p * counts.sum()
    return stats.chi2.sf(np.sum((counts - expected) ** 2 / expected), len(counts) - 1)


def _check_laws(counts, law, loss, rates, dim, eps):
    # the pair: probability |g_ij| / sum |g|; the power to reject |g_ij|^0.8
    assert _chi2_sf(counts, rates / rates.sum()) > 1e-3, (counts, rates / rates.sum() * counts.sum())
    assert _chi2_sf(counts, rates**0.8 / np.sum(rates**0.8)) < 1e-6
    # the direction; the power to reject e uniform on the half sphere g.e > 0 (the weight |g.e| dropped)
    assert stats.kstest(law, stats.uniform(loc=-1, scale=2).cdf).pvalue > 1e-3
    if dim == 3:  # cos(chi) = 1 - 2 u^2, u uniform
        uniform_e = lambda x: 1.0 - np.sqrt((1.0 - np.clip(x, -1.0, 1.0)) / 2.0)
    else:  # sin(angle) of an angle uniform on (-pi/2, pi/2)
        uniform_e = lambda x: 0.5 + np.arcsin(np.clip(x, -1.0, 1.0)) / math.pi
    assert stats.kstest(law, uniform_e).pvalue < 1e-6
    # the lost energy (1 - eps^2)/4 (g.e)^2: a mixture over the pairs (weights |g_ij|) of the law of (g^.e)^2;
    # the power to see eps off by 0.03
    assert stats.kstest(loss, _loss_cdf(dim, eps, rates, rates / rates.sum())).pvalue > 1e-3
    assert stats.kstest(loss, _loss_cdf(dim, eps - 0.03, rates, rates / rates.sum())).pvalue < 1e-6


@pytest.mark.parametrize("dim", [3, 2])
def test_pair_scattering_and_energy_loss_laws_of_one_collision(backend, dim):
    _check_laws(*_trials(backend, dim, 0.6), dim, 0.6)


def _microcanonical(particles, dim, kmax=4):
    """a_0..a_kmax of one particle of the elastic gas of N particles: uniform on the shell sum v = 0,
    sum v^2 = const, <c^2k> / <c^2k>_Maxwell = prod_{j<k} D / (D + 2j), D = d (N - 1)."""
    big_d = dim * (particles - 1)
    reduced = np.array([np.prod([big_d / (big_d + 2 * j) for j in range(k)]) for k in range(kmax + 1)])
    return coefficients_from_moments(reduced * maxwell_moment(np.arange(kmax + 1), dim), dim)


@pytest.mark.parametrize("dim", [3, 2])
def test_elastic_gas_is_maxwellian_over_replicas(backend, dim):
    """eps = 1, N = 3000: the mean a_2..a_4 of R replicas within 3 sigma of the shell's values (a_2 =
    -2/(D + 2), D = d (N - 1); 0 at N -> infinity, the Maxwellian), sigma = the replicas' spread / sqrt(R).
    At this N the shell's offset and the O(1/N) weight of the collision rate are far below sigma."""
    n, replicas = 3000, 16
    a = np.array([simulate(1.0, dim, n, 100, seed=600 + 10 * dim + r, warmup_cpp=5, histogram=False,
                           **_options(backend)).coefficients[2:5] for r in range(replicas)])
    mean, sigma = a.mean(axis=0), a.std(axis=0, ddof=1) / math.sqrt(replicas)
    exact = _microcanonical(n, dim)[2:5]
    assert np.all(np.abs(mean - exact) < 3 * sigma), (mean, exact, sigma)
    assert sigma[0] < 0.003  # a_2 = -0.016 (eps = 0.9) would be seen at 5 sigma


def _agreement(name, eps, dim, n, cpp, seed):
    """a_k of ``name`` and of ``fast`` (the same N) and sigma (sigma^2 the sum of both runs' batch-means
    variances), for the k whose one-run error the engine trusts at this size."""
    runs = [simulate(eps, dim, n, cpp, seed=seed + s, warmup_cpp=50, histogram=False, **_options(b))
            for b, s in ((name, 0), ("fast", 1))]
    ks = [k for k in range(2, 7) if reliable_single_run(k, n, cpp, runs[0].batches)]
    other, fast = (r.coefficients[ks] for r in runs)
    sigma = np.hypot(runs[0].coefficient_errors[ks], runs[1].coefficient_errors[ks])
    return ks, other, fast, sigma


def _assert_agree(ks, other, fast, sigma, expected_ks, teeth=5.0):
    assert ks == expected_ks
    assert np.all(np.abs(other - fast) < 3 * sigma), (other, fast, sigma)
    assert abs(fast[0]) > teeth * sigma[0]  # a_2 is resolved: the comparison has teeth


@pytest.mark.parametrize("eps", [0.2, 0.5, 0.9])
def test_agrees_with_fast(backend, eps):
    """d = 3, N = 4000, 1500 cpp: a_2 and a_3 within 3 sigma (a_4..a_6: test_agrees_with_fast_on_a2_to_a6)."""
    _assert_agree(*_agreement(backend, eps, 3, 4000, 1500, 800 + round(100 * eps)), [2, 3])


@pytest.mark.parametrize("eps, dim", [(1.0, 3), (1.0, 2), (0.2, 3)])
def test_agrees_with_fast_at_twenty_particles(backend, eps, dim):
    """N = 20, 40000 cpp: where the pair law shapes a_k most (a_2 = -2/(D + 2) on the elastic shell, and
    the collision rate sum |g_ij| weights the shell at O(1/N) too), where a batch's proposals conflict
    most (parallel: batches of 64 in deep rounds) and where new record speeds raise its majorant most
    often (about once in 20 collisions at eps = 1): a_2 and a_3 within 3 sigma."""
    _assert_agree(*_agreement(backend, eps, dim, 20, 40_000, 300 + 10 * dim + round(10 * eps)), [2, 3])


@pytest.mark.validate
@pytest.mark.parametrize("eps", [0.2, 0.5, 0.9])
def test_agrees_with_fast_on_a2_to_a6(backend, eps):
    """d = 3, N = 20000, 8000 cpp (N x cpp = 1.6e8, from which the engine trusts one run's error of
    a_4..a_6): a_2..a_6 within 3 sigma."""
    _assert_agree(*_agreement(backend, eps, 3, 20_000, 8000, 850 + round(100 * eps)), [2, 3, 4, 5, 6], teeth=10.0)


@pytest.mark.validate
@pytest.mark.parametrize("dim", [3, 2])
def test_one_collision_laws_with_more_trials(backend, dim):
    """The laws of one collision from 100000 trials (8x those of the default suite)."""
    _check_laws(*_trials(backend, dim, 0.6, trials=100_000, seed=900), dim, 0.6)
