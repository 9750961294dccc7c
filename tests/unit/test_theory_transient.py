"""The Sonine theories in time (sonine.theory.transient) and ``sonine theory --evolve``."""

import json

import numpy as np
import pytest
from scipy.special import gammaln

from sonine._validate import ParameterError
from sonine.cli import main
from sonine.theory.collision import collision_matrix, collision_prefactor, collisional_moment
from sonine.theory.hierarchy import solve_hierarchy
from sonine.theory.predictions import (
    a2_a3_linear,
    a2_a3_nonlinear,
    a2_nonlinear,
    a2_van_noije_ernst,
    cooling_rate,
)
from sonine.theory.transient import collision_frequency_matrix, evolve_sonine, initial_slopes, relaxation_rate

ORDERS = ["a2", "a2a3", 4]


def _slope(result, key, h):
    """Richardson-extrapolated forward difference at s = 0 from the values at h/2 and h."""
    start = {"lnT": 0.0, "a2": 0.0, "a3": 0.0}[key]
    d1 = (result[key][1] - start) / h
    d2 = (result[key][0] - start) / (h / 2)
    return 2 * d2 - d1


def test_spec_orientation_values():
    slopes = initial_slopes(0.5, 3)
    assert slopes["cooling_rate"] == pytest.approx(0.25, rel=1e-15)
    assert slopes["a2"] == pytest.approx(0.025, rel=1e-15)
    # 3 (1-eps^2)(8 eps^4 - 12 eps^2 + 3) / [4 d (d+2)(d+4)] at eps = 1/2, d = 3: 1.125/420
    assert slopes["a3"] == pytest.approx(1.125 / 420, rel=1e-14)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("eps", [0.2, 0.5, 0.9])
@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("linearised", [False, True])
def test_initial_slopes_from_a_maxwellian_are_exact(dim, eps, order, linearised):
    h = 1e-3
    r = evolve_sonine(eps, dim, [h / 2, h], order=order, linearised=linearised)
    exact = initial_slopes(eps, dim)
    assert -_slope(r, "lnT", h) == pytest.approx(exact["cooling_rate"], rel=1e-8)
    assert _slope(r, "a2", h) == pytest.approx(exact["a2"], rel=1e-6)
    if order != "a2":
        assert _slope(r, "a3", h) == pytest.approx(exact["a3"], rel=1e-6)
    # the reported rate at the Maxwellian is the exact one
    r0 = evolve_sonine(eps, dim, [0.0], order=order, linearised=linearised)
    assert r0["cooling_rate"][0] == pytest.approx(exact["cooling_rate"], rel=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("order", ORDERS)
def test_elastic_maxwellian_stays_one_and_t_equals_s(dim, order):
    s = np.array([0.0, 0.5, 3.0, 20.0])
    r = evolve_sonine(1.0, dim, s, order=order)
    for k in range(2, max(r["order"], 3) + 1):
        assert np.max(np.abs(r[f"a{k}"])) <= 1e-13
    assert np.max(np.abs(r["lnT"])) <= 1e-13
    np.testing.assert_allclose(r["t"], s, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(r["tau"], s / (2 * collision_prefactor(dim)), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(r["collision_frequency"], 1.0, rtol=1e-13)


def _steady_coefficients(eps, dim, order, linearised) -> np.ndarray:
    """a_2..a_k0 of the steady theory with the same closure."""
    if order == "a2":
        return np.array([float((a2_van_noije_ernst if linearised else a2_nonlinear)(eps, dim))])
    if order == "a2a3":
        return np.array([float(x) for x in (a2_a3_linear if linearised else a2_a3_nonlinear)(eps, dim)])
    return solve_hierarchy(eps, dim, order, linearised=linearised).coefficients[0]


def _steady(eps, dim, order, linearised):
    a = _steady_coefficients(eps, dim, order, linearised)
    return a[0], (a[1] if a.size > 1 else 0.0)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("eps", [0.3, 0.8])
@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("linearised", [False, True])
def test_long_times_reach_the_steady_theory_and_haff(dim, eps, order, linearised):
    a3_0 = 0.0 if order == "a2" else -0.03
    r = evolve_sonine(eps, dim, [100.0, 150.0], a2_0=0.1, a3_0=a3_0, order=order, linearised=linearised)
    a2s, a3s = (float(x) for x in _steady(eps, dim, order, linearised))
    assert r["a2"][-1] == pytest.approx(a2s, rel=1e-6)
    assert r["a3"][-1] == pytest.approx(a3s, rel=1e-6, abs=1e-15)
    # in collision count the cooling state cools exponentially: constant -d lnT/ds
    rate = -(r["lnT"][1] - r["lnT"][0]) / 50.0
    assert rate == pytest.approx(r["cooling_rate"][-1], rel=1e-8)
    # the closure's own rate at the steady coefficients: (2/d) mu2 / (omega/nu0)
    a = _steady_coefficients(eps, dim, order, linearised)
    full = np.concatenate([[1.0, 0.0], a])
    w = collision_frequency_matrix(full.size - 1, dim)
    if linearised:
        m2 = collision_matrix(2, a.size + 1, dim, eps)[0]  # mu_2 linear in every a_k (a4 enters it too)
        mu2 = collision_prefactor(dim) * (m2[0] + 2 * m2[2:] @ a)
        if order != 4:
            assert mu2 == pytest.approx(cooling_rate(eps, dim, a[0], a[1] if a.size > 1 else 0.0), rel=1e-13)
        omega = 1 + 2 * w[0, 2:] @ a
    else:
        mu2 = collisional_moment(2, a, eps, dim)
        omega = full @ w @ full
    assert rate == pytest.approx((2 / dim) * mu2 / (2 * collision_prefactor(dim) * omega), rel=1e-8)
    # its first orders, exact where mu2 and omega are linear in a2, a3 (the linearised a2, a2-a3 theories)
    first = (1 - eps**2) / dim * (1 + 3 * a2s / 16 + a3s / 64) / (1 - a2s / 16 - a3s / 64)
    if linearised and order != 4:
        assert rate == pytest.approx(first, rel=1e-9)
    elif order != 4:  # the rest is O(a^2)
        assert rate == pytest.approx(first, rel=2e-3)


def test_collision_frequency_matrix():
    for dim in (2, 3):
        w = collision_frequency_matrix(6, dim)
        assert w[0, 0] == pytest.approx(1.0, abs=1e-13)  # the normalisation of the quadrature, not set
        assert 2 * w[0, 2] == pytest.approx(-1 / 16, rel=1e-12)
        assert 2 * w[0, 3] == pytest.approx(-1 / 64, rel=1e-12)
        np.testing.assert_allclose(w, w.T, rtol=0, atol=0)
        h, q = dim / 2, dim / 2 + 0.5
        for k in range(2, 7):  # first order: 2^{-k} E[sqrt(u) S_k(u)]/E[sqrt(u)], u ~ Gamma(d/2)
            n = np.arange(k + 1)
            terms = (-1.0) ** n * np.exp(gammaln(k + h) - gammaln(n + h) - gammaln(k - n + 1) - gammaln(n + 1)
                                         + gammaln(q + n) - gammaln(q))
            assert w[0, k] == pytest.approx(terms.sum() / 2**k, rel=1e-9, abs=1e-14)
        assert w[2, 2] == pytest.approx(-15 / 1024, rel=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("eps", [0.1, 0.5, 0.9, 1.0])
def test_relaxation_rate_is_the_linear_a2_theory(dim, eps):
    a2s = float(a2_van_noije_ernst(eps, dim))
    a2_0, h = a2s + 0.01, 1e-3
    r = evolve_sonine(eps, dim, [h / 2, h], a2_0=a2_0, order="a2", linearised=True)
    slope = 2 * (r["a2"][0] - a2_0) / (h / 2) - (r["a2"][1] - a2_0) / h
    # da2/ds = -lambda_s (a2 - a2_vNE) omega_M/omega: omega at a2_0 is 1 - a2_0/16
    assert -slope / 0.01 * (1 - a2_0 / 16) == pytest.approx(relaxation_rate(eps, dim), rel=1e-7)
    if eps == 1.0:
        assert relaxation_rate(eps, dim) == pytest.approx(4 * (dim - 1) / (dim * (dim + 2)), rel=1e-15)


@pytest.mark.parametrize(
    "kwargs",
    [dict(order="a4"), dict(order=1), dict(order=11), dict(order=2.5), dict(times_s=[1.0, 0.5]),
     dict(times_s=[-1.0]), dict(times_s=[]), dict(a3_0=0.1), dict(eps=0.0), dict(eps=1.5), dict(dim=4),
     dict(a2_0=np.nan)],
)
def test_bad_input_raises(kwargs):
    args = dict(eps=0.5, dim=3, times_s=[1.0])
    args.update(kwargs)
    with pytest.raises(ParameterError):
        evolve_sonine(**args)


def _run(capsys, *args):
    code = main(["theory", *args])
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_evolve_json_is_the_api(capsys):
    code, out, err = _run(capsys, "--evolve", "--eps", "0.6", "--dim", "2", "--times", "log:0.1:10:3",
                          "--order", "a2a3", "--a2-initial", "0.05", "--json")
    assert code == 0 and err == ""
    data = json.loads(out)
    assert (data["eps"], data["dim"], data["order"], data["linearised"]) == (0.6, 2, 3, False)
    api = evolve_sonine(0.6, 2, np.geomspace(0.1, 10, 3), a2_0=0.05, order="a2a3")
    assert [row["s"] for row in data["series"]] == pytest.approx([0.1, 1.0, 10.0], rel=1e-15)
    assert list(data["series"][0]) == ["s", "t", "tau", "lnT", "a2", "a3", "cooling_rate", "collision_frequency"]
    for key in data["series"][0]:
        assert [row[key] for row in data["series"]] == list(api[key])


def test_cli_evolve_table(capsys):
    code, out, _err = _run(capsys, "--evolve", "--eps", "0.5", "--order", "4", "--linearised")
    assert code == 0
    lines = out.splitlines()
    assert lines[0].startswith("#") and "k0 = 4" in lines[0] and "linearised" in lines[0]
    body = [line for line in lines if not line.startswith("#")]
    assert body[0].split() == ["s", "t", "tau", "lnT", "a2", "a3", "a4", "cooling_rate", "collision_frequency"]
    assert len(body) == 1 + 6 and len({len(line) for line in body}) == 1


@pytest.mark.parametrize(
    "args,name",
    [
        (["--evolve", "--eps", "0.5,0.6"], "--eps"),
        (["--evolve", "--eps", "0.5", "--times", "2,1"], "--times"),
        (["--evolve", "--eps", "0.5", "--times", "log:1:2"], "--times"),
        (["--evolve", "--eps", "0.5", "--a3-initial", "0.1"], "--a3-initial"),
        (["--evolve", "--eps", "0.5", "--state", "white-noise"], "--state"),
        (["--evolve", "--eps", "0.5", "--order", "a4"], "--order"),
        (["--eps", "0.5", "--times", "1"], "--evolve"),
        (["--eps", "0.5", "--order", "a2"], "--evolve"),
    ],
)
def test_cli_evolve_bad_input_is_one_line_and_exit_2(capsys, args, name):
    code, out, err = _run(capsys, *args)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and name in err and "Traceback" not in err
