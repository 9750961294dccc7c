"""Sweeps, store, export and report with the driven states; an old (0.1.0) hcs store is unchanged."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from sonine.cli import main
from sonine.sweep import open_store, run_sweep
from sonine.sweep.tasks import SweepParams, Task

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
# the sweep that wrote hcs_store_v010.sqlite (tests/fixtures/README.md)
OLD = dict(eps="0.5,0.8", dim=3, particles=300, collisions_per_particle=20, seed=7, warmup_cpp=5)


@pytest.fixture
def old_store(tmp_path):
    path = tmp_path / "old.sqlite"
    shutil.copy(FIXTURES / "hcs_store_v010.sqlite", path)
    return path


def test_hcs_seeds_and_params_are_those_of_010():
    p = SweepParams(dim=3, particles=300, collisions_per_particle=20, seed=7, warmup_cpp=5.0)
    assert Task(500000, 1, p).seed_entropy == [7, 500000, 1]
    assert p.to_dict() == {"dim": 3, "particles": 300, "collisions_per_particle": 20.0, "seed": 7,
                           "warmup_cpp": 5.0, "sample_interval_cpp": 1.0, "backend": "fast"}
    wn = SweepParams(dim=3, particles=300, collisions_per_particle=20, seed=7, state="white-noise")
    fp = SweepParams(dim=3, particles=300, collisions_per_particle=20, seed=7, state="fokker-planck", friction=0.5)
    fp0 = SweepParams(dim=3, particles=300, collisions_per_particle=20, seed=7, state="fokker-planck", friction=0.0)
    seeds = {tuple(Task(500000, 1, q).seed_entropy) for q in (p, wn, fp, fp0)}
    assert len(seeds) == 4  # state and friction are part of a task's seed
    assert SweepParams.from_dict(fp.to_dict()) == fp and fp.to_dict()["friction"] == 0.5


def test_old_store_opens_exports_and_reports_unchanged(old_store, tmp_path, capsys):
    with open_store(old_store) as db:
        assert db.sweep_params.state == "hcs" and "state" not in db.params
    code = main(["export", "--store", str(old_store), "--json"])
    out, _ = capsys.readouterr()
    assert code == 0
    rows = json.loads(out)
    expected = json.loads((FIXTURES / "hcs_store_v010_export.json").read_text())
    # every 0.1.0 column keeps its value and no state column appears (the error marks are new columns)
    assert [{k: r[k] for k in e} for r, e in zip(rows, expected)] == expected
    assert not any("state" in r or "friction" in r for r in rows)
    code = main(["report", "--store", str(old_store), "--out", str(tmp_path / "rep")])
    capsys.readouterr()
    assert code == 0
    import csv

    for name in ("results.csv", "tail.csv"):
        stem, ext = name.split(".")
        with open(tmp_path / "rep" / name) as fh_new, open(FIXTURES / f"hcs_store_v010_{stem}.{ext}") as fh_old:
            new, old = list(csv.DictReader(fh_new)), list(csv.DictReader(fh_old))
        assert [{k: r[k] for k in o} for r, o in zip(new, old)] == old, name
    assert "the driven state" not in (tmp_path / "rep" / "summary.md").read_text()


def test_old_store_resumes_bit_for_bit(old_store):
    reference = json.loads((FIXTURES / "hcs_reference_v010.json").read_text())["store_full_result_sha256"]
    with open_store(old_store) as db:
        before = db.result_texts()
    summary = run_sweep(OLD["eps"], OLD["dim"], OLD["particles"], OLD["collisions_per_particle"], 3, OLD["seed"],
                        old_store, workers=1, warmup_cpp=OLD["warmup_cpp"], quiet=True)
    assert summary["tasks_run"] == 2 and summary["tasks_done_before"] == 4
    with open_store(old_store) as db:
        after = db.result_texts()
        digests = {f"{r['eps_key']}/{r['replica']}": r["result_sha256"] for r in db.rows()}
    assert {k: after[k] for k in before} == before
    assert digests == reference  # the new replica-2 rows are those 0.1.0 wrote


def test_driven_sweep_store_export_and_report(tmp_path, capsys, old_store):
    store = tmp_path / "wn.sqlite"
    args = ["sweep", "--state", "white-noise", "--eps", "0.5,0.8", "--particles", "1000", "--collisions", "40",
            "--warmup", "5", "--replicas", "2", "--store", str(store), "--workers", "1", "--quiet", "--json"]
    assert main(args) == 0
    capsys.readouterr()
    with open_store(store) as db:
        params = db.params
        rows = list(db.rows())
    assert params["state"] == "white-noise" and params["friction"] is None
    assert all(r["seed"] == [1, r["eps_key"], r["replica"], 1, 0] for r in rows)
    assert all(json.loads(json.dumps(r["state"])) == "white-noise" for r in rows)
    # an hcs sweep into the white-noise store is refused, naming the state
    code = main(["sweep", "--eps", "0.5", "--particles", "1000", "--collisions", "40", "--warmup", "5",
                 "--store", str(store), "--workers", "1", "--quiet"])
    _, err = capsys.readouterr()
    assert code == 2 and "state" in err and len(err.strip().splitlines()) == 1
    assert main(["export", "--store", str(store), "--json"]) == 0
    table = json.loads(capsys.readouterr()[0])
    assert [r["state"] for r in table] == ["white-noise"] * 2
    out = tmp_path / "rep"
    assert main(["report", "--store", str(store), "--out", str(out), "--json"]) == 0
    rep = json.loads(capsys.readouterr()[0])
    assert rep["summary"]["state"] == "white-noise"
    names = {Path(p).name for p in rep["files"]}
    assert {"fig1_a2.png", "fig2_a3.png", "fig6_tail.png", "summary.md", "results.csv"} <= names
    text = (out / "summary.md").read_text()
    assert "white-noise" in text and "cooling state" in text and "c^1.5" in text
    fits = rep["summary"]["tail_fits"]
    assert fits and all(np.isfinite(f["slope"]) and f["slope"] < 0 for f in fits)
    assert "## Against the cooling state's DSMC at the same eps\n\nNot available: a store holds one state" in text
    # the exact steady state of this state (at the coarse $SONINE_EXACT of conftest.py), and the cooling state's
    assert "## Against the exact steady state (sonine solve)" in text
    from sonine.report.exact import ExactSettings
    from sonine.cache import solve_cached

    settings = ExactSettings.from_environment()
    (wn,) = solve_cached([0.5], 3, resolution=settings.resolution, tolerance=settings.tolerance, state="white-noise")
    (hcs,) = solve_cached([0.5], 3, resolution=settings.resolution, tolerance=settings.tolerance)
    at05 = next(t for t in rep["summary"]["driven"] if t["eps"] == 0.5)
    assert at05["exact_a2"] == wn.a(2) and at05["exact_hcs_a2"] == hcs.a(2) != wn.a(2)
    assert f"| 0.5 | {wn.a(2):+.6f} | " in text
    # the tail fit done on the exact solution too, at the same bins and weights (0.5 is a solved eps)
    tail05 = next(t for t in fits if t["eps"] == 0.5)
    assert np.isfinite(tail05["exact_window_slope"]) and tail05["exact_window_slope"] < 0
    assert "| exact, same window |" in text
    # 0.8 is between the solved eps (step 0.25 here): marked, with the spline's error
    assert "| 0.8 * | " in text and "between the solved eps: a cubic spline" in text
    # against the cooling state's DSMC: the 0.1.0 hcs store has the same eps and d
    assert main(["report", "--store", str(store), "--out", str(tmp_path / "rep2"), "--cooling-store",
                 str(old_store)]) == 0
    capsys.readouterr()
    text2 = (tmp_path / "rep2" / "summary.md").read_text()
    with open_store(old_store) as db:
        cooling = {float(r["eps"]): r for r in db.aggregate()}
    for eps in (0.5, 0.8):
        assert f"| {eps:g} | " in text2.split("## Against the cooling state's DSMC")[1]
        assert f"{cooling[eps]['a2']:+.5f} +- {cooling[eps]['a2_err']:.5f}" in text2
    for bad, fragment in (([str(tmp_path / "rep3"), "--cooling-store", str(store)], "must be a cooling-state"),
                          ([str(tmp_path / "rep4"), "--cooling-store", str(tmp_path / "none.sqlite")], "")):
        code = main(["report", "--store", str(store), "--out", *bad])
        _, err = capsys.readouterr()
        assert code == 2 and fragment in err and len(err.strip().splitlines()) == 1
        assert not (tmp_path / bad[0]).exists()
    code = main(["report", "--store", str(old_store), "--out", str(tmp_path / "rep5"), "--cooling-store",
                 str(old_store)])
    _, err = capsys.readouterr()
    assert code == 2 and "applies only to a driven store" in err and not (tmp_path / "rep5").exists()
    # resume: the same command runs nothing new and changes no row
    before = open_store(store).result_texts()
    assert main(args) == 0
    capsys.readouterr()
    assert open_store(store).result_texts() == before


@pytest.mark.parametrize("extra, fragment", [
    (["--state", "nope"], "state must be one of"),
    (["--state", "white-noise", "--friction", "0.1"], "friction applies only"),
    (["--state", "fokker-planck", "--friction", "-1"], "friction must be a finite number >= 0"),
])
def test_bad_sweep_state_writes_nothing(tmp_path, capsys, extra, fragment):
    store = tmp_path / "s.sqlite"
    code = main(["sweep", "--eps", "0.5", "--particles", "100", "--collisions", "5", "--store", str(store),
                 "--quiet", *extra])
    _, err = capsys.readouterr()
    assert code == 2 and fragment in err and len(err.strip().splitlines()) == 1
    assert not store.exists() and not list(tmp_path.iterdir())


def test_a_driven_store_of_the_earlier_noise_stream_is_refused_on_resume(tmp_path, capsys):
    """A driven store written before its noise stream was recorded (no ``noise_stream`` key) could
    only be continued with numbers drawn in another order: resuming it is one line, exit 2, no change."""
    import sqlite3

    args = ["sweep", "--eps", "0.8", "--particles", "200", "--collisions", "10", "--warmup", "2",
            "--state", "white-noise", "--seed", "5", "--workers", "1", "--quiet"]
    store = tmp_path / "wn.sqlite"
    assert main([*args, "--store", str(store)]) == 0
    capsys.readouterr()
    with open_store(store) as db:
        assert db.params["noise_stream"] == 2 and db.sweep_params.noise_stream == 2
    conn = sqlite3.connect(store)  # make it look like a store of the earlier kernel
    params = json.loads(conn.execute("SELECT value FROM meta WHERE key = 'params'").fetchone()[0])
    del params["noise_stream"]
    conn.execute("UPDATE meta SET value = ? WHERE key = 'params'", (json.dumps(params),))
    conn.commit()
    conn.close()
    before = store.read_bytes()
    code = main([*args, "--store", str(store), "--replicas", "2"])
    _, err = capsys.readouterr()
    assert code == 2 and len(err.strip().splitlines()) == 1 and "earlier noise kernel" in err
    assert store.read_bytes() == before
    with open_store(store) as db:  # it still reads (and reports) as what it is
        assert db.sweep_params.noise_stream == 1


def _as_buckets_store(path):
    """Make a copy of a small store look as if its tasks ran the retired buckets backend."""
    import sqlite3

    conn = sqlite3.connect(path)
    params = json.loads(conn.execute("SELECT value FROM meta WHERE key = 'params'").fetchone()[0])
    params["backend"] = "buckets"
    conn.execute("UPDATE meta SET value = ? WHERE key = 'params'", (json.dumps(params),))
    conn.execute("UPDATE tasks SET backend = 'buckets'")
    conn.commit()
    conn.close()


def test_a_store_of_the_retired_buckets_backend_reads_but_does_not_resume(old_store, capsys):
    """Its tasks cannot be continued by the backends this version runs: resuming is one line, exit 2,
    naming the last release that resumes it, and nothing is written; it still opens and exports."""
    import sonine
    from sonine.sweep import StoreRetiredError
    from sonine.sweep.tasks import RETIRED_BACKENDS

    _as_buckets_store(old_store)
    with open_store(old_store) as db:
        assert db.params["backend"] == db.sweep_params.backend == "buckets"
        assert db.result_schema == 1 and len(db) == 4
    assert main(["export", "--store", str(old_store), "--json"]) == 0
    rows = json.loads(capsys.readouterr()[0])
    expected = json.loads((FIXTURES / "hcs_store_v010_export.json").read_text())
    assert [{k: r[k] for k in e} for r, e in zip(rows, expected)] == expected
    assert RETIRED_BACKENDS["buckets"] == sonine.__version__ == "0.1.0"
    before = {p.name: p.read_bytes() for p in old_store.parent.iterdir()}
    resume = ["sweep", "--eps", OLD["eps"], "--particles", "300", "--collisions", "20", "--warmup", "5",
              "--replicas", "3", "--seed", "7", "--store", str(old_store), "--workers", "1", "--quiet"]
    for extra in ([], ["--backend", "fast"]):
        code = main([*resume, *extra])
        _, err = capsys.readouterr()
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1, err
        assert "buckets backend" in lines[0] and "sonine 0.1.0 is the last release that can resume it" in lines[0]
    with pytest.raises(StoreRetiredError, match="sonine 0.1.0 is the last release"):
        run_sweep(OLD["eps"], OLD["dim"], OLD["particles"], OLD["collisions_per_particle"], 3, OLD["seed"],
                  old_store, workers=1, warmup_cpp=OLD["warmup_cpp"], quiet=True)
    assert {p.name: p.read_bytes() for p in old_store.parent.iterdir()} == before  # no lock file either
    with open_store(old_store) as db:
        assert len(db) == 4


def test_a_new_store_of_a_retired_backend_is_refused(tmp_path):
    from sonine._validate import ParameterError

    with pytest.raises(ParameterError, match="backend must be one of fast, reference, parallel, cuda, got 'buckets'"):
        run_sweep("0.5", 3, 200, 5, 1, 1, tmp_path / "b.sqlite", workers=1, warmup_cpp=1, quiet=True,
                  backend="buckets")
    assert list(tmp_path.iterdir()) == []


def test_the_result_schema_is_recorded_in_new_stores_and_left_alone_in_old_ones(old_store, tmp_path):
    from sonine.sweep.store import RESULT_SCHEMA

    new = tmp_path / "new.sqlite"
    run_sweep("0.5", 3, 200, 5, 1, 1, new, workers=1, warmup_cpp=1, quiet=True)
    with open_store(new) as db:
        assert db.meta["result_schema"] == RESULT_SCHEMA == db.result_schema == 2
    with open_store(old_store) as db:
        assert "result_schema" not in db.meta and db.result_schema == 1
    run_sweep(OLD["eps"], OLD["dim"], OLD["particles"], OLD["collisions_per_particle"], 3, OLD["seed"],
              old_store, workers=1, warmup_cpp=OLD["warmup_cpp"], quiet=True)
    with open_store(old_store) as db:  # resumed, not migrated
        assert "result_schema" not in db.meta and db.result_schema == 1 and len(db) == 6
