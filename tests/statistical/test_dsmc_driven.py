"""DSMC of the driven states (SPEC section 8) and the bit-identity of the cooling state.

Statistical checks at fixed seeds, with sigma estimated from the runs (batch means).
"""

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

import sonine
from sonine._validate import ParameterError
from sonine.cli import main
from sonine.dsmc.result import maxwell_collision_frequency
from sonine.theory import a2_a3_linear

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"


def _digest(res) -> str:
    h = hashlib.sha256()
    for name in ("moments", "coefficients", "coefficient_errors", "batch_moments", "tau_int", "histogram_counts",
                 "histogram_batch_counts"):
        h.update(np.ascontiguousarray(getattr(res, name)).tobytes())
    h.update(str((res.accepted_collisions, res.rejected_pairs, res.majorant_exceedances)).encode())
    return h.hexdigest()


def test_hcs_runs_are_bit_identical_to_sonine_010():
    """sha256 of the result arrays of four hcs runs, recorded with sonine 0.1.0 before the driven states."""
    reference = json.loads((FIXTURES / "hcs_reference_v010.json").read_text())
    for case in reference["simulate"].values():
        res = sonine.simulate(**case["params"])
        assert _digest(res) == case["sha256"], case["params"]
        assert res.state == "hcs" and not {"state", "friction", "drive"} & set(res.to_dict())
    # measuring the collision frequency splits the compiled calls but changes no number
    params = reference["simulate"]["0"]["params"]
    res = sonine.simulate(**params, collision_frequency=True)
    assert _digest(res) == reference["simulate"]["0"]["sha256"]
    assert np.isfinite(res.collision_frequency)


@pytest.fixture(scope="module")
def wn05():
    return sonine.simulate(0.5, 3, 20_000, 1100, seed=21, warmup_cpp=20, state="white-noise")


@pytest.fixture(scope="module")
def wn05_half():
    """The same with snapshots (syncs of every particle) twice as often: the scheme's only parameter."""
    return sonine.simulate(0.5, 3, 20_000, 1100, seed=22, warmup_cpp=20, sample_interval_cpp=0.5,
                           state="white-noise")


def test_white_noise_at_08_agrees_with_the_a2_a3_theory():
    res = sonine.simulate(0.8, 3, 20_000, 1200, seed=23, warmup_cpp=20, state="white-noise")
    th2, th3 = (float(x) for x in a2_a3_linear(0.8, 3, "white-noise"))
    s2, s3 = res.coefficient_errors[2], res.coefficient_errors[3]
    assert s2 <= 3e-4
    assert abs(res.coefficients[2] - th2) <= 4 * s2 + 5e-4
    assert abs(res.coefficients[3] - th3) <= 4 * s3 + 5e-4
    assert res.majorant_exceedances == 0
    # the noise strength was set for T = 1 from the theory's mu2: the measured T is 1
    assert abs(res.drive["temperature_mean"] - 1.0) <= 4 * res.drive["temperature_err"] + 1e-3
    # and against the exact steady state (sonine solve --state white-noise: -0.0094655, -0.0034586);
    # 1e-4 allows for the O(1/N) offset at N = 2e4 (|B| <= 2, as in the cooling state)
    from sonine.theory.boltzmann import solve_hcs

    exact = solve_hcs(0.8, 3, state="white-noise", refine=False, max_step=1.0)[0]
    assert exact.newton_converged and abs(exact.a(2) + 0.0094655) < 1e-6 and abs(exact.a(3) + 0.0034586) < 1e-6
    assert abs(res.coefficients[2] - exact.a(2)) <= 4 * s2 + 1e-4
    assert abs(res.coefficients[3] - exact.a(3)) <= 4 * s3 + 1e-4


def test_noise_has_no_time_step_error(wn05, wn05_half):
    """Halving the sync interval leaves a2 unchanged (a block scheme's error would be ~1e-3)."""
    diff = wn05.coefficients[2] - wn05_half.coefficients[2]
    sigma = np.hypot(wn05.coefficient_errors[2], wn05_half.coefficient_errors[2])
    assert 3 * sigma < 1.2e-3  # small enough to see the splitting error of a block scheme (SPEC section 8)
    assert abs(diff) <= 3 * sigma
    th2, _ = a2_a3_linear(0.5, 3, "white-noise")
    for res in (wn05, wn05_half):
        assert abs(res.coefficients[2] - th2) <= 4 * res.coefficient_errors[2] + 5e-4


@pytest.mark.parametrize("state", ["hcs", "white-noise"])
def test_collision_frequency_is_one_minus_a2_over_16_of_the_maxwellian(state, wn05):
    if state == "hcs":
        res = sonine.simulate(0.5, 3, 20_000, 200, seed=24, warmup_cpp=20, collision_frequency=True)
    else:
        res = wn05
    nu_m = maxwell_collision_frequency(3)
    predicted = 1 - res.coefficients[2] / 16
    assert res.collision_frequency_err / nu_m < 3e-4
    assert abs(res.collision_frequency / nu_m - predicted) <= 1e-3
    if state == "white-noise":  # the physical clock: accepted collisions per unit time
        clock = res.drive["collision_frequency_clock"] / nu_m
        err = res.drive["collision_frequency_clock_err"] / nu_m
        assert abs(clock - predicted) <= max(1e-3, 4 * err)


def test_a_strong_bath_makes_the_gas_maxwellian():
    res = sonine.simulate(0.5, 3, 20_000, 200, seed=25, warmup_cpp=20, state="fokker-planck", friction=200.0)
    a, s = res.coefficients[2:7], res.coefficient_errors[2:7]
    assert np.all(np.abs(a) <= 4 * s)
    assert abs(res.drive["friction_effective"] - 200.0) < 0.5
    # the same with weak friction is not Maxwellian (a2 ~ 0.018 at G = 1): the test can fail
    weak = sonine.simulate(0.5, 3, 5_000, 200, seed=26, warmup_cpp=20, state="fokker-planck", friction=1.0)
    assert weak.coefficients[2] > 4 * weak.coefficient_errors[2]


def test_driven_runs_are_reproducible_and_seed_dependent():
    a = sonine.simulate(0.7, 2, 500, 20, seed=5, warmup_cpp=5, state="white-noise")
    b = sonine.simulate(0.7, 2, 500, 20, seed=5, warmup_cpp=5, state="white-noise")
    c = sonine.simulate(0.7, 2, 500, 20, seed=6, warmup_cpp=5, state="white-noise")
    assert _digest(a) == _digest(b) != _digest(c)
    assert a.to_dict()["state"] == "white-noise"
    back = sonine.SimulationResult.from_dict(a.to_dict())
    assert back.state == "white-noise" and back.collision_frequency == a.collision_frequency


def test_bad_driven_input():
    with pytest.raises(ParameterError, match="state must be one of"):
        sonine.simulate(0.5, 3, 100, 5, state="heated")
    with pytest.raises(ParameterError, match="friction applies only"):
        sonine.simulate(0.5, 3, 100, 5, state="white-noise", friction=1.0)
    with pytest.raises(ParameterError, match="backend must be 'fast' or 'parallel'"):
        sonine.simulate(0.5, 3, 100, 5, state="white-noise", backend="reference")


@pytest.mark.parametrize("args", [["--state", "x"], ["--friction", "1"], ["--state", "fokker-planck"],
                                  ["--state", "fokker-planck", "--friction", "nan"]])
def test_run_cli_bad_state_is_one_line(capsys, args):
    code = main(["run", "--particles", "100", "--collisions", "5", *args, "--json"])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1


def test_run_cli_white_noise_json(capsys):
    code = main(["run", "--particles", "400", "--collisions", "10", "--warmup", "2", "--state", "white-noise",
                 "--json"])
    out, _ = capsys.readouterr()
    assert code == 0
    row = json.loads(out)
    assert row["state"] == "white-noise" and row["friction"] is None
    assert row["collision_frequency_maxwell"] == pytest.approx(maxwell_collision_frequency(3))
    assert 0.9 < row["collision_frequency"] / row["collision_frequency_maxwell"] < 1.1
