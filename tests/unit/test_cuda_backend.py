"""The cuda backend in the CUDA simulator: the bits of the parallel backend (d = 2 and 3, forced raises of the
majorant, any split of the run over calls, sampling, a model's own rule), relaxation to the Maxwellian, and the
one-line errors without numba-cuda or without a GPU.

The simulator is chosen by NUMBA_ENABLE_CUDASIM=1 before numba is imported, so the simulated runs take place in
one child process (:data:`_CHILD`), which runs each case on both backends and prints what the tests compare."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import sonine
from sonine.cli import main
from sonine.dsmc import cuda as cuda_backend
from sonine.dsmc.backends import BACKENDS
from sonine.dsmc.cuda import NO_GPU, NO_NUMBA_CUDA, Cuda
from sonine.dsmc.engine import final_velocities

import numba_cuda  # noqa: E402,F401  (the test extra installs numba-cuda; without it these tests fail, never skip)

# the simulator runs every GPU thread as a Python thread: the two simulator files share one xdist worker
# (one after the other, rather than contending for the interpreter side by side)
pytestmark = pytest.mark.xdist_group("cuda-simulator")

# Each case: the run on the parallel and the cuda backend from the same start, in the child; "calls" splits the
# cuda run's intervals over that many calls of advance.
_CASES = {
    "d3": dict(n=128, d=3, steps=[64, 64], calls=1),
    "d2": dict(n=128, d=2, steps=[64, 64], calls=1),
    "split": dict(n=96, d=3, steps=[48, 20, 28], calls=3),
    "raises": dict(n=16, d=3, steps=[8] * 8, calls=2, fast=2, batch=64, margin=0.0),
    "rule": dict(n=64, d=3, steps=[32], calls=1, renamed=True),
}
# The renormalisation and snapshots on the device (a GPU's default): the sums in another order than the host's
# (a tree of 32 particles a leaf and 256 sums a node: N = 600 has 19 leaves, then one node)
_DEVICE_CLOSE = {
    "device-d3": dict(n=600, d=3, steps=[100, 100, 100], calls=2, close="device"),
    "device-d2": dict(n=600, d=2, steps=[100, 100], calls=1, close="device"),
}

_CHILD = r'''
import hashlib, json, math, sys
from typing import ClassVar
import numba, numpy as np
import sonine
from sonine.dsmc import kernels
from sonine.dsmc.backends import kernels_for
from sonine.dsmc.cuda import Cuda
from sonine.dsmc.parallel import Parallel
from sonine.dsmc.rules import smooth_along
from sonine.dsmc.state import maxwellian_state
from sonine.models import Smooth

@numba.njit(inline="always")
def _renamed_along(v, i, j, e, ge, params):
    return smooth_along(v, i, j, e, 0.5 * ge, params)

class Renamed(Smooth):
    # a rule of its own (the smooth one with half the kick): the kernels compiled, and retargeted, against
    # it; a backend that fell back on the built-in rule would give other bits
    name: ClassVar[str] = "half-kick-smooth"
    along: ClassVar = _renamed_along

def start(c):
    s = maxwellian_state(np.random.SeedSequence(7), c["n"], c["d"])
    if c.get("fast"):
        s.v[:c["fast"]] *= 10.0
        _, s.aux[kernels.AUX_VMAX2] = kernels.renormalise(s.v, 1.0)
    return s

def run(backend, c, calls):
    model = Renamed(0.5) if c.get("renamed") else Smooth(0.5)
    s = start(c)
    backend.prepare(s)
    steps = np.array(c["steps"], dtype=np.int64)
    moments = np.zeros((steps.size, 11))
    hist = np.zeros((steps.size, 40), dtype=np.int64)
    done = 0
    for part in np.array_split(np.arange(steps.size), calls):
        backend.advance(kernels_for(model), s, model.params(), steps[part], moments[part], hist,
                        np.arange(done, done + part.size))
        done += part.size
    return dict(v=hashlib.sha256(s.v.tobytes()).hexdigest(), values=s.v.tolist(), istate=s.istate.tolist(),
                counts=s.counts.tolist(),
                aux=s.aux.tolist(), moments=moments.tolist(), hist=hist.tolist())

def relax(d, seed, n, cpp):
    # all speeds equal (<v^4>/<v^2>^2 = 1), then eps = 1: the moments after each cpp
    s = maxwellian_state(np.random.SeedSequence(seed), n, d)
    s.v *= math.sqrt(d) / np.linalg.norm(s.v, axis=1)[:, None]
    _, s.aux[kernels.AUX_VMAX2] = kernels.renormalise(s.v, 1.0)
    b = Cuda()
    b.prepare(s)
    moments = np.zeros((cpp, 11))
    b.advance(kernels_for(Smooth(1.0)), s, Smooth(1.0).params(), np.full(cpp, n // 2), moments,
              np.zeros((1, 0), dtype=np.int64), np.zeros(cpp, dtype=np.int64))
    return (moments[:, 2] / moments[:, 1] ** 2).tolist()

job = json.loads(sys.argv[1])
out = {}
for name, c in job["cases"].items():
    kw = {k: c[k] for k in ("batch", "margin") if k in c}
    out[name] = dict(parallel=run(Parallel(**kw), c, 1), cuda=run(Cuda(close=c.get("close"), **kw), c, c["calls"]))
runs = [sonine.simulate(0.5, 3, 64, 3, seed=9, backend=b, warmup_cpp=1) for b in ("parallel", "cuda")]
out["simulate"] = [dict(backend=r.backend, batch_moments=r.batch_moments.tolist(), hist=r.histogram_counts.tolist(),
                        accepted=r.accepted_collisions) for r in runs]
out["relax"] = [relax(3, seed, 64, 8) for seed in job["relax"]]
print(json.dumps(out))
'''


def _simulated(cases, relax):
    env = {**os.environ, "NUMBA_ENABLE_CUDASIM": "1"}
    job = json.dumps({"cases": cases, "relax": list(relax)})
    done = subprocess.run([sys.executable, "-c", _CHILD, job], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.splitlines()[-1])


@pytest.fixture(scope="module")
def simulated():
    return _simulated({**_CASES, **_DEVICE_CLOSE}, relax=(1, 2))


@pytest.mark.parametrize("case", sorted(_CASES))
def test_the_bits_of_the_parallel_backend_in_the_simulator(simulated, case):
    par, gpu = simulated[case]["parallel"], simulated[case]["cuda"]
    assert gpu["v"] == par["v"]
    assert gpu["aux"] == par["aux"] and gpu["counts"] == par["counts"]
    assert gpu["moments"] == par["moments"] and gpu["hist"] == par["hist"]
    # the counter, the raises, the batches; the rounds and the undone proposals are each scheduler's own
    for slot in (0, 1, 2):
        assert gpu["istate"][slot] == par["istate"][slot], slot
    assert par["counts"][0] == sum(_CASES[case]["steps"]) and par["counts"][2] == 0


@pytest.mark.parametrize("case", sorted(_DEVICE_CLOSE))
def test_the_renormalisation_on_the_device_agrees_with_the_hosts_to_rounding(simulated, case):
    par, gpu = simulated[case]["parallel"], simulated[case]["cuda"]
    # the same chain (every acceptance decided alike: the same counts and counters), the state renormalised by
    # sums in another order: the velocities within a few ulps of the host's, not the same bits
    assert gpu["counts"] == par["counts"] and gpu["istate"][:3] == par["istate"][:3]
    assert gpu["v"] != par["v"]
    np.testing.assert_allclose(gpu["values"], par["values"], rtol=0, atol=1e-13)
    np.testing.assert_allclose(gpu["moments"], par["moments"], rtol=1e-12)
    assert gpu["hist"] == par["hist"]
    np.testing.assert_allclose(gpu["aux"], par["aux"], rtol=1e-13)


def test_forced_raises_are_cut_and_undone_as_in_parallel(simulated):
    gpu = simulated["raises"]["cuda"]
    assert gpu["istate"][1] > 0 and gpu["istate"][4] > 0  # the case has teeth: raises, and proposals undone


def test_simulate_with_the_cuda_backend_gives_the_bits_of_parallel(simulated):
    par, gpu = simulated["simulate"]
    assert (par["backend"], gpu["backend"]) == ("parallel", "cuda")
    assert gpu["batch_moments"] == par["batch_moments"] and gpu["hist"] == par["hist"]
    assert gpu["accepted"] == par["accepted"]


def test_an_elastic_gas_relaxes_towards_the_maxwellian(simulated):
    # d = 3, N = 64, eps = 1, all speeds equal at the start: <v^4>/<v^2>^2 = 1 there, 5/3 (63/64) for the
    # Maxwellian at this N.  Its mean over cpp 5..8 of two replicas: 1.60 with sd 0.069 (400 replicas of the
    # parallel backend, the same chain), 8.7 sd above the start
    ratios = np.array([r[4:] for r in simulated["relax"]])
    assert abs(ratios.mean() - 1.60) < 4 * 0.069, ratios


def test_registered_and_checked():
    assert isinstance(BACKENDS["cuda"], Cuda) and BACKENDS["cuda"].name == "cuda"
    with pytest.raises(ValueError):
        Cuda(batch=0)
    with pytest.raises(ValueError):
        Cuda(margin=1.5)
    with pytest.raises(ValueError, match="close must be one of host, device"):
        Cuda(close="gpu")


def test_without_numba_cuda_one_line_naming_the_extra(monkeypatch, capsys):
    monkeypatch.setattr(cuda_backend, "_numba_cuda_installed", lambda: False)
    with pytest.raises(sonine.ParameterError, match=r"pip install 'sonine\[gpu\]'"):
        sonine.simulate(0.5, 3, 100, 1, backend="cuda")
    assert main(["run", "--backend", "cuda", "--particles", "100", "--collisions", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err == f"sonine: error: {NO_NUMBA_CUDA}\n"


def test_without_a_gpu_one_line(monkeypatch, capsys):
    monkeypatch.setattr(cuda_backend, "_gpu_found", lambda: False)
    with pytest.raises(sonine.ParameterError, match="needs an NVIDIA GPU"):
        final_velocities(1.0, 3, 100, 1.0, backend="cuda")
    assert main(["run", "--backend", "cuda", "--particles", "100", "--collisions", "1", "--quiet"]) == 2
    assert capsys.readouterr().err == f"sonine: error: {NO_GPU}\n"


def test_the_cli_without_a_visible_gpu_exits_2():
    # the real check, no monkeypatching: no device visible (and no simulator) in the child
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_ENABLE_CUDASIM"}
    env["CUDA_VISIBLE_DEVICES"] = ""
    args = ["run", "--backend", "cuda", "--particles", "100", "--collisions", "1", "--quiet"]
    done = subprocess.run([sys.executable, "-c", f"import sys; from sonine.cli import main; sys.exit(main({args!r}))"],
                          env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [f"sonine: error: {NO_GPU}"]


def test_a_later_rounds_reservation_keys_are_below_every_earlier_key():
    # the slots are never reset: a stale key must match no pending proposal, for every batch the backend takes
    from sonine.dsmc import kernels_cuda
    from sonine.dsmc import kernels_parallel as kp
    for r in (1, 2, 1000, 2**37, 2**38 - 2):
        later, earlier = kernels_cuda.reservation_base(r + 1), kernels_cuda.reservation_base(r)
        assert 0 < later and later + kp.MAX_BATCH < earlier < np.iinfo(np.int64).max


def _cut_by_definition(post, raising, need):
    # close_batch's walk: after the first accepted proposal that raises or that is the need-th accepted
    got = 0
    for b in range(post.shape[0]):
        if post[b] >= 0.0:
            got += 1
            if raising[b] or got == need:
                return b, got, bool(raising[b])
    return post.shape[0] - 1, got, False


def test_the_devices_scan_for_the_cut_is_close_batchs():
    # _find_cut (plain Python here, as in the simulator) with small chunks, so that its skips over ranges and
    # chunks are exercised: random acceptances and raises, need before, at and past the batch's accepted total
    import types

    from sonine.dsmc import kernels_cuda
    rng = np.random.default_rng(5)
    for _ in range(3000):
        chunk = int(rng.choice([1, 2, 3, 8]))
        scope = {**kernels_cuda._find_cut.__globals__, "CHUNK": chunk}
        find_cut = types.FunctionType(kernels_cuda._find_cut.__code__, scope, "_find_cut")
        batch = int(rng.integers(1, 100))
        accepted = rng.random(batch) < rng.choice([0.0, 0.1, 0.5, 1.0])
        post = np.where(accepted, rng.random(batch), -1.0)
        raising = accepted & (rng.random(batch) < rng.choice([0.0, 0.05, 0.5]))
        first = int(np.flatnonzero(raising)[0]) if raising.any() else batch
        need = int(rng.choice([1, max(1, accepted.sum()), accepted.sum() + 1, rng.integers(1, batch + 2)]))
        chunks = np.array([accepted[c * chunk:(c + 1) * chunk].sum() for c in range(-(-batch // chunk))])
        parts = int(rng.choice([1, 2, 5, kernels_cuda.THREADS]))
        partials = np.array([kernels_cuda._partial(chunks, p, parts) for p in range(parts)])
        tally = np.zeros(kernels_cuda.N_TALLY, np.int64)
        find_cut(post, chunks, partials, parts, first, need, tally)
        cut, got = int(tally[kernels_cuda._CUT]), int(tally[kernels_cuda._GOT])
        assert (cut, got, cut == first) == _cut_by_definition(post, raising, need)


def test_a_binding_that_the_function_does_not_use_is_an_error():
    # a rule bound on a function that no longer calls it would be dropped without a word
    from sonine.dsmc import kernels_cuda
    from sonine.dsmc import kernels_parallel as kp
    from sonine.dsmc.rules import smooth_along
    with pytest.raises(ValueError, match="refers to no global named along"):
        kernels_cuda.device_function(kp._process, lambda f: f, {}, along=smooth_along)


def test_the_warning_for_a_small_grid_is_silenced_and_a_host_copy_warning_is_not():
    # on a GPU numba-cuda warns at every launch of fewer than 128 blocks (a small batch, the close's last levels);
    # the simulator never does, so the filter is tested on the warnings themselves
    import warnings

    from numba.cuda.core.errors import NumbaPerformanceWarning  # numba-cuda's own class (not numba's)

    from sonine.dsmc.kernels_cuda import quiet_small_grids
    with pytest.warns(NumbaPerformanceWarning) as seen:
        with quiet_small_grids():
            warnings.warn(NumbaPerformanceWarning("Grid size 1 will likely result in GPU under-utilization due to "
                                                  "low occupancy."))
            warnings.warn(NumbaPerformanceWarning("Host array used in CUDA kernel will incur copy overhead to/from "
                                                  "device."))
    # (Numba may wrap a message in a terminal highlight)
    assert len(seen) == 1 and "Host array used in CUDA kernel" in str(seen[0].message)
    with pytest.warns(NumbaPerformanceWarning, match="Grid size"):  # outside it, the warning stands
        warnings.warn(NumbaPerformanceWarning("Grid size 1 will likely result in GPU under-utilization."))


def test_a_simulated_blocks_threads_that_reach_a_shared_array_at_once_get_one_array(monkeypatch):
    # numba-cuda's simulator looks a shared array's call site up and, on a miss, stores a new one: two threads that
    # missed at once kept an array each (a block reduction then read garbage).  Here the allocation is made slow,
    # so that every thread reaches the call while the first is still allocating: all must get the first's array.
    import threading
    import time
    import types

    from numba.cuda.simulator import kernelapi

    from sonine.dsmc import kernels_cuda
    kernels_cuda._simulator_shared_once()

    def slow_empty(shape, dtype):
        time.sleep(0.05)  # the other threads run meanwhile
        return np.empty(shape, dtype)

    monkeypatch.setattr(kernels_cuda, "np", types.SimpleNamespace(empty=slow_empty))
    shared = kernelapi.FakeCUDAShared(0)
    got = [None] * 4
    start = threading.Barrier(4)

    def thread(t):
        start.wait()
        got[t] = shared.array(8, np.int64)  # one call site for every thread

    threads = [threading.Thread(target=thread, args=(t,)) for t in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    assert all(a is got[0] for a in got) and got[0].shape == (8,)
    assert shared.array(8, np.int64) is not got[0]  # another call site, another array
