"""Seeds and bit-identical results: any worker count, at once or interrupted and resumed (real engine)."""

import json

import numpy as np
import pytest

from sonine.dsmc import simulate
from sonine.sweep import SweepTaskError, open_store, run_sweep

EPS = "0.3,0.6,0.9"
REPLICAS = 3
TINY = dict(dim=3, particles=500, collisions_per_particle=20, seed=11, warmup_cpp=5)


def _sweep(path, workers, **kw):
    args = {**TINY, **kw}
    return run_sweep(EPS, args.pop("dim"), args.pop("particles"), args.pop("collisions_per_particle"),
                     REPLICAS, args.pop("seed"), path, workers=workers, quiet=True, **args)


def _texts(path):
    with open_store(path) as db:
        return db.result_texts()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The sweep in this process, one task after the other."""
    path = tmp_path_factory.mktemp("ref") / "ref.sqlite"
    summary = _sweep(path, workers=1)
    assert summary["tasks_run"] == 9 and summary["workers"] == 1
    return _texts(path)


def test_task_equals_a_plain_simulate_call_with_its_seed(reference, tmp_path):
    result = simulate(0.6, 3, 500, 20, seed=np.random.SeedSequence([11, 600_000, 2]), warmup_cpp=5)
    stored = json.loads(reference[(600_000, 2)])
    assert stored["coefficients"] == result.to_dict()["coefficients"]
    assert stored["histogram_counts"] == result.histogram_counts.tolist()


def test_two_local_processes_give_bit_identical_results(reference, tmp_path):
    path = tmp_path / "two.sqlite"
    summary = _sweep(path, workers=2)
    assert summary["workers"] == 2 and summary["tasks_run"] == 9
    assert _texts(path) == reference


class _FailAt:
    """A simulate that fails at one (eps, seed) after running the real engine for the others."""

    def __init__(self, eps, replica):
        self.eps, self.replica = eps, replica

    def __call__(self, **kw):
        if kw["restitution"] == self.eps and kw["seed"].entropy[2] == self.replica:
            raise RuntimeError("injected failure")
        return simulate(**kw)


def test_interrupted_then_resumed_equals_at_once(reference, tmp_path):
    path = tmp_path / "resumed.sqlite"
    with pytest.raises(SweepTaskError) as err:
        _sweep(path, workers=1, _simulate=_FailAt(0.9, 1))
    assert "eps=0.9 replica 1" in str(err.value) and "injected failure" in str(err.value)
    partial = _texts(path)
    assert len(partial) == 5  # replica-major order: all of replica 0, then 0.3 and 0.6 of replica 1
    assert all(reference[key] == text for key, text in partial.items())
    summary = _sweep(path, workers=2)
    assert summary["tasks_done_before"] == len(partial) and summary["tasks_run"] == 9 - len(partial)
    assert _texts(path) == reference
    with open_store(path) as db:
        status = [row[0] for row in db._db().execute("SELECT status FROM invocations ORDER BY id")]
    assert status == ["failed", "complete"]


def test_growing_the_grid_changes_no_finished_task(reference, tmp_path):
    path = tmp_path / "grown.sqlite"
    run_sweep("0.6", 3, 500, 20, 1, 11, path, workers=1, quiet=True, warmup_cpp=5)
    run_sweep("0.9,0.6", 3, 500, 20, 2, 11, path, workers=1, quiet=True, warmup_cpp=5)
    _sweep(path, workers=1)
    assert _texts(path) == reference


def test_an_injected_executor_gives_the_same_results(reference, tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    path = tmp_path / "threads.sqlite"
    with ThreadPoolExecutor(max_workers=2) as pool:
        summary = _sweep(path, workers=None, executor=pool)
        assert pool.submit(lambda: 1).result() == 1  # run_sweep leaves an injected executor open
    assert summary["tasks_run"] == 9 and summary["workers"] is None
    assert _texts(path) == reference


def test_public_names():
    import sonine

    assert sonine.run_sweep is run_sweep and sonine.open_store is open_store
