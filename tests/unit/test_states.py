"""Driven states (SPEC section 8): closures, the a2 / a2-a3 theories with them, tails, bad input."""

import json

import numpy as np
import pytest

from sonine._validate import ParameterError
from sonine.cli import main
from sonine.theory.collision import collision_prefactor
from sonine.theory.hierarchy import hierarchy_residual, solve_hierarchy, solve_linearised
from sonine.theory.polynomials import moments_from_coefficients
from sonine.theory import predictions as th
from sonine.theory.predictions import STATE_KEYS, TABLE_KEYS, theory_table
from sonine.theory.states import HCS, as_state, moment_closure, thermostat_moment

EPS_GRID = np.round(np.arange(0.1, 1.0001, 0.1), 10)
WN = as_state("white-noise")


@pytest.mark.parametrize("dim", [2, 3])
def test_white_noise_closure_mu4_is_d_plus_2_mu2(dim):
    mu2 = np.array([0.3, 1.7, 2.2])
    # <c^2> = d/2 for every distribution (definition of T), whatever <c^4> is
    mu4 = moment_closure(WN, 4, dim, mu2, dim / 2, np.array([5.0, 4.2, 3.3]))
    np.testing.assert_allclose(mu4, (dim + 2) * mu2, rtol=1e-14)


@pytest.mark.parametrize("dim", [2, 3])
def test_gaussian_thermostat_closure_equals_the_hcs_closure_for_every_p(dim):
    rng = np.random.default_rng(3)
    for p in range(2, 21, 2):
        mu2 = rng.uniform(0.1, 3.0, size=5)
        c_pm2 = rng.uniform(0.5, 50.0, size=5)
        c_p = rng.uniform(0.5, 80.0, size=5)
        gaussian = thermostat_moment(p, dim, xi2=0.0, gamma=-mu2 / dim, c_pm2=c_pm2, c_p=c_p)
        hcs = moment_closure(HCS, p, dim, mu2, c_pm2, c_p)
        np.testing.assert_allclose(gaussian, hcs, rtol=1e-13, atol=0)
        np.testing.assert_allclose(hcs, p / dim * mu2 * c_p, rtol=1e-13)


@pytest.mark.parametrize("dim", [2, 3])
def test_white_noise_closure_is_the_general_thermostat_with_no_friction(dim):
    mu2, c2, c4 = 1.3, dim / 2, 4.1
    for p in range(4, 21, 2):
        wn = moment_closure(WN, p, dim, mu2, c2 * p, c4 * p)
        np.testing.assert_allclose(wn, thermostat_moment(p, dim, mu2 / dim, 0.0, c2 * p, c4 * p), rtol=1e-14)
        bath = moment_closure(as_state("fokker-planck", 0.7), p, dim, mu2, c2 * p, c4 * p)
        np.testing.assert_allclose(bath, thermostat_moment(p, dim, 0.7 + mu2 / dim, 0.7, c2 * p, c4 * p),
                                   rtol=1e-14)


@pytest.mark.parametrize("dim", [2, 3])
def test_linear_white_noise_a2_is_the_closed_form(dim):
    np.testing.assert_allclose(th.a2_linear(EPS_GRID, dim, "white-noise"), th.a2_linear_closed_form(EPS_GRID, dim),
                               rtol=1e-12, atol=1e-15)
    # d = 3 denominator of van Noije & Ernst's heated case: 241 - 177 eps + 30 eps^2 (1 - eps)
    if dim == 3:
        e = EPS_GRID
        vne = 16 * (1 - e) * (1 - 2 * e**2) / (241 - 177 * e + 30 * e**2 * (1 - e))
        np.testing.assert_allclose(th.a2_linear(e, 3, "white-noise"), vne, rtol=1e-12, atol=1e-15)


def test_orientation_values_of_spec_section_8():
    for dim, eps, value in [(3, 0.5, 0.02560), (3, 0.8, -0.00868), (3, 0.9, -0.01179),
                            (2, 0.5, 0.03563), (2, 0.8, -0.01349)]:
        assert float(th.a2_linear(eps, dim, "white-noise")) == pytest.approx(value, abs=5e-6)
    a2, a3 = th.a2_a3_linear(0.5, 3, "white-noise")
    assert float(a2) == pytest.approx(0.02492, abs=5e-6)
    assert float(a3) == pytest.approx(-0.00332, abs=5e-6)
    # the non-linear (quadratic) white-noise a2 is within 3e-5 of the linear one for eps >= 0.1
    for dim in (2, 3):
        diff = np.abs(th.a2_nonlinear(EPS_GRID, dim, "white-noise") - th.a2_linear(EPS_GRID, dim, "white-noise"))
        assert diff.max() <= 3e-5


@pytest.mark.parametrize("dim", [2, 3])
def test_the_closed_form_reaches_the_hcs_a2_at_the_gaussian_friction(dim):
    # gamma~ = -(1 - eps^2)/d gives van Noije & Ernst's cooling a2 exactly (SPEC section 8)
    e = EPS_GRID[:-1]
    g = -(1 - e**2) / dim * collision_prefactor(dim)
    np.testing.assert_allclose(th.a2_linear_closed_form(e, dim, g), th.a2_van_noije_ernst(e, dim), rtol=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
def test_bath_a2_tends_to_0_at_large_friction_and_to_white_noise_at_small(dim):
    e = np.array([0.2, 0.5, 0.8])
    wn = th.a2_linear(e, dim, "white-noise")
    wn23 = np.stack(th.a2_a3_nonlinear(e, dim, "white-noise"))
    small = th.a2_linear(e, dim, "fokker-planck", 1e-9)
    np.testing.assert_allclose(small, wn, rtol=1e-7)
    np.testing.assert_allclose(np.stack(th.a2_a3_nonlinear(e, dim, "fokker-planck", 1e-9)), wn23, rtol=1e-6)
    np.testing.assert_allclose(th.a2_linear(e, dim, "fokker-planck", 0.3), th.a2_linear_closed_form(e, dim, 0.3),
                               rtol=1e-12)
    previous = np.abs(wn)
    for g in (1.0, 10.0, 100.0, 1e4):
        a2 = np.abs(th.a2_linear(e, dim, "fokker-planck", g))
        n2, n3 = th.a2_a3_nonlinear(e, dim, "fokker-planck", g)
        assert np.all(a2 < previous)
        assert np.all(np.abs(n2) <= 2 * a2) and np.all(np.abs(n3) <= 2 * a2)
        previous = a2
    assert previous.max() < 1e-4  # ~ 1/G
    sol = solve_hierarchy(e, dim, 5, state="fokker-planck", friction=1e4)
    assert sol.valid.all() and np.abs(sol.coefficients).max() < 1e-4


@pytest.mark.parametrize("dim", [2, 3])
def test_driven_hierarchy_solutions_satisfy_their_closure(dim):
    e = np.array([0.3, 0.6, 0.9])
    for state, friction in (("white-noise", None), ("fokker-planck", 0.8)):
        st = as_state(state, friction)
        sol = solve_hierarchy(e, dim, 4, state=st)
        assert sol.valid.all() and sol.state == state
        assert np.max(np.abs(hierarchy_residual(sol.coefficients, e, dim, st))) < 1e-11
        # the residual of the hcs closure is not zero there: the closure matters
        assert np.max(np.abs(hierarchy_residual(sol.coefficients, e, dim))) > 1e-3
        # mu_p of the solution obeys the state's closure p = 4, 6, 8 (full quadratic mu_p)
        from sonine.theory.collision import collisional_moment

        a = np.zeros((e.size, 5))
        a[:, 0] = 1.0
        a[:, 2:5] = sol.coefficients
        mom = moments_from_coefficients(a, dim, kmax=4)
        mu2 = collisional_moment(2, sol.coefficients, e, dim)
        for p in (4, 6, 8):
            mu_p = collisional_moment(p, sol.coefficients, e, dim)
            want = moment_closure(st, p, dim, mu2, mom[:, p // 2 - 1], mom[:, p // 2])
            np.testing.assert_allclose(mu_p, want, rtol=1e-9, atol=1e-12)
        lin = solve_linearised(e, dim, 3, st)
        np.testing.assert_allclose(lin, np.stack(th.a2_a3_linear(e, dim, st), axis=-1), rtol=0, atol=0)


def test_tail_constants():
    e = np.array([0.2, 0.5, 0.8])
    # d = 3: A = 1.8282 / sqrt((1 - eps^2)(1 + 3 a2 / 16)) (SPEC section 8)
    a2 = 0.03
    np.testing.assert_allclose(th.tail_constant(e, 3, mu2=th.cooling_rate(e, 3, a2)),
                               1.8282 / np.sqrt((1 - e**2) * (1 + 3 * a2 / 16)), rtol=2.8e-5)  # 1.8282 printed to 5 digits
    np.testing.assert_allclose(th.tail_constant(e, 2), (2 / 3) * np.sqrt(2 * 2 * 2 / th.cooling_rate(e, 2)), rtol=1e-14)
    assert th.tail_constant(1.0, 3) == np.inf
    k = th.tail_bath_coefficient(e, 3, 0.5)
    np.testing.assert_allclose(k, 0.5 / (0.5 + th.cooling_rate(e, 3) / 3), rtol=1e-14)
    assert np.all(th.tail_bath_coefficient(e, 3, 0.0) == 0.0)


def test_theory_table_of_a_driven_state_keeps_the_hcs_keys():
    rows = theory_table([0.5, 1.0], 3, state="white-noise", order=3)
    assert tuple(rows[0])[: len(TABLE_KEYS)] == TABLE_KEYS
    assert tuple(rows[0])[-len(STATE_KEYS):] == STATE_KEYS
    assert rows[0]["state"] == "white-noise" and rows[0]["friction"] is None
    assert rows[0]["tail_b"] is None and rows[0]["tail_bath_k"] is None
    assert rows[0]["a2_vne"] == pytest.approx(0.0256, abs=1e-12)
    assert rows[0]["a2_order_3"] == pytest.approx(rows[0]["a2_bp06_nonlinear"], abs=1e-11)
    assert rows[1]["tail_A"] is None and rows[1]["a2_bp06"] == 0.0
    hcs = theory_table([0.5], 3)
    assert tuple(hcs[0]) == TABLE_KEYS  # the hcs rows do not change
    bath = theory_table([0.5], 2, state="fokker-planck", friction=2.0)[0]
    assert bath["friction"] == 2.0 and bath["tail_A"] is None and 0 < bath["tail_bath_k"] < 1


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--state", "nope"], "state must be one of hcs, white-noise, fokker-planck"),
        (["--state", "white-noise", "--friction", "1"], "friction applies only to state 'fokker-planck'"),
        (["--friction", "1"], "friction applies only to state 'fokker-planck'"),
        (["--state", "fokker-planck", "--friction", "-0.5"], "friction must be a finite number >= 0"),
        (["--state", "fokker-planck", "--friction", "nan"], "friction must be a finite number"),
        (["--state", "fokker-planck"], "needs the reduced friction"),
    ],
)
def test_bad_state_input_is_one_line_exit_2(capsys, args, fragment):
    code = main(["theory", "--eps", "0.5", *args, "--json"])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and fragment in err


def test_api_rejects_bad_states():
    with pytest.raises(ParameterError, match="state must be one of"):
        th.a2_linear(0.5, 3, "cooling")
    with pytest.raises(ParameterError, match="friction"):
        th.a2_a3_linear(0.5, 3, "fokker-planck", float("inf"))


def test_cli_json_of_white_noise(capsys):
    code = main(["theory", "--eps", "0.5,0.8", "--state", "white-noise", "--json"])
    out, err = capsys.readouterr()
    assert code == 0 and err == ""
    rows = json.loads(out)
    assert [r["state"] for r in rows] == ["white-noise"] * 2
    assert rows[1]["a2_vne"] == pytest.approx(-0.00868, abs=5e-6)
    code = main(["theory", "--eps", "0.5", "--state", "fokker-planck", "--friction", "1.5"])
    out, _ = capsys.readouterr()
    assert code == 0 and "fokker-planck (friction 1.5)" in out and "tail_k" in out
