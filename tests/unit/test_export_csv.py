"""The CSV writer behind `sonine export --csv`, results.csv and paper_power.csv."""

import csv

import numpy as np

from sonine.sweep.export import write_csv


def test_numpy_scalars_are_written_as_plain_numbers(tmp_path):
    path = tmp_path / "t.csv"
    write_csv([{"eps": np.float64(0.5), "n": np.int64(3), "ok": np.bool_(True), "x": float("nan"), "y": None}],
              path)
    with open(path) as fh:
        row = next(csv.DictReader(fh))
    assert row == {"eps": "0.5", "n": "3", "ok": "true", "x": "", "y": ""}
    assert float(row["eps"]) == 0.5
