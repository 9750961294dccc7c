"""The exactness suite of test_parallel_laws.py applied to the ``cuda`` backend in the CUDA simulator.

The simulator runs every GPU thread in Python (about 6 ms per accepted collision from the six-particle
state, batches of 2 proposals), so the suite here is the laws of one collision from fewer trials than
the CPU suite's 12000 (3000 in d = 3, 2000 in d = 2): the accepted pair ~ |g_ij| (chi^2), the scattering direction from
Theta(g.e) |g.e| (KS) and the lost energy (KS), each with the power to reject a wrong law at this
number of trials (|g|^0.5 for the pair and e uniform on the half sphere at p < 1e-6, eps off by 0.05
at p < 1e-4).  The whole-run
statistics (the elastic gas relaxing to the Maxwellian) are in tests/unit/test_cuda_backend.py; the
bits of whole runs equal those of ``parallel``, whose whole-run suite is test_parallel_laws.py.

NUMBA_ENABLE_CUDASIM=1 must be set before numba is imported: the trials run in one child process.  With
SONINE_CUDA_DEVICE=1 in the environment the child runs them on the machine's GPU instead, with the trial
counts of the CPU suite (``benchmarks/device_check.sh`` does so): the same laws, where fused multiply-adds
and the renormalisation on the device change the last bits.
"""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

import numba_cuda  # noqa: F401  (the test extra installs numba-cuda)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_parallel_laws import _chi2_sf, _loss_cdf

#: On a GPU (SONINE_CUDA_DEVICE=1) rather than in the simulator.
ON_DEVICE = os.environ.get("SONINE_CUDA_DEVICE") == "1"
TRIALS = {3: 12000, 2: 12000} if ON_DEVICE else {3: 3000, 2: 2000}

# the simulator runs every GPU thread as a Python thread: the two simulator files share one xdist worker
# (one after the other, rather than contending for the interpreter side by side)
pytestmark = pytest.mark.xdist_group("cuda-simulator")
EPS = 0.6

_CHILD = r'''
import json, sys
sys.path.insert(0, sys.argv[1])
import test_parallel_laws as suite
from sonine.dsmc.cuda import Cuda
suite._impl = lambda name: Cuda(batch=2)  # batches of 2: rounds and undone proposals, few simulated threads
out = {}
for dim, trials in json.loads(sys.argv[2]).items():
    counts, law, loss, rates = suite._trials("cuda", int(dim), float(sys.argv[3]), trials=trials, seed=1500)
    out[dim] = {"counts": counts.tolist(), "law": law.tolist(), "loss": loss.tolist(), "rates": rates.tolist()}
print(json.dumps(out))
'''


@pytest.fixture(scope="module")
def trials():
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_ENABLE_CUDASIM"}
    if not ON_DEVICE:
        env["NUMBA_ENABLE_CUDASIM"] = "1"
    done = subprocess.run([sys.executable, "-c", _CHILD, str(Path(__file__).resolve().parent),
                           json.dumps({str(d): n for d, n in TRIALS.items()}), str(EPS)],
                          env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    return {int(d): {k: np.array(v) for k, v in r.items()} for d, r in json.loads(done.stdout).items()}


@pytest.mark.parametrize("dim", [3, 2])
def test_the_pair_has_probability_proportional_to_the_relative_speed(trials, dim):
    counts, rates = trials[dim]["counts"], trials[dim]["rates"]
    assert counts.sum() == TRIALS[dim]
    assert _chi2_sf(counts, rates / rates.sum()) > 1e-3, (counts, rates / rates.sum() * counts.sum())
    assert _chi2_sf(counts, rates**0.5 / np.sum(rates**0.5)) < 1e-6  # power: |g|^0.5 is rejected


@pytest.mark.parametrize("dim", [3, 2])
def test_the_direction_has_the_law_of_the_normal_relative_speed(trials, dim):
    law = trials[dim]["law"]
    assert stats.kstest(law, stats.uniform(loc=-1, scale=2).cdf).pvalue > 1e-3
    if dim == 3:  # e uniform on the half sphere g.e > 0: cos(chi) = 1 - 2 u^2, u uniform
        uniform_e = lambda x: 1.0 - np.sqrt((1.0 - np.clip(x, -1.0, 1.0)) / 2.0)
    else:
        uniform_e = lambda x: 0.5 + np.arcsin(np.clip(x, -1.0, 1.0)) / math.pi
    assert stats.kstest(law, uniform_e).pvalue < 1e-6


@pytest.mark.parametrize("dim", [3, 2])
def test_the_lost_energy_has_its_exact_law(trials, dim):
    loss, rates = trials[dim]["loss"], trials[dim]["rates"]
    weights = rates / rates.sum()
    assert stats.kstest(loss, _loss_cdf(dim, EPS, rates, weights)).pvalue > 1e-3
    # power: eps off by 0.05 is rejected (at these trial counts p <= 3e-6 over five other seeds, on parallel)
    assert stats.kstest(loss, _loss_cdf(dim, EPS - 0.05, rates, weights)).pvalue < 1e-4
