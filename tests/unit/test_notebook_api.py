"""The notebook API: sonine.load (the store as a DataFrame) and the readable results."""

import csv
import math

import numpy as np
import pandas as pd
import pytest

import sonine
from sonine.sweep import StoreError
from sonine.sweep.export import write_csv
from sonine.theory import solve_hierarchy


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    path = tmp_path_factory.mktemp("load") / "tiny.sqlite"
    sonine.run_sweep([0.5, 0.8], 3, 200, 20, 3, 7, path, workers=1, warmup_cpp=10, quiet=True)
    return path


def test_load_is_the_exported_table(store, tmp_path):
    table = sonine.load(store)
    assert isinstance(table, pd.DataFrame)
    csv_path = tmp_path / "results.csv"
    with sonine.open_store(store) as db:
        rows = db.aggregate()
    write_csv(rows, csv_path)
    with open(csv_path, newline="") as fh:
        header, *lines = list(csv.reader(fh))
    assert list(table.columns) == header  # the columns of `sonine export --csv`, in order
    assert len(table) == len(lines) == 2 and list(table["eps"]) == [0.5, 0.8]
    for name in ("a2", "a2_err", "chi2_p_a3", "tau_a2", "accepted_collisions"):
        np.testing.assert_array_equal(table[name].to_numpy(dtype=float), [float(r[name]) for r in rows])
    assert list(table["replicas"]) == [3, 3]


def test_load_tasks_has_one_row_per_task(store):
    tasks = sonine.load(store, tasks=True)
    assert len(tasks) == 6
    assert list(zip(tasks["eps"], tasks["replica"])) == [(0.5, 0), (0.5, 1), (0.5, 2), (0.8, 0), (0.8, 1), (0.8, 2)]
    table = sonine.load(store)
    # the aggregated a2 is the mean of the tasks' a2
    np.testing.assert_allclose(table["a2"], tasks.groupby("eps")["a2"].mean().to_numpy(), rtol=0, atol=1e-15)
    assert {"a2_err", "tau_a2", "moment_c4", "seed", "version", "wall_seconds"} <= set(tasks.columns)
    assert "histogram_counts" not in tasks.columns


def test_load_refuses_what_is_not_a_store(tmp_path):
    with pytest.raises(StoreError, match="does not exist"):
        sonine.load(tmp_path / "missing.sqlite")
    junk = tmp_path / "junk.sqlite"
    junk.write_text("not a database")
    with pytest.raises(StoreError):
        sonine.load(junk)


def test_simulation_result_repr_and_to_dict():
    result = sonine.simulate(restitution=0.7, dim=2, particles=100, collisions_per_particle=20, seed=3,
                             warmup_cpp=5)
    text = repr(result)
    assert text.startswith("SimulationResult(eps = 0.7, d = 2, N = 100, 20 cpp after 5 cpp warm-up, seed = 3")
    assert f"a2 = {result.coefficients[2]:+.5f} ± {result.coefficient_errors[2]:.5f}" in text
    assert "a6 = " in text and len(text) < 400  # readable: no arrays dumped
    data = result.to_dict()
    assert data["restitution"] == 0.7 and data["coefficients"][2] == result.coefficients[2]


def test_hierarchy_solution_repr_and_to_dict():
    sol = solve_hierarchy([0.9, 0.5, 0.2], 3, 10)
    assert not sol.valid.all()
    assert repr(sol) == (f"HierarchySolution(order k0 = 10, d = 3, 3 eps in [0.2, 0.9], {int(sol.valid.sum())} valid, "
                         f"branch ends at eps = {sol.eps_break:g} ({sol.reason}))")
    data = sol.to_dict()
    assert data["order"] == 10 and data["eps"] == [0.9, 0.5, 0.2]
    assert data["a2"][0] == sol.coefficient(2)[0]
    assert data["a2"][2] is None and data["valid"][2] is False  # invalid entries are None, not NaN
    assert set(data) >= {f"a{k}" for k in range(2, 11)}
    ok = solve_hierarchy([0.9], 3, 4)
    assert repr(ok) == "HierarchySolution(order k0 = 4, d = 3, 1 eps in [0.9, 0.9], all valid)"
    assert not any(isinstance(x, float) and math.isnan(x) for x in ok.to_dict()["residual"])
