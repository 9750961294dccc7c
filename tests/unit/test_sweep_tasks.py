"""Task identity and seeds of a sweep: independent of list positions."""

import numpy as np
import pytest

from sonine._validate import ParameterError
from sonine.sweep.tasks import SweepParams, Task, eps_key, make_tasks, normalize_eps, root_seed, task_seed


def _params(**kw):
    base = dict(dim=3, particles=500, collisions_per_particle=20, seed=7)
    base.update(kw)
    return SweepParams(**base)


def test_eps_key_is_micro_units_and_absorbs_float_drift():
    assert eps_key(0.5) == 500_000
    assert eps_key(1.0) == 1_000_000
    assert eps_key("0.11") == 110_000
    drift = np.arange(0.1, 1.0, 0.01)  # 0.11000000000000001, ...
    assert [eps_key(x) for x in drift] == [100_000 + 10_000 * i for i in range(len(drift))]


@pytest.mark.parametrize("bad", [0.0, 1.5, float("nan"), 0.1234567, "x"])
def test_eps_key_refuses_out_of_range_and_off_grid(bad):
    with pytest.raises(ParameterError) as err:
        eps_key(bad)
    assert "\n" not in str(err.value) and "eps" in str(err.value)


def test_normalize_eps_sorts_and_refuses_repeats():
    assert normalize_eps("0.9,0.5") == [500_000, 900_000]
    assert normalize_eps([0.3]) == [300_000]
    assert normalize_eps(0.3) == [300_000]
    assert len(normalize_eps("0.1:1.0:0.01")) == 91
    with pytest.raises(ParameterError, match="more than once"):
        normalize_eps([0.5, 0.50000000001])
    with pytest.raises(ParameterError):
        normalize_eps([])


def test_task_seed_depends_on_eps_value_not_list_position():
    p = _params()
    short = {(t.eps_key, t.replica): t.seed_sequence().generate_state(4).tolist()
             for t in make_tasks(normalize_eps("0.5,0.9"), 2, p)}
    longer = {(t.eps_key, t.replica): t.seed_sequence().generate_state(4).tolist()
              for t in make_tasks(normalize_eps("0.1,0.5,0.7,0.9"), 3, p)}
    for key, state in short.items():
        assert longer[key] == state
    states = [tuple(s) for s in longer.values()]
    assert len(set(states)) == len(states)  # all streams distinct
    assert task_seed(7, 500_000, 1).entropy == [7, 500_000, 1]


def test_different_root_seeds_give_different_streams():
    a = Task(500_000, 0, _params(seed=1)).seed_sequence().generate_state(2)
    b = Task(500_000, 0, _params(seed=2)).seed_sequence().generate_state(2)
    assert not np.array_equal(a, b)


def test_make_tasks_is_replica_major_and_skips_done():
    p = _params()
    tasks = make_tasks([500_000, 900_000], 2, p, done={(900_000, 0)})
    assert [(t.eps_key, t.replica) for t in tasks] == [(500_000, 0), (500_000, 1), (900_000, 1)]
    tasks = make_tasks([500_000, 900_000], 2, p)
    assert [(t.eps_key, t.replica) for t in tasks] == [(500_000, 0), (900_000, 0), (500_000, 1), (900_000, 1)]


def test_root_seed_accepts_int_seedsequence_generator():
    assert root_seed(5) == 5
    assert root_seed(np.random.SeedSequence(12345)) == 12345
    g1, g2 = np.random.default_rng(3), np.random.default_rng(3)
    assert root_seed(g1) == root_seed(g2)
    for bad in (-1, 1.5, "a", True, np.random.SeedSequence(1).spawn(1)[0]):
        with pytest.raises(ParameterError):
            root_seed(bad)


def test_params_validate_and_round_trip():
    p = _params(warmup_cpp=5)
    assert SweepParams.from_dict(p.to_dict()) == p
    assert p.to_dict() == {"dim": 3, "particles": 500, "collisions_per_particle": 20.0, "seed": 7,
                           "warmup_cpp": 5.0, "sample_interval_cpp": 1.0, "backend": "fast"}
    for bad in (dict(dim=4), dict(particles=1), dict(collisions_per_particle=0), dict(warmup_cpp=-1),
                dict(sample_interval_cpp=2), dict(backend="gpu"), dict(seed=-3)):
        with pytest.raises(ParameterError):
            _params(**bad)
    with pytest.raises(ParameterError, match="sampling interval"):
        _params(collisions_per_particle=0.001).check_engine_limits()
    with pytest.raises(ParameterError, match="particles"):
        _params(particles=10**15).check_engine_limits()
