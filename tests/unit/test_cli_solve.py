"""``sonine solve``: JSON keys, the cache (a tmp dir), flags and bad input."""

import json

import pytest

from sonine.cli import main

KEYS = {"eps", "dim", "a2", "a3", "a4", "a5", "a6", "a7", "a8", "a9", "a10", "mu2", "tail_b",
        "tail_prefactor", "residual", "refinement_change", "converged", "seconds"}


@pytest.fixture(autouse=True)
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SONINE_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


def test_json_keys_and_cache(capsys, cache):
    assert main(["solve", "--eps", "0.95,1.0", "--nodes", "32", "--json", "--quiet"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["eps"] for r in rows] == [0.95, 1.0]
    for r in rows:
        assert set(r) == KEYS
    files = sorted(p.name for p in cache.iterdir())
    assert len(files) == 2 and all(f.endswith(".npz") for f in files)
    mtimes = {p: p.stat().st_mtime_ns for p in cache.iterdir()}
    # a second call reads the cache (nothing rewritten) and gives the same numbers
    assert main(["solve", "--eps", "0.95,1.0", "--nodes", "32", "--json", "--quiet"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert [r["a2"] for r in again] == [r["a2"] for r in rows]
    assert {p: p.stat().st_mtime_ns for p in cache.iterdir()} == mtimes


def test_unconverged_is_flagged_in_table_and_json(capsys):
    assert main(["solve", "--eps", "0.95", "--nodes", "32", "--tolerance", "1e-15", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "NO" in out and "NOT converged at eps = 0.95" in out
    assert main(["solve", "--eps", "0.95", "--nodes", "32", "--tolerance", "1e-15", "--json", "--quiet"]) == 0
    assert json.loads(capsys.readouterr().out)[0]["converged"] is False


@pytest.mark.parametrize("args, word", [
    (["--eps", "1.5"], "eps"), (["--eps", "0"], "eps"), (["--dim", "4"], "dim"),
    (["--tolerance", "-1"], "tolerance"), (["--tolerance", "abc"], "tolerance"), (["--nodes", "3"], "nodes"),
])
def test_bad_input_one_line_exit_2(capsys, cache, args, word):
    assert main(["solve", "--quiet"] + args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and word in err
    assert not cache.exists()


def test_solve_evolve_gives_the_exact_transient_as_json():
    import json

    from click.testing import CliRunner

    from sonine.cli import cli

    out = CliRunner().invoke(cli, ["solve", "--evolve", "--eps", "0.5", "--times", "0,1e-4,2", "--json"])
    assert out.exit_code == 0, out.output
    data = json.loads(out.output)
    s = [row["s"] for row in data["series"]]
    assert s == [0.0, 1e-4, 2.0]
    slope = data["series"][1]["lnT"] / 1e-4
    assert abs(slope + (1 - 0.25) / 3) < 1e-5 * 0.25  # -d lnT/ds at s = 0 from a Maxwellian: (1 - eps^2)/d
    assert data["series"][2]["step_change"] < 1e-8
    bad = CliRunner().invoke(cli, ["solve", "--evolve", "--eps", "0.5,0.6"])
    assert bad.exit_code != 0


def test_solve_evolve_viscoelastic_starts_with_the_exact_maxwellian_slopes(capsys):
    from sonine.theory.viscoelastic import viscoelastic_initial_slopes

    assert main(["solve", "--evolve", "--model", "viscoelastic", "--dissipation", "0.1", "--times", "0,1e-4",
                 "--json", "--quiet"]) == 0
    data = json.loads(capsys.readouterr().out)
    exact = viscoelastic_initial_slopes(0.1, 3)
    row = data["series"][1]
    assert data["model"] == "viscoelastic" and data["dissipation"] == 0.1
    assert abs(row["a2"] / 1e-4 - exact["a2"]) < 1e-3 * abs(exact["a2"])
    assert abs(-row["lnT"] / 1e-4 - exact["cooling_rate"]) < 1e-3 * exact["cooling_rate"]
    assert row["delta"] < 0.1  # the dissipation falls with T, as delta0 (T/T0)^(1/10)


@pytest.mark.parametrize("args, word", [
    (["--evolve", "--dissipation", "0.1"], "--dissipation goes with --model viscoelastic"),
    (["--evolve", "--model", "viscoelastic"], "needs --dissipation"),
    (["--model", "viscoelastic", "--dissipation", "0.1"], "no stationary state"),
    (["--evolve", "--model", "viscoelastic", "--dissipation", "0.1", "--state", "white-noise"], "only free cooling"),
    (["--evolve", "--model", "viscoelastic", "--dissipation", "2"], "dissipation"),
])
def test_solve_viscoelastic_bad_input_one_line_exit_2(capsys, args, word):
    assert main(["solve", "--quiet"] + args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and word in err
