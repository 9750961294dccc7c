"""sonine evolve --preset: the three classic experiments run, draw their figure and state their numbers."""

import json
import math

import pytest

from sonine.cli import main
from sonine.report.presets import run_preset


def test_mpemba_preset_crosses_and_its_control_does_not(tmp_path):
    out = run_preset("mpemba", tmp_path, particles=4000, replicas=3, seed=2)
    cases = out["cases"]
    assert cases["mpemba"]["theory_crossing_time"] > 0 and cases["control"]["theory_crossing_time"] is None
    assert 0 < out["x0"] < out["window"]  # inside the linear window, where the theory says they cross
    for path in out["figures"]:
        assert (tmp_path / path.split("/")[-1]).stat().st_size > 1000


def test_haff_preset_follows_the_theory_at_late_times(tmp_path):
    out = run_preset("haff", tmp_path, particles=4000, replicas=4, seed=3, eps=(0.9,))
    (row,) = out["eps"]
    # T/T_Haff from a Maxwellian settles near 1 (the a2 transient shifts it by O(a2)); the a2-a3
    # theory follows the DSMC within its errors plus the theory's O(a2^2) truncation
    assert abs(row["T_over_haff"] - row["T_over_haff_theory"]) < 3 * row["T_over_haff_err"] + 1e-3
    assert abs(row["a2_end"] - row["a2_exact_steady"]) < 4 * row["a2_end_err"]


def test_kovacs_preset_on_the_command_line(tmp_path, capsys):
    code = main(["evolve", "--preset", "kovacs", "--eps", "0.5", "--particles", "4000", "--replicas", "3",
                 "--out", str(tmp_path), "--json", "--quiet"])
    assert code in (0, None)
    out = json.loads(capsys.readouterr().out)
    assert out["hump_theory"]["sign"] == -1  # eps < 1/sqrt(2): a minimum
    assert math.isfinite(out["switch_time"]) and abs(out["switch_time"] - out["switch_time_theory"]) < 0.2
    assert json.loads((tmp_path / "kovacs.json").read_text())["preset"] == "kovacs"


@pytest.mark.parametrize("argv, message", [
    (["--preset", "mpemba", "--eps", "0.3,0.5"], "takes one eps"),
    (["--preset", "kovacs", "--eps", "1"], "inelastic"),
    (["--preset", "haff", "--model", "viscoelastic", "--dissipation", "0.1"], "smooth"),
    (["--out", "x"], "--out goes with --preset"),
])
def test_bad_preset_options_exit_2(argv, message, capsys):
    assert main(["evolve", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_viscoelastic_preset_reaches_the_t53_plateau(tmp_path, capsys):
    assert main(["evolve", "--preset", "viscoelastic", "--dissipation", "0.1", "--particles", "4000",
                 "--replicas", "3", "--out", str(tmp_path), "--json", "--quiet"]) in (0, None)
    out = json.loads(capsys.readouterr().out)
    end = out["T_t53_end"]
    # late times: T t^(5/3) flat; DSMC and the first-Sonine theory within 3 sigma + 1 % (the theory's truncation)
    assert abs(end["dsmc"] - end["theory"]) < 3 * end["err"] + 0.01 * end["theory"], end
    assert out["a2_minimum_theory"]["a2"] < 0 and 5 < out["a2_minimum_theory"]["s"] < 20
    # the exact transient and the first-Sonine theory: within 1 % on the plateau, and the exact a2 dips deeper
    assert abs(end["exact"] / end["theory"] - 1) < 0.01, end
    exact_min = out["a2_minimum_exact"]
    assert exact_min["a2"] < out["a2_minimum_theory"]["a2"] and 5 < exact_min["s"] < 20
    assert (tmp_path / "viscoelastic.png").stat().st_size > 1000


def test_mpemba_preset_under_white_noise(tmp_path):
    out = run_preset("mpemba", tmp_path, particles=4000, replicas=3, seed=5, state="white-noise")
    assert out["drive"] == "white-noise" and 0 < out["x0"] < out["window"]
    assert out["cases"]["mpemba"]["theory_crossing_time"] > 0 and out["cases"]["control"]["theory_crossing_time"] is None
    assert set(out["cases"]["control"]) >= {"crossing_time", "crossing_time_err"}
    assert (tmp_path / "mpemba.png").stat().st_size > 1000
